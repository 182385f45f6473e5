"""The workbench's gait page for one user: a walk analysed as ``hmi gait --user`` does (the same
:func:`~hmi.app.gait.run_gait`; a recording in the user's folder, or a simulated walk), stored
with the user's data, and the sessions over days (``hmi gait-history``) for the page to plot:
cadence and stride time with its spread."""

from __future__ import annotations

import time
from pathlib import Path

from hmi.app.background import JobRunner
from hmi.app.data_home import user_paths
from hmi.errors import HmiError

SITES = ("foot", "shank")


class GaitSessions:
    """Analyse and list one user's walks, as jobs of ``jobs``."""

    def __init__(self, user: str, jobs: JobRunner):
        self.user = user
        self.jobs = jobs

    def start(self, *, site: str, simulate: bool, recording: str | None = None, cal: str | None = None,
              sensor: int | None = None, seed: int = 1) -> dict:
        if site not in SITES:
            raise HmiError(f"site {site!r}: the gait events come from a {' or a '.join(SITES)} sensor")
        paths = None
        if not simulate:
            from hmi.app.profile_check import inside_user_folder

            if not recording or not cal:
                raise HmiError("give the walk's recording and its calibration (both in the user's folder), "
                               "or simulate a walk")
            paths = (str(inside_user_folder(self.user, recording, "recording")),
                     str(inside_user_folder(self.user, cal, "calibration")))
        return self.jobs.start("gait", self._run, site, paths, sensor, seed)

    def _run(self, site: str, paths, sensor, seed: int) -> list[str]:
        from hmi.app.gait import run_gait, simulated_walk

        out = str(user_paths(self.user).ensure("gait") / time.strftime(f"strides-{site}-%Y%m%d-%H%M%S.csv"))
        if paths is None:
            block, _ = simulated_walk(seed, site)
            t_s, gyro, source = block.t_s, block.gyro_dps, f"simulated walk, seed {seed}"
        else:
            from hmi.fusion.fuse_job import load_calibrated

            t_s, _acc, gyro, _mag, _ = load_calibrated(paths[0], paths[1], sensor)
            source = paths[0]
        lines, _ = run_gait(t_s=t_s, gyro_dps=gyro, site=site, out=out, plot_path=None, user=self.user,
                            right_axis=None, source=source)
        self.jobs.lines.extend(lines)
        return lines

    def sessions(self) -> list[dict]:
        """The stored sessions, oldest first, with their summaries (``hmi gait-history``)."""
        from hmi.gait.report import load_sessions

        folder = user_paths(self.user).folder
        return [{**s, "path": str(Path(s["path"]).relative_to(folder))}
                for s in load_sessions(folder / "gait")]
