"""The closed lists that several layers share, one definition each: the live modes, the
binding actions, the mouse buttons, the kinds of key-or-button a safe output holds.

They are :class:`enum.StrEnum`: a member equals its string (``Mode.PAUSED == "paused"``),
which is what profiles, the event stream's JSON and the terminal carry. Profiles and output
backends may import this module (it imports nothing of the project).
"""

from __future__ import annotations

from enum import StrEnum


class Mode(StrEnum):
    """What the user's movements do now."""

    POINTER = "pointer"
    """Motion moves the pointer; gestures act."""
    KEYS = "keys"
    """The pointer stays; gestures act."""
    PAUSED = "paused"
    """Nothing acts but the pause gesture (and the hotkeys)."""
    STOPPED = "stopped"
    """The emergency stop: everything released, the session ends."""


SELECTABLE_MODES = (Mode.POINTER, Mode.KEYS, Mode.PAUSED)
"""The modes a binding (``action = "mode"``) can switch to."""


class ActionKind(StrEnum):
    """What a binding does (docs/actions.md)."""

    KEY = "key"
    HOLD = "hold"
    CHORD = "chord"
    TEXT = "text"
    CLICK = "click"
    DOUBLE_CLICK = "double_click"
    DRAG_TOGGLE = "drag_toggle"
    SCROLL = "scroll"
    MODE = "mode"
    PAUSE = "pause"
    PRECISION = "precision"
    RECENTER = "recenter"


class Button(StrEnum):
    """A mouse button."""

    LEFT = "left"
    RIGHT = "right"
    MIDDLE = "middle"


class Held(StrEnum):
    """What the safe output holds down: a key or a mouse button."""

    KEY = "key"
    BUTTON = "button"
