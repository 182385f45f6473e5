"""Bindings as the engine reads them: one frozen object per ``[[bindings]]`` table, with
key names parsed and the risky ones marked (they need the confirming gesture)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from hmi.actions.keys import parse_combo, strokes_for_text
from hmi.errors import ActionError
from hmi.profiles.sections import BINDING
from hmi.vocabulary import ActionKind, Button, Mode


@dataclass(frozen=True)
class Binding:
    """One row of the profile's ``[[bindings]]``: a gesture, the action it fires and its per-
    binding thresholds (confidence, peak rate, cooldown, mode, confirmation)."""

    index: int
    gesture: str
    action: ActionKind
    keys: tuple[str, ...] = ()
    """For key, hold and chord: the keys pressed together, in order."""
    text: str = BINDING["text"]
    button: Button = BINDING["button"]
    scroll_steps: int = BINDING["scroll_steps"]
    mode: Mode = BINDING["mode"]
    hold_s: float = BINDING["hold_s"]
    min_confidence: float = BINDING["min_confidence"]
    min_peak_dps: float = BINDING["min_peak_dps"]
    cooldown_s: float = BINDING["cooldown_s"]
    confirm: bool = BINDING["confirm"]
    in_mode: str = BINDING["in_mode"]

    def __post_init__(self) -> None:
        for name, kind in (("action", ActionKind), ("button", Button), ("mode", Mode)):
            object.__setattr__(self, name, kind(getattr(self, name)))

    @property
    def label(self) -> str:
        what = {"key": "+".join(self.keys), "hold": "+".join(self.keys),
                "chord": "+".join(self.keys), "text": repr(self.text), "mode": self.mode,
                "scroll": f"{self.scroll_steps:+d}"}.get(self.action, self.button)
        return f"{self.action} {what}" if self.action not in ("pause", "precision", "recenter") \
            else self.action


def bindings_from_profile(profile: dict) -> list[Binding]:
    """The profile's bindings as :class:`Binding` rows, key names parsed and risky keys marked for
    confirmation."""
    safety = profile["safety"]
    risky = {tuple(parse_combo(k)) for k in safety["risky_keys"]}
    out = []
    for i, b in enumerate(profile["bindings"]):
        keys: tuple[str, ...] = ()
        if b["action"] in ("key", "hold"):
            keys = parse_combo(b["key"])
        elif b["action"] == "chord":
            keys = tuple(k for name in b["keys"] for k in parse_combo(name))
        elif b["action"] == "text":
            strokes_for_text(b["text"])  # refuses what cannot be typed, now
        confirm = b["confirm"] or (keys in risky)
        if confirm and not safety["confirm_gesture"]:
            raise ActionError(f"bindings[{i}] ({b['gesture']} -> {b['action']}) needs confirming "
                              "(confirm = true or a risky key): set [safety] confirm_gesture")
        if b["gesture"] == safety["pause_gesture"]:
            raise ActionError(f"bindings[{i}]: {b['gesture']!r} is the pause gesture ([safety] "
                              "pause_gesture); bind another gesture")
        same = {f.name: b[f.name] for f in dataclasses.fields(Binding) if f.name in b}
        out.append(Binding(**{**same, "index": i, "keys": keys, "confirm": confirm}))
    return out
