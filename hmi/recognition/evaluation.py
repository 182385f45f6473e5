"""`hmi evaluate`: a model measured on a dataset, takes and streams, with plots.

Takes: each take is one window (trimmed like a live one); accuracy, per-class precision
and recall, confusion matrix. Streams: the live recogniser runs over each stream; a
detection is a hit when it names a labelled gesture and falls between its start and 1 s
after its end, and only the first detection of a gesture counts (a second one is a false
positive); false triggers per hour count false detections in the streams' rest time and
every detection in the rest and activity recordings (``rest`` takes), over both their
durations; each false positive is also sorted by where it falls (a gesture found again, inside
another gesture, or in unlabelled movement), and false triggers per hour counted again for the
last kind alone; latency is detection time minus the gesture's end.
"""

from __future__ import annotations

import os

import numpy as np

from hmi.io.figures import pyplot, save
from hmi.recognition.dataset import REST, GestureDataset
from hmi.recognition.features import resample, select_channels, window_features
from hmi.recognition.onnx_model import GestureModel
from hmi.recognition.recognizer import recognize_recording

MATCH_AFTER_END_S = 1.0


def evaluate_takes(model: GestureModel, data: GestureDataset) -> dict:
    """Accuracy, confusion matrix and per-class precision/recall of a model on a dataset's takes."""
    if not data.takes:
        return {}
    feats, truth, files = [], [], []
    for take in data.takes:
        rec = take.recording
        cols = select_channels(list(rec.channels), model.spec, rec.path)
        _, x = resample(rec.t_s, rec.x[:, cols], model.spec.rate_hz)
        feats.append(window_features(x, model.spec))
        truth.append(take.label)
        files.append(rec.path)
    probs = model.predict(np.stack(feats))
    pred = [model.labels[i] for i in probs.argmax(1)]
    labels = model.labels
    confusion = np.zeros((len(labels), len(labels)), dtype=int)
    for t, p in zip(truth, pred):
        if t in labels:
            confusion[labels.index(t), labels.index(p)] += 1
    per_class = {}
    for i, lab in enumerate(labels):
        tp = confusion[i, i]
        per_class[lab] = {"precision": float(tp / max(confusion[:, i].sum(), 1)),
                          "recall": float(tp / max(confusion[i].sum(), 1)),
                          "takes": int(confusion[i].sum())}
    wrong = [{"file": f, "label": t, "predicted": p, "confidence": round(float(pr.max()), 3)}
             for f, t, p, pr in zip(files, truth, pred, probs) if t != p]
    return {"accuracy": float(np.mean([t == p for t, p in zip(truth, pred)])),
            "per_class": per_class, "confusion": confusion.tolist(), "labels": labels,
            "wrong_takes": wrong}


def match_events(events, truth) -> tuple[int, int, int, list[float]]:
    """Detections against labelled gestures ``(start_s, end_s, label)``: hits, false
    positives, misses, and each hit's latency (detection time minus the gesture's end).
    A detection hits the first gesture of its label from its start to 1 s after its end,
    once; a second detection of it is a false positive."""
    return _counted(events, truth, *_matches(events, truth))


def _counted(events, truth, found, matched) -> tuple[int, int, int, list[float]]:
    """:func:`match_events`' figures from the matching (:func:`_matches`)."""
    latencies = [ev.t_s - truth[k][1] for ev, k in zip(events, found) if k is not None]
    hits = len(latencies)
    return hits, len(events) - hits, matched.count(False), latencies


FALSE_POSITIVE_KINDS = ("again", "other_gesture", "unlabelled")
"""Where a false positive falls (:func:`false_positive_kinds`)."""


def false_positive_kinds(events, truth) -> list[str | None]:
    """For each detection, None when it hits a gesture, else where the false positive falls:
    ``again`` (within a gesture of its label, from its start to 1 s after its end, already found),
    ``other_gesture`` (only within gestures of other labels: a look-alike taken for one) or
    ``unlabelled`` (within no gesture: a false trigger in the person's other movement)."""
    return _kinds(events, truth, _matches(events, truth)[0])


def _kinds(events, truth, found) -> list[str | None]:
    """:func:`false_positive_kinds` from the matching's ``found`` (:func:`_matches`)."""
    kinds: list[str | None] = []
    for ev, k in zip(events, found):
        near = [label for start, end, label in truth if start <= ev.t_s <= end + MATCH_AFTER_END_S]
        if k is not None:
            kinds.append(None)
        elif ev.label in near:
            kinds.append("again")
        else:
            kinds.append("other_gesture" if near else "unlabelled")
    return kinds


