"""``--set NAME=VALUE`` for the real-data benchmarks: training settings to compare on a
validation part."""

from __future__ import annotations

import dataclasses

from training.train import TrainSettings


def settings_from(pairs: list[str]) -> TrainSettings:
    """TrainSettings with NAME=VALUE overrides (each value read as its field's type)."""
    fields = {f.name: f for f in dataclasses.fields(TrainSettings)}
    values = {}
    for pair in pairs:
        name, _, text = pair.partition("=")
        if name not in fields:
            raise SystemExit(f"--set {pair}: no training setting {name!r}; they are {', '.join(fields)}")
        default = getattr(TrainSettings, name)
        if text == "None":
            values[name] = None
        elif isinstance(default, bool) or name == "repeats":
            values[name] = text.lower() in ("1", "true", "yes")
        else:
            kind = int if name == "members" else type(default if default is not None else 0.0)
            try:
                values[name] = kind(text)
            except ValueError:
                raise SystemExit(f"--set {pair}: {name} takes a {kind.__name__}, e.g. {name}={default}") from None
    return TrainSettings(**values)
