"""A phone's motion sensors, whatever app sends them, into samples (docs/sensors.md).

Phones send the accelerometer, the gyroscope and the magnetometer as separate readings, each
on its own schedule. :class:`PhoneDecoder` joins them into samples on one time base: one sample
per gyroscope reading, the accelerometer interpolated to its time (it waits for the reading
after it, at most ``_HOLD_S``, then holds the last one), the magnetometer's last reading held.
Values arrive calibrated by the phone (m/s^2 with gravity, rad/s, microtesla); they travel as
integer counts of fixed resolution (:data:`RESOLUTION`), so that the stages see a sensor like any
other, with a calibration that undoes the resolution (:func:`phone_calibration`).

The messages (the bytes one reading or one reply is, logged as they came):

- ``phone-sensorserver`` (SensorServer, umer0586/SensorServer): JSON ``{"values": [x, y, z],
  "timestamp": NS, "accuracy": A}``, one connection per sensor type; logged as
  ``TYPE\\nJSON`` (the connection's type before the message). Android's units: m/s^2, rad/s, uT;
  the timestamp in nanoseconds of the phone's clock.
- ``phone-phyphox`` (phyphox's remote interface): the JSON reply of ``/get`` with the buffers
  ``accX accY accZ acc_time``, ``gyrX gyrY gyrZ gyr_time`` and ``magX magY magZ mag_time``
  (seconds from the experiment's start).
- ``phone-udp-ids`` (IMU+GPS-Stream style): a line ``t_s, 3, ax, ay, az, 4, gx, gy, gz[, 5, mx,
  my, mz]`` (sensor ids 3 accelerometer, 4 gyroscope, 5 magnetometer; seconds).
- ``phone-udp-columns`` (HyperIMU style, its timestamp on and the accelerometer, gyroscope and
  magnetometer chosen in that order): ``t_ms, ax, ay, az, gx, gy, gz[, mx, my, mz]``.
"""

from __future__ import annotations

import json
import math

import numpy as np

from hmi.errors import SourceError
from hmi.io.sample_track import SampleTrack
from hmi.io.samples import SensorCounters, StreamBatch, StreamCounters

PHONE_KINDS = ("phone-sensorserver", "phone-phyphox", "phone-udp-ids", "phone-udp-columns")
RESOLUTION = {"acc": 1e-4, "gyro": 1e-3, "mag": 1e-3}
"""Units per count as phone values travel: m/s^2, deg/s, microtesla."""
MIN_RATE_HZ = 25.0
_RATE_AFTER_S = 2.0
_HOLD_S = 0.2
ANDROID_TYPES = {"android.sensor.accelerometer": "acc", "android.sensor.gyroscope": "gyro",
                 "android.sensor.magnetic_field": "mag"}
_UDP_IDS = {3: "acc", 4: "gyro", 5: "mag"}
_RATE_ADVICE = {
    "phone-sensorserver": "in SensorServer's settings set the sampling rate to the fastest "
                          "(its default, 200000 us, is 5 Hz)",
    "phone-phyphox": "use an experiment whose sensors run at their highest rate (rate 0 in the "
                     "wisp-hmi experiment of docs/sensors.md)",
    "phone-udp-ids": "set the app's sending interval to 10 ms or less",
    "phone-udp-columns": "set HyperIMU's sampling rate to 10 ms or less",
}


def phone_calibration(source: str):
    """The calibration that turns values travelling at :data:`RESOLUTION` back into the
    device's own (a phone's, a board's in SI units)."""
    from hmi.io.hid_reports import Calibration

    return Calibration(np.zeros(3), np.full(3, RESOLUTION["gyro"]), np.zeros(3),
                       np.full(3, RESOLUTION["acc"]), source, raw_counts=False)


