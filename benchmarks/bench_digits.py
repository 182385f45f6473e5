"""The gesture trainer on real data (isolated takes), beside MiniRocket, MultiRocket-Hydra and
1-NN DTW on identical splits.

    .venv/bin/python benchmarks/bench_digits.py [--takes 5 3 2 1] [--seeds 0 1 2] [--data DIR]
        [--as-recorded] [--command]
    ./run peers   (this benchmark with the peers, in an environment of its own)

Data: ../shared/data/android-imu-digits (one person, ten air-drawn digits, 50 takes each). For k
takes: the first k of each digit in time order train; of the later ones the first half is the
validation part (ours only: where settings may be chosen) and the second half (the last 22-25 of
each digit) the report part, for ours (mean ± sd over the seeds) and the peers in the same run
(benchmarks/takes_protocol.py). Ours: `hmi train`'s own code (features, augmentation, ensemble,
ONNX export) then the exported model under onnxruntime; peers (aeon 1.6, a benchmark-only
dependency: it pins numpy below the project's, so ``./run peers`` runs this in a separate
environment) on accelerometer + gyroscope resampled to 128 points, the random-convolution ones
fitted on each of the same seeds (mean ± sd). Also: training time, model
size, and inference per window on one thread (p50, p99); with --command, `hmi train` itself timed on
the budget case (10 digits x 5 takes), its imports and export included. The first trainer recipe was chosen
looking at all later takes of this set (before this protocol): its report figures are
development figures, not held-out ones.
"""

from __future__ import annotations

import argparse
import glob
import os
import re
import subprocess
import sys
import tempfile
import time

import numpy as np
import takes_protocol
from protocol_settings import settings_from
from takes_protocol import run_units

from hmi.recognition.dataset import Recording

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "android-imu-digits")
CHANNELS = ("acc_x_mps2", "acc_y_mps2", "acc_z_mps2", "gyro_x_dps", "gyro_y_dps", "gyro_z_dps")
AS_RECORDED = ("the accelerometer and gyroscope named (and the gyroscope in the unit) as the files have "
               "them, as hmi train sees data nobody has renamed; default: acc_*_mps2, gyro_*_dps")


def load_digits(folder: str, as_recorded: bool = False) -> dict[str, list[Recording]]:
    """digit -> its takes in time order; ``as_recorded``: the columns' own names and units
    (accelerometer_x …, gyroscope_x … in rad/s)."""
    takes: dict[str, list[tuple[str, Recording]]] = {}
    for path in sorted(glob.glob(os.path.join(folder, "digit*.csv"))):
        m = re.match(r"digit(\d)_(\d+_\d+)\.csv", os.path.basename(path))
        a = np.genfromtxt(path, delimiter=",", skip_header=1)
        t = (a[:, 0] - a[0, 0]) / 1000.0
        x, names = np.hstack([a[:, 2:5], np.degrees(a[:, 5:8])]), CHANNELS
        if as_recorded:
            with open(path) as f:
                x, names = a[:, 2:8], tuple(f.readline().strip().split(",")[2:8])
        keep = np.concatenate([[True], np.diff(t) > 0])
        takes.setdefault(m.group(1), []).append((m.group(2), Recording(path, t[keep], x[keep], names)))
    return {d: [r for _, r in sorted(v, key=lambda item: item[0])] for d, v in takes.items()}


def time_command(digits: dict[str, list[Recording]], k: int) -> None:
    """``hmi train`` run as a command on the first ``k`` takes of each digit, written in the
    layout it reads (``<label>/*.csv``): its wall time and the fit's own figure."""
    with tempfile.TemporaryDirectory() as folder:
        for digit, takes in digits.items():
            os.makedirs(os.path.join(folder, "data", digit))
            for i, rec in enumerate(takes[:k]):
                table = np.column_stack([rec.t_s, rec.x])
                np.savetxt(os.path.join(folder, "data", digit, f"take{i}.csv"), table, delimiter=",",
                           fmt="%.6g", header=",".join(("t_s", *rec.channels)), comments="")
        t0 = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "hmi", "train", "--data", os.path.join(folder, "data"),
                               "--out", os.path.join(folder, "m.onnx")], capture_output=True, text=True)
        wall_s = time.perf_counter() - t0
    if done.returncode != 0:
        said = (done.stderr.strip().splitlines() or ["(nothing on stderr)"])[-1]
        raise SystemExit(f"hmi train failed on the budget case: {said}")
    fit = next((line for line in done.stdout.splitlines() if "train accuracy" in line), "")
    print(f"hmi train, the command ({len(digits)} digits x {k} takes, its default two threads): "
          f"{wall_s:.1f} s wall; it said: {fit.strip()}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--takes", type=int, nargs="+", default=[5, 3, 2, 1])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--data", default=DATA)
    parser.add_argument("--set", nargs="+", default=[], metavar="NAME=VALUE",
                        help="training settings to try on the validation part")
    parser.add_argument("--as-recorded", action="store_true", help=AS_RECORDED)
    parser.add_argument("--command", action="store_true",
                        help="also time `hmi train` itself, the command as a therapist runs it (its "
                             "imports, reading the takes, the fit, the export and its check), on the "
                             "budget case: the first 5 takes of each digit")
    args = parser.parse_args()
    if not glob.glob(os.path.join(args.data, "digit*.csv")):
        raise SystemExit(f"no digit*.csv takes in {os.path.abspath(args.data)}: give the "
                         "android-imu-digits folder with --data DIR")
    digits = load_digits(args.data, args.as_recorded)
    print(f"{sum(map(len, digits.values()))} takes of {len(digits)} digits from {args.data}; "
          f"seeds {args.seeds}")
    channels = next(iter(digits.values()))[0].channels
    run_units({"digits": digits}, channels, args.takes, args.seeds, settings_from(args.set))
    if args.command:
        time_command(digits, 5)
    if not takes_protocol.peers_available():
        print("peers skipped: aeon is not installed here (it pins numpy below the project's); "
              "`./run peers` runs this benchmark in an environment of its own with them")


if __name__ == "__main__":
    main()
