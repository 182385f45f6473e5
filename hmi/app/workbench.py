"""What the workbench (``hmi ui``) works on for one user: the live runner, the profile store with
its trial, and the background jobs - gestures, calibration, range of motion, gait. The web layer
holds one :class:`Workbench` and calls these, the same functions the commands call."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from hmi import __version__
from hmi.app.background import JobRunner, LinesFile
from hmi.app.calibration_steps import CalibrationSteps
from hmi.app.data_home import user_paths
from hmi.app.gait_sessions import GaitSessions
from hmi.app.gesture_jobs import GestureJobs
from hmi.app.live_runner import LiveRunner
from hmi.app.profile_store import ProfileStore
from hmi.app.profile_trial import ProfileTrial
from hmi.app.rom_sessions import RomSessions
from hmi.errors import HmiError

DEFAULT_TRIAL_S = 30.0


@dataclass
class Workbench:
    """One user's workbench. ``trial_s``: how long a change runs on trial before it reverts."""

    user: str
    screen_px: tuple[int, int] = (1920, 1080)
    trial_s: float = DEFAULT_TRIAL_S
    runner: LiveRunner = field(init=False)
    profiles: ProfileStore = field(init=False)
    trial: ProfileTrial = field(init=False)
    jobs: JobRunner = field(init=False)
    gestures: GestureJobs = field(init=False)
    calibration: CalibrationSteps = field(init=False)
    rom: RomSessions = field(init=False)
    gait: GaitSessions = field(init=False)

    def __post_init__(self) -> None:
        self.dry_run: deque[str] = deque(maxlen=300)
        """The dry-run backend's lines (what would have fired), the newest kept for the page."""
        self.runner = LiveRunner(self.user, self._open_backend)
        self.profiles = ProfileStore(self.user, self.screen_px)
        self.trial = ProfileTrial(self.profiles)
        self.jobs = JobRunner()
        self.gestures = GestureJobs(self.user, self.jobs)
        self.calibration = CalibrationSteps(self.user, self.jobs)
        self.rom = RomSessions(self.user, self.jobs)
        self.gait = GaitSessions(self.user, self.jobs)

    def _open_backend(self, name: str):
        """The run's output: dry-run keeps its lines for the page (what would have fired)."""
        from hmi.output.choose import open_output

        if name == "dry-run":
            from hmi.output.dry_run import DryRunOutput

            self.dry_run.clear()
            return DryRunOutput(LinesFile(self.dry_run), screen_px=self.screen_px, moves=False)
        return open_output(name, screen_px=self.screen_px)

    def user_file(self, relative: str):
        """A file the page may show (a plot), inside the user's folder: its path, or a one-line
        error."""
        from hmi.app.profile_check import inside_user_folder

        path = inside_user_folder(self.user, relative, "file").resolve()
        folder = user_paths(self.user).folder.resolve()
        if folder not in path.parents or path.suffix.lower() not in (".png", ".md", ".csv", ".json") \
                or not path.is_file():
            raise HmiError(f"no file {relative} to show in the user's folder")
        return path

    def status(self) -> dict:
        live = self.runner.status()
        live["output_lines"] = list(self.dry_run)[-30:]
        return {"version": __version__, "user": self.user, "live": live,
                "trial": self.trial.status(), "trial_last": self.trial.last,
                "trial_s": self.trial_s, "jobs": self.jobs.status()}

    def close(self) -> None:
        """Everything released and nothing left on trial: the runner stops (keys released on
        its way out), a change on trial reverts, a training child is ended."""
        try:
            self.runner.stop()
        finally:
            try:
                self.trial.close()
            finally:
                self.jobs.cancel()