class PhoneDecoder:
    """Messages of one phone -> joined 6- or 9-axis samples (``use_mag``: wait for the
    magnetometer and carry it)."""

    def __init__(self, kind: str, sensor_id: int = 1, use_mag: bool = False):
        if kind not in PHONE_KINDS:
            raise ValueError(f"no decoder for {kind!r}")
        self.kind, self.sensor_id, self.use_mag = kind, sensor_id, use_mag
        self.counters = StreamCounters()
        self._sensor = self.counters.sensors.setdefault(sensor_id, SensorCounters())
        self._t0: float | None = None
        self._acc: list[tuple[float, tuple]] = []
        self._gyro: list[tuple[float, tuple, float]] = []
        self._mag: tuple | None = None
        self._gyro_first: float | None = None
        self._gyro_count = 0
        self._rate_checked = False
        self._track = SampleTrack(sensor_id, self._sensor, kind, 100.0, follow_rate=False)
        self._phyphox_seen: dict[str, float] = {}

    # -- messages ------------------------------------------------------------------------
    def feed(self, message: bytes, host_t_s: float) -> int:
        """One message as it came; returns the readings it held (0 for one it could not read:
        counted as corrupt). A phone sending below 25 Hz is refused with what to change."""
        self.counters.bytes_in += len(message)
        try:
            readings = list(self._parse(message))
        except (ValueError, KeyError, TypeError, IndexError, UnicodeDecodeError):
            self.counters.frames_corrupt += 1
            self._sensor.packets_corrupt += 1
            return 0
        self._sensor.packets_ok += 1
        self._sensor.last_host_t_s = host_t_s
        for what, t_s, values in readings:
            self._reading(what, t_s, values, host_t_s)
        self._join(final=False)
        return len(readings)

    def _parse(self, message: bytes):
        if self.kind == "phone-sensorserver":
            head, _, body = message.partition(b"\n")
            data = json.loads(body if body else head)
            what = ANDROID_TYPES[data.get("type") or head.decode()]
            yield what, float(data["timestamp"]) * 1e-9, _unit(what, data["values"][:3])
        elif self.kind == "phone-phyphox":
            buffers = json.loads(message)["buffer"]
            for what, prefix in (("acc", "acc"), ("gyro", "gyr"), ("mag", "mag")):
                if f"{prefix}_time" not in buffers:
                    continue
                times = buffers[f"{prefix}_time"]["buffer"]
                axes = [buffers[f"{prefix}{a}"]["buffer"] for a in "XYZ"]
                seen = self._phyphox_seen.get(what, -math.inf)
                for i, t in enumerate(times):
                    if t is None or t <= seen or any(a[i] is None for a in axes):
                        continue
                    seen = t
                    yield what, float(t), _unit(what, [a[i] for a in axes])
                self._phyphox_seen[what] = seen
        else:
            fields = [f.strip() for f in message.decode("ascii").strip().split(",")]
            if self.kind == "phone-udp-ids":
                t = float(fields[0])
                for at in range(1, len(fields) - 3, 4):
                    what = _UDP_IDS.get(int(float(fields[at])))
                    if what:
                        yield what, t, _unit(what, [float(v) for v in fields[at + 1:at + 4]])
            else:
                t = float(fields[0]) / 1000.0
                values = [float(v) for v in fields[1:]]
                if len(values) not in (6, 9):
                    raise ValueError("a HyperIMU line has 6 or 9 values after its timestamp")
                for what, at in (("acc", 0), ("gyro", 3), ("mag", 6)):
                    if at < len(values):
                        yield what, t, _unit(what, values[at:at + 3])

    def _reading(self, what: str, t_s: float, values, host_t_s: float) -> None:
        if self._t0 is None:
            self._t0 = t_s
        t = t_s - self._t0
        if what == "acc":
            if not self._acc or t > self._acc[-1][0]:
                self._acc.append((t, values))
        elif what == "gyro":
            if self._gyro and t <= self._gyro[-1][0]:
                return
            self._gyro.append((t, values, host_t_s))
            self._gyro_count += 1
            if self._gyro_first is None:
                self._gyro_first = t
            elif not self._rate_checked and t - self._gyro_first >= _RATE_AFTER_S:
                self._rate_checked = True
                rate = (self._gyro_count - 1) / (t - self._gyro_first)
                if rate < MIN_RATE_HZ:
                    raise SourceError(f"the phone sends its gyroscope {rate:.0f} times a second; "
                                      f"wisp-hmi needs {MIN_RATE_HZ:.0f} or more: "
                                      f"{_RATE_ADVICE[self.kind]}")
                self._track.set_rate(rate)
        elif what == "mag":
            self._mag = values

    # -- joining -------------------------------------------------------------------------
    def _join(self, final: bool) -> None:
        keep = []
        for t, gyro, host in self._gyro:
            acc = None if keep else self._acc_at(t, final or self._gyro[-1][0] - t > _HOLD_S)
            if acc is None or (self.use_mag and self._mag is None):
                keep.append((t, gyro, host))  # and every later one: samples stay in order
                continue
            self._emit(t, host, acc, gyro)
        self._gyro = keep
        # the accelerometer readings still needed: from the one before the oldest waiting gyro
        if self._acc:
            oldest = self._gyro[0][0] if self._gyro else self._track.t_s or 0.0
            first = max(0, int(np.searchsorted([a[0] for a in self._acc], oldest)) - 1)
            self._acc = self._acc[first:]

    def _acc_at(self, t: float, hold: bool):
        """The accelerometer at ``t``: between its readings either side; the last one when
        ``hold`` (it stopped, or is slower); None while the reading after ``t`` is awaited."""
        if not self._acc:
            return None
        times = [a[0] for a in self._acc]
        k = int(np.searchsorted(times, t))
        if k < len(times) and times[k] == t:
            return self._acc[k][1]
        if 0 < k < len(times):
            (t0, a0), (t1, a1) = self._acc[k - 1], self._acc[k]
            w = (t - t0) / (t1 - t0)
            return tuple(x0 + w * (x1 - x0) for x0, x1 in zip(a0, a1))
        if k == 0:
            return self._acc[0][1] if hold else None
        return self._acc[-1][1] if hold else None

    def _emit(self, t: float, host: float, acc, gyro) -> None:
        row = [round(v / RESOLUTION["acc"]) for v in acc] + [round(v / RESOLUTION["gyro"]) for v in gyro]
        if self.use_mag:
            row += [round(v / RESOLUTION["mag"]) for v in self._mag]
        self._track.add(t, host, row)

    @property
    def rate_hz(self) -> float:
        return self._track.rate_hz

    def take(self) -> StreamBatch:
        """The samples joined since the last call."""
        return self._track.take()


def _unit(what: str, values) -> tuple:
    """Android's and the apps' units to the travelling ones: the gyroscope from rad/s to deg/s."""
    v = [float(x) for x in values]
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise ValueError("a reading has three finite values")
    if what == "gyro":
        v = [math.degrees(x) for x in v]
    return tuple(v)
