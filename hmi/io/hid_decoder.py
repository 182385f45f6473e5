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

import numpy as np

from hmi.io import hid_reports
from hmi.io.samples import SIX_AXES, Gap, SampleBlock, SensorCounters, StreamBatch, StreamCounters

NOMINAL_RATE_HZ = {"switch": 200.0, "playstation": 250.0}
"""Samples a second before the device's own steps are measured: a PlayStation controller sends a
report every 4 ms over USB; a Switch controller three frames every 15 ms."""
_GAP_STEPS = 4
"""A jump of more than this many sample steps is a gap (handed on for the dropout safety)."""


class HidDecoder:
    """One controller's reports -> :class:`StreamBatch` es of 6-axis raw counts (int16 as the
    device sends them), with the battery in percent."""

    def __init__(self, kind: str, sensor_id: int = 1):
        if kind not in hid_reports.LAYOUTS and kind not in hid_reports.SWITCH_KINDS:
            raise ValueError(f"no decoder for {kind!r}")
        self.kind = kind
        self.sensor_id = sensor_id
        self.switch = kind in hid_reports.SWITCH_KINDS
        self.rate_hz = NOMINAL_RATE_HZ["switch" if self.switch else "playstation"]
        self._step_s = 1.0 / self.rate_hz
        self.counters = StreamCounters()
        self._sensor = self.counters.sensors.setdefault(sensor_id, SensorCounters())
        self._stamp: int | None = None
        self._host: float | None = None
        self._host0: float | None = None
        self._t_s = 0.0
        self._index = -1
        self._rows: list[tuple] = []
        self._gaps: list[Gap] = []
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
            self._advance(dt, host_t_s)
        else:
            self._index = 0
        self._stamp, self._host = r.timestamp, host_t_s
        self._rows.append((self._index, self._t_s, host_t_s, (*r.accel, *r.gyro), r.battery_percent))

    def _switch_frames(self, frames: list[hid_reports.Reading], host_t_s: float) -> None:
        step = hid_reports.SWITCH_FRAME_S
        if self._host0 is None:
            self._host0 = host_t_s - (len(frames) - 1) * step
        for k, r in enumerate(frames):
            t = host_t_s - (len(frames) - 1 - k) * step - self._host0
            if self._index >= 0:
                dt = t - self._t_s
                if dt < step / 2:  # a report early on a busy host: keep the frames in order
                    t, dt = self._t_s + step, step
                self._advance(dt, host_t_s)
            else:
                self._index = 0
            self._t_s = t
            self._rows.append((self._index, t, host_t_s, (*r.accel, *r.gyro), r.battery_percent))

    def _advance(self, dt: float, host_t_s: float) -> None:
        """The next sample ``dt`` after the last: lost reports counted, a long jump a Gap."""
        steps = max(1, int(round(dt / self._step_s)))
        if steps > 1:
            self._sensor.packets_lost += steps - 1
            if steps > _GAP_STEPS:
                self._gaps.append(Gap(self.sensor_id, self._index + 1, steps - 1, 0, host_t_s,
                                      t_s=self._t_s + self._step_s, duration_s=dt - self._step_s))
        elif self._sensor.packets_ok > 8:  # follow the device's real pace (a slow average)
            self._step_s += 0.02 * (dt - self._step_s)
            self.rate_hz = float(np.clip(1.0 / self._step_s, 25.0, 1000.0))
        self._index += steps
        self._t_s += dt

    def take(self) -> StreamBatch:
        """What was decoded since the last call."""
        rows, gaps = self._rows, self._gaps
        self._rows, self._gaps = [], []
        if not rows:
            return StreamBatch((), tuple(gaps))
        index, t, host, counts, battery = zip(*rows)
        block = SampleBlock(
            sensor_id=self.sensor_id, sample_index=np.array(index, dtype=np.int64),
            t_s=np.array(t, dtype=float), host_t_s=np.array(host, dtype=float),
            counts=np.array(counts, dtype=np.int32), battery_v=np.full(len(rows), np.nan, np.float32),
            flags=np.zeros(len(rows), np.uint8), channels=SIX_AXES,
            rate_hz=round(self.rate_hz, 1), clock=self.kind,
            battery_percent=np.array(battery, dtype=np.float32))
        return StreamBatch((block,), tuple(gaps))
