"""Apply with a safety net: a changed profile runs on trial and goes back to the version before
it when the trial's countdown ends, unless the caregiver (or the user) keeps it first -
FLipMouse's slot test mode, for every change the workbench makes. A running ``hmi run`` (or the
workbench's own run) reloads the file each time, so the trial is live at once and the revert
too.

A revert writes the version the trial started from through the store (checked, kept in the
history); when the file was changed by something else meanwhile, nothing is overwritten and the
trial ends saying so.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from hmi.app.profile_store import ProfileStore
from hmi.errors import HmiError


class ProfileTrial:
    """At most one trial at a time for a store. ``timer(seconds, callback)`` makes the countdown
    (a started :class:`threading.Timer` by default; tests may pass their own)."""

    def __init__(self, store: ProfileStore, clock: Callable[[], float] = time.monotonic,
                 timer: Callable | None = None):
        self.store = store
        self._clock = clock
        self._timer = timer or _start_timer
        self._lock = threading.RLock()
        self._trial: dict | None = None
        self._handle = None
        self.last: str | None = None
        """How the last trial ended, for the page."""

    def start(self, name: str, *, version: str, changes: list | None = None, text: str | None = None,
              trial_s: float) -> dict:
        """Save the change and start the countdown; refused while another trial runs."""
        if not 1.0 <= trial_s <= 600.0:
            raise HmiError(f"a trial of {trial_s:g} s: choose between 1 and 600 s")
        with self._lock:
            if self._trial is not None:
                raise HmiError(f"a trial of {self._trial['name']} runs: keep it or revert it first")
            before = self.store.load(name)
            saved = self.store.save(name, version=version, changes=changes, text=text,
                                    why=f"on trial ({trial_s:g} s)")
            self._trial = {"name": name, "before_text": before["text"], "version": saved["version"],
                           "ends_s": self._clock() + trial_s, "trial_s": trial_s}
            self._handle = self._timer(trial_s, self._expire)
            self.last = None
            return saved

    def status(self) -> dict | None:
        with self._lock:
            if self._trial is None:
                return None
            return {"name": self._trial["name"], "trial_s": self._trial["trial_s"],
                    "remaining_s": round(max(0.0, self._trial["ends_s"] - self._clock()), 1)}

    def keep(self) -> dict:
        """The change on trial stays."""
        with self._lock:
            trial = self._end()
            self.last = f"kept the change to {trial['name']}"
            return self.store.read(trial["name"])

    def revert(self, why: str = "reverted") -> dict:
        """Back to the version before the trial (now, not at the countdown's end)."""
        with self._lock:
            trial = self._end()
            name = trial["name"]
            try:
                out = self.store.save(name, version=trial["version"], text=trial["before_text"],
                                      why=f"{why}: back to the version before the trial")
            except HmiError as exc:
                self.last = f"the trial of {name} ended but was not reverted: {exc}"
                raise
            self.last = f"{why}: {name} is back to the version before the trial"
            return out

    def _end(self) -> dict:
        if self._trial is None:
            raise HmiError("no change is on trial")
        trial, self._trial = self._trial, None
        if self._handle is not None:
            self._handle.cancel()
            self._handle = None
        return trial

    def _expire(self) -> None:
        with self._lock:
            if self._trial is None:
                return
            try:
                self.revert("the trial's time ran out")
            except HmiError:
                pass  # said in self.last; the file stays what someone else made it

    def close(self) -> None:
        """The workbench is closing: a change still on trial is reverted (never left in force
        unconfirmed)."""
        with self._lock:
            if self._trial is not None:
                try:
                    self.revert("the workbench closed during the trial")
                except HmiError:
                    pass


def _start_timer(seconds: float, callback: Callable[[], None]):
    timer = threading.Timer(seconds, callback)
    timer.daemon = True
    timer.start()
    return timer
