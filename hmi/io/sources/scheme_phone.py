"""Sources: a phone's motion sensors over the network (docs/sensors.md), joined by
:class:`hmi.io.phone.PhoneDecoder`:

- ``sensorserver://HOST[:PORT]`` — SensorServer; the phone is the WebSocket server and each
  sensor type is a connection of its own (``/sensor/connect?type=android.sensor.gyroscope``);
- ``phyphox://HOST[:PORT]`` — phyphox's remote interface, polled (``/get`` with the buffers'
  time thresholds, after ``/control?cmd=start``);
- ``udp://[HOST]:PORT?format=ids|columns`` — a UDP sender on the phone (IMU+GPS-Stream style
  sensor ids, or HyperIMU style columns); wisp-hmi listens on PORT.

Options for all: ``mag=1`` (carry the magnetometer), ``sensor=N`` (the samples' sensor id,
default 1). The network is read by a worker thread per connection; ``poll`` hands on what came
(every message also raw, for the log). A phone that goes away is a ``disconnected`` link event
(the dropout safety releases everything); WebSocket and HTTP are tried again every second.
"""

from __future__ import annotations

import json
import queue
import socket
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Callable
from urllib.parse import urlsplit

from hmi.errors import SourceError
from hmi.io.device_info import DeviceInfo
from hmi.io.phone import ANDROID_TYPES, PhoneDecoder, phone_calibration
from hmi.io.samples import LinkEvent, RawReport, StreamBatch, StreamCounters
from hmi.io.sources import parse_options

_OPTIONS = {"mag": int, "sensor": int, "format": str, "every": float}
_DEFAULT_PORT = {"sensorserver": 8080, "phyphox": 8080}
_RETRY_S = 1.0
_MAX_ITEMS_PER_POLL = 2048


