"""Latency of the live pipeline under the full 15-WISP load.

    .venv/bin/python benchmarks/bench_live_latency.py [--seconds 60] [--seed 1]

A simulated base station streams 15 WISPs on a pseudo-terminal, in real time, from its own
process (as real hardware would: nothing of it shares the measured process), read by the
real serial reader. The profile uses all 15 (each calibrated, fused and turned into
angles); WISP 1 is the demo user's head, whose gestures the bundled model recognises and
whose motion moves the pointer; every gesture of its script is bound (circle and shake to
keys, without confirmation or pause, for more actions to measure). The output is the dry-run
backend (what a real backend
adds is one system call). Latency: host time from the arrival of the last sample of the
block that caused an action (the reader's read) to the action leaving the backend.
Reported apart: the recogniser's inherent delay (event time minus the end of the gesture,
sensor clock) - the window it needs to see the gesture, not processing time. Targets
(issue 6): actions p50 <= 5 ms, p99 <= 20 ms; the process <= 10 % of one core (issue 11).
"""

from __future__ import annotations

import argparse
import io
import json
import multiprocessing
import os
import tempfile
import threading
import time

import numpy as np
from rich.console import Console

from hmi import bundled
from hmi.app import live_session
from hmi.feedback.events import EventStream
from hmi.io.sources import source_for_url
from hmi.output.dry_run import DryRunOutput
from hmi.simulator.calibrated_wisp import calibrate_simulated_wisp
from hmi.simulator.head_user import demo_session, demo_system
from hmi.simulator.pty_port import PseudoTerminalPort
from hmi.simulator.streamer import RealTimeStreamer


class TimedOutput(DryRunOutput):
    def __init__(self, events: EventStream):
        super().__init__(io.StringIO(), moves=False)
        self.events = events
        self.move_ms: list[float] = []

    def move(self, dx_px, dy_px, t_s):
        super().move(dx_px, dy_px, t_s)
        if not np.isnan(self.events.block_host_s):
            self.move_ms.append((time.monotonic() - self.events.block_host_s) * 1000)


def base_station(link: str, seed: int, repeats: int, seconds: float) -> None:
    """The simulated base station, in a process of its own."""
    port = PseudoTerminalPort(link)
    port.open()
    stop = threading.Event()
    try:
        RealTimeStreamer(demo_system(seed, 15, repeats=repeats), port).run(stop, seconds)
    finally:
        port.close()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    home = tempfile.mkdtemp(prefix="bench-live-")
    os.environ["WISP_HMI_HOME"] = home
    profile = os.path.join(home, "all15.toml")
    text = open(os.path.join(bundled.profiles_folder(), "head-mouse.toml"), encoding="utf-8").read()
    extra = "".join(f'\n[[sensors]]\nid = {i}\nsite = "sensor"\ncalibration = '
                    f'"calibrations/wisp-{i}.json"\n' for i in range(2, 16))
    text = text.replace("[model]", extra.lstrip() + "\n[model]", 1)
    # every gesture of the script acts (more actions to measure): no confirmation, no pause
    text = text.replace("confirm = true", "").replace('pause_gesture = "shake"', "")
    text += '\n[[bindings]]\ngesture = "shake"\naction = "key"\nkey = "space"\n'
    with open(profile, "w", encoding="utf-8") as fh:
        fh.write(text)
    # the clinic's calibrations are made before the session (2 s of rig simulation per WISP):
    # not part of the process load measured below
    folder = os.path.join(home, "users", "bench", "calibrations")
    os.makedirs(folder)
    for sid in range(1, 16):
        with open(os.path.join(folder, f"wisp-{sid}.json"), "w", encoding="utf-8") as fh:
            json.dump(calibrate_simulated_wisp(args.seed, sid).to_dict(), fh)
    link = os.path.join(home, "base-station")
    repeats = int(args.seconds // 30) + 1
    hardware = multiprocessing.get_context("spawn").Process(
        target=base_station, args=(link, args.seed, repeats, args.seconds + 30.0), daemon=True)
    hardware.start()
    while not os.path.exists(link):
        time.sleep(0.05)
    events = EventStream()
    backend = TimedOutput(events)
    recognised = []
    events.add_sink(lambda e: recognised.append(e) if e.kind == "recognised" else None)
    first = {}

    def first_data(batch, _now):  # the steady state starts with the first sample
        if batch.blocks and not first:
            first.update(cpu=time.process_time(), wall=time.monotonic())

    cpu0, wall0 = time.process_time(), time.monotonic()
    try:
        live_session.run_live(profile_path=profile, source=source_for_url(link), backend=backend,
                              user="bench", console=Console(file=io.StringIO()), events=events,
                              seconds=args.seconds, simulated_seed=args.seed, hotkeys=False,
                              view=False, sinks=[first_data])
    finally:
        hardware.terminate()
        hardware.join(timeout=3)
    cpu1, wall1 = time.process_time(), time.monotonic()
    cpu = (cpu1 - cpu0) / (wall1 - wall0)
    steady = (cpu1 - first["cpu"]) / (wall1 - first["wall"])
    _, performances = demo_session(args.seed, repeats=repeats)
    ends = np.array([p.start_s + p.duration_s for p in performances])
    delays = [e.t_s - ends[np.argmin(np.abs(ends - e.t_s))] for e in recognised]
    lat = np.array(events.latencies_ms)
    mv = np.array(backend.move_ms)
    print(f"15 WISPs, {args.seconds:.0f} s in real time through a pseudo-terminal; "
          f"{len(lat)} actions, {len(mv)} pointer moves")
    print(f"action latency (reader -> backend): p50 {np.percentile(lat, 50):.2f} ms, "
          f"p99 {np.percentile(lat, 99):.2f} ms, max {lat.max():.2f} ms   "
          f"(target p50 <= 5, p99 <= 20; p50 ratio to target {np.percentile(lat, 50) / 5:.2f})")
    print(f"pointer move latency:               p50 {np.percentile(mv, 50):.2f} ms, "
          f"p99 {np.percentile(mv, 99):.2f} ms")
    print(f"recogniser's inherent delay (event - gesture end, sensor clock): p50 "
          f"{np.median(delays):+.2f} s over {len(delays)} gestures (not processing time)")
    print(f"the wisp-hmi process (reader thread + pipeline): {cpu * 100:.1f}% of one core "
          f"(start-up included); {steady * 100:.1f}% from the first sample on (target <= 10 %)")


if __name__ == "__main__":
    main()
