"""Real-time pacing for sources that play back data (replays, the in-process simulator)."""

from __future__ import annotations

import threading
from collections.abc import Callable


class Pacer:
    """Releases data at its due time on ``clock`` (real time), or at once (fast)."""

    def __init__(self, clock: Callable[[], float], realtime: bool):
        self._clock = clock
        self.realtime = realtime
        self._sleeper = threading.Event()
        self.start_s = clock()

    def now(self) -> float:
        return self._clock()

    def wait_for(self, offset_s: float, timeout_s: float) -> bool:
        """Wait until ``start + offset_s``, at most timeout_s; True when it is due."""
        if not self.realtime:
            return True
        delay = self.start_s + offset_s - self._clock()
        if delay <= 0:
            return True
        self._sleeper.wait(min(delay, timeout_s))
        return delay <= timeout_s
