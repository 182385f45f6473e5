"""A microcontroller's IMU over a serial port: the wisp-hmi line protocol (docs/sensors.md; the
sketch in ``docs/mcu-imu/wisp-hmi-imu.ino``).

Text lines, ``\\n``-terminated, at any baud rate the port is opened with:

- a header, sent at start and again every second so that a reader that attaches late learns
  the format: ``# wisp-hmi imu 1 chip=mpu6050 units=counts acc_lsb_per_g=16384
  gyro_lsb_per_dps=131`` (``units=si``: m/s^2, deg/s, microtesla, e.g. a BNO08x's; with a
  magnetometer in counts, also ``mag_lsb_per_ut=``);
- one sample a line: ``t_us,ax,ay,az,gx,gy,gz`` or with ``,mx,my,mz`` — the microcontroller's
  ``micros()`` (32 bits, it wraps after 71.6 minutes: unwrapped here; a reset of the board, the
  clock starting again, is bridged by the host clock), then integers (counts) or decimals (SI).

Other lines (the board's own prints, a line cut by a reconnect) are counted and skipped; data
lines before the first header are skipped (their format is not known yet).
"""

from __future__ import annotations

import numpy as np

from hmi.io.hid_reports import GRAVITY_MPS2, Calibration
from hmi.io.phone import RESOLUTION, phone_calibration
from hmi.io.sample_track import SampleTrack
from hmi.io.samples import SensorCounters, StreamBatch, StreamCounters

MAGIC = "# wisp-hmi imu 1"
KIND = "mcu-serial"
_WRAP_S = (1 << 32) * 1e-6
_MAX_LINE = 256


class McuHeader:
    """What a header line says."""

    def __init__(self, line: str):
        fields = dict(f.split("=", 1) for f in line[len(MAGIC):].split() if "=" in f)
        self.chip = fields.get("chip", "imu")
        self.si = fields.get("units", "counts") == "si"
        try:
            self.acc_lsb_per_g = float(fields.get("acc_lsb_per_g", 1.0))
            self.gyro_lsb_per_dps = float(fields.get("gyro_lsb_per_dps", 1.0))
            self.mag_lsb_per_ut = float(fields.get("mag_lsb_per_ut", 1.0))
        except ValueError:
            raise ValueError(f"a header with a scale that is not a number: {line!r}") from None
        if not self.si and (self.acc_lsb_per_g <= 0 or self.gyro_lsb_per_dps <= 0):
            raise ValueError("a counts header needs acc_lsb_per_g and gyro_lsb_per_dps above 0")
        self.text = line

    def calibration(self) -> Calibration:
        """The chip's datasheet scale (counts), or the travelling resolution (SI values)."""
        if self.si:
            return phone_calibration(f"{self.chip}: its own SI values")
        return Calibration(np.zeros(3), np.full(3, 1.0 / self.gyro_lsb_per_dps), np.zeros(3),
                           np.full(3, GRAVITY_MPS2 / self.acc_lsb_per_g),
                           f"{self.chip}: datasheet scale ({self.acc_lsb_per_g:g} counts per g, "
                           f"{self.gyro_lsb_per_dps:g} per deg/s)")


class McuDecoder:
    """Bytes (or whole lines) from the board -> sample blocks on its clock."""

    def __init__(self, sensor_id: int = 1, keep_lines: bool = False):
        """``keep_lines``: gather every complete line in :attr:`lines` (a live source logs them)."""
        self.sensor_id = sensor_id
        self.keep_lines = keep_lines
        self.header: McuHeader | None = None
        self.counters = StreamCounters()
        self._sensor = self.counters.sensors.setdefault(sensor_id, SensorCounters())
        self._partial = b""
        self._track = SampleTrack(sensor_id, self._sensor, KIND, 100.0)
        self._last_us: int | None = None
        self._last_host = 0.0
        self._t_s = 0.0
        self.lines: list[tuple[bytes, float]] = []
        """Every complete line, newline included, with ``keep_lines`` (the caller empties it)."""

    def mark_reconnected(self) -> None:
        self._partial = b""  # a line cut by the reconnect is not joined to the next one

    def feed(self, data: bytes, host_t_s: float) -> None:
        """Bytes as read (a logged line with its newline too); :meth:`take` gives the samples."""
        self.counters.bytes_in += len(data)
        chunks = (self._partial + data).split(b"\n")
        self._partial = chunks.pop()
        if len(self._partial) > _MAX_LINE:  # no newline in sight: not this protocol
            self.counters.bytes_discarded += len(self._partial)
            self._partial = b""
        for line in chunks:
            self._line(line, host_t_s)

    def _line(self, raw: bytes, host_t_s: float) -> None:
        """One complete line (without its newline)."""
        if self.keep_lines:
            self.lines.append((raw + b"\n", host_t_s))
        text = raw.decode("ascii", errors="replace").strip()
        if not text:
            return
        if text.startswith(MAGIC):
            try:
                self.header = McuHeader(text)
            except ValueError:
                self.counters.frames_corrupt += 1
            return
        if self.header is None or not text[0].isdigit():  # the board's own prints, comments
            self.counters.frames_unknown += 1
            return
        try:
            fields = text.split(",")
            t_us = int(fields[0])
            if len(fields) not in (7, 10):
                raise ValueError
            values = [float(v) for v in fields[1:]] if self.header.si else [int(v) for v in fields[1:]]
            if not all(np.isfinite(values)):
                raise ValueError
        except ValueError:
            self.counters.frames_corrupt += 1
            self._sensor.packets_corrupt += 1
            return
        self._sample(t_us, values, host_t_s)

    def _sample(self, t_us: int, values, host_t_s: float) -> None:
        if self._last_us is not None:
            dt = ((t_us - self._last_us) % (1 << 32)) * 1e-6
            host_gap = host_t_s - self._last_host
            if dt > host_gap + 1.0:  # the board started again (its clock from 0): the host's
                dt = max(host_gap, self._track.step_s)
            if dt <= 0:
                return
            self._t_s += dt
        self._last_us, self._last_host = t_us, host_t_s
        self._sensor.packets_ok += 1
        self._sensor.last_host_t_s = host_t_s
        if self.header.si:
            res = [RESOLUTION["acc"]] * 3 + [RESOLUTION["gyro"]] * 3 + [RESOLUTION["mag"]] * 3
            values = [round(v / r) for v, r in zip(values, res)]
        self._track.add(self._t_s, host_t_s, values)

    def take(self) -> StreamBatch:
        """The samples decoded since the last call."""
        return self._track.take()
