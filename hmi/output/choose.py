"""Which backend: ``--output NAME``, else ``$WISP_HMI_OUTPUT``, else automatic.

Automatic: on Linux uinput when /dev/uinput can be written (X11 and Wayland alike), else
X11 when a display is set; on Windows and macOS pynput. When nothing fits, the error says
how to make one work, and that ``--output dry-run`` tries a profile without any.
"""

from __future__ import annotations

import os
import sys
from typing import TextIO

from hmi.errors import OutputError
from hmi.output.backend import DEFAULT_SCREEN_PX, OutputBackend

NAMES = ("auto", "uinput", "x11", "pynput", "dry-run")
ENV = "WISP_HMI_OUTPUT"


def choose_name(requested: str | None, *, platform: str = sys.platform,
                environ=os.environ, uinput_path: str = "/dev/uinput") -> str:
    """The backend to use: the one asked for, else ``$WISP_HMI_OUTPUT``, else the platform's
    default."""
    name = requested or environ.get(ENV) or "auto"
    if name not in NAMES:
        raise OutputError(f"unknown output {name!r} (from {'--output' if requested else ENV}): "
                          f"choose one of {', '.join(NAMES)}")
    if name != "auto":
        return name
    if platform.startswith("linux"):
        if os.access(uinput_path, os.W_OK):
            return "uinput"
        if environ.get("DISPLAY"):
            return "x11"
        why = ("no permission to write /dev/uinput: add your user to the input group and log in "
               "again" if os.path.exists(uinput_path) else
               "/dev/uinput is missing (sudo modprobe uinput)")
        raise OutputError(f"no way to send input: {why}, and no X display is set; or try the "
                          "profile with --output dry-run")
    return "pynput"


def open_output(name: str, *, dry_run_stream: TextIO | None = None,
                screen_px: tuple[int, int] = DEFAULT_SCREEN_PX) -> OutputBackend:
    """Open the named backend; an error says how to make it work."""
    if name == "dry-run":
        from hmi.output.dry_run import DryRunOutput

        return DryRunOutput(dry_run_stream or sys.stdout, screen_px)
    if name == "x11":
        from hmi.output.x11 import X11Output

        return X11Output()
    if name == "uinput":
        from hmi.output.uinput import UinputOutput

        return UinputOutput(screen_px=screen_px)
    from hmi.output.pynput_out import PynputOutput

    return PynputOutput()
