"""Everything ``hmi run`` needs of a profile, checked before it runs: by ``hmi run`` itself
(through :func:`check_profile` in ``live_session.build``), by ``profile validate`` and by
``profile set`` before it writes. One function, so the three can never disagree.

Beyond the schema (types, ranges, choices: ``hmi.profiles.schema``) it checks:

- the sensors named by ``[model]`` and ``[pointer]`` are in ``[[sensors]]``;
- every path in the profile stays inside the user's data folder (no absolute path, no
  ``..`` leaving it);
- each calibration file that exists is readable and belongs to its sensor;
- the model (when the file exists) knows every bound gesture, the pause and the confirming
  gesture; where it does not exist yet (a profile waiting for ``hmi train``), everything else
  is checked and a note says the gesture names were not;
- key names, typed text, risky keys and hotkeys parse; confirmations have a confirming gesture;
- the user is left a way to pause: a pause gesture (``[safety] pause_gesture`` or a binding
  with ``action = "pause"``) or a pause hotkey.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from hmi import bundled
from hmi.actions.bindings import bindings_from_profile
from hmi.actions.keys import parse_combo
from hmi.app.data_home import user_paths
from hmi.errors import HmiError


@dataclass
class ProfileCheck:
    """What the check found: the resolved paths ``run`` uses, and notes for the user."""

    model_path: Path
    calibration_paths: dict[int, Path | None]
    events_path: Path | None
    labels: list[str] | None
    """The model's labels, or None when its file does not exist yet."""
    notes: list[str] = field(default_factory=list)


def inside_user_folder(user: str, relative: str, where: str) -> Path:
    """``relative`` joined to the user's data folder; a path that is absolute or leaves the
    folder is refused, naming the field."""
    folder = user_paths(user).folder
    if os.path.isabs(relative) or Path(relative).drive:
        raise HmiError(f"{where} = {relative!r} is an absolute path: give a path inside the user's "
                       f"data folder ({folder}), e.g. calibrations/wisp-1.json")
    joined = Path(os.path.normpath(folder / relative))
    if joined != folder and folder not in joined.parents:
        raise HmiError(f"{where} = {relative!r} leaves the user's data folder ({folder}): give a "
                       "path inside it, without '..'")
    return joined


def check_profile(profile: dict, *, user: str, labels: list[str] | None = None,
                  simulated: bool = False) -> ProfileCheck:
    """Check a schema-valid profile for everything ``hmi run`` needs; raises :class:`HmiError`
    (one line, what to do) at the first problem. ``labels`` are the running model's (a reload);
    without them they are read from the model file. ``simulated``: a calibration that does not
    exist is made on the simulated rigs, so its absence is no note."""
    from hmi.calibration import calibration_file as cf

    notes: list[str] = []
    sites = {s["id"]: s["site"] for s in profile["sensors"]}
    pointer = profile["pointer"]
    for what, sid in (("model", profile["model"]["sensor"]),
                      ("pointer", pointer["sensor"] if pointer["mode"] != "off" else None)):
        if sid is not None and sid not in sites:
            raise HmiError(f"[{what}] sensor = {sid} is not in [[sensors]]: add it, or name one "
                           f"of {sorted(sites)}")

    calibrations: dict[int, Path | None] = {}
    for i, sensor in enumerate(profile["sensors"]):
        sid, name = sensor["id"], sensor["calibration"]
        path = inside_user_folder(user, name, f"sensors[{i}].calibration") if name else None
        calibrations[sid] = path
        if path is not None and path.is_file():
            cal = cf.load(str(path))
            if cal.sensor_id is not None and int(cal.sensor_id) != sid:
                raise HmiError(f"sensors[{i}] (id {sid}) names {path}, which is sensor "
                               f"{cal.sensor_id}'s calibration: name sensor {sid}'s file")
        elif not simulated:
            notes.append(f"sensor {sid}: no calibration at {path or '(none named)'} yet: calibrate "
                         "it (hmi calibrate) before hmi run with a real sensor")

    events_path = None
    if profile["feedback"]["events_file"]:
        events_path = inside_user_folder(user, profile["feedback"]["events_file"],
                                         "feedback.events_file")

    model_name = profile["model"]["path"]
    model_path = bundled.model_path() if model_name == "default" else \
        inside_user_folder(user, model_name, "model.path")
    needs_model = bool(profile["bindings"] or profile["safety"]["pause_gesture"])
    if labels is None and needs_model:
        if model_path.is_file():
            from hmi.recognition.onnx_model import GestureModel

            labels = GestureModel(str(model_path)).labels
        else:
            notes.append(f"the model {model_path} does not exist yet (hmi train): the gesture "
                         "names were not checked")
    if labels is not None:
        known = [label for label in labels if label != "rest"]
        named = [(f"bindings[{i}].gesture", b["gesture"]) for i, b in enumerate(profile["bindings"])]
        named += [(f"safety.{k}", profile["safety"][k]) for k in ("pause_gesture", "confirm_gesture")
                  if profile["safety"][k]]
        for where, gesture in named:
            if gesture not in known:
                raise HmiError(f"{where} = {gesture!r}: the model {model_path.name} knows "
                               f"{', '.join(known)}; train it with that gesture, or name one of those")

    bindings_from_profile(profile)  # key names, text, risky keys, confirmations
    safety = profile["safety"]
    for key in ("pause_hotkey", "emergency_hotkey"):
        if safety[key]:
            try:
                parse_combo(safety[key])
            except HmiError as exc:
                raise HmiError(f"safety.{key}: {exc}") from None
    pause_routes = [r for r in (safety["pause_gesture"] and f"the gesture {safety['pause_gesture']!r}",
                                *(f"the gesture {b['gesture']!r}" for b in profile["bindings"]
                                  if b["action"] == "pause"),
                                safety["pause_hotkey"] and f"the hotkey {safety['pause_hotkey']}") if r]
    if not pause_routes:
        raise HmiError("the profile leaves the user no way to pause: set [safety] pause_gesture to "
                       "a gesture of the model, bind one to action = \"pause\", or keep a "
                       "pause_hotkey (docs/profiles.md)")
    notes.append("pause: " + " or ".join(pause_routes))
    return ProfileCheck(model_path, calibrations, events_path, labels, notes)