class PhoneSource:
    """One phone: worker threads put (message, host time) in a queue; ``poll`` decodes them."""

    finished = False

    def __init__(self, url: str, *, clock: Callable[[], float] = time.monotonic):
        scheme, _, rest = url.partition("://")
        if scheme not in ("sensorserver", "phyphox", "udp") or not rest:
            raise SourceError(f"{url}: a phone is sensorserver://HOST[:PORT], phyphox://HOST[:PORT] "
                              "or udp://[HOST]:PORT?format=ids|columns")
        parts = urlsplit(url)
        options = parse_options(parts.query, _OPTIONS, url)
        self.url, self.description, self.scheme = url, url, scheme
        self.host = parts.hostname or ("0.0.0.0" if scheme == "udp" else "")
        try:
            self.port = parts.port or _DEFAULT_PORT.get(scheme)
        except ValueError:
            self.port = None
        if not self.host or not self.port:
            raise SourceError(f"{url}: give the phone's address and port (the app shows them), "
                              f"e.g. {scheme}://192.168.1.20:8080" if scheme != "udp" else
                              f"{url}: give the port the phone sends to, e.g. udp://:5555?format=ids")
        fmt = options.get("format", "ids")
        if scheme == "udp" and fmt not in ("ids", "columns"):
            raise SourceError(f"{url}: format is ids (sensor ids in each line) or columns (HyperIMU)")
        self.kind = {"sensorserver": "phone-sensorserver", "phyphox": "phone-phyphox"}.get(
            scheme, f"phone-udp-{fmt}")
        self.sensor_id = options.get("sensor", 1)
        self.use_mag = bool(options.get("mag", 0))
        self.every_s = options.get("every", 0.05)
        self._clock = clock
        self._decoder = PhoneDecoder(self.kind, self.sensor_id, self.use_mag)
        self._queue: queue.Queue = queue.Queue()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._socket: socket.socket | None = None
        self._opened = False
        # a phone has no serial to tell it by (its address changes): its kind is its identity
        self.info = DeviceInfo(self.kind, "", f"{self.kind} at {self.host}:{self.port}",
                               phone_calibration(f"the phone's own calibrated values ({self.kind})"),
                               {"mag": self.use_mag})

    @property
    def counters(self) -> StreamCounters:
        return self._decoder.counters

    @property
    def devices(self) -> dict[int, DeviceInfo]:
        return {self.sensor_id: self.info}

    def open(self) -> None:
        """Connect (or bind the UDP port); a second call does nothing."""
        if self._opened:
            return
        if self.scheme == "udp":
            self._bind()
            workers = [self._udp]
        elif self.scheme == "sensorserver":
            self._probe_websocket()
            types = [t for t, what in ANDROID_TYPES.items() if what != "mag" or self.use_mag]
            workers = [lambda t=t: self._websocket(t) for t in types]
        else:
            self._phyphox_start()
            workers = [self._phyphox]
        self._opened = True
        self._link("connected", f"{self.kind} at {self.host}:{self.port}")
        for work in workers:
            thread = threading.Thread(target=work, name=f"phone-{self.scheme}", daemon=True)
            thread.start()
            self._threads.append(thread)

    def _link(self, kind: str, detail: str) -> None:
        self._queue.put(LinkEvent(kind, self._clock(), detail))

    # -- UDP -----------------------------------------------------------------------------
    def _bind(self) -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind((self.host, self.port))
        except OSError as exc:
            sock.close()
            raise SourceError(f"cannot listen on UDP port {self.port} ({exc.strerror}): another "
                              "program holds it, or choose a port above 1024") from None
        sock.settimeout(0.2)
        self._socket = sock

    def _udp(self) -> None:
        while not self._stop.is_set():
            try:
                data, _ = self._socket.recvfrom(65536)
            except socket.timeout:
                continue
            except OSError:
                return
            host = self._clock()
            for line in data.splitlines():
                if line.strip():
                    self._queue.put((line, host))

    # -- SensorServer --------------------------------------------------------------------
    def _ws_url(self, android_type: str) -> str:
        return f"ws://{self.host}:{self.port}/sensor/connect?type={android_type}"

    def _probe_websocket(self) -> None:
        from websockets.sync.client import connect

        try:
            with connect(self._ws_url("android.sensor.gyroscope"), open_timeout=3):
                pass
        except Exception as exc:  # noqa: BLE001 - any failure to reach the phone, said once
            raise SourceError(f"cannot reach SensorServer at {self.host}:{self.port} ({exc}): "
                              "start its server on the phone, check the address it shows, and that "
                              "both are on the same network") from None

    def _websocket(self, android_type: str) -> None:
        from websockets.sync.client import connect

        while not self._stop.is_set():
            try:
                with connect(self._ws_url(android_type), open_timeout=3) as ws:
                    while not self._stop.is_set():
                        try:
                            message = ws.recv(timeout=0.5)
                        except TimeoutError:
                            continue
                        data = message.encode() if isinstance(message, str) else message
                        self._queue.put((android_type.encode() + b"\n" + data, self._clock()))
            except Exception as exc:  # noqa: BLE001 - the phone went away: say so, try again
                if self._stop.is_set():
                    return
                self._link("disconnected", f"{android_type}: {exc}; trying again")
                self._stop.wait(_RETRY_S)

    # -- phyphox -------------------------------------------------------------------------
    def _get(self, path: str) -> bytes:
        with urllib.request.urlopen(f"http://{self.host}:{self.port}{path}", timeout=2) as reply:
            return reply.read()

    def _phyphox_start(self) -> None:
        try:
            self._get("/control?cmd=start")
        except (OSError, urllib.error.URLError) as exc:
            raise SourceError(f"cannot reach phyphox at {self.host}:{self.port} ({exc}): open the "
                              "experiment, allow remote access in its menu, and give the address "
                              "it shows") from None

    def _phyphox(self) -> None:
        since = {"acc": None, "gyr": None, "mag": None}
        groups = ["acc", "gyr"] + (["mag"] if self.use_mag else [])
        down = False
        while not self._stop.is_set():
            query = []
            for g in groups:
                t = since[g]
                mark = "full" if t is None else f"{t!r}|{g}_time"
                query += [f"{g}{a}={mark}" for a in "XYZ"]
                query.append(f"{g}_time=" + ("full" if t is None else repr(t)))
            try:
                reply = self._get("/get?" + "&".join(query))
                buffers = json.loads(reply)["buffer"]
                for g in groups:
                    times = [v for v in buffers.get(f"{g}_time", {}).get("buffer", []) if v is not None]
                    if times:
                        since[g] = max(times)
                self._queue.put((reply, self._clock()))
                if down:
                    down = False
                    self._link("connected", f"phyphox at {self.host}:{self.port} again")
            except (OSError, ValueError, KeyError, urllib.error.URLError) as exc:
                if not down:
                    down = True
                    self._link("disconnected", f"phyphox: {exc}; trying again")
                self._stop.wait(_RETRY_S)
                continue
            self._stop.wait(self.every_s)

    # -- the caller's side ---------------------------------------------------------------
    def poll(self, timeout_s: float) -> StreamBatch:
        links, reports = [], []
        try:
            item = self._queue.get(timeout=timeout_s)
        except queue.Empty:
            return StreamBatch()
        while True:
            if isinstance(item, LinkEvent):
                links.append(item)
            else:
                message, host = item
                reports.append(RawReport(self.sensor_id, host, message))
                self._decoder.feed(message, host)
            if len(reports) >= _MAX_ITEMS_PER_POLL:
                break
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                break
        batch = self._decoder.take()
        return StreamBatch(batch.blocks, batch.gaps, tuple(links), tuple(reports))

    def close(self) -> None:
        self._stop.set()
        if self._socket is not None:
            self._socket.close()
        for thread in self._threads:
            thread.join(timeout=2.0)
