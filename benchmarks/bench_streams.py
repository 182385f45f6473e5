"""Continuous recognition for several simulated users, each with their own model.

    .venv/bin/python benchmarks/bench_streams.py [--users 1 2 3] [--minutes 20]
                                                 [--activity-minutes 30] [--bundled] [--grid]

For every user (a simulator seed: their amplitude, speed and tremor, their WISP): a model
trained by the bundled model's recipe (`training/default_model.py`: 8 takes per gesture,
6 rest/activity recordings, 2 labelled 3-minute streams; `--bundled` takes
models/default.onnx for user 1, which is exactly that), then a new recording session of
the same user that training never saw: ``--minutes`` of labelled streams with gestures
between rest and daily activity, and ``--activity-minutes`` of daily activity with no
gesture at all. The live recogniser (`StreamRecognizer`, with the model's recommended
post-processing) runs over both, scored as `hmi evaluate` scores streams: a detection
matches a gesture of its label from its start to 1 s after its end, and only once; any
other detection is a false positive. False triggers per hour: every detection in the
activity-only recording, and (second figure) false positives per hour of rest and
activity between the gestures of the labelled streams. Targets (issue 5): event F1 >=
0.95, <= 1 false trigger per hour of activity, latency p50 <= 0.25 s after the gesture
ends. ``--grid`` adds other thresholds and consensus settings.

``--everyday`` also scores every user's model on the second activity generator
(`hmi/simulator/everyday.py`, which training never sees): talking, coughing, quick glances,
posture changes, the sensor slipped 10-20 deg on the head and the gestures at another day's
size, in labelled streams (``--minutes``) and alone (``--activity-minutes``). All simulated.
"""

from __future__ import annotations

import argparse
import itertools
import os
import tempfile
import time

import numpy as np

from hmi.recognition.dataset import load_dataset
from hmi.recognition.evaluation import match_events
from hmi.recognition.onnx_model import GestureModel
from hmi.recognition.postprocess import REST, PostProcessor
from hmi.recognition.recognizer import StreamRecognizer
from hmi.simulator.gestures import GestureSession, SimulatedUser, daily_activity
from training.default_model import train_simulated_user
from training.simulated_dataset import COLUMNS, SimulatedRecorder, write_dataset

BUNDLED = os.path.join(os.path.dirname(__file__), "..", "models", "default.onnx")


def window_probabilities(model, t_s, x, channels, where):
    r = StreamRecognizer(model, list(channels), where)
    r.process(t_s, x)
    return np.array(r.window_times), np.array(r.probabilities), r.motions


def labelled_runs(model, folder):
    runs = []
    for s in load_dataset(folder, min_takes=1).streams:
        rec = s.recording
        times, probs, motions = window_probabilities(model, rec.t_s, rec.x, rec.channels, rec.path)
        truth = [e for e in s.events if e[2] != REST]
        runs.append((times, probs, motions, truth, rec.t_s[-1] - rec.t_s[0]))
    return runs


def activity_run(model, user_seed: int, minutes: float):
    """Daily activity of the user with no gesture, recorded like the streams."""
    user = SimulatedUser.draw(np.random.default_rng([user_seed, 42]))
    rng = np.random.default_rng([user_seed, 42, 8])
    seconds = 60.0 * minutes
    background = daily_activity(rng, seconds)
    t, x = SimulatedRecorder(user_seed).record(GestureSession([], user, rng, background=background),
                                               seconds)
    times, probs, motions = window_probabilities(model, t, x, COLUMNS[1:], "the activity recording")
    return times, probs, motions, [], seconds


def everyday_runs(model, user_seed: int, user, minutes: float, activity_minutes: float):
    """The second generator: labelled everyday streams of the user, and everyday movement with no
    gesture, each recorded with noise of its own; the labels the model knows."""
    from hmi.simulator.everyday import EverydaySession

    labels = [lab for lab in model.labels if lab != REST]
    runs = []
    for k, (seconds, gestures) in enumerate(((60.0 * minutes, labels), (60.0 * activity_minutes, []))):
        session = EverydaySession(gestures, user, np.random.default_rng([user_seed, 42, 11, k]), seconds)
        t, x = SimulatedRecorder(user_seed, session=11 + k).record(session, seconds)
        times, probs, motions = window_probabilities(model, t, x, COLUMNS[1:], "an everyday recording")
        runs.append((times, probs, motions, session.labels, seconds))
    return runs, session.background.episodes


def triggers_by_kind(model, run, episodes) -> dict:
    """Where the false triggers of the gesture-free everyday recording fell: per episode kind
    (a detection up to 1.5 s after an episode counts for it), per hour of that kind."""
    times, probs, motions, _, _ = run
    post = PostProcessor.for_model(model)
    events = [e for e in (post(t, p, m) for t, p, m in zip(times, probs, motions)) if e]
    out = {}
    for kind in sorted({k for k, _, _ in episodes}):
        spans = [(a, b + 1.5) for k, a, b in episodes if k == kind]
        hours = sum(b - a for k, a, b in episodes if k == kind) / 3600.0
        n = sum(any(a <= e.t_s <= b for a, b in spans) for e in events)
        out[kind] = (n, n / hours if hours else float("nan"))
    return out


