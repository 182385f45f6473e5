"""The simulated WISP's noise against real sensors' (issue 14, item 5).

    .venv/bin/python benchmarks/bench_sensor_noise.py [--data DIR]

Real: the still starts of the six shared BROAD trials (a 9-axis IMU on a table before each
trial, 29-45 s, averaged to ~40.8 Hz; ../shared/data/broad-dev) and the paper's Table 1
(the WISP hardware: gyroscope error sd 0.52-0.80 deg/s against the pendulum). Simulated: a
WISP lying still (hmi rig still), the same averaging times. Prints the overlapping Allan
deviation (allantools) of gyroscope and accelerometer at 0.1-10 s, the white noise per
sample, and the magnetometer's field-norm spread in the undisturbed and the magnet trial
against the simulator's disturbances.
"""

from __future__ import annotations

import argparse
import os
import sys

import allantools
import numpy as np

from hmi.simulator.motion import FIELD_UT, MagneticDisturbance, Rest
from hmi.simulator.rigs import lying_still
from hmi.simulator.system import wisp_errors

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "broad-dev")
TAUS = (0.1, 0.5, 1.0, 2.0, 5.0, 10.0)


def adev(x: np.ndarray, rate: float) -> np.ndarray:
    return np.mean([np.interp(TAUS, *allantools.oadev(x[:, k], rate=rate, data_type="freq",
                                                      taus="all")[:2]) for k in range(3)], axis=0)


def row(name, gyro, acc, rate):
    g, a = adev(gyro, rate), adev(acc, rate)
    white = np.mean(np.std(np.diff(gyro, axis=0), axis=0)) / np.sqrt(2)
    print(f"  {name:34s} gyro ADEV " + " ".join(f"{v:7.4f}" for v in g)
          + " | acc ADEV " + " ".join(f"{v:7.5f}" for v in a) + f" | gyro white {white:.3f}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=DATA)
    args = ap.parse_args()
    trials = sorted(f for f in os.listdir(args.data) if f.endswith(".csv")
                    and not f.endswith(".truth.csv")) if os.path.isdir(args.data) else []
    if not trials:
        print(f"no BROAD trials in {os.path.abspath(args.data)}: give --data DIR", file=sys.stderr)
        return 2
    print(f"Allan deviation at tau = {', '.join(f'{t:g}' for t in TAUS)} s: gyroscope deg/s, "
          "accelerometer m/s^2; white noise deg/s per sample")
    print("real (BROAD still starts):")
    norms = {}
    for f in trials:
        a = np.genfromtxt(os.path.join(args.data, f), delimiter=",", names=True)
        tr = np.genfromtxt(os.path.join(args.data, f[:-4] + ".truth.csv"), delimiter=",", names=True)
        n = int(np.argmax(tr["moving"] > 0)) - 40
        rate = 1.0 / float(np.median(np.diff(a["t_s"])))
        gyro = np.column_stack([a[f"gyro_{c}_dps"] for c in "xyz"])
        acc = np.column_stack([a[f"acc_{c}_mps2"] for c in "xyz"])
        row(f"{f[:-4][:30]} ({n / rate:.0f} s)", gyro[:n], acc[:n], rate)
        mag = np.column_stack([a[f"mag_{c}_norm"] for c in "xyz"])
        moving = tr["moving"] > 0
        norms[f[:-4]] = np.linalg.norm(mag[moving], axis=1)
    print("simulated WISP lying still (40 s, 3 WISPs):")
    for sid in (3, 4, 5):
        run = lying_still(1, sid, 40.0)
        e = wisp_errors(1, sid)
        gyro = (run.counts[:, 3:6] - run.counts[:, 3:6].mean(0)) @ np.linalg.pinv(e.gyro.counts_per_unit).T
        acc = (run.counts[:, 0:3] - run.counts[:, 0:3].mean(0)) @ np.linalg.pinv(e.acc.counts_per_unit).T
        row(f"WISP {sid} (hidden errors undone)", gyro, acc, 40.0)
    print("magnetometer field norm while moving (1 = the median), 5th-95th percentile:")
    for name, v in norms.items():
        print(f"  real {name[:40]:40s} {np.percentile(v, 5):.3f} - {np.percentile(v, 95):.3f}")
    t = np.arange(0, 60, 0.025)
    sim = MagneticDisturbance(Rest(), [(10.0, 20.0, (12, -8, 5))]).field_nwu_ut(t)
    v = np.linalg.norm(sim, axis=1) / FIELD_UT
    print(f"  simulated steel nearby (bench_fusion's)   {np.percentile(v, 5):.3f} - "
          f"{np.percentile(v, 95):.3f} (max {v.max():.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
