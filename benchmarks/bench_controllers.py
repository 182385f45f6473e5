"""Game controllers (issue 12): the decoding cost, and the action latency beside the WISP path.

    .venv/bin/python benchmarks/bench_controllers.py [--seconds 30] [--reports 20000]

1. Decoding: pre-built DualSense reports (USB 0x01; Bluetooth 0x31 with its CRC-32) fed through
   the decoder every live controller, capture and log goes through (``hmi/io/hid_decoder.py``),
   a block taken every 8 reports as the live source does; the CPU time per report as a share of
   one core at 1000 reports a second (target < 5 %), beside the WISP decoder's cost for the
   same number of samples in the same run (a 15-WISP base station stream).
2. Latency (simulated): the demo user's head through ``hmi run``'s chain, once on a simulated
   DualSense behind hidapi's interface (``sim:?device=dualsense-usb``, 250 reports a second,
   the real ``hid:`` source and decoder) and once on a WISP through a simulated base station on
   a pseudo-terminal (the real serial reader), each ``--seconds`` in real time, every gesture
   bound. Latency: host time from the read of the last sample of the block that caused an
   action to the action leaving the backend (dry-run). Target p99 <= 20 ms (issue 6).
"""

from __future__ import annotations

import argparse
import io
import os
import tempfile
import time

import numpy as np
from rich.console import Console

from hmi import bundled
from hmi.app import live_session
from hmi.app.simulated import simulated_base_station
from hmi.app.sources import simulated_controller
from hmi.feedback.events import EventStream
from hmi.io.decoder import StreamDecoder
from hmi.io.hid_decoder import HidDecoder
from hmi.output.dry_run import DryRunOutput
from hmi.simulator.controller import playstation_report
from hmi.simulator.head_user import demo_system
from hmi.simulator.system import SimulationSettings, WispSystem


def decode_cost(kind: str, n: int) -> float:
    """CPU seconds per report."""
    rng = np.random.default_rng(1)
    steps = 3e6
    reports = [playstation_report(kind, int(i * 0.001 * steps), rng.integers(-500, 500, 3),
                                  rng.integers(-9000, 9000, 3), 8) for i in range(n)]
    decoder = HidDecoder(kind)
    t0 = time.process_time()
    for i, r in enumerate(reports):
        decoder.feed(r, i * 0.001)
        if i % 8 == 7:
            decoder.take()
    decoder.take()
    return (time.process_time() - t0) / n


def wisp_decode_cost(n_samples: int) -> float:
    """CPU seconds per sample of the WISP decoder on a 15-WISP stream."""
    system = WispSystem(SimulationSettings(n_wisps=15, seed=1))
    data = b"".join(system.step(4).data for _ in range(max(1, n_samples // (15 * 2 * 4))))
    decoder = StreamDecoder()
    t0 = time.process_time()
    samples = 0
    for a in range(0, len(data), 512):
        samples += decoder.feed(data[a:a + 512], 0.0).n_samples
    return (time.process_time() - t0) / max(samples, 1)


def profile_with_every_gesture(home: str) -> str:
    text = open(os.path.join(bundled.profiles_folder(), "head-mouse.toml"), encoding="utf-8").read()
    text = text.replace("confirm = true", "").replace('pause_gesture = "shake"', "")
    text += '\n[[bindings]]\ngesture = "shake"\naction = "key"\nkey = "space"\n'
    path = os.path.join(home, "every-gesture.toml")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
    return path


def latency(source, profile: str, user: str, seconds: float, seed: int | None) -> np.ndarray:
    events = EventStream()
    live_session.run_live(profile_path=profile, source=source, backend=DryRunOutput(io.StringIO()),
                          user=user, console=Console(file=io.StringIO()), events=events,
                          seconds=seconds, simulated_seed=seed, hotkeys=False, view=False)
    return np.array(events.latencies_ms)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--reports", type=int, default=20000)
    args = ap.parse_args()
    print("1. decoding (CPU time, this run)")
    wisp = wisp_decode_cost(args.reports)
    for kind in ("dualsense-usb", "dualsense-bt"):
        per = decode_cost(kind, args.reports)
        share = per * 1000 * 100
        print(f"   {kind:14s} {per * 1e6:6.2f} us a report: {share:.2f} % of one core at 1000 "
              f"reports/s (target < 5 %; ratio to target {share / 5:.2f}); the WISP decoder "
              f"{wisp * 1e6:.2f} us a sample (ratio {per / wisp:.1f})")
    home = tempfile.mkdtemp(prefix="bench-controllers-")
    os.environ["WISP_HMI_HOME"] = home
    profile = profile_with_every_gesture(home)
    print(f"2. action latency, {args.seconds:.0f} s each in real time (simulated sensors)")
    pad = simulated_controller({"device": "dualsense-usb", "seed": 1}, "sim:?device=dualsense-usb")
    lat_pad = latency(pad, profile, "pad", args.seconds, None)
    with simulated_base_station(demo_system(1, 1), None, Console(file=io.StringIO())) as (_, source, _s):
        lat_wisp = latency(source, profile, "wisp", args.seconds, 1)
    for name, lat in (("DualSense (hid:)", lat_pad), ("WISP (serial)", lat_wisp)):
        if len(lat) == 0:
            print(f"   {name:17s} no action in {args.seconds:.0f} s")
            continue
        print(f"   {name:17s} {len(lat):3d} actions: p50 {np.percentile(lat, 50):.2f} ms, p99 "
              f"{np.percentile(lat, 99):.2f} ms, max {lat.max():.2f} ms (target p99 <= 20)")
    if len(lat_pad) and len(lat_wisp):
        print(f"   p99 ratio DualSense / WISP: {np.percentile(lat_pad, 99) / np.percentile(lat_wisp, 99):.2f}")


if __name__ == "__main__":
    main()
