"""The workbench's calibration page for one user: the paper's procedures, step by step, into the
sensor's calibration file in the user's folder (``calibrations/wisp-ID.json``, the file the
profiles name) through the same functions as ``hmi calibrate`` (:mod:`hmi.calibration.jobs`),
and the report of ``hmi calibrate report``.

Each step takes a recording the therapist made (a CSV in the user's folder) or, with
``simulate``, the simulated rig's run of that WISP (``hmi rig``: the fixture's 18 poses, six
pendulum runs, a hand rotation), written beside the user's recordings first. The page shows
each section's fit against its quality limit, what it covered, and the report's plots.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from hmi.app.background import JobRunner
from hmi.app.data_home import user_paths
from hmi.errors import HmiError

STEPS = ("accel", "gyro", "mag", "report")
SECTIONS = {"accel": "accelerometer", "gyro": "gyroscope", "mag": "magnetometer"}
PENDULUM_ORIENTATIONS = (0, 2, 4, 6, 9, 14)
"""Six of the pendulum gimbal's 18 orientations: every axis of the WISP swung, both ways."""


class CalibrationSteps:
    """Calibrate one user's sensors, a step at a time, as jobs of ``jobs``."""

    def __init__(self, user: str, jobs: JobRunner):
        self.user = user
        self.jobs = jobs

    def cal_path(self, sensor: int) -> Path:
        if not 0 <= sensor <= 254:
            raise HmiError(f"sensor {sensor}: a sensor id is 0 to 254")
        return user_paths(self.user).ensure("calibrations") / f"wisp-{sensor}.json"

    def report_folder(self, sensor: int) -> Path:
        return user_paths(self.user).ensure("calibrations") / f"report-wisp-{sensor}"

    def _inside(self, relative: str, what: str) -> str:
        """A recording the page names, inside the user's folder."""
        from hmi.app.profile_check import inside_user_folder

        path = inside_user_folder(self.user, relative, what)
        if not path.is_file():
            raise HmiError(f"no recording {relative} in the user's folder ({user_paths(self.user).folder}): "
                           "record it there first, or simulate the rig")
        return str(path)

    # what the page shows ---------------------------------------------------------------------
    def state(self, sensor: int) -> dict:
        """Each section: present or not, the model, the fit's residual against its limit, what it
        covered; and the report's plots (paths inside the user's folder)."""
        from hmi.calibration import calibration_file as cf
        from hmi.calibration.quality import LIMITS, noise_factor

        path = self.cal_path(sensor)
        folder = user_paths(self.user).folder
        out: dict = {"sensor": sensor, "file": str(path.relative_to(folder)), "exists": path.is_file(),
                     "sections": {}, "plots": []}
        if path.is_file():
            cal = cf.load(str(path))
            for step, name in SECTIONS.items():
                section = cal.get(name)
                if section is None:
                    out["sections"][step] = {"present": False}
                    continue
                limit = LIMITS[name]
                allowed = limit.residual_limit * noise_factor(name, cal.noise)
                provenance = section.provenance or {}
                out["sections"][step] = {
                    "present": True, "model": section.model, "residual_rms": section.residual_rms,
                    "limit": allowed, "unit": limit.unit, "within_limit": section.residual_rms <= allowed,
                    "basis": limit.basis, "procedure": provenance.get("procedure"),
                    "sources": [os.path.basename(s) for s in provenance.get("sources", [])],
                    "coverage": provenance.get("coverage") or provenance.get("coverage_deg")}
        report = self.report_folder(sensor)
        if report.is_dir():
            out["plots"] = sorted(str(p.relative_to(folder)) for p in report.glob("*.png"))
        return out

    # the steps -------------------------------------------------------------------------------
    def start(self, step: str, sensor: int, *, simulate: bool = False, recording: str | None = None,
              runs: list | None = None, source: str | None = None, seconds: float = 90.0,
              seed: int = 1) -> dict:
        """Run a step as the background job; arguments are checked before it starts. The
        magnetometer can also be rotated live (``source``: the rotation is read for ``seconds``
        with its coverage shown as it goes, as ``hmi calibrate mag --source`` does)."""
        if step not in STEPS:
            raise HmiError(f"no calibration step {step!r}: choose {', '.join(STEPS)}")
        path = self.cal_path(sensor)
        if step in ("gyro", "report") and not path.is_file():
            raise HmiError(f"sensor {sensor} has no calibration yet: calibrate the accelerometer first")
        recorded = None  # what the step reads, made in the job: a recording, or pendulum runs
        if simulate and step != "report":
            rig = {"accel": "fixture", "gyro": "pendulum", "mag": "hand"}[step]
            recorded = lambda: self._simulated(rig, sensor, seed)
        elif step == "mag" and source:
            if not 5.0 <= seconds <= 600.0:
                raise HmiError(f"a rotation of {seconds:g} s: choose between 5 and 600 s")
            recorded = lambda: self._rotate_live(sensor, source, float(seconds))
        elif step == "gyro":
            if not runs:
                raise HmiError("give the pendulum runs (recording and encoder file), or simulate the rig")
            given = [(self._inside(r, "run"), self._inside(e, "encoder")) for r, e in runs]
            recorded = lambda: given
        elif step != "report":
            if not recording:
                raise HmiError("give the recording (a CSV in the user's folder), or simulate the rig")
            given = self._inside(recording, "recording")
            recorded = lambda: given
        return self.jobs.start(f"calibrate {step}", self._run, step, sensor, recorded)

    def _recordings(self) -> Path:
        """Where the page's calibration recordings go: the user's ``recordings/calibration``."""
        folder = user_paths(self.user).ensure("recordings") / "calibration"
        folder.mkdir(exist_ok=True)
        return folder

    def _simulated(self, rig: str, sensor: int, seed: int):
        """The simulated rig's run of that WISP: a recording, or the pendulum's six runs."""
        from hmi.simulator.rig_files import write_rig

        prefixes = []
        for k in PENDULUM_ORIENTATIONS if rig == "pendulum" else (0,):
            prefixes.append(str(self._recordings() / f"{time.strftime('%Y%m%d-%H%M%S')}-{rig}{k:02d}-wisp{sensor}"))
            self.jobs.lines.extend(write_rig(rig, seed=seed, sensor=sensor, out=prefixes[-1], orientation=k))
        if rig == "pendulum":
            return [(p + ".csv", p + ".enc.csv") for p in prefixes]
        return prefixes[0] + ".csv"

    def _run(self, step: str, sensor: int, recorded) -> dict:
        from hmi.calibration import jobs
        from hmi.fusion.noise_job import chain_dict

        path = str(self.cal_path(sensor))
        base = path if os.path.isfile(path) else None
        storing = jobs.Storing(force=False, keep_worse=True, accept_poor_fit=False)
        if step == "accel":
            rec = recorded()
            lines = jobs.calibrate_accel(rec, path, sensor=sensor, model="9", gravity_mps2=9.81,
                                         storing=storing, base=base, settings_for=chain_dict)
            self._remember(sensor, accel=rec)
        elif step == "gyro":
            runs = recorded()
            lines = jobs.calibrate_gyro(path, runs, path, sensor=sensor, storing=storing)
            self._remember(sensor, runs=runs)
        elif step == "mag":
            rec = recorded()
            lines = jobs.calibrate_mag(rec, base, path, sensor=sensor, method="ellipsoid",
                                       align_path=self._used(sensor).get("accel"), storing=storing)
            self._remember(sensor, mag=rec)
        else:
            from hmi.calibration.report import write_report

            used = self._used(sensor)
            if not used:
                raise HmiError("the report measures the recordings the steps used: run a step on this "
                               "page first")
            lines = write_report(cal_path=path, out=str(self.report_folder(sensor)), sensor=sensor,
                                 accel_path=used.get("accel"), runs=[tuple(r) for r in used.get("runs", [])],
                                 mag_path=used.get("mag"))
        self.jobs.lines.extend(lines)
        return self.state(sensor)

    def _rotate_live(self, sensor: int, url: str, seconds: float) -> str:
        """The run-time rotation read live into a recording beside the user's others."""
        import threading

        from rich.console import Console

        from hmi.app.background import LinesFile
        from hmi.app.guided import run_calibrate_mag_live

        csv_out = str(self._recordings() / f"{time.strftime('%Y%m%d-%H%M%S')}-mag-rotation-wisp{sensor}.csv")
        stop = threading.Event()
        self.jobs.on_cancel(stop.set)
        return run_calibrate_mag_live(url=url, sensor=sensor, seconds=seconds, csv_out=csv_out,
                                      console=Console(file=LinesFile(self.jobs.lines), width=200), stop=stop)

    # which recordings each step used, for the report -----------------------------------------
    def _used_path(self, sensor: int) -> Path:
        return user_paths(self.user).ensure("calibrations") / f".wisp-{sensor}.recordings.json"

    def _used(self, sensor: int) -> dict:
        path = self._used_path(sensor)
        if not path.is_file():
            return {}
        try:
            return json.loads(path.read_text(encoding="utf-8"))
        except ValueError:
            return {}

    def _remember(self, sensor: int, **used) -> None:
        from hmi.files import atomic_write

        atomic_write(str(self._used_path(sensor)), [json.dumps({**self._used(sensor), **used}, indent=1)])
