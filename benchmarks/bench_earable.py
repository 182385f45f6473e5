"""Head gestures from an in-ear IMU (real data), few takes per session, beside the peers.

    .venv/bin/python benchmarks/bench_earable.py [--takes 2 3] [--seeds 0] [--data DIR]
    ./run peers ... runs bench_digits; for this one: .venv-peers/bin/python benchmarks/bench_earable.py

Data: ../shared/data/earable-head-gestures (6 sessions x 5 head gestures, each gesture's stream
labelled performance by performance). Per session and for k takes: the first k performances of
each gesture (cut from its stream, 0.2 s either side of its label) train; the session's later
performances test — the few-shot case of a therapist recording a tiring person (issue 13:
"head gestures from 2 takes train and beat 1-NN DTW"). Ours: `hmi train`'s fit and export on
the takes alone, then the exported model; peers (aeon, when installed): MiniRocket and 1-NN
DTW on the same takes resampled to 128 points. Isolated performances, not spotting in the
stream. Nothing was tuned on this set: these are held-out figures for the recipe as it is.
"""

from __future__ import annotations

import argparse
import glob
import os
import tempfile

import numpy as np
from bench_digits import CHANNELS, peers

from hmi.recognition.dataset import GestureDataset, Recording, Take
from hmi.recognition.evaluation import evaluate_takes
from hmi.recognition.features import default_spec
from hmi.recognition.onnx_model import GestureModel
from training.export import export_model
from training.train import TrainSettings, fit

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "earable-head-gestures")
MARGIN_S = 0.2


def load_sessions(folder: str) -> dict[str, dict[str, list[Recording]]]:
    """session -> gesture -> its performances in time order, each a Recording."""
    out: dict[str, dict[str, list[Recording]]] = {}
    for path in sorted(glob.glob(os.path.join(folder, "streams", "session*.csv"))):
        if path.endswith(".labels.csv"):
            continue
        session = os.path.basename(path).split("_", 1)[0]
        a = np.genfromtxt(path, delimiter=",", skip_header=1)
        t, x = a[:, 0], a[:, 1:7]
        labels = np.genfromtxt(path[:-4] + ".labels.csv", delimiter=",", skip_header=1, dtype=None,
                               encoding="utf-8")
        for start, end, label in np.atleast_1d(labels):
            sel = (t >= start - MARGIN_S) & (t <= end + MARGIN_S)
            if sel.sum() >= 8:
                out.setdefault(session, {}).setdefault(str(label), []).append(
                    Recording(f"{path}@{start:.2f}", t[sel] - t[sel][0], x[sel], CHANNELS))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--takes", type=int, nargs="+", default=[2, 3])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--data", default=DATA)
    args = parser.parse_args()
    if not glob.glob(os.path.join(args.data, "streams", "session*.csv")):
        raise SystemExit(f"no streams/session*.csv in {os.path.abspath(args.data)}: give the "
                         "earable-head-gestures folder with --data DIR")
    sessions = load_sessions(args.data)
    print(f"{len(sessions)} sessions from {args.data}; seeds {args.seeds}")
    for k in args.takes:
        rows = []
        for name, gestures in sorted(sessions.items()):
            train = [(g, r) for g in sorted(gestures) for r in gestures[g][:k]]
            test = [(g, r) for g in sorted(gestures) for r in gestures[g][k:]]
            data = GestureDataset(name, takes=[Take(g, r) for g, r in train])
            test_data = GestureDataset(name + "-test", takes=[Take(g, r) for g, r in test])
            spec = default_spec(list(CHANNELS))
            ours = []
            for seed in args.seeds:
                settings = TrainSettings(seed=seed)
                model, labels, x, summary = fit(data, spec, settings)
                with tempfile.TemporaryDirectory() as folder:
                    path = os.path.join(folder, "m.onnx")
                    export_model(model, labels, spec, x, summary, path, settings)
                    ours.append(evaluate_takes(GestureModel(path, threads=1), test_data)["accuracy"])
            peer = peers(train, test)
            rows.append((name, float(np.mean(ours)), peer, len(test)))
            p = f"MiniRocket {peer[0]:.3f}, 1-NN DTW {peer[1]:.3f}" if peer else "peers skipped"
            print(f"  {k} takes, {name}: ours {np.mean(ours):.3f} ({len(test)} tested); {p}", flush=True)
        ours_all = np.array([r[1] for r in rows])
        line = f"{k} takes: ours mean {ours_all.mean():.3f} (worst session {ours_all.min():.3f})"
        if rows[0][2] is not None:
            mini = np.array([r[2][0] for r in rows])
            dtw = np.array([r[2][1] for r in rows])
            line += (f"; MiniRocket {mini.mean():.3f} (worst {mini.min():.3f}); 1-NN DTW {dtw.mean():.3f} "
                     f"(worst {dtw.min():.3f}); ours / best peer {ours_all.mean() / max(mini.mean(), dtw.mean()):.3f}")
        print(line)


if __name__ == "__main__":
    main()
