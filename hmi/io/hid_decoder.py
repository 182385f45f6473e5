"""A game controller's input reports, one at a time, into sample blocks on the device's own clock
— the one decoder behind a live controller (``hid:``), a text HID capture and a log of raw
reports (docs/sensors.md).

The PlayStation controllers' counters are unwrapped into seconds (across a silence longer than
half the counter's period the host clock says how many times it wrapped); the Switch
controllers have no clock to trust, so their frames take the host's, 5 ms apart. A jump of the
device clock is counted as lost reports and handed on as a :class:`Gap` (the dropout safety);
a Bluetooth report failing its CRC-32 and a truncated report are counted, never passed on.
"""

from __future__ import annotations

from hmi.io import hid_reports
from hmi.io.sample_track import SampleTrack
from hmi.io.samples import SensorCounters, StreamBatch, StreamCounters

NOMINAL_RATE_HZ = {"switch": 200.0, "playstation": 250.0}
"""Samples a second before the device's own steps are measured: a PlayStation controller sends a
report every 4 ms over USB; a Switch controller three frames every 15 ms."""


class HidDecoder:
    """One controller's reports -> :class:`StreamBatch` es of 6-axis raw counts (int16 as the
    device sends them), with the battery in percent."""

    def __init__(self, kind: str, sensor_id: int = 1):
        if kind not in hid_reports.LAYOUTS and kind not in hid_reports.SWITCH_KINDS:
            raise ValueError(f"no decoder for {kind!r}")
        self.kind = kind
        self.sensor_id = sensor_id
        self.switch = kind in hid_reports.SWITCH_KINDS
        self.counters = StreamCounters()
        self._sensor = self.counters.sensors.setdefault(sensor_id, SensorCounters())
        self._track = SampleTrack(sensor_id, self._sensor, kind,
                                  NOMINAL_RATE_HZ["switch" if self.switch else "playstation"])
        self._stamp: int | None = None
        self._host: float | None = None
        self._host0: float | None = None
        self._t_s = 0.0
        self.truncated = 0
        self.crc_failures = 0

    def feed(self, report: bytes, host_t_s: float, *, strict: bool = False) -> int:
        """One report as hidapi's ``read()`` gives it; returns the motion frames it held (0 for a
        report of another id, a damaged or a truncated one). ``strict``: a truncated report
        raises ValueError (a capture names the line) instead of being counted."""
        self.counters.bytes_in += len(report)
        try:
            if self.switch:
                frames = hid_reports.parse_switch(report)
            else:
                one = hid_reports.parse(self.kind, report)
                frames = None if one is None else [one]
        except ValueError as exc:
            if "CRC" in str(exc):
                self.crc_failures += 1
            elif strict:
                raise
            else:
                self.truncated += 1
            self.counters.frames_corrupt += 1
            self._sensor.packets_corrupt += 1
            return 0
        if frames is None:
            self.counters.frames_unknown += 1
            return 0
        self._sensor.packets_ok += 1
        self._sensor.last_host_t_s = host_t_s
        self._sensor.battery_percent = frames[-1].battery_percent
        if self.switch:
            self._switch_frames(frames, host_t_s)
        else:
            self._playstation(frames[0], host_t_s)
        return len(frames)

    def _playstation(self, r: hid_reports.Reading, host_t_s: float) -> None:
        layout = hid_reports.LAYOUTS[self.kind]
        if self._stamp is not None:
            modulo = 1 << (8 * layout.timestamp_bytes)
            dt = ((r.timestamp - self._stamp) % modulo) * layout.timestamp_s
            period = modulo * layout.timestamp_s
            gap = host_t_s - self._host
            if gap > period / 2:  # the counter wrapped unseen: the host says how often
                dt += round((gap - dt) / period) * period
            if dt <= 0:
                return  # the same report again: nothing new
            self._t_s += dt
        self._stamp, self._host = r.timestamp, host_t_s
        self._track.add(self._t_s, host_t_s, (*r.accel, *r.gyro), r.battery_percent)

    def _switch_frames(self, frames: list[hid_reports.Reading], host_t_s: float) -> None:
        step = hid_reports.SWITCH_FRAME_S
        if self._host0 is None:
            self._host0 = host_t_s - (len(frames) - 1) * step
        for k, r in enumerate(frames):
            t = host_t_s - (len(frames) - 1 - k) * step - self._host0
            last = self._track.t_s
            if last is not None and t - last < step / 2:  # early on a busy host: keep the order
                t = last + step
            self._track.add(t, host_t_s, (*r.accel, *r.gyro), r.battery_percent)

    @property
    def rate_hz(self) -> float:
        return self._track.rate_hz

    def take(self) -> StreamBatch:
        """What was decoded since the last call."""
        return self._track.take()
