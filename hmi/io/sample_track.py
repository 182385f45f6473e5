"""One device's samples as its decoder makes them (a game controller, a phone, a board): the
sample numbers from the device's clock, lost samples counted, a long jump handed on as a
:class:`Gap` (the dropout safety), the rate followed as the device keeps it, and the rows
gathered into :class:`SampleBlock` s."""

from __future__ import annotations

import numpy as np

from hmi.io.protocol import CHANNELS
from hmi.io.samples import SIX_AXES, Gap, SampleBlock, SensorCounters, StreamBatch

GAP_STEPS = 4
"""A jump of more than this many sample steps is a gap."""


class SampleTrack:
    """``add`` each sample (device time, host time, counts); ``take`` the block of what came."""

    def __init__(self, sensor_id: int, counters: SensorCounters, clock: str, rate_hz: float,
                 follow_rate: bool = True):
        self.sensor_id, self.counters, self.clock = sensor_id, counters, clock
        self.rate_hz = rate_hz
        self.step_s = 1.0 / rate_hz
        self.follow_rate = follow_rate
        self.t_s: float | None = None
        self._index = -1
        self._samples = 0
        self._rows: list[tuple] = []
        self._gaps: list[Gap] = []

    def set_rate(self, rate_hz: float) -> None:
        self.rate_hz = float(np.clip(rate_hz, 25.0, 1000.0))
        self.step_s = 1.0 / self.rate_hz

    def add(self, t_s: float, host_t_s: float, counts, battery_percent: float | None = None) -> None:
        if self.t_s is None:
            self._index = 0
        else:
            dt = t_s - self.t_s
            steps = max(1, int(round(dt / self.step_s)))
            if steps > 1:
                self.counters.packets_lost += steps - 1
                if steps > GAP_STEPS:
                    self._gaps.append(Gap(self.sensor_id, self._index + 1, steps - 1, 0, host_t_s,
                                          t_s=self.t_s + self.step_s, duration_s=dt - self.step_s))
            elif self.follow_rate and self._samples > 8:  # the device's real pace, a slow average
                self.set_rate(1.0 / (self.step_s + 0.02 * (dt - self.step_s)))
            self._index += steps
        self.t_s = t_s
        self._samples += 1
        self._rows.append((self._index, t_s, host_t_s, counts, battery_percent))

    def take(self) -> StreamBatch:
        """The samples added since the last call (6 or 9 axes, as the rows are)."""
        rows, gaps = self._rows, self._gaps
        self._rows, self._gaps = [], []
        if not rows:
            return StreamBatch((), tuple(gaps))
        if len({len(r[3]) for r in rows}) > 1:  # a device that changed its axes mid-stream
            rows = [(i, t, h, c[:6], b) for i, t, h, c, b in rows]
        index, t, host, counts, battery = zip(*rows)
        n = len(rows)
        block = SampleBlock(
            sensor_id=self.sensor_id, sample_index=np.array(index, dtype=np.int64),
            t_s=np.array(t, dtype=float), host_t_s=np.array(host, dtype=float),
            counts=np.array(counts, dtype=np.int64), battery_v=np.full(n, np.nan, np.float32),
            flags=np.zeros(n, np.uint8), channels=CHANNELS if len(counts[0]) == 9 else SIX_AXES,
            rate_hz=round(self.rate_hz, 1), clock=self.clock,
            battery_percent=None if battery[0] is None else np.array(battery, dtype=np.float32))
        return StreamBatch((block,), tuple(gaps))
