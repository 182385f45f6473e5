"""Profiles: what a caregiver tunes for one user, as a versioned TOML file (docs/profiles.md).

Validation names the file, the line and the field, and says what is allowed. Units are in
the key names. Writing goes through tomlkit so that hand-edits keep their comments, and a
change is validated before the file is replaced (a profile on disk is always valid).
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from typing import Any

from hmi.errors import HmiError
from hmi.vocabulary import SELECTABLE_MODES, ActionKind, Button

SCHEMA_VERSION = 1
SITES = ("head", "shoulder", "wrist", "forearm", "upper_arm", "foot", "sensor")
ACTIONS = tuple(a.value for a in ActionKind)
BUTTONS = tuple(b.value for b in Button)
MODES = tuple(m.value for m in SELECTABLE_MODES)


class ProfileError(HmiError):
    """A profile cannot be read, is invalid, or a change to it is refused."""


@dataclass(frozen=True)
class Field:
    """One profile field: its type, default, range or choices, whether it is required, and its help
    text."""

    kind: type | tuple
    default: Any = None
    low: float | None = None
    high: float | None = None
    choices: tuple | None = None
    required: bool = False
    help: str = ""


SECTIONS: dict[str, dict[str, Field]] = {
    "": {
        "schema": Field(int, required=True, help=f"profile format version, {SCHEMA_VERSION}"),
        "name": Field(str, required=True, help="what this profile is for"),
    },
    "sensors": {  # array of tables
        "id": Field(int, required=True, low=0, high=254, help="the WISP's sensor id"),
        "site": Field(str, required=True, choices=SITES, help="where it is worn"),
        "calibration": Field(str, default="", help="calibration file, relative to the user's folder"),
        "use_magnetometer": Field(bool, default=False, help="heading from the magnetometer"),
    },
    "model": {
        "path": Field(str, default="default", help="gesture model (.onnx); 'default' = bundled"),
        "sensor": Field(int, default=1, low=0, high=254, help="whose angle stream it reads"),
    },
    "bindings": {  # array of tables
        "gesture": Field(str, required=True, help="a label of the model"),
        "action": Field(str, required=True, choices=ACTIONS),
        "key": Field(str, default="", help="for key/hold: a key name, e.g. enter, space, a"),
        "keys": Field(list, default=[], help="for chord: keys pressed together"),
        "text": Field(str, default="", help="for text: what to type"),
        "button": Field(str, default="left", choices=BUTTONS, help="for click, drag_toggle"),
        "scroll_steps": Field(int, default=3, low=-50, high=50, help="for scroll: + up, - down"),
        "mode": Field(str, default="pointer", choices=MODES, help="for mode: which mode"),
        "hold_s": Field(float, default=0.5, low=0.05, high=10.0, help="for hold: how long"),
        "min_confidence": Field(float, default=0.7, low=0.0, high=1.0),
        "min_peak_dps": Field(float, default=0.0, low=0.0, high=1000.0,
                              help="ignore smaller performances (peak angular rate)"),
        "in_mode": Field(str, default="any", choices=("any", "pointer", "keys"),
                         help="the mode this binding works in"),
        "cooldown_s": Field(float, default=1.0, low=0.0, high=60.0),
        "confirm": Field(bool, default=False, help="needs the confirming gesture first"),
    },
    "pointer": {
        "mode": Field(str, default="rate", choices=("rate", "joystick", "off")),
        "sensor": Field(int, default=1, low=0, high=254),
        "gain_px_per_deg": Field(float, default=12.0, low=0.1, high=200.0),
        "acceleration": Field(float, default=1.3, low=1.0, high=3.0, help="speed-curve exponent"),
        "dead_zone_dps": Field(float, default=2.0, low=0.0, high=30.0),
        "joystick_dead_zone_deg": Field(float, default=3.0, low=0.0, high=30.0),
        "joystick_px_per_s_per_deg": Field(float, default=60.0, low=1.0, high=2000.0),
        "joystick_x_from": Field(str, default="tilt", choices=("tilt", "turn"),
                                 help="sideways from tilting (no drift) or turning"),
        "max_speed_px_per_s": Field(float, default=1500.0, low=10.0, high=20000.0),
        "smoothing_min_cutoff_hz": Field(float, default=1.0, low=0.05, high=20.0, help="1-euro filter"),
        "smoothing_beta": Field(float, default=0.005, low=0.0, high=10.0, help="1-euro filter"),
        "precision_factor": Field(float, default=0.3, low=0.05, high=1.0),
        "dwell_s": Field(float, default=0.0, low=0.0, high=10.0, help="0 = no dwell click"),
        "dwell_radius_px": Field(float, default=20.0, low=1.0, high=300.0),
        "dwell_pause_s": Field(float, default=1.5, low=0.0, high=30.0),
        "freeze_during_gestures": Field(bool, default=True),
    },
    "sensitivity": {
        "scale_from_rom": Field(bool, default=True, help="gains from the user's range of motion"),
        "rom_file": Field(str, default="latest", help="a file in the user's rom folder, or latest"),
        "screen_fraction_of_rom": Field(float, default=0.8, low=0.1, high=2.0),
        "min_press_s": Field(float, default=0.05, low=0.0, high=2.0, help="anti-tremor timing"),
        "min_release_s": Field(float, default=0.05, low=0.0, high=2.0),
        "min_gap_s": Field(float, default=0.2, low=0.0, high=5.0),
        "adapt_to_fatigue": Field(bool, default=True),
        "fatigue_threshold_floor": Field(float, default=0.5, low=0.1, high=1.0),
    },
    "safety": {
        "pause_gesture": Field(str, default="", help="a gesture that pauses and resumes"),
        "confirm_gesture": Field(str, default="", help="the gesture that confirms risky actions"),
        "confirm_window_s": Field(float, default=4.0, low=0.5, high=30.0),
        "pause_hotkey": Field(str, default="ctrl+alt+p"),
        "emergency_hotkey": Field(str, default="ctrl+alt+escape"),
        "max_hold_s": Field(float, default=10.0, low=0.1, high=300.0),
        "max_events_per_s": Field(float, default=10.0, low=0.5, high=100.0),
        "dropout_release_ms": Field(float, default=200.0, low=50.0, high=2000.0),
        "low_battery_v": Field(float, default=3.45, low=3.0, high=4.2),
        "start_paused": Field(bool, default=True),
        "risky_keys": Field(list, default=["enter", "delete", "alt+f4"]),
    },
    "feedback": {
        "status_line": Field(bool, default=True),
        "sound": Field(bool, default=False),
        "events_file": Field(str, default="", help="also write the event stream as JSON lines"),
    },
}
ARRAYS = ("sensors", "bindings")


def _line_of(text: str, table: str, key: str, index: int | None = None) -> int:
    """Best line number of ``key`` inside ``[table]`` (or the n-th ``[[table]]``)."""
    lines = text.splitlines()
    start, seen = 0, -1
    if table:
        pattern = re.compile(r"^\s*\[\[\s*%s\s*\]\]" % table if table in ARRAYS else r"^\s*\[\s*%s\s*\]" % table)
        for i, line in enumerate(lines):
            if pattern.match(line):
                seen += 1
                if index is None or seen == index:
                    start = i
                    break
    key_re = re.compile(r"^\s*%s\s*=" % re.escape(key)) if key else None
    for i in range(start, len(lines)):
        if i > start and table and re.match(r"^\s*\[", lines[i]):
            break
        if key_re is None or key_re.match(lines[i]):
            return i + 1
    return start + 1


def _check_value(path: str, text: str, table: str, key: str, value, f: Field, index=None):
    where = f"{path} line {_line_of(text, table, key, index)}: {table + '.' if table else ''}{key}"
    if index is not None:
        where = where.replace(f"{table}.", f"{table}[{index}].")
    kinds = f.kind if isinstance(f.kind, tuple) else (f.kind,)
    ok = isinstance(value, kinds) and not (isinstance(value, bool) and bool not in kinds)
    if float in kinds and isinstance(value, int) and not isinstance(value, bool):
        ok = True
    if not ok:
        raise ProfileError(f"{where} must be {'/'.join(k.__name__ for k in kinds)}, not "
                           f"{type(value).__name__} {value!r}")
    if f.choices and value not in f.choices:
        raise ProfileError(f"{where} is {value!r}; choose one of {', '.join(f.choices)}")
    if f.low is not None and not (f.low <= value <= f.high):
        raise ProfileError(f"{where} is {value}; it must be between {f.low:g} and {f.high:g}")


def validate(data: dict, text: str, path: str) -> dict:
    """Check every field; returns the profile with defaults filled in."""
    out: dict = {}
    known = [*SECTIONS[""], *(s for s in SECTIONS if s)]
    for key, value in data.items():
        if key not in known:
            line = _line_of(text, key, "") if isinstance(value, dict | list) else _line_of(text, "", key)
            raise ProfileError(f"{path} line {line}: unknown section or field {key!r}; known: "
                               f"{', '.join(known)}")
    for key, f in SECTIONS[""].items():
        if key not in data:
            raise ProfileError(f"{path} line 1: {key} is missing ({f.help})")
        _check_value(path, text, "", key, data[key], f)
        out[key] = data[key]
    if data["schema"] != SCHEMA_VERSION:
        raise ProfileError(f"{path}: schema {data['schema']}; this wisp-hmi reads schema "
                           f"{SCHEMA_VERSION}: upgrade wisp-hmi, or rewrite the profile")
    for section, fields in SECTIONS.items():
        if not section:
            continue
        raw = data.get(section, [] if section in ARRAYS else {})
        if section in ARRAYS:
            if not isinstance(raw, list):
                raise ProfileError(f"{path} line {_line_of(text, section, '')}: {section} is a "
                                   f"list of [[{section}]] tables")
            out[section] = [_table(path, text, section, item, fields, i) for i, item in enumerate(raw)]
        else:
            if not isinstance(raw, dict):
                raise ProfileError(f"{path}: [{section}] must be a table")
            out[section] = _table(path, text, section, raw, fields)
    ids = [s["id"] for s in out["sensors"]]
    if len(set(ids)) != len(ids):
        raise ProfileError(f"{path}: a sensor id appears twice in [[sensors]]")
    for i, b in enumerate(out["bindings"]):
        need = {"key": "key", "hold": "key", "chord": "keys", "text": "text"}.get(b["action"])
        if need and not b[need]:
            raise ProfileError(f"{path} line {_line_of(text, 'bindings', 'action', i)}: "
                               f"bindings[{i}] ({b['gesture']} -> {b['action']}) needs {need}")
    return out


def _table(path, text, section, raw, fields, index=None) -> dict:
    out = {}
    for key, value in raw.items():
        if key not in fields:
            line = _line_of(text, section, key, index)
            raise ProfileError(f"{path} line {line}: {section}.{key} is not a field of "
                               f"[{section}]; fields: {', '.join(fields)}")
        _check_value(path, text, section, key, value, fields[key], index)
        out[key] = value
    for key, f in fields.items():
        if key not in out:
            if f.required:
                raise ProfileError(f"{path} line {_line_of(text, section, '', index)}: "
                                   f"{section}{'' if index is None else f'[{index}]'}.{key} is "
                                   f"missing ({f.help or 'required'})")
            out[key] = list(f.default) if isinstance(f.default, list) else f.default
    return out


def load(path: str) -> dict:
    """Read and validate a profile; every error names the file, line and field."""
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except FileNotFoundError:
        raise ProfileError(f"no profile at {path}: check the path, or start from one in profiles/") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ProfileError(f"cannot read {path} ({exc}): check the file") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(f"{path}: not valid TOML ({exc}): fix that line") from None
    return validate(data, text, path)
