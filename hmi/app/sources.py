"""Sources for the jobs: ``hmi.io``'s schemes plus ``sim:``, the simulator, registered here (as
pyserial registers its URL handlers) so that the stages never import the simulator and a job
that does not use it never loads it.

``sim:?device=KIND`` is a simulated game controller worn on the demo user's head, behind
hidapi's own interface: the same ``hid:`` source and decoders as a real one (docs/sensors.md)."""

from __future__ import annotations

import time
from collections.abc import Callable

from hmi.io.sources import Source, parse_options, source_for_url

_SIM_DEVICE_OPTIONS = {"device": str, "seed": int, "battery": float}


def _simulated(url: str, *, realtime: bool, clock: Callable[[], float]) -> Source:
    query = url[len("sim:"):].lstrip("/").lstrip("?")
    if "device=" in query:
        return simulated_controller(parse_options(query, _SIM_DEVICE_OPTIONS, url), url, clock)
    from hmi.simulator.source import SimulatedSource

    return SimulatedSource.from_url(url, realtime=realtime, clock=clock)


def simulated_controller(options: dict, url: str, clock: Callable[[], float] = time.monotonic):
    """A ``hid:`` source on a simulated controller worn on the demo user's head."""
    from hmi.errors import SourceError
    from hmi.io.sources.scheme_hid import HidSource
    from hmi.simulator.controller import KINDS
    from hmi.simulator.head_user import demo_session
    from hmi.simulator.hid_device import SimulatedController, SimulatedHidApi

    kind, seed = options["device"], options.get("seed", 1)
    if kind not in KINDS:
        raise SourceError(f"{url}: the simulator speaks {', '.join(KINDS)}, not {kind!r}")
    motion, _ = demo_session(seed, repeats=20)
    controller = SimulatedController(kind, motion, seed=seed, clock=clock,
                                     battery_percent=options.get("battery", 80.0))
    source = HidSource(f"hid:{kind}", api=SimulatedHidApi([controller]), clock=clock)
    source.description = f"simulated {kind} on the demo user's head (seed {seed})"
    return source


SCHEMES = {"sim": _simulated}


def open_source(url: str, *, realtime: bool = True,
                clock: Callable[[], float] = time.monotonic) -> Source:
    """The source for a URL: a serial port or pyserial URL, ``replay:FILE``, ``hid:...`` or
    ``sim:...``."""
    return source_for_url(url, realtime=realtime, clock=clock, schemes=SCHEMES)
