"""Leave-one-take-out cross-validation: fold j holds out the j-th take of every gesture,
trains on the rest with the same recipe (one ensemble member, to keep it quick), and
classifies the held-out takes.

    python -m training.crossval --data DATASET   (`hmi evaluate --cross-validate` runs it)
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace

import numpy as np
import torch

from hmi.errors import HmiError
from hmi.recognition.dataset import REST, GestureDataset, load_dataset
from hmi.recognition.features import default_spec, resample, select_channels, window_features
from training.train import TrainSettings, fit, plan_members, plan_windows


def cross_validate(data: GestureDataset, settings: TrainSettings, most_cnns: int | None = None) -> dict:
    """Leave one take of each gesture out, fold by fold, with the members ``hmi train`` would
    choose for these data (:func:`plan_members`), at most ``most_cnns`` CNNs of them (for speed)."""
    spec = plan_windows(data, default_spec(data.channels, data.recordings), settings)
    settings = plan_members(data, spec, settings)
    if most_cnns is not None:
        settings = replace(settings, members=min(settings.members, most_cnns))
    by_label: dict[str, list] = {}
    for take in data.takes:
        by_label.setdefault(take.label, []).append(take)
    gestures = [g for g in by_label if g != REST]
    folds = min(len(by_label[g]) for g in gestures)
    results = []
    for j in range(folds):
        held = [by_label[g][j] for g in gestures]
        train = GestureDataset(data.folder, takes=[t for t in data.takes if t not in held],
                               streams=data.streams)
        model, labels, _, _ = fit(train, spec, settings)
        feats = []
        for take in held:
            rec = take.recording
            cols = select_channels(list(rec.channels), spec, rec.path)
            _, x = resample(rec.t_s, rec.x[:, cols], spec.rate_hz)
            feats.append(window_features(x, spec))
        with torch.no_grad():
            pred = model(torch.from_numpy(np.stack(feats))).argmax(1).numpy()
        correct = [labels[p] == t.label for p, t in zip(pred, held)]
        results.append({"fold": j, "accuracy": float(np.mean(correct)),
                        "wrong": [t.recording.path for t, ok in zip(held, correct) if not ok]})
    return {"folds": folds, "accuracy": float(np.mean([r["accuracy"] for r in results])),
            "per_fold": results, "members": settings.members, "rocket_members": settings.rocket_members,
            "max_epochs": settings.max_epochs}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="hmi evaluate --cross-validate")
    parser.add_argument("--data", required=True)
    parser.add_argument("--epochs", type=int, default=150)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        data = load_dataset(args.data)
        result = cross_validate(data, replace(TrainSettings(seed=args.seed), max_epochs=args.epochs), most_cnns=1)
    except HmiError as exc:
        print(f"hmi evaluate: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