def _matches(events, truth) -> tuple[list[int | None], list[bool]]:
    """For each detection the gesture it hits (None: a false positive), and which gestures were
    found."""
    matched = [False] * len(truth)
    found: list[int | None] = []
    for ev in events:
        k = next((k for k, (start, end, label) in enumerate(truth)
                  if label == ev.label and start <= ev.t_s <= end + MATCH_AFTER_END_S), None)
        if k is not None and not matched[k]:
            matched[k] = True
            found.append(k)
        else:
            found.append(None)
    return found, matched


def evaluate_streams(model: GestureModel, data: GestureDataset) -> dict:
    """Event precision, recall, F1, latency and false triggers per hour of a model run live over a
    dataset's streams and rest recordings."""
    rest_takes = [t.recording for t in data.takes if t.label == REST]
    if not data.streams and not rest_takes:
        return {}
    tp = fp = fn = 0
    kinds_count = dict.fromkeys(FALSE_POSITIVE_KINDS, 0)
    rest_s, latencies = 0.0, []
    recorded_fp, recorded_s = 0, 0.0
    for rec in rest_takes:  # rest and activity recordings: every detection is a false trigger
        events, _ = recognize_recording(model, rec.t_s, rec.x, list(rec.channels), rec.path)
        recorded_fp += len(events)
        recorded_s += rec.t_s[-1] - rec.t_s[0]
    timeline = []
    for stream in data.streams:
        rec = stream.recording
        events, _ = recognize_recording(model, rec.t_s, rec.x, list(rec.channels), rec.path)
        truth = [e for e in stream.events if e[2] != REST]
        found, matched = _matches(events, truth)  # once: the figures and the kinds from the same matching
        hits, false, missed, delays = _counted(events, truth, found, matched)
        kinds = _kinds(events, truth, found)
        for kind in filter(None, kinds):
            kinds_count[kind] += 1
        timeline.append({
            "stream": stream.name, "duration_s": round(float(rec.t_s[-1] - rec.t_s[0]), 2),
            "gestures": [[round(a, 3), round(b, 3), lab, bool(m)] for (a, b, lab), m in zip(truth, matched)],
            "detections": [[round(ev.t_s, 3), ev.label, round(float(getattr(ev, "confidence", 0.0)), 3),
                            k is not None, kind or "hit"] for ev, k, kind in zip(events, found, kinds)]})
        tp, fp, fn = tp + hits, fp + false, fn + missed
        latencies += delays
        busy = sum(end - start for start, end, _ in truth)
        rest_s += max(rec.t_s[-1] - rec.t_s[0] - busy, 0.0)
    hours = max((rest_s + recorded_s) / 3600.0, 1e-9)
    result = {"false_triggers_per_hour": (fp + recorded_fp) / hours,
              "unlabelled_false_triggers_per_hour": (kinds_count["unlabelled"] + recorded_fp) / hours,
              "rest_recordings_s": recorded_s, "rest_recordings_false_triggers": recorded_fp}
    if not data.streams:
        return result
    precision = tp / max(tp + fp, 1)
    recall = tp / max(tp + fn, 1)
    return {"event_precision": precision, "event_recall": recall,
            "event_f1": 2 * precision * recall / max(precision + recall, 1e-12), **result,
            "latency_p50_s": float(np.median(latencies)) if latencies else None,
            "latencies_s": [round(v, 3) for v in latencies],
            "events_true": tp + fn, "detections": tp + fp, "false_positives": kinds_count,
            "timeline": timeline}


TIMELINE_MARKERS = (("hit", "o", "hit"), ("again", "x", "found again"),
                    ("other_gesture", "P", "inside another gesture"), ("unlabelled", "^", "unlabelled movement"))


