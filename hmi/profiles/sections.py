"""The profile's sections as typed, frozen dataclasses: the one definition of every setting -
its type, default, range or choices, unit and help. The schema that validates a profile
(``hmi.profiles.schema``), the defaults the stages start from (``PointerSettings``,
``SafetySettings``, ``EngineSettings``, ``PipelineSettings``, ``Binding`` take theirs from
here) and the field tables of docs/profiles.md are all made from these classes.

A field's metadata: ``low``/``high`` (inclusive range), ``choices``, ``unit`` (also in the
key's name), ``help`` (one line a caregiver can follow), ``required``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from hmi.vocabulary import SELECTABLE_MODES, ActionKind, Button

SCHEMA_VERSION = 1
SITES = ("head", "shoulder", "wrist", "forearm", "upper_arm", "foot", "shank", "sensor")
"""Body sites a sensor can be worn on (the fusion stage's BodySite labels)."""
_REQUIRED: Any = dataclasses.MISSING


def setting(default: Any = _REQUIRED, *, low: float | None = None, high: float | None = None,
            choices: tuple | None = None, unit: str = "", help: str = ""):  # noqa: A002
    """A profile field: ``default`` (none: required) and its metadata."""
    meta = {"low": low, "high": high, "choices": choices, "unit": unit, "help": help,
            "required": default is _REQUIRED}
    if isinstance(default, list):
        return dataclasses.field(default_factory=lambda: list(default), metadata=meta)
    if default is _REQUIRED:
        return dataclasses.field(metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _values(kind) -> tuple:
    return tuple(k.value for k in kind)


@dataclass(frozen=True)
class TopLevel:
    """The fields outside any table."""

    schema: int = setting(help=f"profile format version, {SCHEMA_VERSION}")
    name: str = setting(help="what this profile is for")


@dataclass(frozen=True)
class SensorEntry:
    """One ``[[sensors]]`` table: a sensor the user wears."""

    id: int = setting(low=0, high=254, help="the sensor's id (a WISP's own; any for a controller)")
    site: str = setting(choices=SITES, help="where it is worn")
    source: str = setting("", help="its source URL (hid:dualsense-usb, ...; docs/sensors.md); "
                          "empty: hmi run --source")
    calibration: str = setting("", help="calibration file, relative to the user's folder")
    use_magnetometer: bool = setting(False, help="heading from the magnetometer")


@dataclass(frozen=True)
class ModelSection:
    """``[model]``: the gesture model and the sensor it reads."""

    path: str = setting("default", help="gesture model (.onnx) in the user's folder; 'default' = bundled")
    sensor: int = setting(1, low=0, high=254, help="whose angle stream it reads")


@dataclass(frozen=True)
class BindingEntry:
    """One ``[[bindings]]`` table: a gesture and what it does."""

    gesture: str = setting(help="a label of the model")
    action: str = setting(choices=_values(ActionKind), help="what the gesture does (docs/actions.md)")
    key: str = setting("", help="for key/hold: a key name, e.g. enter, space, a")
    keys: list = setting([], help="for chord: keys pressed together")
    text: str = setting("", help="for text: what to type")
    button: str = setting("left", choices=_values(Button), help="for click, double_click, drag_toggle")
    scroll_steps: int = setting(3, low=-50, high=50, help="for scroll: + up, - down")
    mode: str = setting("pointer", choices=_values(SELECTABLE_MODES), help="for mode: which mode")
    hold_s: float = setting(0.5, low=0.05, high=10.0, unit="s", help="for hold: how long")
    min_confidence: float = setting(0.7, low=0.0, high=1.0,
                                    help="ignore recognitions less sure than this")
    min_peak_dps: float = setting(0.0, low=0.0, high=1000.0, unit="deg/s",
                                  help="ignore smaller performances (peak angular rate)")
    in_mode: str = setting("any", choices=("any", "pointer", "keys"),
                           help="the mode this binding works in")
    cooldown_s: float = setting(1.0, low=0.0, high=60.0, unit="s",
                                help="the same binding fires again only after this long")
    confirm: bool = setting(False, help="needs the confirming gesture first")


@dataclass(frozen=True)
class PointerSection:
    """``[pointer]``: continuous control of the mouse pointer."""

    mode: str = setting("rate", choices=("rate", "joystick", "off"),
                        help="rate: speed from turning; joystick: speed from the angle off neutral")
    sensor: int = setting(1, low=0, high=254, help="the sensor that moves the pointer")
    gain_px_per_deg: float = setting(12.0, low=0.1, high=200.0, unit="px/deg",
                                     help="rate mode: pixels per degree turned (or from the ROM)")
    acceleration: float = setting(1.3, low=1.0, high=3.0, help="speed-curve exponent (1 = linear)")
    dead_zone_dps: float = setting(2.0, low=0.0, high=30.0, unit="deg/s",
                                   help="rate mode: slower turns do not move the pointer")
    joystick_dead_zone_deg: float = setting(3.0, low=0.0, high=30.0, unit="deg",
                                            help="joystick mode: smaller angles do not move it")
    joystick_px_per_s_per_deg: float = setting(60.0, low=1.0, high=2000.0, unit="px/s/deg",
                                               help="joystick mode: speed per degree off neutral")
    joystick_x_from: str = setting("tilt", choices=("tilt", "turn"),
                                   help="sideways from tilting (no drift) or turning")
    max_speed_px_per_s: float = setting(1500.0, low=10.0, high=20000.0, unit="px/s",
                                        help="the pointer never moves faster")
    smoothing_min_cutoff_hz: float = setting(1.0, low=0.05, high=20.0, unit="Hz",
                                             help="1-euro filter: lower = steadier, more lag")
    smoothing_beta: float = setting(0.005, low=0.0, high=10.0,
                                    help="1-euro filter: higher = less lag when moving fast")
    precision_factor: float = setting(0.3, low=0.05, high=1.0,
                                      help="precision mode scales every speed by this")
    dwell_s: float = setting(0.0, low=0.0, high=10.0, unit="s",
                             help="resting this long clicks (0 = no dwell click)")
    dwell_radius_px: float = setting(20.0, low=1.0, high=300.0, unit="px",
                                     help="resting = staying within this radius")
    dwell_pause_s: float = setting(1.5, low=0.0, high=30.0, unit="s",
                                   help="after a dwell click, the next one waits this long")
    freeze_during_gestures: bool = setting(True, help="the pointer stops while a gesture is coming")


@dataclass(frozen=True)
class SensitivitySection:
    """``[sensitivity]``: settings for the user's strength and range."""

    scale_from_rom: bool = setting(True, help="gains from the user's range of motion")
    rom_file: str = setting("latest", help="a file name in the user's rom folder, or latest")
    screen_fraction_of_rom: float = setting(0.8, low=0.1, high=2.0,
                                            help="this fraction of the comfortable range spans the screen")
    min_press_s: float = setting(0.05, low=0.0, high=2.0, unit="s",
                                 help="a tap is held this long (anti-tremor timing)")
    min_release_s: float = setting(0.05, low=0.0, high=2.0, unit="s",
                                   help="the gap between the taps of one action")
    min_gap_s: float = setting(0.2, low=0.0, high=5.0, unit="s",
                               help="a gesture this soon after the last action is ignored")
    adapt_to_fatigue: bool = setting(True, help="thresholds follow the user's tiring")
    fatigue_threshold_floor: float = setting(0.5, low=0.1, high=1.0,
                                             help="thresholds never drop below this fraction")


@dataclass(frozen=True)
class SafetySection:
    """``[safety]``: what keeps the user in control."""

    pause_gesture: str = setting("", help="a gesture that pauses and resumes")
    confirm_gesture: str = setting("", help="the gesture that confirms risky actions")
    confirm_window_s: float = setting(4.0, low=0.5, high=30.0, unit="s",
                                      help="how long a risky action waits for confirming")
    pause_hotkey: str = setting("ctrl+alt+p", help="a global hotkey that pauses and resumes")
    emergency_hotkey: str = setting("ctrl+alt+escape", help="a global hotkey that releases all and stops")
    max_hold_s: float = setting(10.0, low=0.1, high=300.0, unit="s",
                                help="nothing stays held longer")
    max_events_per_s: float = setting(10.0, low=0.5, high=100.0, unit="1/s",
                                      help="at most this many actions a second")
    dropout_release_ms: float = setting(200.0, low=50.0, high=2000.0, unit="ms",
                                        help="a sensor silent this long releases everything")
    low_battery_v: float = setting(3.45, low=3.0, high=4.2, unit="V",
                                   help="below this battery voltage: release and pause")
    low_battery_percent: float = setting(10.0, low=5.0, high=50.0, unit="%",
                                         help="a controller or phone below this charge: release and pause")
    start_paused: bool = setting(True, help="paused until the neutral pose is captured")
    risky_keys: list = setting(["enter", "delete", "alt+f4"],
                               help="keys that need the confirming gesture")


@dataclass(frozen=True)
class FeedbackSection:
    """``[feedback]``: what the user and the carer see and hear."""

    status_line: bool = setting(True, help="the live status line in the terminal")
    sound: bool = setting(False, help="the terminal bell on each action and pause")
    events_file: str = setting("", help="also write the event stream as JSON lines")


SECTION_CLASSES: dict[str, type] = {
    "": TopLevel, "sensors": SensorEntry, "model": ModelSection, "bindings": BindingEntry,
    "pointer": PointerSection, "sensitivity": SensitivitySection, "safety": SafetySection,
    "feedback": FeedbackSection,
}
ARRAYS = ("sensors", "bindings")
"""Sections that are lists of tables (``[[sensors]]``)."""

POINTER = PointerSection()
SENSITIVITY = SensitivitySection()
SAFETY = SafetySection()
BINDING = {f.name: f.default for f in dataclasses.fields(BindingEntry)
           if f.default is not dataclasses.MISSING}
"""The defaults, for the stages' own settings classes to start from."""


def settings_from(cls: type, *tables: dict, **overrides):
    """A settings dataclass from validated tables: each of its fields that a table has (the
    later table wins), then ``overrides``. Nothing is copied by hand, so a field added to a
    section and to a stage's settings reaches the stage."""
    values = {}
    for table in tables:
        values.update(table)
    names = {f.name for f in dataclasses.fields(cls)}
    return cls(**{k: v for k, v in values.items() if k in names}, **overrides)
