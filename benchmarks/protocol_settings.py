"""Shared by the real-data benchmarks: ours trained and exported as ``hmi train`` does it, and
``--set NAME=VALUE`` (training settings to compare on a validation part)."""

from __future__ import annotations

import dataclasses
import os
import tempfile
import time

import numpy as np

from hmi.recognition.features import default_spec
from hmi.recognition.onnx_model import GestureModel
from training.export import export_model
from training.train import TrainSettings, train_model


def trained(data, channels, seed: int, settings: TrainSettings | None = None):
    """``hmi train``'s own path (training.train.train_model, the export) on ``data``, then the
    exported model loaded for one thread: (model, training examples, training s, model KB)."""
    settings = dataclasses.replace(settings or TrainSettings(), seed=seed)
    t0 = time.perf_counter()
    model, labels, spec, x, summary = train_model(data, default_spec(list(channels), data.recordings), settings)
    train_s = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "m.onnx")
        export_model(model, labels, spec, x, summary, path, settings)
        return GestureModel(path, threads=1), x, train_s, os.path.getsize(path) / 1024


def window_times(predict, window: np.ndarray, rounds: int = 5, runs: int = 60) -> np.ndarray:
    """``predict(window)``'s times (s), one window at a time as live (ours and the peers alike):
    after a warm-up, the round of ``runs`` with the lowest median of ``rounds`` (a shared
    machine's bursts of other work last longer than a round and would otherwise move the median
    by half)."""
    for _ in range(20):
        predict(window)

    def one_round() -> list[float]:
        times = []
        for _ in range(runs):
            t = time.perf_counter()
            predict(window)
            times.append(time.perf_counter() - t)
        return times

    return np.array(min((one_round() for _ in range(rounds)), key=np.median))


KINDS = {int: "a whole number", float: "a number", str: "a text"}


def settings_from(pairs: list[str]) -> TrainSettings:
    """TrainSettings with NAME=VALUE overrides (each value read as its field's type)."""
    fields = {f.name: f for f in dataclasses.fields(TrainSettings)}
    values = {}
    for pair in pairs:
        name, _, text = pair.partition("=")
        if name not in fields:
            raise SystemExit(f"--set {pair}: no training setting {name!r}; they are {', '.join(fields)}")
        default = getattr(TrainSettings, name)
        annotation = str(fields[name].type)  # e.g. "int | None": the type a value is read as
        if text == "None":
            values[name] = None
        elif annotation.startswith("bool"):
            values[name] = text.lower() in ("1", "true", "yes")
        else:
            kind = int if annotation.startswith("int") else float if annotation.startswith("float") else str
            try:
                values[name] = kind(text)
            except ValueError:
                raise SystemExit(f"--set {pair}: {name} takes {KINDS[kind]}, e.g. {name}={default}") from None
    return TrainSettings(**values)