def score(runs, make_post):
    tp = fp = fn = 0
    rest_s, latencies = 0.0, []
    for times, probs, motions, truth, duration in runs:
        post = make_post()
        events = [e for e in (post(t, p, m) for t, p, m in zip(times, probs, motions)) if e]
        hits, false, missed, delays = match_events(events, truth)
        tp, fp, fn = tp + hits, fp + false, fn + missed
        latencies += delays
        rest_s += duration - sum(b - a for a, b, _ in truth)
    p, r = tp / max(tp + fp, 1), tp / max(tp + fn, 1)
    return {"f1": 2 * p * r / max(p + r, 1e-12), "precision": p, "recall": r, "fp": fp,
            "ft_per_h": fp / (rest_s / 3600.0), "gestures": tp + fn,
            "latency_p50_s": float(np.median(latencies)) if latencies else float("nan")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--users", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--minutes", type=float, default=20.0, help="labelled streams per user")
    ap.add_argument("--activity-minutes", type=float, default=30.0)
    ap.add_argument("--bundled", action="store_true", help="user 1: models/default.onnx")
    ap.add_argument("--grid", action="store_true")
    ap.add_argument("--everyday", action="store_true", help="also the second activity generator")
    args = ap.parse_args()
    print(f"{'user':>4s} {'amp':>5s} {'speed':>5s} {'train s':>7s} {'gestures':>8s} {'F1':>6s} "
          f"{'prec':>6s} {'recall':>6s} {'lat p50':>8s} {'FT/h activity':>13s} {'FP/h between':>12s}")
    pooled_runs, pooled_activity, everyday = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for u in args.users:
            user = SimulatedUser.draw(np.random.default_rng([u, 42]))
            path, train_s = os.path.join(tmp, f"user{u}.onnx"), 0.0
            if args.bundled and u == 1:
                path = BUNDLED
            else:
                t0 = time.perf_counter()
                train_simulated_user(u, path)
                train_s = time.perf_counter() - t0
            model = GestureModel(path)
            folder = os.path.join(tmp, f"session{u}")
            write_dataset(folder, seed=u, session=7, takes=1, rest_takes=1,
                          streams=max(1, int(round(args.minutes / 10))), stream_s=600.0)
            runs = labelled_runs(model, folder)
            activity = activity_run(model, u, args.activity_minutes)
            pooled_runs.append((model, runs))
            pooled_activity.append((model, activity))
            if args.everyday:
                everyday.append((u, model, everyday_runs(model, u, user, args.minutes, args.activity_minutes)))
            s = score(runs, lambda model=model: PostProcessor.for_model(model))
            a = score([activity], lambda model=model: PostProcessor.for_model(model))
            print(f"{u:4d} {user.amplitude:5.2f} {user.speed:5.2f} {train_s:7.0f} {s['gestures']:8d} "
                  f"{s['f1']:6.3f} {s['precision']:6.3f} {s['recall']:6.3f} "
                  f"{s['latency_p50_s']:+7.2f}s {a['ft_per_h']:13.1f} {s['ft_per_h']:12.1f}")
    if everyday:
        print("the second generator (everyday movement, sensor slipped, another day's size; simulated):")
        print(f"{'user':>4s} {'gestures':>8s} {'F1':>6s} {'prec':>6s} {'recall':>6s} {'FT/h everyday':>13s} "
              f"{'FP/h between':>12s}")
        for u, model, ((labelled, alone), episodes) in everyday:
            s = score([labelled], lambda model=model: PostProcessor.for_model(model))
            a = score([alone], lambda model=model: PostProcessor.for_model(model))
            print(f"{u:4d} {s['gestures']:8d} {s['f1']:6.3f} {s['precision']:6.3f} {s['recall']:6.3f} "
                  f"{a['ft_per_h']:13.1f} {s['ft_per_h']:12.1f}")
            kinds = triggers_by_kind(model, alone, episodes)
            print("     false triggers in the gesture-free recording by episode (count, per hour of it): "
                  + ", ".join(f"{k} {n} ({h:.0f}/h)" for k, (n, h) in kinds.items()))
    if args.grid:
        print("threshold consensus  F1 per user (mean)          FT/h activity  FP/h between  "
              "latency p50 per user")
        for th, cons in itertools.product((0.6, 0.7, 0.8, 0.9), ((2, 3), (3, 4), (4, 5))):
            f1s, act, between, lats = [], 0, 0.0, []
            for (model, runs), (_, activity) in zip(pooled_runs, pooled_activity):
                def make(model=model, th=th, cons=cons):
                    return PostProcessor(model.labels, {lab: th for lab in model.labels},
                                         consensus=cons)
                s = score(runs, make)
                f1s.append(s["f1"])
                lats.append(s["latency_p50_s"])
                act += score([activity], make)["fp"]
                between += s["ft_per_h"]
            hours = len(pooled_activity) * args.activity_minutes / 60.0
            per_user = " ".join(f"{f:.3f}" for f in f1s)
            print(f"  {th:.1f}        {cons[0]}/{cons[1]}     {per_user} ({np.mean(f1s):.3f})   "
                  f"{act / hours:6.1f}       {between / len(f1s):6.1f}   "
                  + " ".join(f"{v:+.2f}" for v in lats))


if __name__ == "__main__":
    main()
