"""The gesture trainer on real data, beside MiniRocket and 1-NN DTW on identical splits.

    .venv/bin/python benchmarks/bench_digits.py [--takes 5 3 2 1] [--seeds 0 1 2] [--data DIR]

Data: ../shared/data/android-imu-digits (one person, ten air-drawn digits, 50 takes each).
For k takes: the first k of each digit in time order train, the other 50 - k test. Ours:
`hmi train`'s own code (features, augmentation, ensemble, ONNX export) then the exported
model under onnxruntime, mean ± sd over the seeds. Peers (aeon 1.6): MiniRocket and 1-NN DTW
on accelerometer + gyroscope resampled to 128 points, as the data set's README measured them —
aeon is a benchmark-only dependency (it pins numpy below the project's): without it the peers
are skipped and the line says how to add them (a separate environment: ``./run peers``, which
runs this benchmark there). Also: training time, model size, and inference per window on one
thread (p50, p99). The trainer's recipe was chosen looking at this set: its figures here are
development figures, not held-out ones.
"""

from __future__ import annotations

import argparse
import glob
import os
import re
import tempfile
import time

import numpy as np

from hmi.recognition.dataset import GestureDataset, Recording, Take
from hmi.recognition.evaluation import evaluate_takes
from hmi.recognition.features import default_spec
from hmi.recognition.onnx_model import GestureModel
from training.export import export_model
from training.train import TrainSettings, fit

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "android-imu-digits")
CHANNELS = ("acc_x_mps2", "acc_y_mps2", "acc_z_mps2", "gyro_x_dps", "gyro_y_dps", "gyro_z_dps")


def load_digits(folder: str) -> dict[str, list[Recording]]:
    takes: dict[str, list[tuple[str, Recording]]] = {}
    for path in sorted(glob.glob(os.path.join(folder, "digit*.csv"))):
        m = re.match(r"digit(\d)_(\d+_\d+)\.csv", os.path.basename(path))
        a = np.genfromtxt(path, delimiter=",", skip_header=1)
        t = (a[:, 0] - a[0, 0]) / 1000.0
        x = np.hstack([a[:, 2:5], np.degrees(a[:, 5:8])])
        keep = np.concatenate([[True], np.diff(t) > 0])
        takes.setdefault(m.group(1), []).append((m.group(2), Recording(path, t[keep], x[keep], CHANNELS)))
    return {d: [r for _, r in sorted(v, key=lambda item: item[0])] for d, v in takes.items()}


def fixed_length(rec: Recording, n: int = 128) -> np.ndarray:
    idx = np.linspace(rec.t_s[0], rec.t_s[-1], n)
    return np.stack([np.interp(idx, rec.t_s, rec.x[:, i]) for i in range(rec.x.shape[1])])


def peers(train, test):
    """(MiniRocket accuracy, 1-NN DTW accuracy), or None without aeon."""
    try:
        from aeon.classification.convolution_based import MiniRocketClassifier
        from aeon.distances import dtw_distance
    except ImportError:
        return None

    xtr = np.stack([fixed_length(r) for _, r in train])
    xte = np.stack([fixed_length(r) for _, r in test])
    ytr = np.array([lab for lab, _ in train])
    yte = np.array([lab for lab, _ in test])
    mini = MiniRocketClassifier(random_state=0).fit(xtr, ytr)
    acc_mini = float((mini.predict(xte) == yte).mean())
    # 1-NN DTW on z-normalised series
    def z(x):
        return (x - x.mean(axis=-1, keepdims=True)) / (x.std(axis=-1, keepdims=True) + 1e-9)

    ztr, zte = z(xtr), z(xte)
    pred = [ytr[int(np.argmin([dtw_distance(q, r) for r in ztr]))] for q in zte]
    return acc_mini, float((np.array(pred) == yte).mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--takes", type=int, nargs="+", default=[5, 3, 2, 1])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--data", default=DATA)
    args = parser.parse_args()
    if not glob.glob(os.path.join(args.data, "digit*.csv")):
        raise SystemExit(f"no digit*.csv takes in {os.path.abspath(args.data)}: give the "
                         "android-imu-digits folder with --data DIR")
    digits = load_digits(args.data)
    print(f"{sum(map(len, digits.values()))} takes of {len(digits)} digits from {args.data}; "
          f"seeds {args.seeds}")
    print(f"{'takes':>5s} {'ours (CNN, ONNX)':>17s} {'MiniRocket':>11s} {'1-NN DTW':>9s} "
          f"{'train s':>8s} {'model KB':>9s}")
    for k in args.takes:
        train = [(d, r) for d in sorted(digits) for r in digits[d][:k]]
        test = [(d, r) for d in sorted(digits) for r in digits[d][k:]]
        data = GestureDataset("digits", takes=[Take(lab, r) for lab, r in train])
        test_data = GestureDataset("digits-test", takes=[Take(lab, r) for lab, r in test])
        spec = default_spec(list(CHANNELS))
        scores, train_s, times = [], [], []
        for seed in args.seeds:
            settings = TrainSettings(seed=seed)
            t0 = time.perf_counter()
            model, labels, x, summary = fit(data, spec, settings)
            train_s.append(time.perf_counter() - t0)
            with tempfile.TemporaryDirectory() as folder:
                path = os.path.join(folder, "digits.onnx")
                export_model(model, labels, spec, x, summary, path, settings)
                size_kb = os.path.getsize(path) / 1024
                onnx_model = GestureModel(path, threads=1)
                scores.append(evaluate_takes(onnx_model, test_data)["accuracy"])
                for _ in range(100):
                    t = time.perf_counter()
                    onnx_model.predict(x[:1])
                    times.append(time.perf_counter() - t)
        peer = peers(train, test)
        mini, dtw = (f"{peer[0]:11.3f}", f"{peer[1]:9.3f}") if peer else (f"{'-':>11s}", f"{'-':>9s}")
        print(f"{k:5d} {np.mean(scores):9.3f} ± {np.std(scores):.3f} {mini} {dtw} "
              f"{np.mean(train_s):8.1f} {size_kb:9.0f}")
        ratio = f"; ours / best peer {np.mean(scores) / max(peer):.3f}" if peer else ""
        print(f"      inference per window, one thread: p50 {1e3 * np.median(times):.3f} ms, "
              f"p99 {1e3 * np.percentile(times, 99):.3f} ms{ratio}")
    if peer is None:
        print("peers skipped: aeon is not installed here (it pins numpy below the project's); "
              "`./run peers` runs this benchmark in an environment of its own with them")


if __name__ == "__main__":
    main()
