"""Sample sources chosen by URL, one handler module per scheme (as pyserial's
``serial_for_url`` loads ``protocol_<scheme>``):

- a device path or any pyserial URL (``/dev/ttyUSB0``, ``COM3``, ``socket://host:port``,
  ``rfc2217://``, ``loop://``): the base station, read live (scheme_serial);
- ``replay:FILE``: a recording log or a byte capture played back (scheme_replay);
- ``hid:[KIND | VID:PID][?serial=S&sensor=N]``: a game controller through hidapi (scheme_hid);
- ``sensorserver://HOST:PORT``, ``phyphox://HOST:PORT``, ``udp://[HOST]:PORT?format=...``: a
  phone's motion sensors over the network (scheme_phone);
- ``mcu:PORT[?baud=115200]``: a microcontroller's IMU in the wisp-hmi line protocol (scheme_mcu);
- more schemes from the caller: ``source_for_url(url, schemes={"sim": factory})``. The
  composition root (``hmi.app.sources``) adds ``sim:``, the simulator in-process, so that
  this package never imports the simulator (and nothing here needs a pseudo-terminal).

Every source gives the same thing: :class:`hmi.io.samples.StreamBatch` from ``poll``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Protocol
from urllib.parse import parse_qs

from hmi.errors import SourceError
from hmi.io.samples import StreamBatch, StreamCounters


class Source(Protocol):
    """What every source offers: open, poll for a :class:`StreamBatch`, counters, finished, close."""

    description: str

    @property
    def counters(self) -> StreamCounters: ...

    @property
    def finished(self) -> bool:
        """True once a finite source (a replay, a timed simulation) has nothing more."""

    def open(self) -> None: ...

    def poll(self, timeout_s: float) -> StreamBatch:
        """Wait up to timeout_s, then return what arrived (possibly nothing)."""

    def close(self) -> None: ...


def parse_options(query: str, allowed: dict[str, type], url: str) -> dict:
    """``a=1&b=2`` -> typed values; unknown names are an error that lists the known ones."""
    options = {}
    for name, values in parse_qs(query, keep_blank_values=True).items():
        if name not in allowed:
            raise SourceError(f"{url}: unknown option {name!r}; known: {', '.join(allowed)}")
        try:
            options[name] = allowed[name](values[-1])
        except ValueError:
            raise SourceError(f"{url}: option {name} must be a {allowed[name].__name__}") from None
    return options


SchemeFactory = Callable[..., Source]
"""``factory(url, realtime=..., clock=...)`` -> a source for a URL of its scheme."""


def source_for_url(url: str, *, realtime: bool = True,
                   clock: Callable[[], float] = time.monotonic,
                   schemes: Mapping[str, SchemeFactory] | None = None) -> Source:
    """The source for a URL (see the module docstring); ``schemes`` maps more URL schemes
    (``"sim"`` for ``sim:...``) to the factories that open them."""
    if url.startswith("replay:"):
        from hmi.io.sources.scheme_replay import ReplaySource

        return ReplaySource(url[len("replay:"):], realtime=realtime, clock=clock)
    if url.startswith("hid:"):
        from hmi.io.sources.scheme_hid import HidSource

        return HidSource(url, clock=clock)
    if url.startswith("mcu:"):
        from hmi.io.sources.scheme_mcu import McuSource

        return McuSource(url, clock=clock)
    if url.startswith(("sensorserver://", "phyphox://", "udp://")):
        from hmi.io.sources.scheme_phone import PhoneSource

        return PhoneSource(url, clock=clock)
    scheme = url.split(":", 1)[0] if ":" in url else ""
    if schemes and scheme in schemes:
        return schemes[scheme](url, realtime=realtime, clock=clock)
    from hmi.io.sources.scheme_serial import SerialSource

    return SerialSource(url, clock=clock)
