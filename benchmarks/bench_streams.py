"""Continuous recognition on long held-out streams, and where the false triggers come from.

    .venv/bin/python benchmarks/bench_streams.py [--model models/default.onnx] [--seed 1]
                                                 [--minutes 40]

A new recording session of a simulated user (``write_dataset(seed, session=7)``: streams
of gestures between rest and daily activity, none of it seen in training) goes through the
live recogniser once; the window probabilities are then post-processed with a grid of
thresholds and consensus settings (the same filters as hmi/recognition/postprocess.py),
scored as `hmi evaluate` scores streams (a detection matches a gesture of its label from
its start to 1 s after its end; anything else is a false trigger). Each false trigger is
put in one of three kinds: late (its own gesture, but more than 1 s after the end), wrong
(during another gesture) or activity (no gesture near). Targets (issue 5): event F1 >=
0.95, <= 1 false trigger per hour, latency p50 <= 0.25 s after the gesture ends.
"""

from __future__ import annotations

import argparse
import itertools
import os
import tempfile

import numpy as np

from hmi.recognition.dataset import load_dataset
from hmi.recognition.evaluation import MATCH_AFTER_END_S
from hmi.recognition.onnx_model import GestureModel
from hmi.recognition.postprocess import REST, PostProcessor
from hmi.recognition.recognizer import StreamRecognizer
from training.simulated_dataset import write_dataset


def probabilities(model, folder):
    runs = []
    for s in load_dataset(folder, min_takes=1).streams:
        rec = s.recording
        r = StreamRecognizer(model, list(rec.channels), rec.path)
        r.process(rec.t_s, rec.x)
        truth = [e for e in s.events if e[2] != REST]
        runs.append((r.window_times, r.probabilities, truth, rec.t_s[-1] - rec.t_s[0]))
    return runs


def score(model, runs, threshold, consensus):
    tp = fp = fn = 0
    rest_s, latencies, kinds = 0.0, [], {"late": 0, "wrong": 0, "activity": 0}
    for times, probs, truth, duration in runs:
        post = PostProcessor(model.labels, {lab: threshold for lab in model.labels},
                             consensus=consensus)
        events = [e for e in (post(t, p) for t, p in zip(times, probs)) if e]
        matched = [False] * len(truth)
        for ev in events:
            hit = next((k for k, (a, b, lab) in enumerate(truth)
                        if lab == ev.label and a <= ev.t_s <= b + MATCH_AFTER_END_S), None)
            if hit is not None and not matched[hit]:
                matched[hit] = True
                tp += 1
                latencies.append(ev.t_s - truth[hit][1])
                continue
            fp += 1
            near = [lab for a, b, lab in truth if a - 1.0 <= ev.t_s <= b + 3.0]
            kinds["late" if ev.label in near else "wrong" if near else "activity"] += 1
        fn += matched.count(False)
        rest_s += duration - sum(b - a for a, b, _ in truth)
    p, r = tp / max(tp + fp, 1), tp / max(tp + fn, 1)
    return {"f1": 2 * p * r / max(p + r, 1e-12), "ft_per_h": fp / (rest_s / 3600.0),
            "latency_p50_s": float(np.median(latencies)) if latencies else float("nan"),
            "gestures": tp + fn, "rest_h": rest_s / 3600.0, **kinds}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default="models/default.onnx")
    ap.add_argument("--seed", type=int, default=1, help="the simulated user")
    ap.add_argument("--minutes", type=float, default=40.0)
    args = ap.parse_args()
    model = GestureModel(args.model)
    with tempfile.TemporaryDirectory() as folder:
        n = max(1, int(round(args.minutes / 10)))
        write_dataset(folder, seed=args.seed, session=7, takes=1, rest_takes=1, streams=n,
                      stream_s=600.0)
        runs = probabilities(model, folder)
    first = score(model, runs, 0.6, (2, 3))
    print(f"{os.path.basename(args.model)} on user {args.seed}, new session: {first['gestures']} "
          f"gestures in {n * 10} min, {first['rest_h'] * 60:.0f} min of rest and activity")
    print("threshold consensus   F1    FT/h  latency  false triggers: late wrong activity")
    for threshold, consensus in itertools.product((0.6, 0.7, 0.8, 0.9), ((2, 3), (3, 4))):
        s = score(model, runs, threshold, consensus)
        print(f"  {threshold:.1f}      {consensus[0]}/{consensus[1]}    {s['f1']:.3f} {s['ft_per_h']:6.1f} "
              f"{s['latency_p50_s']:+6.2f} s   {s['late']:4d} {s['wrong']:5d} {s['activity']:8d}")


if __name__ == "__main__":
    main()
