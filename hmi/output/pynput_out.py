"""Windows and macOS output through pynput.

Not on Linux: under X11 pynput types letters with XSendEvent (synthetic events, which many
applications ignore; tests/test_output_x11.py shows it), so Linux uses uinput or XTEST.
"""

from __future__ import annotations

import sys

from hmi.errors import OutputError
from hmi.output.backend import Pressed

_PYNPUT_KEYS = {
    "enter": "enter", "space": "space", "tab": "tab", "escape": "esc", "backspace": "backspace",
    "delete": "delete", "insert": "insert", "home": "home", "end": "end",
    "page_up": "page_up", "page_down": "page_down", "up": "up", "down": "down", "left": "left",
    "right": "right", "ctrl": "ctrl", "alt": "alt", "shift": "shift", "super": "cmd",
    "caps_lock": "caps_lock", "menu": "menu", "print": "print_screen",
    "volume_up": "media_volume_up", "volume_down": "media_volume_down",
    "mute": "media_volume_mute", **{f"f{i}": f"f{i}" for i in range(1, 13)},
}
_CHARS = {"minus": "-", "equal": "=", "comma": ",", "period": ".", "slash": "/",
          "semicolon": ";", "apostrophe": "'", "grave": "`", "left_bracket": "[",
          "right_bracket": "]", "backslash": "\\"}


class PynputOutput:
    """Output through pynput (Windows, macOS)."""

    name = "pynput"

    def __init__(self, allow_linux: bool = False):
        if sys.platform.startswith("linux") and not allow_linux:
            raise OutputError("on Linux choose --output uinput or x11: pynput sends letters as "
                              "synthetic X events, which many applications ignore")
        try:
            from pynput import keyboard, mouse
        except ImportError as exc:
            raise OutputError(f"pynput cannot drive this desktop ({str(exc).splitlines()[0]}): "
                              "pip install pynput, and on Linux run inside the desktop session"
                              ) from None
        self._kb, self._mouse = keyboard.Controller(), mouse.Controller()
        self._Key, self._KeyCode, self._Button = keyboard.Key, keyboard.KeyCode, mouse.Button
        self.screen_px = _screen_size()
        self._pressed = Pressed()

    def _resolve(self, key: str):
        if key in _PYNPUT_KEYS:
            return getattr(self._Key, _PYNPUT_KEYS[key])
        return self._KeyCode.from_char(_CHARS.get(key, key))

    def key(self, key: str, down: bool, t_s: float) -> None:
        (self._kb.press if down else self._kb.release)(self._resolve(key))
        self._pressed.note("key", key, down, t_s)

    def button(self, button: str, down: bool, t_s: float) -> None:
        b = getattr(self._Button, button)
        (self._mouse.press if down else self._mouse.release)(b)
        self._pressed.note("button", button, down, t_s)

    def move(self, dx_px: int, dy_px: int, t_s: float) -> None:
        self._mouse.move(dx_px, dy_px)

    def scroll(self, steps: int, t_s: float) -> None:
        self._mouse.scroll(0, steps)

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self._pressed.release_all(self.key, self.button)


def _screen_size() -> tuple[int, int]:
    try:  # Windows
        import ctypes

        user32 = ctypes.windll.user32  # type: ignore[attr-defined]
        return int(user32.GetSystemMetrics(0)), int(user32.GetSystemMetrics(1))
    except (AttributeError, OSError):
        pass
    try:  # X11
        from Xlib import display

        d = display.Display()
        s = d.screen()
        size = (s.width_in_pixels, s.height_in_pixels)
        d.close()
        return size
    except Exception:  # noqa: BLE001 - any failure: fall back to the common size
        from hmi.output.backend import DEFAULT_SCREEN_PX

        return DEFAULT_SCREEN_PX
