"""Gait events against motion capture (real) and against the simulator (simulated).

    .venv/bin/python benchmarks/bench_gait.py [--data DIR] [--seeds 5]

Real: ../shared/data/gaitmap-foot-walk (MIT; one person, both feet, 2 x 20 m, 204.8 Hz, with
motion-capture initial and terminal contacts), at its own rate and averaged to 40.96 Hz
(5 samples, as a 40 Hz sensor sees it). Each reference initial contact is matched one to one
with a detected one within 100 ms; stride time is scored over successive reference strides.
Targets (issue 14): >= 95 % found, initial contact <= 30 ms, terminal contact <= 50 ms,
stride time <= 20 ms (mean absolute errors). The detector's thresholds are the literature's;
which foot event marks the initial contact was chosen looking at this walk (docs/gait.md), so
these are development figures.

Simulated: a WISP (documented noise, 40 Hz, calibrated on the simulated rigs, strapped on at
a random angle) on the foot and on the shank of a simulated walker, several seeds.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

from hmi.app.gait import analyse, simulated_walk
from hmi.gait.scoring import score

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "gaitmap-foot-walk")
TARGETS = {"found": 0.95, "ic": 0.030, "tc": 0.050, "stride": 0.020}


def read(path):
    a = np.genfromtxt(path, delimiter=",", names=True)
    return a["t_s"], np.column_stack([a[f"gyro_{c}_dps"] for c in "xyz"])


def average(t_s, gyro, k):
    n = len(t_s) // k * k
    return t_s[:n].reshape(-1, k).mean(axis=1), gyro[:n].reshape(-1, k, 3).mean(axis=1)


def verdict(sc) -> str:
    ok = (sc.found_fraction >= TARGETS["found"] and sc.ic_mae_s <= TARGETS["ic"]
          and sc.tc_mae_s <= TARGETS["tc"] and sc.stride_time_mae_s <= TARGETS["stride"])
    return "meets the targets" if ok else "MISSES a target"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=DATA)
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args()
    feet = [f for f in ("left_foot", "right_foot")
            if os.path.exists(os.path.join(args.data, f + ".csv"))]
    if not feet:
        print(f"no gaitmap walk in {os.path.abspath(args.data)} (left_foot.csv, right_foot.csv "
              "with .strides.csv): give --data DIR", file=sys.stderr)
        return 2
    print("real: gaitmap example walk (motion-capture events)")
    for foot in feet:
        t_s, gyro = read(os.path.join(args.data, foot + ".csv"))
        ref = np.genfromtxt(os.path.join(args.data, foot + ".strides.csv"), delimiter=",", names=True)
        consecutive = np.abs(ref["end_s"][:-1] - ref["start_s"][1:]) < 1e-3
        for k in (1, 5):
            t, g = (t_s, gyro) if k == 1 else average(t_s, gyro, k)
            events, _, _ = analyse(t, g, "foot", None)
            sc = score(events, ref["ic_s"], ref["tc_s"], consecutive)
            print(f"  {foot:10s} {1 / np.median(np.diff(t)):6.1f} Hz  {sc.line()}  [{verdict(sc)}]")
    print(f"simulated: a WISP at 40 Hz on a walker, {args.seeds} seeds (30 strides each)")
    for site in ("foot", "shank"):
        scores = []
        for seed in range(1, args.seeds + 1):
            block, walker = simulated_walk(seed, site)
            events, _, _ = analyse(block.t_s, block.gyro_dps, site, None)
            scores.append(score(events, walker.ic_s, walker.tc_s))
        found = np.mean([s.found_fraction for s in scores])

        def m(attr, scores=scores):
            v = np.array([getattr(s, attr) for s in scores]) * 1e3
            return f"{v.mean():.1f} +- {v.std(ddof=1):.1f} ms"

        print(f"  {site:5s} found {100 * found:.1f} %, initial contact {m('ic_mae_s')}, terminal "
              f"contact {m('tc_mae_s')}, stride time {m('stride_time_mae_s')} (simulated)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
