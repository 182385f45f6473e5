"""Key names: the one vocabulary that profiles, the action engine and every backend share.

A key name is lower case: a letter ``a``-``z``, a digit ``0``-``9``, ``f1``-``f12``, or one
of :data:`NAMED`. A combination joins names with ``+`` (``ctrl+alt+p``, ``alt+f4``): the
keys are pressed in order and released in reverse. Text is typed on a US layout: each
character becomes a key, with shift where the character needs it (:func:`strokes_for_text`).
"""

from __future__ import annotations

import string

from hmi.errors import ActionError

NAMED = (
    "enter", "space", "tab", "escape", "backspace", "delete", "insert", "home", "end",
    "page_up", "page_down", "up", "down", "left", "right", "ctrl", "alt", "shift", "super",
    "minus", "equal", "comma", "period", "slash", "semicolon", "apostrophe", "grave",
    "left_bracket", "right_bracket", "backslash", "caps_lock", "menu", "print",
    "volume_up", "volume_down", "mute",
)
MODIFIERS = ("ctrl", "alt", "shift", "super")
KEY_NAMES = frozenset([*string.ascii_lowercase, *string.digits,
                       *(f"f{i}" for i in range(1, 13)), *NAMED])

_PUNCTUATION = {  # character -> (key, shift) on a US layout
    " ": ("space", False), "\n": ("enter", False), "\t": ("tab", False),
    "-": ("minus", False), "_": ("minus", True), "=": ("equal", False), "+": ("equal", True),
    ",": ("comma", False), "<": ("comma", True), ".": ("period", False), ">": ("period", True),
    "/": ("slash", False), "?": ("slash", True), ";": ("semicolon", False),
    ":": ("semicolon", True), "'": ("apostrophe", False), '"': ("apostrophe", True),
    "`": ("grave", False), "~": ("grave", True), "[": ("left_bracket", False),
    "{": ("left_bracket", True), "]": ("right_bracket", False), "}": ("right_bracket", True),
    "\\": ("backslash", False), "|": ("backslash", True),
    **{s: (d, True) for d, s in zip("1234567890", "!@#$%^&*()")},
}


def parse_combo(text: str) -> tuple[str, ...]:
    """``"ctrl+alt+p"`` -> ``("ctrl", "alt", "p")``; unknown names are refused."""
    keys = tuple(k.strip().lower() for k in text.split("+"))
    for key in keys:
        if key not in KEY_NAMES:
            raise ActionError(f"unknown key {key!r} in {text!r}: use a letter, a digit, f1-f12 "
                              f"or one of {', '.join(NAMED[:12])}, ... (docs/actions.md)")
    if len(set(keys)) != len(keys):
        raise ActionError(f"{text!r} names a key twice")
    return keys


def strokes_for_text(text: str) -> list[tuple[str, bool]]:
    """Each character as (key, shift); characters a US keyboard cannot type are refused."""
    out = []
    for ch in text:
        if ch in string.ascii_lowercase or ch in string.digits:
            out.append((ch, False))
        elif ch in string.ascii_uppercase:
            out.append((ch.lower(), True))
        elif ch in _PUNCTUATION:
            out.append(_PUNCTUATION[ch])
        else:
            raise ActionError(f"cannot type {ch!r} in {text!r}: text bindings type US-keyboard "
                              "characters; bind the key itself instead")
    return out
