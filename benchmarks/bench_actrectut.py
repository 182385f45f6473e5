"""Spotting arm gestures in real continuous streams (ActRecTut), beside a sliding-window peer.

    .venv/bin/python benchmarks/bench_actrectut.py [--takes 3 5] [--seeds 0] [--data DIR]
    .venv-peers/bin/python benchmarks/bench_actrectut.py ...   (with the peer: aeon's MiniRocket)

Data: ../shared/data/actrectut-arm-gestures (2 people, one 33-37 min session each at 32 Hz, 3 arm
IMUs, 11 gestures x 26 performances among unlabelled real movement). Issue 13's stream protocol:
for k takes, the first k performances of each gesture in a person's stream train; the stream up to
the end of the last of them is the training part (its unlabelled time gives the rest examples,
4-s pieces every 2 s); everything after it tests. Scored as ``hmi evaluate`` scores streams
(a detection hits a gesture of its label from its start to 1 s after its end, once; every other
detection is a false trigger), false triggers counted over the test part's unlabelled minutes.

Ours: ``hmi train``'s fit and export on those takes, then the exported model run live
(``StreamRecognizer`` with the model's recommended post-processing). The peer (the issue's
recipe): MiniRocket on 3-s windows every 0.5 s, a window labelled with the gesture that covers
most of it (else rest), a detection when two windows in a row say the same gesture. Nothing
was tuned on this set: held-out figures for the recipes as they are.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from dataclasses import dataclass

import numpy as np

from hmi.recognition.dataset import REST, GestureDataset, Recording, Take
from hmi.recognition.evaluation import match_events
from hmi.recognition.features import default_spec
from hmi.recognition.onnx_model import GestureModel
from hmi.recognition.recognizer import recognize_recording
from training.export import export_model
from training.train import TrainSettings, fit

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "actrectut-arm-gestures")
MARGIN_S = 0.25
REST_PIECE_S, REST_STEP_S = 4.0, 2.0
WINDOW_S, HOP_S = 3.0, 0.5


@dataclass(frozen=True)
class Detection:
    t_s: float
    label: str


def load(folder: str, person: str):
    path = os.path.join(folder, "streams", f"{person}.csv")
    with open(path, encoding="utf-8") as fh:
        channels = tuple(fh.readline().strip().split(",")[1:])
    a = np.loadtxt(path, delimiter=",", skiprows=1)
    labels = np.genfromtxt(path[:-4] + ".labels.csv", delimiter=",", skip_header=1, dtype=None, encoding="utf-8")
    truth = [(float(s), float(e), str(lab)) for s, e, lab in np.atleast_1d(labels)]
    return a[:, 0], a[:, 1:].astype(float), channels, sorted(truth)


def split(t, truth, k: int):
    """The training performances (first k of each gesture), the split time, the test gestures."""
    seen, train = {}, []
    for g in truth:
        if seen.get(g[2], 0) < k:
            seen[g[2]] = seen.get(g[2], 0) + 1
            train.append(g)
    t_split = max(e for _, e, _ in train) + 1.0
    return train, t_split, [g for g in truth if g[0] >= t_split]


def unlabelled(t0: float, t1: float, truth) -> list[tuple[float, float]]:
    """The stretches of [t0, t1] outside every labelled gesture."""
    out, cur = [], t0
    for s, e, _ in truth:
        if e <= t0 or s >= t1:
            continue
        if s > cur:
            out.append((cur, min(s, t1)))
        cur = max(cur, e)
    if cur < t1:
        out.append((cur, t1))
    return out


def cut(t, x, a, b, channels, name):
    sel = (t >= a) & (t <= b)
    return Recording(name, t[sel] - t[sel][0], x[sel], channels)


def ours(t, x, channels, train, t_split, truth, seed: int) -> tuple[list[Detection], float]:
    takes = [Take(lab, cut(t, x, s - MARGIN_S, e + MARGIN_S, channels, f"{lab}@{s:.1f}")) for s, e, lab in train]
    for a, b in unlabelled(t[0], t_split, truth):
        for s in np.arange(a, b - REST_PIECE_S, REST_STEP_S):
            takes.append(Take(REST, cut(t, x, s, s + REST_PIECE_S, channels, f"rest@{s:.1f}")))
    data = GestureDataset("actrectut", takes=takes)
    spec = default_spec(list(channels))
    settings = TrainSettings(seed=seed)
    t0 = time.perf_counter()
    model, labels, xs, summary = fit(data, spec, settings)
    train_s = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "m.onnx")
        export_model(model, labels, spec, xs, summary, path, settings)
        sel = t >= t_split
        events, _ = recognize_recording(GestureModel(path, threads=1), t[sel], x[sel], list(channels), "test part")
    return [Detection(e.t_s, e.label) for e in events], train_s


def peer(t, x, train, train_end_s, truth) -> list[Detection] | None:
    """MiniRocket on sliding windows; None without aeon. It learns from what ours learns from:
    the k performances and the unlabelled time of the training part (windows touching another
    performance there are left out)."""
    try:
        from aeon.classification.convolution_based import MiniRocketClassifier
    except ImportError:
        return None
    rate = 1.0 / float(np.median(np.diff(t)))
    n = int(round(WINDOW_S * rate))
    starts = np.arange(0, len(t) - n, int(round(HOP_S * rate)))

    def label_of(a, b):
        best, cover = REST, 0.5 * (b - a)
        for s, e, lab in train:
            c = min(b, e) - max(a, s)
            if c > cover:
                best, cover = lab, c
        return best

    others = [g for g in truth if g not in train and g[1] <= train_end_s]
    windows = np.stack([x[i:i + n].T for i in starts])
    ends = t[starts + n - 1]
    clean = np.array([not any(min(t[i + n - 1], e) > max(t[i], s) for s, e, _ in others) for i in starts])
    is_train = (ends <= train_end_s) & clean
    is_test = t[starts] >= train_end_s
    y = np.array([label_of(t[i], t[i + n - 1]) for i in starts[is_train]])
    clf = MiniRocketClassifier(random_state=0).fit(windows[is_train], y)
    pred = clf.predict(windows[is_test])
    out, last, fired = [], None, None
    for when, p in zip(ends[is_test], pred):
        if p != REST and p == last and p != fired:
            out.append(Detection(float(when), str(p)))
            fired = p
        if p == REST:
            fired = None
        last = p
    return out


def score(detections, test, rest_s):
    hits, false, missed, _ = match_events(detections, test)
    p, r = hits / max(hits + false, 1), hits / max(hits + missed, 1)
    return 2 * p * r / max(p + r, 1e-12), false, false / (rest_s / 3600.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--takes", type=int, nargs="+", default=[3, 5])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--people", nargs="+", default=["subject1", "subject2"])
    ap.add_argument("--data", default=DATA)
    ap.add_argument("--no-peer", action="store_true")
    args = ap.parse_args()
    if not os.path.isfile(os.path.join(args.data, "streams", f"{args.people[0]}.csv")):
        raise SystemExit(f"no streams/{args.people[0]}.csv in {os.path.abspath(args.data)}: give the "
                         "actrectut-arm-gestures folder with --data DIR")
    print(f"{'person':>9s} {'takes':>5s} {'test min':>8s} {'null min':>8s} {'gestures':>8s} "
          f"{'ours F1 (mean±sd)':>18s} {'ours FT (per h)':>16s} {'train s':>7s} "
          f"{'MiniRocket F1':>13s} {'its FT (per h)':>15s}")
    for person in args.people:
        t, x, channels, truth = load(args.data, person)
        for k in args.takes:
            train, t_split, test = split(t, truth, k)
            test_s = t[-1] - t_split
            rest_s = sum(b - a for a, b in unlabelled(t_split, t[-1], truth))
            runs = [ours(t, x, channels, train, t_split, truth, seed) for seed in args.seeds]
            scored = [score(d, test, rest_s) for d, _ in runs]
            f1 = np.array([s[0] for s in scored])
            fts = np.mean([s[1] for s in scored])
            fth = np.mean([s[2] for s in scored])
            line = (f"{person:>9s} {k:5d} {test_s / 60:8.1f} {rest_s / 60:8.1f} {len(test):8d} "
                    f"{f1.mean():8.3f} ± {f1.std():.3f} {fts:7.0f} ({fth:5.0f}) {np.mean([r[1] for r in runs]):7.0f}")
            found = None if args.no_peer else peer(t, x, train, t_split, truth)
            if found is not None:
                pf1, pft, pfth = score(found, test, rest_s)
                line += f" {pf1:13.3f} {pft:6d} ({pfth:5.0f})"
            else:
                line += f" {'(no aeon)':>13s}"
            print(line, flush=True)


if __name__ == "__main__":
    main()
