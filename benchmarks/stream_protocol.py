"""Issue 13's protocol for spotting gestures in real continuous streams, shared by the stream
benchmarks (bench_actrectut.py, bench_earable_streams.py).

A *unit* is what one model is trained for: a person's session (ActRecTut), or a session's
streams (earable). For k takes: the first k performances of each gesture train; each stream up
to 1 s after the end of its last training performance is its training part, and its unlabelled
time there gives the rest examples (pieces of up to 4 s every 2 s, none under 1 s). The rest of
each stream is split in time at its middle: the first half is the **validation** part (where a
setting may be chosen: the benchmarks print ours at several thresholds there), the second half
the **report** part (scored with the model's own recommended settings only, never used to choose
anything). Scored as ``hmi evaluate`` scores streams: a detection hits a gesture of its label from
its start to 1 s after its end, once; every other detection is a false trigger, counted with the
unlabelled minutes of the part.

Ours: ``hmi train``'s own path (:func:`training.train.train_model`: the window planned for the
data, the fit) and export, then the exported model run live by ``StreamRecognizer``. Peers
(aeon, when installed; the issue's recipe): MiniRocket and MultiRocket-Hydra on 3-s windows
every 0.5 s, a window labelled with the training gesture covering most of it (or most of the
gesture, for one shorter than half a window: the earable's head gestures), else rest; a
detection when two windows in a row say the same gesture.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
from protocol_settings import trained, window_times

from hmi.recognition.dataset import REST, GestureDataset, Recording, Stream, Take, load_dataset
from hmi.recognition.evaluation import false_positive_kinds, match_events
from hmi.recognition.postprocess import PostProcessor
from hmi.recognition.recognizer import recognize_recording
from training.train import TrainSettings

MARGIN_S = 0.25
REST_PIECE_S, REST_STEP_S, REST_MIN_S = 4.0, 2.0, 1.0
WINDOW_S, HOP_S = 3.0, 0.5
THRESHOLDS = (0.5, 0.6, 0.7, 0.8, 0.9, 0.95)
"""Ours on the validation part at each of these (the model's own threshold replaced)."""


@dataclass(frozen=True)
class Detection:
    t_s: float
    label: str


def load_streams(folder: str) -> list[Stream]:
    """The streams of a dataset folder (``streams/<name>.csv`` with ``.labels.csv``), read as
    ``hmi train`` reads them, their gestures in time order."""
    return [replace(st, events=sorted(st.events)) for st in load_dataset(folder, min_takes=1).streams]


@dataclass
class Split:
    """One stream cut for k takes: training performances, the part edges, the test gestures."""

    stream: Stream
    train: list
    t_split: float
    t_mid: float

    def part(self, which: str) -> tuple[float, float]:
        end = float(self.stream.recording.t_s[-1])
        return (self.t_split, self.t_mid) if which == "validation" else (self.t_mid, end)

    def gestures(self, which: str):
        a, b = self.part(which)
        return [g for g in self.stream.events if a <= g[0] < b]

    def null_s(self, which: str) -> float:
        a, b = self.part(which)
        return sum(e - s for s, e in unlabelled(a, b, self.stream.events))


def split_unit(streams: list[Stream], k: int) -> list[Split]:
    seen: dict[str, int] = {}
    out = []
    for st in streams:
        train = []
        for g in st.events:
            if seen.get(g[2], 0) < k:
                seen[g[2]] = seen.get(g[2], 0) + 1
                train.append(g)
        t = st.recording.t_s
        t_split = (max(e for _, e, _ in train) + 1.0) if train else float(t[0])
        middle = 0.5 * (t_split + float(t[-1]))  # moved to a gesture's start: none straddles it
        t_mid = min((s for s, _, _ in st.events if s >= middle), default=middle)
        out.append(Split(st, train, t_split, t_mid))
    return out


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


def cut(st: Stream, a: float, b: float, name: str) -> Recording:
    return st.recording.between(a, b, name)


def training_takes(splits: list[Split]) -> list[Take]:
    takes = []
    for sp in splits:
        st = sp.stream
        takes += [Take(lab, cut(st, s - MARGIN_S, e + MARGIN_S, f"{st.name}:{lab}@{s:.1f}"))
                  for s, e, lab in sp.train]
        for a, b in unlabelled(float(st.recording.t_s[0]), sp.t_split, st.events):
            for s in np.arange(a, max(b - REST_MIN_S, a) + 1e-9, REST_STEP_S):
                if min(s + REST_PIECE_S, b) - s >= REST_MIN_S:
                    takes.append(Take(REST, cut(st, s, min(s + REST_PIECE_S, b), f"{st.name}:rest@{s:.1f}")))
    return takes


def training_streams(splits: list[Split]) -> list[Stream]:
    """Each stream's training part as a labelled stream of its own (its start to ``t_split``,
    with the training performances' labels): the session as a therapist would give it to ``hmi
    train``, instead of cut into takes. Only for units whose training parts hold no performance
    beyond the first k (ActRecTut's gestures come in rounds, so its do not)."""
    out = []
    for sp in splits:
        st = sp.stream
        t0 = float(st.recording.t_s[0])
        extra = [g for g in st.events if g not in sp.train and g[0] < sp.t_split]
        if extra:
            many = f"{len(extra)} performance{'s' if len(extra) != 1 else ''}"
            raise SystemExit(f"{st.name}: its training part holds {many} beyond the first k (a gesture "
                             "done again within a second); give it as takes (leave out --train-as streams)")
        out.append(Stream(st.name, cut(st, t0, sp.t_split, st.name), [(s - t0, e - t0, lab) for s, e, lab in sp.train]))
    return out


def training_data(splits: list[Split], as_streams: bool = False, unlabelled: bool = False) -> GestureDataset:
    """What ``hmi train`` is given: takes (the performances cut with MARGIN_S, rest pieces), or
    (``as_streams``) the training parts as labelled streams; with ``unlabelled``, each stream's
    validation part as a recording of ordinary use, its labels withheld (``DATASET/unlabelled/``:
    training.selftrain) — the report part, later, stays unseen."""
    extra = [cut(sp.stream, sp.t_split, sp.t_mid, f"{sp.stream.name}:validation") for sp in splits if unlabelled]
    if as_streams:
        return GestureDataset("unit", streams=training_streams(splits), unlabelled=extra)
    return GestureDataset("unit", takes=training_takes(splits), unlabelled=extra)


def ours(splits: list[Split], seed: int, settings: TrainSettings | None = None, post: dict | None = None,
         as_streams: bool = False, unlabelled: bool = False):
    """Train on the training parts (as takes, or ``as_streams``); the detections on each
    stream's test part at the model's own thresholds and at each of THRESHOLDS: {threshold or
    None: [detections per split]}.
    ``post`` overrides the model's recommended post-processing (to compare on validation). The
    model runs once over each test part (one thread, as live: its time a window, features and
    model, is returned last); each threshold replays its windows' probabilities."""
    channels = list(splits[0].stream.recording.channels)
    if unlabelled:  # hmi train --self-train
        settings = replace(settings or TrainSettings(), self_train=True)
    gm, _, train_s, size_kb = trained(training_data(splits, as_streams, unlabelled), channels, seed, settings)
    gm.contract["postprocess"] = {**gm.contract.get("postprocess", {}), **(post or {})}
    windows, run_s = [], 0.0
    for sp in splits:
        rec = sp.stream.recording
        sel = rec.t_s >= sp.t_split
        t0 = time.perf_counter()
        _, recognizer = recognize_recording(gm, rec.t_s[sel], rec.x[sel], channels, sp.stream.name)
        run_s += time.perf_counter() - t0
        windows.append((recognizer.window_times, recognizer.probabilities, recognizer.motions))
    ms_per_window = 1000 * run_s / max(sum(len(t) for t, _, _ in windows), 1)
    own = dict(gm.thresholds)
    out = {}
    for thr in (None, *THRESHOLDS):
        gm.thresholds = own if thr is None else {lab: thr for lab in own}
        out[thr] = [_replay(PostProcessor.for_model(gm), *window) for window in windows]
    return out, train_s, size_kb, ms_per_window


def _replay(post: PostProcessor, times, probs, motions) -> list[Detection]:
    """The post-processing chain over a stream's windows, as the live recogniser runs it."""
    return [Detection(e.t_s, e.label) for t, p, m in zip(times, probs, motions) if (e := post(t, p, m)) is not None]


PEERS = ("MiniRocket", "MultiRocket-Hydra")


def peer(splits: list[Split], name: str, seed: int = 0, timed: bool = True):
    """A sliding-window peer's detections on each split's test part and its time a window (ms):
    predicted in one batch of a test part (aeon's own threads), and, when ``timed``, one window at
    a time as ours runs live (:func:`protocol_settings.window_times`' median; else None); None
    without aeon. ``seed``: its ``random_state`` (the benchmarks run it on each of ours' seeds and
    time the first)."""
    try:
        from aeon.classification.convolution_based import MiniRocketClassifier, MultiRocketHydraClassifier
    except ImportError:
        return None
    xs, ys, tests = [], [], []
    for sp in splits:
        t, x = sp.stream.recording.t_s, sp.stream.recording.x
        rate = 1.0 / float(np.median(np.diff(t)))
        n = int(round(WINDOW_S * rate))
        starts = np.arange(0, len(t) - n, int(round(HOP_S * rate)))
        ends = t[starts + n - 1]
        others = [g for g in sp.stream.events if g not in sp.train and g[1] <= sp.t_split]
        for i, end in zip(starts, ends):
            a = t[i]
            if end <= sp.t_split and not any(min(end, e) > max(a, s) for s, e, _ in others):
                xs.append(x[i:i + n].T)
                ys.append(_cover(a, end, sp.train))
        test = t[starts] >= sp.t_split
        tests.append((np.stack([x[i:i + n].T for i in starts[test]]), ends[test]))
    n_min = min(x.shape[-1] for x in xs + [t[0] for t in tests])
    make = MiniRocketClassifier if name == "MiniRocket" else MultiRocketHydraClassifier
    clf = make(random_state=seed).fit(np.stack([x[:, :n_min] for x in xs]), np.array(ys))
    found, run_s = [], 0.0
    for windows, ends in tests:
        t0 = time.perf_counter()
        pred = clf.predict(windows[:, :, :n_min])
        run_s += time.perf_counter() - t0
        out, last, fired = [], None, None
        for when, p in zip(ends, pred):
            if p != REST and p == last and p != fired:
                out.append(Detection(float(when), str(p)))
                fired = p
            if p == REST:
                fired = None
            last = p
        found.append(out)
    one_ms = (1000 * float(np.median(window_times(lambda w: clf.predict(w[:, :, :n_min]), tests[0][0][:1])))
              if timed else None)
    return found, 1000 * run_s / max(sum(len(e) for _, e in tests), 1), one_ms


def _cover(a: float, b: float, train) -> str:
    """The training gesture covering most of [a, b] (over half of it, or, for a gesture shorter
    than half a window, over half of the gesture), else rest."""
    best, cover = REST, 0.0
    for s, e, lab in train:
        c = min(b, e) - max(a, s)
        need = 0.5 * (b - a) if e - s >= 0.5 * (b - a) else 0.5 * (e - s)
        if c > need and c > cover:
            best, cover = lab, c
    return best


def score(splits: list[Split], found, which: str) -> tuple[float, int, float, int]:
    """Event F1, false triggers, the null minutes they were counted over, and of the false
    triggers those in unlabelled movement (``hmi evaluate``'s kind ``unlabelled``: inside no
    gesture's start to 1 s after its end), for one part."""
    hits = false = missed = in_null = 0
    for sp, dets in zip(splits, found):
        a, b = sp.part(which)
        events, truth = [d for d in dets if a <= d.t_s < b], sp.gestures(which)
        h, f, m, _ = match_events(events, truth)
        hits, false, missed = hits + h, false + f, missed + m
        in_null += false_positive_kinds(events, truth).count("unlabelled")
    p, r = hits / max(hits + false, 1), hits / max(hits + missed, 1)
    return 2 * p * r / max(p + r, 1e-12), false, sum(sp.null_s(which) for sp in splits) / 60.0, in_null
