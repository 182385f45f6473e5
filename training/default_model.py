"""The bundled model: `python -m training.default_model` writes models/default.onnx.

Simulated user (seed 1) with a head WISP: the five simulated gestures (nod, shake, tilt,
flick, circle), 8 takes each, 6 rest/activity recordings and 2 labelled 3-minute streams,
then `hmi train`'s own fit and export with seed 0. Deterministic: the same command gives
the same model.
"""

from __future__ import annotations

import os
import sys
import tempfile

from hmi.recognition.dataset import load_dataset
from hmi.recognition.features import default_spec
from training.export import export_model
from training.simulated_dataset import write_dataset
from training.train import TrainSettings, fit

OUT = os.path.join(os.path.dirname(__file__), "..", "models", "default.onnx")


def main(out: str = OUT) -> int:
    with tempfile.TemporaryDirectory() as folder:
        data_dir = os.path.join(folder, "dataset")
        write_dataset(data_dir, seed=1, takes=8, rest_takes=6, streams=2, stream_s=180.0)
        data = load_dataset(data_dir)
        spec = default_spec(data.channels)
        settings = TrainSettings(seed=0)
        model, labels, x, summary = fit(data, spec, settings)
        for line in export_model(model, labels, spec, x, summary, out, settings):
            print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
