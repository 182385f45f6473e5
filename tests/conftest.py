"""Shared test helpers. Hardware is faked only at the OS boundary: pseudo-terminals."""

from __future__ import annotations

import threading
import time
from contextlib import contextmanager

import numpy as np
import pytest

from hmi.simulator.pty_port import PseudoTerminalPort
from hmi.simulator.streamer import RealTimeStreamer
from hmi.simulator.system import SimulationStep


class SentLog:
    """What a streamer put on the wire, per step, with which frames reached the port."""

    def __init__(self):
        self.steps: list[tuple[SimulationStep, np.ndarray]] = []
        self.written_at_s: list[float] = []
        self.lock = threading.Lock()

    def __call__(self, step, written):
        with self.lock:
            self.steps.append((step, written.copy()))
            self.written_at_s.append(time.monotonic())

    def packets(self):
        """Arrays over every packet sent: sensor, frame, delivered (reached the reader's
        port intact or damaged), dropped, header_damaged, body_damaged, counts."""
        with self.lock:
            steps = list(self.steps)
        out = {k: [] for k in ("sensor", "frame", "on_wire", "dropped", "header", "body", "counts")}
        for step, written in steps:
            s = step.sent
            n_w = len(s.sensor_id) // len(written)
            out["sensor"].append(s.sensor_id)
            out["frame"].append(s.frame)
            out["on_wire"].append(np.repeat(written, n_w))
            out["dropped"].append(s.dropped)
            out["header"].append(s.header_damaged)
            out["body"].append(s.body_damaged)
            out["counts"].append(s.counts)
        return {k: np.concatenate(v) if v else np.empty(0) for k, v in out.items()}


@contextmanager
def streaming(system, tmp_path, name="base-station", seconds=None, frames_per_step=4, speed=1.0):
    """A simulated base station on a pseudo-terminal (with a stable symlink), streaming in
    a thread once a reader opens it, ``speed`` times faster than real time (``seconds`` are
    the base station's). Yields (port, streamer, sent_log, done_event)."""
    port = PseudoTerminalPort(str(tmp_path / name))
    port.open()
    sent = SentLog()
    streamer = RealTimeStreamer(system, port, on_step=sent, frames_per_step=frames_per_step,
                                clock=lambda: speed * time.monotonic())
    stop = threading.Event()
    done = threading.Event()

    def run():
        try:
            streamer.run(stop, seconds)
        finally:
            done.set()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        yield port, streamer, sent, done
    finally:
        stop.set()
        thread.join(timeout=5)
        port.close()
        port.remove_link()


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