def plot_timeline(result: dict, folder: str) -> str:
    """Each stream's labelled gestures (bars: filled when found, hatched when missed) against the
    detections (a dot when it hit; when false, a cross for a gesture found again, a plus inside
    another gesture, a triangle in unlabelled movement), label names written beside them."""
    plt = pyplot()
    rows = result["timeline"]
    fig, axes = plt.subplots(len(rows), 1, figsize=(12, 1.6 * len(rows) + 0.6), squeeze=False)
    for ax, row in zip(axes[:, 0], rows):
        for a, b, lab, found in row["gestures"]:
            ax.axvspan(a, b, ymin=0.1, ymax=0.5, facecolor="0.6" if found else "none",
                       edgecolor="0.2", hatch=None if found else "//")
            ax.text(a, 0.05, lab, fontsize=6)
        for kind, marker, name in TIMELINE_MARKERS:
            times = [d[0] for d in row["detections"] if d[4] == kind]
            ax.plot(times, [0.75] * len(times), marker, color="k", label=name)
        for d in row["detections"]:
            ax.text(d[0], 0.85, d[1], fontsize=6, rotation=45)
        ax.set(xlim=(0, row["duration_s"]), ylim=(0, 1.1), yticks=[], title=row["stream"])
    axes[-1, 0].set_xlabel("s")
    axes[0, 0].legend(loc="upper right", fontsize=7)
    return save(fig, os.path.join(folder, "timeline.png"))


def plot_confusion(result: dict, folder: str) -> str:
    """Plot the confusion matrix into ``folder``; returns the file."""
    plt = pyplot()
    labels, confusion = result["labels"], np.array(result["confusion"])
    fig, ax = plt.subplots(figsize=(1 + 0.5 * len(labels), 1 + 0.5 * len(labels)))
    ax.imshow(confusion, cmap="Blues")
    ax.set_xticks(range(len(labels)), labels, rotation=90)
    ax.set_yticks(range(len(labels)), labels)
    for i in range(len(labels)):
        for j in range(len(labels)):
            if confusion[i, j]:
                ax.text(j, i, int(confusion[i, j]), ha="center", va="center", fontsize=8)
    ax.set(xlabel="recognised", ylabel="performed", title="confusion (takes)")
    return save(fig, os.path.join(folder, "confusion.png"))


def plot_per_class(result: dict, folder: str) -> str:
    """Plot per-class precision and recall into ``folder``; returns the file."""
    plt = pyplot()
    labels = result["labels"]
    precision = [result["per_class"][lab]["precision"] for lab in labels]
    recall = [result["per_class"][lab]["recall"] for lab in labels]
    fig, ax = plt.subplots(figsize=(1.5 + 0.6 * len(labels), 3.5))
    pos = np.arange(len(labels))
    ax.bar(pos - 0.2, precision, 0.4, label="precision")
    ax.bar(pos + 0.2, recall, 0.4, label="recall")
    ax.set_xticks(pos, labels, rotation=45)
    ax.set(ylim=(0, 1.05), title="per-class precision and recall (takes)")
    ax.legend(loc="lower right")
    return save(fig, os.path.join(folder, "per_class.png"))


def plot_streams(result: dict, folder: str) -> str:
    """Event precision, recall and F1 beside the latency of every found gesture."""
    plt = pyplot()
    fig, (bars, hist) = plt.subplots(1, 2, figsize=(8, 3.5))
    names = ("event_precision", "event_recall", "event_f1")
    bars.bar(range(3), [result[k] for k in names])
    bars.set_xticks(range(3), ["precision", "recall", "F1"])
    bars.set(ylim=(0, 1.05), title=f"streams: {result['events_true']} gestures, "
             f"{result['false_triggers_per_hour']:.1f} false triggers/h")
    hist.hist(result["latencies_s"], bins=20)
    if result["latency_p50_s"] is not None:
        hist.axvline(result["latency_p50_s"], color="k", linestyle="--",
                     label=f"p50 {result['latency_p50_s']:+.2f} s")
        hist.legend(loc="upper right")
    hist.set(xlabel="detection time - gesture end (s)", ylabel="gestures", title="latency")
    return save(fig, os.path.join(folder, "streams.png"))


def plot_cross_validation(cv: dict, folder: str) -> str:
    """Leave-one-take-out accuracy per fold, with the mean."""
    plt = pyplot()
    folds = [f["accuracy"] for f in cv["per_fold"]]
    fig, ax = plt.subplots(figsize=(1.5 + 0.5 * len(folds), 3.5))
    ax.bar(range(1, len(folds) + 1), folds)
    ax.axhline(cv["accuracy"], color="k", linestyle="--", label=f"mean {cv['accuracy']:.3f}")
    ax.set(ylim=(0, 1.05), xlabel="fold (take left out of each gesture)", ylabel="accuracy",
           title="leave-one-take-out cross-validation")
    ax.legend(loc="lower right")
    return save(fig, os.path.join(folder, "cross_validation.png"))
