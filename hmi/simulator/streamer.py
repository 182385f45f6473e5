"""Plays a WispSystem in real time into a pseudo-terminal, as the base station would.

This is simulated hardware: it runs in its own thread (or process) and keeps its own
pace. Unplugging is modelled at the port: the pseudo-terminal vanishes while the WISPs go
on sending, so the packets of that time are lost.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np

from hmi.io.protocol import SEQ_MODULO
from hmi.simulator.pty_port import PseudoTerminalPort
from hmi.simulator.system import SimulationStep, WispSystem


class RealTimeStreamer:
    """Writes each TDMA frame's bytes at its due time on the host clock."""

    def __init__(self, system: WispSystem, port: PseudoTerminalPort, *,
                 frames_per_step: int = 4, clock: Callable[[], float] = time.monotonic,
                 on_step: Callable[[SimulationStep, np.ndarray], None] | None = None):
        """``on_step(step, written)`` sees every step and, per frame, whether its bytes
        reached the port (False while unplugged or when the reader is not reading)."""
        self.system = system
        self.port = port
        self._frames_per_step = frames_per_step
        self._clock = clock
        self._on_step = on_step
        self._unplug_requests: list[tuple[float, bool]] = []
        self._lock = threading.Lock()
        self.frames_sent = 0
        self.replugged_at_s: float | None = None
        """Host time at which the port re-appeared after the last unplug."""
        self._drop_until = float("-inf")

    def unplug(self, seconds: float, power_cycle: bool = False) -> None:
        """Pull the cable for ``seconds`` (the port vanishes, then a new one appears at the
        same link path). ``power_cycle`` restarts the base station's frame counter too."""
        with self._lock:
            self._unplug_requests.append((seconds, power_cycle))

    def run(self, stop: threading.Event, seconds: float | None = None) -> None:
        """Stream until stop is set or ``seconds`` of simulated time have gone by."""
        if not self.port.wait_for_reader(stop):
            return
        t0 = self._clock()
        base = 0.0
        frames_done = 0
        limit = None if seconds is None else int(round(seconds / self.system.frame_period_host_s))
        plugged_again_at: float | None = None
        while not stop.is_set() and (limit is None or frames_done < limit):
            n = self._frames_per_step if limit is None else min(self._frames_per_step,
                                                                limit - frames_done)
            step = self.system.step(n)
            if frames_done == 0:
                base = step.due_host_s[0]
            written = np.zeros(n, dtype=bool)
            for i, chunk in enumerate(step.frame_bytes):
                due = t0 + step.due_host_s[i] - base
                if stop.wait(max(0.0, due - self._clock())):
                    break
                plugged_again_at = self._service_unplug(plugged_again_at, stop)
                # a USB device sends nothing until the host has the port open again
                if plugged_again_at is None and chunk and due >= self._drop_until:
                    written[i] = self.port.write(chunk) == len(chunk)
                else:
                    written[i] = False
            frames_done += n
            self.frames_sent += n
            if self._on_step:
                self._on_step(step, written)

    def _service_unplug(self, plugged_again_at, stop):
        now = self._clock()
        if plugged_again_at is not None:
            if now < plugged_again_at:
                return plugged_again_at
            self.port.open()
            self.replugged_at_s = self._clock()
            self.port.wait_for_reader(stop)
            self._drop_until = self._clock()
            return None
        with self._lock:
            request = self._unplug_requests.pop(0) if self._unplug_requests else None
        if request is None:
            return None
        seconds, power_cycle = request
        self.port.close()
        if power_cycle:
            self.system.restart_frame_counter(int(np.random.default_rng(
                self.frames_sent).integers(SEQ_MODULO)))
        return now + seconds
