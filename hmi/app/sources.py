"""Sources for the jobs: ``hmi.io``'s schemes plus ``sim:``, the simulator, registered here
(as pyserial registers its URL handlers) so that the stages never import the simulator and
a job that does not use it never loads it."""

from __future__ import annotations

import time
from collections.abc import Callable

from hmi.io.sources import Source, source_for_url


def _simulated(url: str, *, realtime: bool, clock: Callable[[], float]) -> Source:
    from hmi.simulator.source import SimulatedSource

    return SimulatedSource.from_url(url, realtime=realtime, clock=clock)


SCHEMES = {"sim": _simulated}


def open_source(url: str, *, realtime: bool = True,
                clock: Callable[[], float] = time.monotonic) -> Source:
    """The source for a URL: a serial port or pyserial URL, ``replay:FILE`` or ``sim:...``."""
    return source_for_url(url, realtime=realtime, clock=clock, schemes=SCHEMES)
