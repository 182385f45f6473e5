"""The ``hmi train``, ``hmi evaluate`` and ``hmi recognize`` jobs of the command line.

``hmi train`` runs the training package in a child Python (training imports hmi, never
the other way round, and the runtime never imports torch)."""

from __future__ import annotations

import json
import subprocess
import sys

from hmi.errors import HmiError


def add_parsers(sub) -> None:
    p = sub.add_parser("train", help="train a gesture model from a dataset (needs the training extra)",
                       description="Trains a small temporal CNN on a dataset folder "
                       "(docs/recognition.md) and writes MODEL.onnx with a model card. Needs "
                       "PyTorch: pip install 'wisp-hmi[training]'.", add_help=False)
    p.add_argument("rest", nargs="*")
    p = sub.add_parser("evaluate", help="measure a model on a dataset (JSON and plots)",
                       description="Prints JSON: accuracy on takes, and on streams event "
                       "precision, recall, F1, false triggers per hour and latency.")
    p.add_argument("--model", required=True, metavar="MODEL.onnx")
    p.add_argument("--data", required=True, metavar="DATASET")
    p.add_argument("--plots", default=None, metavar="FOLDER",
                   help="write the confusion matrix and per-class precision/recall here")
    p.add_argument("--cross-validate", action="store_true",
                   help="also leave-one-take-out cross-validation (retrains; needs PyTorch)")
    p = sub.add_parser("recognize", help="find gestures in a recording",
                       description="Runs the live recogniser over a CSV stream and writes "
                       "t_s,label,confidence, one row per detected gesture.")
    p.add_argument("--model", required=True, metavar="MODEL.onnx")
    p.add_argument("--input", required=True, metavar="STREAM.csv")
    p.add_argument("--out", required=True, metavar="EVENTS.csv")


def run_train(argv: list[str]) -> int:
    try:
        import torch  # noqa: F401  (only to give a clear message when it is missing)
    except ImportError:
        print("hmi train: PyTorch is not installed: pip install 'wisp-hmi[training]' (CPU: "
              "torch==2.13.0)", file=sys.stderr)
        return 2
    return subprocess.call([sys.executable, "-m", "training.train", *argv])


def _cross_validate(data: str) -> dict:
    proc = subprocess.run([sys.executable, "-m", "training.crossval", "--data", data],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        message = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else "failed"
        if "No module named 'torch'" in proc.stderr:
            message = "cross-validation retrains: install PyTorch (pip install 'wisp-hmi[training]')"
        raise HmiError(message.removeprefix("hmi evaluate: "))
    return json.loads(proc.stdout)


def dispatch(args, console) -> list[str]:
    from hmi.recognition.onnx_model import GestureModel

    model = GestureModel(args.model)
    if args.job == "evaluate":
        from hmi.recognition.dataset import load_dataset
        from hmi.recognition.evaluation import (
            evaluate_streams,
            evaluate_takes,
            plot_confusion,
            plot_per_class,
        )

        data = load_dataset(args.data, min_takes=1)
        result = {**evaluate_takes(model, data), **evaluate_streams(model, data)}
        if not result:
            raise HmiError(f"{args.data} has nothing to evaluate on")
        if args.plots and "confusion" in result:
            result["plots"] = [plot_confusion(result, args.plots), plot_per_class(result, args.plots)]
        if args.cross_validate:
            result["cross_validation"] = _cross_validate(args.data)
        return [json.dumps(result, indent=2)]
    from hmi.io.atomic_file import atomic_write
    from hmi.recognition.dataset import read_csv_recording
    from hmi.recognition.recognizer import recognize_recording

    rec = read_csv_recording(args.input)
    events, _ = recognize_recording(model, rec.t_s, rec.x, list(rec.channels), args.input)
    atomic_write(args.out, ["t_s,label,confidence\n",
                            *(f"{e.t_s:.3f},{e.label},{e.confidence:.3f}\n" for e in events)])
    return [f"{len(events)} gestures found; wrote {args.out}"]
