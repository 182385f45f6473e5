"""The bundled model: `python -m training.default_model` writes models/default.onnx.

Simulated user (seed 1) with a head WISP: the five simulated gestures (nod, shake, tilt,
flick, circle), 8 takes each, 6 rest/activity recordings and 2 labelled 3-minute streams,
then `hmi train`'s own fit and export with seed 0. Deterministic: the same command gives
the same model (the shipped one was remade on 2026-12-15 with today's recipe; its simulated
figures are in docs/recognition.md).
:func:`train_simulated_user` is today's recipe for any simulated user (benchmarks/bench_streams.py
trains several).
"""

from __future__ import annotations

import os
import sys
import tempfile

from hmi import bundled
from hmi.recognition.dataset import load_dataset
from hmi.recognition.features import default_spec
from training.export import export_model
from training.simulated_dataset import write_dataset
from training.train import TrainSettings, train_model

OUT = str(bundled.model_path())


def train_simulated_user(user_seed: int, out: str) -> list[str]:
    """Record the user's training session in the simulator, train, export to ``out``."""
    with tempfile.TemporaryDirectory() as folder:
        data_dir = os.path.join(folder, "dataset")
        write_dataset(data_dir, seed=user_seed, takes=8, rest_takes=6, streams=2, stream_s=180.0)
        data = load_dataset(data_dir)
        spec = default_spec(data.channels, data.recordings)
        settings = TrainSettings(seed=0)
        model, labels, spec, x, summary = train_model(data, spec, settings)
        return export_model(model, labels, spec, x, summary, out, settings)


def main(out: str = OUT) -> int:
    for line in train_simulated_user(1, out):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
