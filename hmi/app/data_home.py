"""Where each user's data lives: calibrations, recordings, models, range of motion, profiles.

The root is the platform's user data directory (``~/.local/share/wisp-hmi`` on Linux,
``%LOCALAPPDATA%\\wisp-hmi`` on Windows, ``~/Library/Application Support/wisp-hmi`` on
macOS), or ``$WISP_HMI_HOME`` when set. Each user has a folder of their own under
``users/<name>/``.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import platformdirs

from hmi.errors import HmiError

APP_NAME = "wisp-hmi"
KINDS = ("calibrations", "recordings", "models", "rom", "gait", "profiles")
_USER_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def data_home(environ: dict | None = None) -> Path:
    """The root of every user's data: ``$WISP_HMI_HOME`` when set, else the platform's user data
    folder."""
    env = os.environ if environ is None else environ
    override = env.get("WISP_HMI_HOME")
    return Path(override) if override else Path(platformdirs.user_data_dir(APP_NAME, appauthor=False))


@dataclass(frozen=True)
class UserPaths:
    """The folders of one user; ``ensure`` creates them."""

    root: Path
    user: str

    @property
    def folder(self) -> Path:
        return self.root / "users" / self.user

    def __getattr__(self, kind: str) -> Path:
        if kind in KINDS:
            return self.folder / kind
        raise AttributeError(kind)

    def ensure(self, kind: str) -> Path:
        path = self.folder / kind
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise HmiError(f"cannot create {path} ({exc.strerror}): set WISP_HMI_HOME to a "
                           "folder you can write to") from None
        return path


def user_paths(user: str = "default", environ: dict | None = None) -> UserPaths:
    """The folders of ``user`` (a name usable as a folder name) under the data home."""
    if not _USER_NAME.match(user):
        raise HmiError(f"user name {user!r} is not usable as a folder name: use letters, "
                       "digits, '.', '_' or '-'")
    return UserPaths(data_home(environ), user)
