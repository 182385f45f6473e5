"""A user's profiles as the workbench edits them: read with a version, changed through the same
checks as ``hmi profile set`` and ``hmi run`` (the schema, :func:`check_profile`) plus the screen
reach (:mod:`hmi.app.reach`), written atomically, every saved version kept with why it was
saved (history, diff, rollback), and exported or imported as one bundle.

A write names the version it was made on; when the file has changed since (another tab, the
terminal, a trial's revert) it is refused with :class:`ConflictError`, never merged or lost.
"""

from __future__ import annotations

import hashlib
import json
import re
import threading
import time
import tomllib
from pathlib import Path

from hmi import bundled
from hmi.app.data_home import user_paths
from hmi.errors import HmiError
from hmi.files import atomic_write, replace_keeping_previous

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
BUNDLE_FORMAT = "wisp-hmi profile bundle"
BUNDLE_VERSION = 1


class ConflictError(HmiError):
    """The profile changed since the version a write was made on."""


def version_of(text: str) -> str:
    """A profile text's version: the first 16 hex digits of its SHA-256."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


class ProfileStore:
    """One user's profiles folder, with history. Safe across the web server's threads."""

    def __init__(self, user: str, screen_px: tuple[int, int] = (1920, 1080),
                 clock=time.time):
        self.user = user
        self.screen_px = screen_px
        self._clock = clock
        self._lock = threading.RLock()

    # where things are ------------------------------------------------------------------------
    @property
    def folder(self) -> Path:
        return user_paths(self.user).ensure("profiles")

    def _history_folder(self, name: str) -> Path:
        return self.folder / ".history" / name

    @staticmethod
    def check_name(name: str) -> str:
        if not _NAME.match(name or "") or name.endswith(".toml"):
            raise HmiError(f"profile name {name!r}: use letters, digits, '.', '_' or '-' (no .toml, "
                           "at most 64)")
        return name

    def path(self, name: str) -> Path:
        return self.folder / f"{self.check_name(name)}.toml"

    # reading ---------------------------------------------------------------------------------
    def names(self) -> list[dict]:
        """The user's profiles (editable) and the examples that ship with wisp-hmi (copy one to
        edit it)."""
        own = [{"name": p.stem, "editable": True} for p in sorted(self.folder.glob("*.toml"))]
        return own + [{"name": n, "editable": False} for n in bundled.example_profiles()]

    def load(self, name: str) -> dict:
        """A profile's file as it is: path, whether it can be edited, text and version."""
        path = self.path(name)
        editable = path.is_file()
        if not editable:
            path = bundled.profiles_folder() / f"{name}.toml"
            if not path.is_file():
                raise HmiError(f"no profile {name!r} among {self.user}'s profiles or the examples: "
                               "copy an example first")
        text = path.read_text(encoding="utf-8")
        return {"name": name, "path": str(path), "editable": editable, "text": text,
                "version": version_of(text)}

    def read(self, name: str) -> dict:
        """A profile: its text, version, the settings in force (defaults filled in), whether it
        can be edited, and the checks' notes. A profile that fails a check beyond the schema (a
        range of motion measured since made the screen unreachable, a gesture the model no longer
        knows) is still read, with ``problem`` saying what to change: it must stay mendable."""
        from hmi.profiles.schema import validate

        out = self.load(name)
        try:
            profile, notes = self.check(out["text"], out["path"])
            problem = None
        except HmiError as exc:
            profile, notes, problem = validate(tomllib.loads(out["text"]), out["text"], out["path"]), [], str(exc)
        return {**out, "profile": profile, "notes": notes, "problem": problem}

    def check(self, text: str, where: str) -> tuple[dict, list[str]]:
        """Every check ``hmi run`` makes, and the screen reach: (profile, notes), or a one-line
        :class:`HmiError` saying what to change."""
        from hmi.app.profile_check import check_profile
        from hmi.app.reach import reach_problems
        from hmi.app.sensor_setup import latest_rom
        from hmi.profiles.schema import ProfileError, validate

        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ProfileError(f"{where}: not valid TOML ({exc}): fix that line") from None
        profile = validate(data, text, where)
        notes = check_profile(profile, user=self.user).notes
        pointer = profile["pointer"]
        rom = None
        if pointer["mode"] != "off":
            sites = {s["id"]: s["site"] for s in profile["sensors"]}
            rom, _ = latest_rom(self.user, sites[pointer["sensor"]], profile["sensitivity"]["rom_file"])
        problems, note = reach_problems(profile, rom, self.screen_px)
        if problems:
            raise HmiError(f"refused, the user could not reach the whole screen: {problems[0]}")
        return profile, [*notes, note]

    # writing ---------------------------------------------------------------------------------
    def save(self, name: str, *, version: str, changes: list | None = None, text: str | None = None,
             why: str = "saved") -> dict:
        """Write ``text`` (or the current text with ``changes``: [(dotted field, value)]) if the
        file is still at ``version``; checked first, the old version kept in the history."""
        from hmi.profiles.editing import changed_text

        with self._lock:
            current = self.load(name)
            if not current["editable"]:
                raise HmiError(f"{name} is an example that ships with wisp-hmi: copy it to edit it")
            if current["version"] != version:
                raise ConflictError(f"{name} changed since you opened it (another tab, the terminal "
                                    "or a trial's revert): reload it, then make your change again")
            new = text if text is not None else changed_text(current["text"], current["path"], changes or [])
            self.check(new, current["path"])
            self._remember(name, current["text"], "before the workbench's first change", first=True)
            replace_keeping_previous(current["path"], [new])
            self._remember(name, new, why)
            return self.read(name)

    def preview(self, name: str, changes: list) -> dict:
        """What a change would give, checked as a save checks it, written nowhere: ``ok`` with
        the notes, or not ``ok`` with the one-line refusal a save would give."""
        from hmi.profiles.editing import changed_text

        current = self.load(name)
        try:
            _, notes = self.check(changed_text(current["text"], current["path"], changes), current["path"])
        except HmiError as exc:
            return {"ok": False, "refusal": str(exc), "notes": []}
        return {"ok": True, "refusal": None, "notes": notes}

    def create(self, name: str, text: str, why: str) -> dict:
        """A new profile of the user's; refused when the name is taken."""
        with self._lock:
            path = self.path(name)
            if path.exists():
                raise HmiError(f"the user has a profile {name!r} already: choose another name")
            self.check(text, str(path))
            atomic_write(str(path), [text])
            self._remember(name, text, why)
            return self.read(name)

    def copy_example(self, example: str, name: str) -> dict:
        source = bundled.profiles_folder() / f"{self.check_name(example)}.toml"
        if not source.is_file():
            raise HmiError(f"no example {example!r}: choose one of {', '.join(bundled.example_profiles())}")
        return self.create(name, source.read_text(encoding="utf-8"), f"copied from the example {example}")

    # history ---------------------------------------------------------------------------------
    def _index(self, name: str) -> list[dict]:
        index = self._history_folder(name) / "index.json"
        if not index.is_file():
            return []
        try:
            return json.loads(index.read_text(encoding="utf-8"))
        except ValueError:
            raise HmiError(f"the history of {name} ({index}) is damaged: move the folder aside to "
                           "start a new history") from None

    def _remember(self, name: str, text: str, why: str, first: bool = False) -> None:
        entries = self._index(name)
        if first and entries:
            return
        version = version_of(text)
        if entries and entries[-1]["version"] == version:
            return
        folder = self._history_folder(name)
        folder.mkdir(parents=True, exist_ok=True)
        number = (entries[-1]["id"] + 1) if entries else 1
        atomic_write(str(folder / f"{number:04d}.toml"), [text])
        entries.append({"id": number, "saved_s": round(self._clock(), 3), "version": version, "why": why})
        atomic_write(str(folder / "index.json"), [json.dumps(entries, indent=1)])

    def history(self, name: str) -> list[dict]:
        """Every saved version, newest first."""
        self.check_name(name)
        return list(reversed(self._index(name)))

    def version_text(self, name: str, number: int) -> str:
        entry = next((e for e in self._index(name) if e["id"] == number), None)
        if entry is None:
            raise HmiError(f"{name} has no saved version {number}: the history lists the ones it has")
        return (self._history_folder(name) / f"{number:04d}.toml").read_text(encoding="utf-8")

    def diff(self, name: str, number: int) -> list[str]:
        """What changes from saved version ``number`` to the profile as it is now."""
        from hmi.profiles.editing import diff_profiles
        from hmi.profiles.schema import validate

        text = self.version_text(name, number)
        return diff_profiles(validate(tomllib.loads(text), text, f"{name} version {number}"),
                             self.read(name)["profile"])

    def rollback(self, name: str, number: int, version: str) -> dict:
        return self.save(name, version=version, text=self.version_text(name, number),
                         why=f"rolled back to version {number}")

    # bundles ---------------------------------------------------------------------------------
    def export(self, name: str) -> dict:
        """One JSON object a caregiver can keep or move to another computer: the profile's text
        and its history."""
        current = self.load(name)
        history = [{**e, "text": self.version_text(name, e["id"])} for e in self._index(name)] \
            if current["editable"] else []
        return {"format": BUNDLE_FORMAT, "format_version": BUNDLE_VERSION, "name": name,
                "text": current["text"], "history": history}

    def import_bundle(self, bundle: dict, name: str | None = None) -> dict:
        """A bundle as a new profile of the user's (its text is checked like any change)."""
        if not isinstance(bundle, dict) or bundle.get("format") != BUNDLE_FORMAT:
            raise HmiError("that file is not a wisp-hmi profile bundle: export one from the profile page")
        if bundle.get("format_version") != BUNDLE_VERSION or not isinstance(bundle.get("text"), str):
            raise HmiError(f"a profile bundle of version {bundle.get('format_version')!r}; this wisp-hmi "
                           f"reads version {BUNDLE_VERSION}: upgrade wisp-hmi")
        return self.create(name or str(bundle.get("name", "")), bundle["text"], "imported from a bundle")
