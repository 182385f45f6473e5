"""The typed events of the live pipeline: what was recognised (with confidence and peak
rate), what action fired, what was refused and why, confirmations, mode changes, safety
releases and status. One frozen :class:`Event` per happening; its JSON-lines form
(:meth:`Event.to_json`) and the JSON Schema of that form (:func:`json_schema`, printed in
docs/actions.md) are generated from the dataclass, so the three cannot disagree.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from enum import StrEnum

from hmi.vocabulary import Mode


class EventKind(StrEnum):
    """What an event reports."""

    RECOGNISED = "recognised"
    """The recogniser found a gesture (before any binding is looked at)."""
    ACTION = "action"
    """A binding fired."""
    REJECTED = "rejected"
    """Something was not acted on; ``why`` says why."""
    CONFIRM = "confirm"
    """A risky action waits for the confirm gesture."""
    MODE = "mode"
    """The mode changed."""
    SAFETY = "safety"
    """Keys or buttons were released by the safety layer, or a sensor dropped out or came back."""
    STATUS = "status"
    """Anything else worth knowing (a profile reloaded)."""


def _doc(text: str, unit: str = "") -> dict:
    return {"doc": text, "unit": unit}


@dataclass(frozen=True)
class Event:
    """One event of the live pipeline. ``kind`` and ``t_s`` are always set; the other
    fields where the kind has them (None otherwise, left out of the JSON)."""

    kind: EventKind = field(metadata=_doc("recognised, action, rejected, confirm, mode, safety or status"))
    t_s: float = field(metadata=_doc("stream time (the sensor clock)", "s"))
    gesture: str | None = field(default=None, metadata=_doc("the gesture's label ('dwell' for a dwell click)"))
    confidence: float | None = field(default=None, metadata=_doc("the recogniser's confidence, 0-1"))
    peak_dps: float | None = field(default=None, metadata=_doc("peak angular rate over the gesture", "deg/s"))
    action: str | None = field(default=None, metadata=_doc("what the binding does, e.g. 'click left', 'key enter'"))
    mode: Mode | None = field(default=None, metadata=_doc("the new mode (pointer, keys, paused, stopped)"))
    what: str | None = field(default=None, metadata=_doc("what was released, refused or reported"))
    why: str | None = field(default=None, metadata=_doc("the reason, for a person to read"))
    confirmed: bool | None = field(default=None, metadata=_doc("an action that was confirmed by the confirm gesture"))
    latency_ms: float | None = field(default=None, metadata=_doc(
        "host time from the arrival of the samples that caused an action to the action leaving "
        "the output backend", "ms"))

    def __post_init__(self) -> None:
        if not isinstance(self.kind, EventKind):
            object.__setattr__(self, "kind", EventKind(self.kind))
        if self.mode is not None and not isinstance(self.mode, Mode):
            object.__setattr__(self, "mode", Mode(self.mode))

    def to_json(self) -> dict:
        """The JSON-lines form: the set fields, ``t_s`` to the millisecond."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is None:
                continue
            if isinstance(value, StrEnum):
                value = value.value
            elif f.name == "t_s":
                value = round(float(value), 3)
            elif isinstance(value, float) and not isinstance(value, bool):
                value = round(value, 3)
            out[f.name] = value
        return out

    @classmethod
    def from_json(cls, data: dict) -> Event:
        """An event back from its JSON form (unknown keys are an error)."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"not an event field: {', '.join(sorted(unknown))}")
        return cls(**data)


_JSON_TYPES = {"str": "string", "float": "number", "bool": "boolean", "EventKind": "string", "Mode": "string"}


def json_schema() -> dict:
    """The JSON Schema (draft 2020-12) of :meth:`Event.to_json`, made from the dataclass."""
    properties = {}
    for f in dataclasses.fields(Event):
        base = str(f.type).split("|")[0].strip()
        prop = {"type": _JSON_TYPES[base], "description": f.metadata["doc"]}
        if f.metadata["unit"]:
            prop["description"] += f" ({f.metadata['unit']})"
        if base == "EventKind":
            prop["enum"] = [k.value for k in EventKind]
        if base == "Mode":
            prop["enum"] = [m.value for m in Mode]
        properties[f.name] = prop
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "wisp-hmi live event",
        "type": "object",
        "properties": properties,
        "required": ["kind", "t_s"],
        "additionalProperties": False,
    }
