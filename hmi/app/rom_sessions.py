"""The workbench's range-of-motion page for one user: the guided session of ``hmi rom`` (the
same :func:`~hmi.app.guided.run_rom`, its prompts as the job's lines) and the sessions kept in
the user's ``rom`` folder, newest first, each with its comfortable ranges and its plot - the
ranges the pointer's gains and the screen-reach check come from."""

from __future__ import annotations

import json
import threading

from rich.console import Console

from hmi.app.background import JobRunner, LinesFile
from hmi.app.data_home import user_paths
from hmi.errors import HmiError


class RomSessions:
    """Measure and list one user's range of motion, as jobs of ``jobs``."""

    def __init__(self, user: str, jobs: JobRunner):
        self.user = user
        self.jobs = jobs

    def start(self, *, sensor: int, site: str, simulate: bool, source: str | None = None,
              cal: str | None = None, seed: int = 1, fast: bool = False) -> dict:
        from hmi.fusion.body import BodySite

        BodySite.named(site)  # a one-line error naming the sites, before anything starts
        cal_path = None
        if cal:
            from hmi.app.profile_check import inside_user_folder

            cal_path = str(inside_user_folder(self.user, cal, "calibration"))
        elif not simulate:
            own = user_paths(self.user).folder / "calibrations" / f"wisp-{sensor}.json"
            cal_path = str(own) if own.is_file() else None
        return self.jobs.start("range of motion", self._run, sensor, site, simulate, source, cal_path,
                               seed, fast)

    def _run(self, sensor, site, simulate, source, cal_path, seed, fast) -> list[str]:
        from hmi.app.guided import rom_source_and_calibration, run_rom

        src, calibration = rom_source_and_calibration(
            site_name=site, sensor=sensor, seed=seed, simulate=simulate, source_url=source,
            cal_path=cal_path, realtime=not fast)
        stop = threading.Event()
        self.jobs.on_cancel(stop.set)
        lines = run_rom(source=src, sensor=sensor, site_name=site, calibration=calibration, user=self.user,
                        console=Console(file=LinesFile(self.jobs.lines), width=200), stop=stop)
        self.jobs.lines.extend(lines)
        return lines

    def sessions(self) -> list[dict]:
        """Every stored session, newest first: its file, site, date, whether complete, the
        comfortable range per axis, and its plot (paths inside the user's folder)."""
        folder = user_paths(self.user).folder
        out = []
        for path in sorted((folder / "rom").glob("rom-*.json"), reverse=True):
            try:
                data = json.loads(path.read_text(encoding="utf-8"))
                axes = [{"name": a["name"], "comfortable_min_deg": round(a["comfortable_min_deg"], 1),
                         "comfortable_max_deg": round(a["comfortable_max_deg"], 1),
                         "min_deg": round(a["min_deg"], 1), "max_deg": round(a["max_deg"], 1)}
                        for a in data["axes"]]
            except (ValueError, KeyError, TypeError) as exc:
                raise HmiError(f"cannot read the range of motion in {path} ({exc}): move it out of the "
                               "rom folder, or run the session again") from None
            png = path.with_suffix(".png")
            out.append({"file": str(path.relative_to(folder)), "site": data.get("site"),
                        "date": data.get("date"), "complete": data.get("complete", True), "axes": axes,
                        "plot": str(png.relative_to(folder)) if png.is_file() else None})
        return out
