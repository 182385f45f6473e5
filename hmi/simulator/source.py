"""Source: the simulator in-process (no pseudo-terminal), in real time or as fast as possible.

The composition root registers it for ``sim:`` URLs (``hmi.app.sources``); ``hmi.io`` never
imports the simulator."""

from __future__ import annotations

import time
from collections.abc import Callable

from hmi.io.decoder import StreamDecoder
from hmi.io.samples import StreamBatch, StreamCounters
from hmi.io.sources import parse_options
from hmi.io.sources.pacing import Pacer
from hmi.simulator.system import SimulationSettings, WispSystem

_OPTIONS = {"wisps": int, "seed": int, "loss": float, "corrupt": float, "seconds": float}
_FRAMES_PER_POLL = 4


class SimulatedSource:
    """Simulated WISPs -> their USB bytes -> the decoder, without any port in between."""

    def __init__(self, system: WispSystem, *, seconds: float | None = None,
                 realtime: bool = True, clock: Callable[[], float] = time.monotonic):
        self.description = f"sim:{system.settings.n_wisps} WISPs, seed {system.settings.seed}"
        self.system = system
        self._decoder = StreamDecoder()
        self._limit = None if seconds is None else int(round(seconds / system.frame_period_host_s))
        self._done = 0
        self._realtime = realtime
        self._clock = clock
        self._pacer: Pacer | None = None

    @classmethod
    def from_url(cls, url: str, *, realtime: bool, clock) -> "SimulatedSource":
        query = url[len("sim:"):].lstrip("/").lstrip("?")
        o = parse_options(query, _OPTIONS, url)
        settings = SimulationSettings(
            n_wisps=o.get("wisps", 15), seed=o.get("seed", 1), packet_loss=o.get("loss", 0.0),
            byte_error_rate=o.get("corrupt", 0.0))
        return cls(WispSystem(settings), seconds=o.get("seconds"), realtime=realtime, clock=clock)

    @property
    def counters(self) -> StreamCounters:
        return self._decoder.counters

    @property
    def finished(self) -> bool:
        return self._limit is not None and self._done >= self._limit

    def open(self) -> None:
        self._pacer = Pacer(self._clock, self._realtime)

    def poll(self, timeout_s: float) -> StreamBatch:
        if self.finished:
            return StreamBatch()
        n = _FRAMES_PER_POLL if self._limit is None else min(_FRAMES_PER_POLL,
                                                             self._limit - self._done)
        due = (self._done + n) * self.system.frame_period_host_s
        if not self._pacer.wait_for(due, timeout_s):
            return StreamBatch()
        step = self.system.step(n)
        self._done += n
        return self._decoder.feed(step.data, self._pacer.now())

    def close(self) -> None:
        pass
