"""Simulated phones speaking the apps' own protocols on this machine's loopback, so that the
phone sources run end to end (docs/sensors.md): a SensorServer WebSocket server (one connection
per sensor type, JSON readings with nanosecond timestamps), a phyphox remote interface over HTTP
(``/control``, ``/get`` with time thresholds) and a UDP sender (sensor-id lines or HyperIMU
columns). Each reads a motion script in real time at its own rate per sensor, on the phone's
clock (Android's: nanoseconds since boot). Android's units: m/s^2 with gravity, rad/s, uT.
"""

from __future__ import annotations

import json
import socket
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qsl, urlsplit

import numpy as np

from hmi.simulator.motion import MotionScript

_BOOT_NS = 3_925_657_519_043_709  # a phone up for some days (the app's README example)


class _Phone:
    """A phone's sensors on its clock: readings from the motion script, with a little noise."""

    def __init__(self, motion: MotionScript, rates_hz: dict[str, float], seed: int = 1):
        self.motion, self.rates_hz = motion, rates_hz
        self.rng = np.random.default_rng([seed, 0x9E])
        self.t0 = time.monotonic()
        self.stop = threading.Event()

    def reading(self, what: str, t: float) -> list[float]:
        truth = self.motion.truth(np.array([t]))
        if what == "acc":
            return (truth.acc_mps2[0] + self.rng.normal(0, 0.01, 3)).tolist()
        if what == "gyro":
            return np.radians(truth.gyro_dps[0] + self.rng.normal(0, 0.05, 3)).tolist()
        return (truth.mag_ut[0] + self.rng.normal(0, 0.3, 3)).tolist()

    def schedule(self, what: str):
        """(phone time) of each reading of one sensor, in real time, until stopped."""
        period = 1.0 / self.rates_hz[what]
        k = 0
        while not self.stop.is_set():
            t = k * period
            wait = self.t0 + t - time.monotonic()
            if wait > 0:
                self.stop.wait(wait)
            yield t
            k += 1


class SensorServerPhone(_Phone):
    """The SensorServer app: ``ws://127.0.0.1:PORT/sensor/connect?type=android.sensor.X``."""

    TYPES = {"android.sensor.accelerometer": "acc", "android.sensor.gyroscope": "gyro",
             "android.sensor.magnetic_field": "mag"}

    def __init__(self, motion: MotionScript, rates_hz: dict[str, float], seed: int = 1):
        from websockets.sync.server import serve

        super().__init__(motion, rates_hz, seed)
        self.server = serve(self._handler, "127.0.0.1", 0)
        self.port = self.server.socket.getsockname()[1]
        self.connections = 0
        self._thread = threading.Thread(target=self.server.serve_forever, daemon=True)
        self._thread.start()

    def _handler(self, connection) -> None:
        query = dict(parse_qsl(urlsplit(connection.request.path).query))
        what = self.TYPES.get(query.get("type", ""))
        if what is None or what not in self.rates_hz:
            connection.close(1008, "unknown sensor type")
            return
        self.connections += 1
        try:
            for t in self.schedule(what):
                connection.send(json.dumps({"accuracy": 3, "timestamp": _BOOT_NS + int(t * 1e9),
                                            "values": self.reading(what, t)}))
        except Exception:  # noqa: BLE001 - the client went away
            return

    def close(self) -> None:
        self.stop.set()
        self.server.shutdown()


class PhyphoxPhone(_Phone):
    """phyphox with an experiment of buffers accX..acc_time, gyrX..gyr_time, magX..mag_time."""

    PREFIX = {"acc": "acc", "gyro": "gyr", "mag": "mag"}

    def __init__(self, motion: MotionScript, rates_hz: dict[str, float], seed: int = 1):
        super().__init__(motion, rates_hz, seed)
        self.buffers: dict[str, list] = {}
        self.lock = threading.Lock()
        self.measuring = False
        phone = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):  # quiet
                pass

            def do_GET(self):
                body = phone.answer(self.path)
                self.send_response(200)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.port = self.server.server_address[1]
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def _fill(self, what: str) -> None:
        for t in self.schedule(what):
            if not self.measuring:
                continue
            values = self.reading(what, t)
            p = self.PREFIX[what]
            with self.lock:
                self.buffers.setdefault(f"{p}_time", []).append(t)
                for axis, v in zip("XYZ", values):
                    self.buffers.setdefault(f"{p}{axis}", []).append(v)

    def answer(self, path: str) -> bytes:
        parts = urlsplit(path)
        if parts.path == "/control":
            if not self.measuring:
                self.measuring = True
                self.t0 = time.monotonic()
                for what in self.rates_hz:
                    threading.Thread(target=self._fill, args=(what,), daemon=True).start()
            return b'{"result": true}'
        out = {}
        with self.lock:
            for name, value in parse_qsl(parts.query, keep_blank_values=True):
                data = self.buffers.get(name, [])
                if value == "full":
                    chosen = list(data)
                elif "|" in value:
                    threshold, by = value.split("|", 1)
                    times = self.buffers.get(by, [])
                    chosen = [v for v, t in zip(data, times) if t > float(threshold)]
                elif value:
                    chosen = [v for v in data if v > float(value)]
                else:
                    chosen = data[-1:]
                out[name] = {"size": 0, "updateMode": "partial", "buffer": chosen}
        return json.dumps({"buffer": out, "status": {"measuring": self.measuring}}).encode()

    def close(self) -> None:
        self.stop.set()
        self.server.shutdown()


class UdpPhone(_Phone):
    """A UDP sender: every gyroscope period one line with the newest of each sensor
    (``ids``: ``t, 3, ax, ay, az, 4, gx, gy, gz[, 5, ...]`` in seconds; ``columns``: HyperIMU's
    ``t_ms, ax, ..., gz[, mx, my, mz]``)."""

    def __init__(self, motion: MotionScript, rates_hz: dict[str, float], port: int, fmt: str = "ids",
                 seed: int = 1):
        super().__init__(motion, rates_hz, seed)
        self.fmt, self.port = fmt, port
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._thread = threading.Thread(target=self._send, daemon=True)
        self._thread.start()

    def _send(self) -> None:
        for t in self.schedule("gyro"):
            values = {w: self.reading(w, t) for w in ("acc", "gyro", "mag") if w in self.rates_hz}
            if self.fmt == "ids":
                fields = [f"{t:.4f}"]
                for ident, w in ((3, "acc"), (4, "gyro"), (5, "mag")):
                    if w in values:
                        fields += [str(ident)] + [f"{v:.6f}" for v in values[w]]
            else:
                fields = [str(int(round(t * 1000)))] + [f"{v:.6f}" for w in ("acc", "gyro", "mag")
                                                        if w in values for v in values[w]]
            try:
                self.sock.sendto((", ".join(fields) + "\n").encode(), ("127.0.0.1", self.port))
            except OSError:
                return

    def close(self) -> None:
        self.stop.set()
        self.sock.close()


def free_udp_port() -> int:
    """A UDP port nobody listens on now (for a test's phone)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]

