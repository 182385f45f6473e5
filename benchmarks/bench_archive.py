"""The trainer on isolated takes from the public time-series archive sets that ship with aeon,
beside MiniRocket, MultiRocket-Hydra and 1-NN DTW on identical splits.

    ./run peers                                   (once: the environment with aeon)
    .venv-peers/bin/python benchmarks/bench_archive.py [--sets BasicMotions PickupGestureWiimoteZ GunPoint]
                                                       [--takes 1 2 3 5] [--seeds 0 1 2] [--set NAME=VALUE ...]

Data (aeon's bundled copies of the UEA/UCR archive's files): BasicMotions (a smartwatch's
accelerometer and gyroscope, 4 activities, 10 s at 10 Hz; 10 takes a class to train, 10 to test),
PickupGestureWiimoteZ (a Wiimote's z acceleration, 10 gestures of 0.3-3.6 s; 5 takes a class
to train, 5 to test; taken as the Wiimote's 100 Hz: the files give no rate) and GunPoint (a
hand's position in video, 2 gestures, 5 s at 30 frames a second). Protocol: the first
k takes of each class of the archive's TRAIN split train; its later takes are the *validation*
part (ours only: where a setting may be chosen; none at k = 5 for the Wiimote); the TEST split is
the *report* part, for ours (``hmi train``'s own path, the exported model under onnxruntime; mean
± sd over the seeds) and the peers (benchmarks/takes_protocol.py, the takes resampled to 128
points; MiniRocket and MultiRocket-Hydra fitted on each of the same seeds, mean ± sd) in the same
run. Where the takes differ in length (the Wiimote's), the peers again on the archive's own form of
such sets, each take zero-padded to the longest: there how long a take lasts is in the series,
and the peers read it (MiniRocket 0.713 against 0.593 at one take, seeds 0-2).
"""

from __future__ import annotations

import argparse

import numpy as np
import takes_protocol as tp
from protocol_settings import settings_from

from hmi.recognition.dataset import Recording

SETS = {"BasicMotions": (10.0, ("acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z")),
        "PickupGestureWiimoteZ": (100.0, ("acc_z",)),
        "GunPoint": (30.0, ("hand_x",))}
"""Each set's rate (Hz) and its channels, named as a logger's export names them. GunPoint (added
2026-12-25, a check on a set nothing was chosen on): a hand's horizontal position in video at 30
frames a second, 5 s a take, drawing a gun from a holster and pointing it against pointing a
finger; 24 / 26 takes a class to train, 76 / 74 to test."""


def load(name: str, split: str) -> dict[str, list[Recording]]:
    """class -> its takes in the file's order."""
    from aeon.datasets import load_classification

    rate, channels = SETS[name]
    xs, ys = load_classification(name, split=split)
    out: dict[str, list[Recording]] = {}
    for i, (x, label) in enumerate(zip(xs, ys)):
        x = np.asarray(x, dtype=float)
        x = x[:, ~np.isnan(x).any(axis=0)]  # unequal lengths come padded
        out.setdefault(str(label), []).append(
            Recording(f"{name}_{split}/{i}", np.arange(x.shape[1]) / rate, x.T.copy(), channels))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sets", nargs="+", default=list(SETS), choices=list(SETS))
    parser.add_argument("--takes", type=int, nargs="+", default=[1, 2, 3, 5])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--set", nargs="+", default=[], metavar="NAME=VALUE",
                        help="training settings to try on the validation part")
    args = parser.parse_args()
    if not tp.peers_available():
        raise SystemExit("these sets ship with aeon, the peers' package: run `./run peers` once, then "
                         ".venv-peers/bin/python benchmarks/bench_archive.py")
    settings = settings_from(args.set)
    print(f"{'set':>22s} {'k':>2s} {'ours val':>8s} {'ours report (mean±sd)':>21s} {'train s':>7s} {'KB':>5s} "
          f"{'p50 ms':>6s}  " + "  ".join(f"{p:>17s}" for p in tp.PEERS))
    for name in args.sets:
        train, test = load(name, "train"), load(name, "test")
        report = [(g, r) for g in sorted(test) for r in test[g]]
        for k in args.takes:
            fit = [(g, r) for g in sorted(train) for r in train[g][:k]]
            val = [(g, r) for g in sorted(train) for r in train[g][k:]]
            runs = [tp.ours(fit, [val, report] if val else [report], SETS[name][1], seed, settings)
                    for seed in args.seeds]
            v = f"{np.mean([r[0][0] for r in runs]):8.3f}" if val else f"{'-':>8s}"
            rep = np.array([r[0][-1] for r in runs])
            times = np.concatenate([r[3] for r in runs])
            peer, timing, spread = tp.peers(fit, report, seeds=args.seeds)
            print(f"{name:>22s} {k:2d} {v} {rep.mean():13.3f} ± {rep.std():.3f} "
                  f"{np.mean([r[1] for r in runs]):7.1f} {runs[0][2]:5.0f} {1e3 * np.median(times):6.3f}  "
                  + "  ".join(f"{tp.spread_of(peer, spread, p):>17s}" for p in tp.PEERS), flush=True)
            print(f"{'':>25s} " + tp.timing_line(timing, runs, times, settings), flush=True)
            if tp.unequal(fit, report):  # the peers on the archive's own form too: how long a take lasts kept
                padded, _, padded_spread = tp.peers(fit, report, padded=True, seeds=args.seeds)
                print(f"{'':>25s} the peers on the takes zero-padded to the longest (the archive's form): "
                      + ", ".join(f"{p} {tp.spread_of(padded, padded_spread, p)}" for p in tp.PEERS)
                      + f"; best of both forms {max(max(peer.values()), max(padded.values())):.3f}", flush=True)


if __name__ == "__main__":
    main()
