"""The workbench's gesture jobs for one user: a guided recording session (the same
:func:`~hmi.app.guided.run_record_gestures` as ``hmi record-gestures``), the takes it left
(listed with a trace and the checks' warnings; delete or relabel), training in a child process
(``hmi train``: the runtime never imports torch; its progress lines shown, cancel-able) and the
evaluation of the model it made (``hmi evaluate``'s figures).

Jobs run one at a time (:class:`~hmi.app.background.JobRunner`). The dataset is the user's
``recordings/gestures`` folder, the models go to the user's ``models`` folder under new names.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import threading
import time

import numpy as np
from rich.console import Console

from hmi.app.background import JobRunner, LinesFile
from hmi.app.data_home import user_paths
from hmi.errors import HmiError

_LABEL = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,31}$")
_TRACE_POINTS = 120


class GestureJobs:
    """Record, list, train and evaluate for one user, as jobs of ``jobs`` (the workbench's one
    background job at a time)."""

    def __init__(self, user: str, jobs: JobRunner):
        self.user = user
        self.jobs = jobs

    @property
    def dataset(self) -> str:
        return str(user_paths(self.user).ensure("recordings") / "gestures")

    # recording -------------------------------------------------------------------------------
    def record(self, gestures: list[str], takes: int, *, simulate: bool, source: str | None,
               cal: str | None, sensor: int, seed: int = 1, fast: bool = False,
               background: bool = True, redo: tuple[str, str] | None = None) -> dict:
        """A guided session (prompts as lines), its takes kept when they pass the checks; with
        ``background`` false no rest and activity recordings. ``redo`` (label, file): that take
        leaves the dataset first (into ``.deleted``), as :meth:`redo` does."""
        from hmi.recognition.recording_session import schedule

        if not gestures or "rest" in gestures or len(set(gestures)) != len(gestures):
            raise HmiError("name the gestures to record, each once (rest is recorded anyway)")
        for name in gestures:
            self._check_label(name)
        if not 1 <= takes <= 20:
            raise HmiError(f"{takes} takes: record between 1 and 20 of each gesture")
        if simulate:
            from hmi.simulator.gestures import GESTURES

            unknown = [g for g in gestures if g not in GESTURES]
            if unknown:
                raise HmiError(f"the simulated user cannot perform {', '.join(unknown)}: choose from "
                               f"{', '.join(GESTURES)}")
        slots = schedule(gestures, takes, background=background)
        if redo is not None:
            self._take_path(*redo)  # checked before anything starts
        return self.jobs.start("record", self._record, slots, simulate, source, cal, sensor, seed, fast, redo)

    def redo(self, label: str, file: str, **source) -> dict:
        """Record one take of ``label`` again in place of ``file`` (no rest or activity)."""
        if label == "rest":
            raise HmiError("a rest recording is not redone: delete it, and record a session again")
        return self.record([label], 1, background=False, redo=(label, file), **source)

    def _record(self, slots, simulate, source_url, cal, sensor, seed, fast, redo) -> list[str]:
        from hmi.app.guided import run_record_gestures, session_source_and_calibration

        if redo is not None:
            self.delete_take(*redo)
            self.jobs.lines.append(f"{redo[0]}/{redo[1]} moved into .deleted; recording it again")

        def simulated():
            from hmi.simulator.guided_users import simulated_recording_source

            # a take recorded again is another performance of the same simulated user
            again = len(os.listdir(os.path.join(self.dataset, ".deleted", redo[0]))) if redo else 0
            return simulated_recording_source(seed=seed, sensor=sensor, slots=slots, realtime=not fast,
                                              session=again)

        source, calibration = session_source_and_calibration(
            source_url=source_url, cal_path=cal, simulate=simulate, seed=seed, sensor=sensor,
            simulated=simulated)

        def review(label, index, faults, warnings):
            self.jobs.lines.append(f"{label} take {index + 1}: " + ("; ".join(faults + warnings) or "good")
                              + (" - dropped" if faults else ""))
            return "delete" if faults else "keep"

        os.makedirs(self.dataset, exist_ok=True)
        stop = threading.Event()
        self.jobs.on_cancel(stop.set)
        lines = run_record_gestures(source=source, sensor=sensor, calibration=calibration, slots=slots,
                                    folder=self.dataset, review=review, stop=stop,
                                    console=Console(file=LinesFile(self.jobs.lines), width=200))
        self.jobs.lines.extend(lines)
        return lines

    # the takes -------------------------------------------------------------------------------
    def _check_label(self, name: str) -> str:
        if not _LABEL.match(name or ""):
            raise HmiError(f"gesture name {name!r}: use letters, digits, '_' or '-' (at most 32)")
        return name

    def _take_path(self, label: str, file: str) -> str:
        self._check_label(label)
        if os.path.basename(file) != file or not file.endswith(".csv"):
            raise HmiError(f"{file!r} is not a take of the dataset: give its file name")
        path = os.path.join(self.dataset, label, file)
        if not os.path.isfile(path):
            raise HmiError(f"no take {label}/{file}: the take list shows the ones there are")
        return path

    def takes(self) -> list[dict]:
        """Every take of the dataset: label, file, length, a trace of its angular rate (deg/s,
        at most 120 points) and the checks' problems."""
        from hmi.recognition.dataset import read_csv_recording
        from hmi.recognition.recording_session import movement_checks

        out = []
        if not os.path.isdir(self.dataset):
            return out
        for label in sorted(os.listdir(self.dataset)):
            folder = os.path.join(self.dataset, label)
            if not os.path.isdir(folder) or label == "streams":
                continue
            for file in sorted(os.listdir(folder)):
                if not file.endswith(".csv"):
                    continue
                try:
                    rec = read_csv_recording(os.path.join(folder, file), None)
                except HmiError as exc:
                    out.append({"label": label, "file": file, "problems": [str(exc)], "trace": []})
                    continue
                gyro = [i for i, c in enumerate(rec.channels) if c.startswith("gyro_")]
                rate = np.linalg.norm(rec.x[:, gyro], axis=1) if gyro else np.zeros(len(rec.t_s))
                step = max(1, len(rate) // _TRACE_POINTS)
                problems = movement_checks(rec.t_s, rec.x[:, gyro]) if gyro and label != "rest" else []
                out.append({"label": label, "file": file, "seconds": round(float(rec.t_s[-1] - rec.t_s[0]), 2),
                            "trace": [round(float(v), 1) for v in rate[::step]], "problems": problems})
        return out

    def delete_take(self, label: str, file: str) -> None:
        """The take leaves the dataset (moved into ``.deleted``, so a mistaken click loses
        nothing)."""
        path = self._take_path(label, file)
        bin_ = os.path.join(self.dataset, ".deleted", label)
        os.makedirs(bin_, exist_ok=True)
        shutil.move(path, os.path.join(bin_, file))

    def relabel_take(self, label: str, file: str, new_label: str) -> None:
        path = self._take_path(label, file)
        folder = os.path.join(self.dataset, self._check_label(new_label))
        target = os.path.join(folder, file)
        if os.path.exists(target):
            raise HmiError(f"{new_label} has a take named {file} already: delete one of them first")
        os.makedirs(folder, exist_ok=True)
        os.replace(path, target)

    # training and evaluation -----------------------------------------------------------------
    def train(self, *, seed: int = 0, epochs: int | None = None, members: int | None = None,
              repeats: bool | None = None) -> dict:
        """``hmi train`` on the dataset in a child process; its progress lines kept. ``repeats``:
        ``--repeats`` (True), ``--no-repeats`` (False), or decided from the streams (None)."""
        import importlib.util

        if importlib.util.find_spec("torch") is None:
            raise HmiError("training needs PyTorch: pip install 'wisp-hmi[training]' (CPU: torch==2.13.0)")
        folder = user_paths(self.user).ensure("models")
        out = str(folder / time.strftime("gestures-%Y%m%d-%H%M%S.onnx"))
        argv = [sys.executable, "-P", "-m", "training.train", "--data", self.dataset, "--out", out,
                "--seed", str(seed)]
        argv += ["--epochs", str(epochs)] if epochs else []
        argv += ["--members", str(members)] if members else []
        argv += [] if repeats is None else ["--repeats" if repeats else "--no-repeats"]
        return self.jobs.start("train", self._train, argv, out)

    def _train(self, argv: list[str], out: str) -> dict:
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        child = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
        self.jobs.on_cancel(lambda: child.poll() is None and child.terminate())
        for line in child.stdout:
            self.jobs.lines.append(line.rstrip())
        code = child.wait()
        if self.jobs.cancelled:
            raise HmiError("training cancelled: no model written")
        if code != 0:
            last = next((ln for ln in reversed(self.jobs.lines) if ln.strip()), "failed")
            raise HmiError(last.removeprefix("hmi train: "))
        result = {"model": out, "model_name": os.path.relpath(out, user_paths(self.user).folder)}
        result["evaluation"] = self.evaluate(out)
        return result

    def models(self) -> list[dict]:
        """The models a profile can name: the bundled one (``default``) and the user's own,
        newest first, each with its gestures."""
        from hmi import bundled
        from hmi.recognition.onnx_model import GestureModel

        out = []
        folder = user_paths(self.user).folder
        for path in [*sorted((folder / "models").glob("*.onnx"), reverse=True), bundled.model_path()]:
            try:
                labels = [x for x in GestureModel(str(path)).labels if x != "rest"]
            except HmiError:
                continue  # a model this wisp-hmi cannot read is not offered
            name = "default" if path == bundled.model_path() else str(path.relative_to(folder))
            out.append({"path": name, "labels": labels})
        return out

    def evaluate(self, model_path: str) -> dict:
        """``hmi evaluate``'s figures for a model on the dataset (takes and streams)."""
        from hmi.recognition.dataset import load_dataset
        from hmi.recognition.evaluation import evaluate_streams, evaluate_takes
        from hmi.recognition.onnx_model import GestureModel

        model = GestureModel(model_path)
        data = load_dataset(self.dataset, min_takes=1)
        return {**evaluate_takes(model, data), **evaluate_streams(model, data)}
