"""The ``hmi train``, ``hmi evaluate`` and ``hmi recognize`` jobs of the command line.

``hmi train`` runs the training package in a child Python (training imports hmi, never
the other way round, and the runtime never imports torch)."""

from __future__ import annotations

import json
import re
import subprocess
import sys

from hmi.cli.args import add_sensor_option, take_count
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
    add_sensor_option(p)
    p.add_argument("--force", action="store_true", help="replace EVENTS.csv if it exists")


    p = sub.add_parser("record-gestures", help="a guided session recording gesture takes",
                       description="Prompts the user take by take ('get ready - nod now - "
                       "rest'), then rest and ordinary activity; checks every take (too short, "
                       "too little movement, clipped, inconsistent, too similar to another "
                       "gesture) and lets the therapist keep, delete or relabel it. Takes go "
                       "into DATASET/<gesture>/ (docs/recognition.md).")
    p.add_argument("--data", required=True, metavar="DATASET", help="dataset folder (added to)")
    p.add_argument("--gestures", required=True, help="comma-separated names, e.g. nod,shake")
    p.add_argument("--takes", type=take_count, default=5, help="takes per gesture (default 5)")
    add_sensor_option(p, required=True)
    p.add_argument("--source", metavar="URL")
    p.add_argument("--cal", metavar="CAL.json")
    p.add_argument("--auto", action="store_true",
                   help="no questions: keep the takes that pass the checks, drop the others")
    p.add_argument("--simulate", action="store_true", help="a simulated user follows the prompts")
    p.add_argument("--fast", action="store_true", help="with --simulate: not in real time")
    p.add_argument("--seed", type=int, default=1)


def record_gestures(args, console) -> list[str]:
    from hmi.app.guided import run_record_gestures, session_source_and_calibration
    from hmi.recognition.recording_session import schedule

    gestures = [g.strip() for g in args.gestures.split(",") if g.strip()]
    if not gestures or "rest" in gestures:
        raise HmiError("--gestures names the gestures to record (rest is recorded anyway)")
    for name in gestures:  # a label is a folder of the dataset: a plain name, nothing else
        if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_-]{0,31}", name):
            raise HmiError(f"gesture name {name!r}: use letters, digits, '_' or '-' (at most 32)")
    if args.simulate:
        from hmi.simulator.gestures import GESTURES

        unknown = [g for g in gestures if g not in GESTURES]
        if unknown:
            raise HmiError(f"the simulated user cannot perform {', '.join(unknown)}: choose from "
                           f"{', '.join(GESTURES)}")
    slots = schedule(gestures, args.takes)

    def simulated():
        from hmi.simulator.guided_users import simulated_recording_source

        return simulated_recording_source(seed=args.seed, sensor=args.sensor, slots=slots,
                                          realtime=not args.fast)

    source, calibration = session_source_and_calibration(
        source_url=args.source, cal_path=args.cal, simulate=args.simulate, seed=args.seed,
        sensor=args.sensor, simulated=simulated)

    def review(label, index, faults, warnings):
        head = f"{label} take {index + 1}: " + ("; ".join(faults + warnings) or "good")
        if args.auto or not sys.stdin.isatty():
            # unattended: drop what cannot be used, keep (and say) what only looks odd
            console.print(head + (" - dropped" if faults else " - kept" if warnings else ""),
                          markup=False)
            return "delete" if faults else "keep"
        answer = console.input(head + "  [Enter] keep, d delete, or a new label: ").strip()
        return "keep" if not answer else "delete" if answer == "d" else answer

    return run_record_gestures(source=source, sensor=args.sensor, calibration=calibration,
                               slots=slots, folder=args.data, review=review, console=console)


def run_train(argv: list[str]) -> int:
    import importlib.util

    # looked up, not imported: the runtime never imports torch
    if importlib.util.find_spec("torch") is None:
        print("hmi train: PyTorch is not installed: pip install 'wisp-hmi[training]' (CPU: "
              "torch==2.13.0)", file=sys.stderr)
        return 2
    return subprocess.call([sys.executable, "-P", "-m", "training.train", *argv])


def _cross_validate(data: str) -> dict:
    proc = subprocess.run([sys.executable, "-P", "-m", "training.crossval", "--data", data],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        message = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else "failed"
        if "No module named 'torch'" in proc.stderr:
            message = "cross-validation retrains: install PyTorch (pip install 'wisp-hmi[training]')"
        raise HmiError(message.removeprefix("hmi evaluate: "))
    return json.loads(proc.stdout)


def evaluate(args, _console) -> list[str]:
    from hmi.recognition.onnx_model import GestureModel

    model = GestureModel(args.model)
    from hmi.recognition.dataset import load_dataset
    from hmi.recognition.evaluation import (
        evaluate_streams,
        evaluate_takes,
        plot_confusion,
        plot_cross_validation,
        plot_per_class,
        plot_streams,
        plot_timeline,
    )

    data = load_dataset(args.data, min_takes=1)
    result = {**evaluate_takes(model, data), **evaluate_streams(model, data)}
    if not result:
        raise HmiError(f"{args.data} has nothing to evaluate on")
    plots = []
    if args.plots and "confusion" in result:
        plots += [plot_confusion(result, args.plots), plot_per_class(result, args.plots)]
    if args.plots and "event_f1" in result:
        plots += [plot_streams(result, args.plots), plot_timeline(result, args.plots)]
    if args.cross_validate:
        result["cross_validation"] = _cross_validate(args.data)
        if args.plots:
            plots.append(plot_cross_validation(result["cross_validation"], args.plots))
    if plots:
        result["plots"] = plots
    return [json.dumps(result, indent=2)]


def recognize(args, _console) -> list[str]:
    from hmi.files import atomic_write, check_output
    from hmi.recognition.dataset import read_csv_recording
    from hmi.recognition.onnx_model import GestureModel
    from hmi.recognition.recognizer import recognize_recording

    check_output(args.out, force=args.force, inputs=[args.input, args.model])
    model = GestureModel(args.model)
    rec = read_csv_recording(args.input, args.sensor)
    events, _ = recognize_recording(model, rec.t_s, rec.x, list(rec.channels), args.input)
    atomic_write(args.out, ["t_s,label,confidence\n",
                            *(f"{e.t_s:.3f},{e.label},{e.confidence:.3f}\n" for e in events)])
    return [f"{len(events)} gestures found; wrote {args.out}"]


JOBS = {"evaluate": evaluate, "recognize": recognize, "record-gestures": record_gestures}
