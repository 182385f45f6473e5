"""The event stream: every typed :class:`~hmi.actions.events.Event` of the live pipeline
to its sinks - the terminal (:func:`describe`), a JSON-lines file (:func:`json_lines_sink`,
one ``Event.to_json()`` per line), the bell - with counts and the recent events kept for
the status line.

An action also gets ``latency_ms`` here: host time from the arrival of the last sample of
the block that caused it to the action leaving the backend.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections import Counter, deque
from collections.abc import Callable
from typing import TextIO

from hmi.actions.events import Event, EventKind


class EventStream:
    """The live pipeline's event stream: every event goes to each sink (terminal, JSON lines,
    bell), with counts, action latencies and the recent events kept for the status line and
    tests."""

    def __init__(self, sinks: list[Callable[[Event], None]] = (),
                 clock: Callable[[], float] = time.monotonic):
        self._sinks = list(sinks)
        self._clock = clock
        self._block_host_s = math.nan
        self.recent: deque[Event] = deque(maxlen=200)
        self.counts: Counter = Counter()
        self.latencies_ms: list[float] = []

    def add_sink(self, sink: Callable[[Event], None]) -> None:
        self._sinks.append(sink)

    @property
    def block_host_s(self) -> float:
        """Host arrival time of the block being processed (nan between blocks)."""
        return self._block_host_s

    def mark(self, host_s: float) -> None:
        """The block now being processed arrived at host_s (nan: between blocks)."""
        self._block_host_s = host_s

    def __call__(self, event: Event) -> None:
        if event.kind is EventKind.ACTION and not math.isnan(self._block_host_s):
            latency = (self._clock() - self._block_host_s) * 1000.0
            event = dataclasses.replace(event, latency_ms=round(latency, 3))
            self.latencies_ms.append(latency)
        self.recent.append(event)
        self.counts[event.kind] += 1
        for sink in self._sinks:
            sink(event)

    def last(self, kind: EventKind) -> Event | None:
        """The latest event of that kind still kept."""
        return next((e for e in reversed(self.recent) if e.kind == kind), None)


def json_lines_sink(stream: TextIO) -> Callable[[Event], None]:
    """A sink that writes each event as one JSON line and flushes it."""
    def sink(event: Event) -> None:
        stream.write(json.dumps(event.to_json()) + "\n")
        stream.flush()
    return sink


def describe(event: Event) -> str:
    """One line for a person reading the terminal."""
    k, e = event.kind, event
    t = f"{e.t_s:8.2f} s  "
    if k is EventKind.RECOGNISED:
        return t + f"recognised {e.gesture} ({e.confidence:.2f})"
    if k is EventKind.ACTION:
        extra = f"  [{e.latency_ms:.1f} ms]" if e.latency_ms is not None else ""
        return t + f"{e.gesture} -> {e.action}{extra}"
    if k is EventKind.REJECTED:
        return t + f"not acted on: {e.gesture or e.what or ''}: {e.why}"
    if k is EventKind.CONFIRM:
        return t + f"{e.gesture} -> {e.action}? {e.why}"
    if k is EventKind.MODE:
        return t + f"mode {e.mode} ({e.why})"
    return t + f"{e.what or k}: {e.why or ''}"


def bell_sink(stream: TextIO) -> Callable[[Event], None]:
    """The optional sound cue: the terminal bell on every action and every pause."""
    def sink(event: Event) -> None:
        if event.kind is EventKind.ACTION or (event.kind is EventKind.MODE and event.mode == "paused"):
            stream.write("\a")
            stream.flush()
    return sink
