"""Self-training on recordings of ordinary use (``DATASET/unlabelled/``, docs/recognition.md).

A therapist records one to three takes of each gesture; the person then uses the computer, and
their gestures in that use drift from the takes (later in the day, tired, in another posture).
Given recordings of such use whose gestures nobody labelled, ``hmi train --self-train`` trains
the model on the labelled data, runs it over them as the live recogniser does (the exported
model, its own thresholds and post-processing), and trains again with what it found there:

- each detection as a take of its gesture: the window the recogniser decided on (the live
  window ending at the detection);
- windows where no gesture's probability reaches :data:`REST_BELOW`, at least
  :data:`REST_EVERY_S` apart and :data:`REST_CLEAR_S` from any detection, as rest: the person's
  own everyday movement, for fewer false triggers.

One round; the planned window stays the first model's. It finds far more of the person's
gestures, and, where two of them look alike, takes one for the other more often (a detection that
was wrong becomes a wrong take): asked for (``TrainSettings.self_train``), not done by default.
Chosen on ActRecTut's validation parts only (benchmarks/README.md, "Self-training"): adapted on
the first half of each validation part, scored on its second half.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from hmi.recognition.dataset import REST, GestureDataset, Recording, Take

REST_BELOW = 0.2
"""A window is taken for rest when every gesture's probability is below this."""
REST_EVERY_S = 2.0
"""Rest windows at least this far apart (s)."""
REST_CLEAR_S = 3.0
"""And at least this far from any detection (s): a gesture missed beside one found is not rest."""
MOST_PER_GESTURE = 30
MOST_REST = 200
"""At most this many takes of a gesture and rest windows, spread evenly over what was found, so
that hours of use cost no more than half an hour (ActRecTut's 11-19 validation minutes gave 1-13
takes of a gesture and 27-138 rest windows: under both)."""


@dataclass
class Found:
    """What the first model found in the unlabelled recordings."""

    gestures: list[Take] = field(default_factory=list)
    rest: list[Take] = field(default_factory=list)
    minutes: float = 0.0

    def summary(self, recordings: int) -> dict:
        return {"recordings": recordings, "minutes": round(self.minutes, 1),
                "gesture_takes": dict(Counter(t.label for t in self.gestures)), "rest_windows": len(self.rest)}


def described(said: dict) -> str:
    """What :meth:`Found.summary` says, in words (the progress line and the model card)."""
    takes = ", ".join(f"{n} {lab}" for lab, n in sorted(said["gesture_takes"].items())) or "no gesture"
    n = said["recordings"]
    return (f"the first model found {takes} and {said['rest_windows']} rest windows in {n} unlabelled "
            f"recording{'s' if n != 1 else ''} ({said['minutes']:g} min)")


def found_in(rec: Recording, window_times, probabilities, events, labels: list[str], window_s: float) -> Found:
    """The takes one recording gives (the rules in the module's docstring), from the recogniser's
    windows (their end times and probabilities, in ``labels`` order) and its events."""
    out = Found(minutes=float(rec.t_s[-1] - rec.t_s[0]) / 60.0)
    for event in events:
        out.gestures.append(Take(event.label, _cut(rec, event.t_s - window_s, event.t_s, event.label)))
    at = np.array([e.t_s for e in events])
    gesture_cols = [i for i, lab in enumerate(labels) if lab != REST]
    last = -np.inf
    for t, p in zip(window_times, probabilities):
        quiet = float(np.max(np.asarray(p)[gesture_cols])) < REST_BELOW
        clear = not len(at) or float(np.abs(at - t).min()) > REST_CLEAR_S
        if quiet and clear and t - last >= REST_EVERY_S and t - window_s >= rec.t_s[0]:
            out.rest.append(Take(REST, _cut(rec, t - window_s, t, REST)))
            last = t
    return out


def _spread(takes: list[Take], most: int) -> list[Take]:
    """At most ``most`` of ``takes``, evenly spaced over them (in time order)."""
    if len(takes) <= most:
        return takes
    return [takes[int(i)] for i in np.linspace(0, len(takes) - 1, most).round()]


def _spread_by_label(takes: list[Take], most: int) -> list[Take]:
    """At most ``most`` takes of each gesture (:func:`_spread`), the rest in their order."""
    kept = {id(t) for lab in {t.label for t in takes} for t in _spread([t for t in takes if t.label == lab], most)}
    return [t for t in takes if id(t) in kept]


def _cut(rec: Recording, a: float, b: float, what: str) -> Recording:
    return rec.between(a, b, f"{rec.path} at {a:.1f}-{b:.1f} s ({what}, self-training)")


def find(model_path: str, data: GestureDataset, threads: int) -> Found:
    """Run the exported model over each unlabelled recording as live, and gather what it found."""
    from hmi.recognition.onnx_model import GestureModel
    from hmi.recognition.recognizer import recognize_recording

    model = GestureModel(model_path, threads=threads)
    window_s = float(model.contract["window_s"])
    found = Found()
    for rec in data.unlabelled:
        events, run = recognize_recording(model, rec.t_s, rec.x, list(rec.channels), rec.path)
        part = found_in(rec, run.window_times, run.probabilities, events, list(model.labels), window_s)
        found.gestures += part.gestures
        found.rest += part.rest
        found.minutes += part.minutes
    return found


def self_train(data: GestureDataset, spec, settings, first, fit, progress=None, stage=None):
    """``first`` (model, labels, x, summary) trained on ``data``'s labelled part; with unlabelled
    recordings (and ``settings.self_train``) the model trained again with what it found in them
    (``fit`` is training.train.fit), else ``first`` as it is."""
    if not data.unlabelled or not settings.self_train:
        return first
    from training.export import export_model

    t0 = time.perf_counter()
    model, labels, x, summary = first
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "first.onnx")
        export_model(model, labels, spec, x, summary, path, settings)
        found = find(path, data, settings.threads)
    found = Found(_spread_by_label(found.gestures, MOST_PER_GESTURE), _spread(found.rest, MOST_REST), found.minutes)
    said = found.summary(len(data.unlabelled))
    if stage:
        stage(f"self-training: {described(said)}; training again with them")
    if found.gestures or found.rest:
        adapted = GestureDataset(data.folder, takes=data.takes + found.gestures + found.rest, streams=data.streams)
        model, labels, x, summary = fit(adapted, spec, settings, progress=progress)
    seconds = round(first[3]["seconds"] + time.perf_counter() - t0, 1)  # both fits and the pass between
    return model, labels, x, {**summary, "self_training": said, "seconds": seconds}
