"""Linux output through a uinput virtual device (python-evdev): works under X11 and Wayland.

The device offers the keys of hmi.actions.keys, three buttons, relative motion and a
wheel. Each op is followed by a SYN_REPORT, so the kernel delivers it at once.
"""

from __future__ import annotations

import os
import string

from hmi.errors import OutputError
from hmi.output.backend import DEFAULT_SCREEN_PX, Pressed

DEVNODE = "/dev/uinput"
_EVDEV = {
    "enter": "KEY_ENTER", "space": "KEY_SPACE", "tab": "KEY_TAB", "escape": "KEY_ESC",
    "backspace": "KEY_BACKSPACE", "delete": "KEY_DELETE", "insert": "KEY_INSERT",
    "home": "KEY_HOME", "end": "KEY_END", "page_up": "KEY_PAGEUP", "page_down": "KEY_PAGEDOWN",
    "up": "KEY_UP", "down": "KEY_DOWN", "left": "KEY_LEFT", "right": "KEY_RIGHT",
    "ctrl": "KEY_LEFTCTRL", "alt": "KEY_LEFTALT", "shift": "KEY_LEFTSHIFT",
    "super": "KEY_LEFTMETA", "minus": "KEY_MINUS", "equal": "KEY_EQUAL", "comma": "KEY_COMMA",
    "period": "KEY_DOT", "slash": "KEY_SLASH", "semicolon": "KEY_SEMICOLON",
    "apostrophe": "KEY_APOSTROPHE", "grave": "KEY_GRAVE", "left_bracket": "KEY_LEFTBRACE",
    "right_bracket": "KEY_RIGHTBRACE", "backslash": "KEY_BACKSLASH", "caps_lock": "KEY_CAPSLOCK",
    "menu": "KEY_COMPOSE", "print": "KEY_SYSRQ", "volume_up": "KEY_VOLUMEUP",
    "volume_down": "KEY_VOLUMEDOWN", "mute": "KEY_MUTE",
    **{c: f"KEY_{c.upper()}" for c in string.ascii_lowercase + string.digits},
    **{f"f{i}": f"KEY_F{i}" for i in range(1, 13)},
}
_BUTTONS = {"left": "BTN_LEFT", "right": "BTN_RIGHT", "middle": "BTN_MIDDLE"}


def _check_devnode(devnode: str) -> None:
    if not os.path.exists(devnode):
        raise OutputError(f"{devnode} does not exist: load the uinput module (sudo modprobe "
                          "uinput), or choose --output x11")
    if not os.access(devnode, os.W_OK):
        raise OutputError(f"no permission to write {devnode}: add your user to the input group "
                          "(sudo usermod -aG input $USER) and log in again, or install the udev "
                          "rule in docs/actions.md")


class UinputOutput:
    """Output through a virtual uinput device (Linux, X11 and Wayland); destroying the device
    releases everything."""

    name = "uinput"

    def __init__(self, devnode: str = DEVNODE, screen_px: tuple[int, int] = DEFAULT_SCREEN_PX,
                 device_name: str = "wisp-hmi virtual input"):
        try:
            from evdev import UInput, UInputError, ecodes
        except ImportError:  # pragma: no cover - evdev is a dependency on Linux
            raise OutputError("python-evdev is not installed: pip install evdev") from None
        _check_devnode(devnode)
        self.screen_px = screen_px
        self._pressed = Pressed()
        self._e = ecodes
        self._keys = {k: getattr(ecodes, v) for k, v in _EVDEV.items()}
        self._buttons = {k: getattr(ecodes, v) for k, v in _BUTTONS.items()}
        capabilities = {
            ecodes.EV_KEY: sorted({*self._keys.values(), *self._buttons.values()}),
            ecodes.EV_REL: [ecodes.REL_X, ecodes.REL_Y, ecodes.REL_WHEEL],
        }
        try:
            self._device = UInput(capabilities, name=device_name, devnode=devnode)
        except (UInputError, OSError) as exc:
            raise OutputError(f"cannot create the uinput device on {devnode} ({exc}): check "
                              "that the uinput module is loaded and you are in the input group"
                              ) from None

    def _emit(self, etype: int, code: int, value: int) -> None:
        try:
            self._device.write(etype, code, value)
            self._device.syn()
        except OSError as exc:
            raise OutputError(f"the uinput device stopped taking input ({exc}): restart wisp-hmi")\
                from None

    def key(self, key: str, down: bool, t_s: float) -> None:
        self._emit(self._e.EV_KEY, self._keys[key], 1 if down else 0)
        self._pressed.note("key", key, down, t_s)

    def button(self, button: str, down: bool, t_s: float) -> None:
        self._emit(self._e.EV_KEY, self._buttons[button], 1 if down else 0)
        self._pressed.note("button", button, down, t_s)

    def move(self, dx_px: int, dy_px: int, t_s: float) -> None:
        self._device.write(self._e.EV_REL, self._e.REL_X, int(dx_px))
        self._emit(self._e.EV_REL, self._e.REL_Y, int(dy_px))

    def scroll(self, steps: int, t_s: float) -> None:
        self._emit(self._e.EV_REL, self._e.REL_WHEEL, int(steps))

    def flush(self) -> None:
        pass

    def close(self) -> None:
        try:  # destroying the device releases too; say it explicitly first
            self._pressed.release_all(self.key, self.button)
        finally:
            self._device.close()
