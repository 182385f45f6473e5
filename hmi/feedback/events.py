"""The structured event stream: what was recognised (with confidence), what action fired,
what was rejected and why, mode changes and safety releases - one dict per event, for the
terminal, a JSON-lines file and the coming web UI.

Every event has ``kind`` (recognised, action, rejected, confirm, mode, safety, status) and
``t_s`` (stream time). An action also gets ``latency_ms``: host time from the arrival of
the last sample of the block that caused it to the action leaving the backend.
"""

from __future__ import annotations

import json
import math
import time
from collections import Counter, deque
from collections.abc import Callable
from typing import TextIO


class EventStream:
    """The live pipeline's event stream: every event goes to each sink (terminal, JSON lines,
    bell), with counts, action latencies and the recent events kept for the status line and
    tests."""

    def __init__(self, sinks: list[Callable[[dict], None]] = (),
                 clock: Callable[[], float] = time.monotonic):
        self._sinks = list(sinks)
        self._clock = clock
        self._block_host_s = math.nan
        self.recent: deque[dict] = deque(maxlen=200)
        self.counts: Counter = Counter()
        self.latencies_ms: list[float] = []

    def add_sink(self, sink: Callable[[dict], None]) -> None:
        self._sinks.append(sink)

    @property
    def block_host_s(self) -> float:
        """Host arrival time of the block being processed (nan between blocks)."""
        return self._block_host_s

    def mark(self, host_s: float) -> None:
        """The block now being processed arrived at host_s (nan: between blocks)."""
        self._block_host_s = host_s

    def __call__(self, event: dict) -> None:
        if event["kind"] == "action" and not math.isnan(self._block_host_s):
            latency = (self._clock() - self._block_host_s) * 1000.0
            event["latency_ms"] = round(latency, 3)
            self.latencies_ms.append(latency)
        if isinstance(event.get("t_s"), float):
            event["t_s"] = round(event["t_s"], 3)
        self.recent.append(event)
        self.counts[event["kind"]] += 1
        for sink in self._sinks:
            sink(event)

    def last(self, kind: str) -> dict | None:
        return next((e for e in reversed(self.recent) if e["kind"] == kind), None)


def json_lines_sink(stream: TextIO) -> Callable[[dict], None]:
    """A sink that writes each event as one JSON line and flushes it."""
    def sink(event: dict) -> None:
        stream.write(json.dumps(event) + "\n")
        stream.flush()
    return sink


def describe(event: dict) -> str:
    """One line for a person reading the terminal."""
    k = event["kind"]
    t = f"{event.get('t_s', 0.0):8.2f} s  "
    if k == "recognised":
        return t + f"recognised {event['gesture']} ({event['confidence']:.2f})"
    if k == "action":
        extra = f"  [{event['latency_ms']:.1f} ms]" if "latency_ms" in event else ""
        return t + f"{event['gesture']} -> {event['action']}{extra}"
    if k == "rejected":
        return t + f"not acted on: {event.get('gesture', event.get('what', ''))}: {event['why']}"
    if k == "confirm":
        return t + f"{event['gesture']} -> {event['action']}? {event['why']}"
    if k == "mode":
        return t + f"mode {event['mode']} ({event['why']})"
    return t + f"{event.get('what', k)}: {event.get('why', '')}"


def bell_sink(stream: TextIO) -> Callable[[dict], None]:
    """The optional sound cue: the terminal bell on every action and every pause."""
    def sink(event: dict) -> None:
        if event["kind"] == "action" or (event["kind"] == "mode" and event["mode"] == "paused"):
            stream.write("\a")
            stream.flush()
    return sink
