"""Changing and comparing profiles from the terminal, keeping hand-written comments."""

from __future__ import annotations

import re
import tomllib
from collections.abc import Callable

import tomlkit

from hmi.files import replace_keeping_previous
from hmi.profiles.schema import SECTIONS, ProfileError, load, validate

_STEP = re.compile(r"^([a-z_]+)(?:\[(\d+)\])?$")


def flatten(profile: dict, prefix: str = "") -> dict[str, object]:
    """A profile as a flat mapping of dotted field names (``bindings[0].key``) to values."""
    out = {}
    for key, value in profile.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, name + "."))
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            for i, item in enumerate(value):
                out.update(flatten(item, f"{name}[{i}]."))
        else:
            out[name] = value
    return out


def show(path: str) -> list[str]:
    """Every setting in force, defaults included (marked)."""
    profile = load(path)  # every problem with the file is a one-line message from here
    with open(path, encoding="utf-8") as fh:
        given = flatten(tomllib.loads(fh.read()))
    return [f"{k} = {tomlkit.item(v).as_string()}" + ("" if k in given else "   # default")
            for k, v in flatten(profile).items()]


def diff(a: str, b: str) -> list[str]:
    """``hmi profile diff``: the settings that differ between two profiles."""
    return diff_profiles(load(a), load(b))


def diff_profiles(a: dict, b: dict) -> list[str]:
    """The settings that differ between two validated profiles, one line each."""
    fa, fb = flatten(a), flatten(b)
    lines = []
    for key in sorted(set(fa) | set(fb)):
        if fa.get(key, "<absent>") != fb.get(key, "<absent>"):
            lines.append(f"{key}: {fa.get(key, '<absent>')!r} -> {fb.get(key, '<absent>')!r}")
    return lines or ["the two profiles are the same (defaults included)"]


def _parse_value(text: str):
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text  # a bare word: a string


def changed_text(text: str, path: str, changes: list[tuple[str, object]]) -> str:
    """The profile text with each (dotted field, value) set - ``pointer.gain_px_per_deg``,
    ``bindings[0].key``, or ``bindings`` with a whole list of tables - keeping its comments and
    layout; validated (raises :class:`ProfileError` naming the field) before it is returned."""
    doc = tomlkit.parse(text)
    for dotted, value in changes:
        steps = dotted.split(".")
        if steps == ["bindings"]:
            if not isinstance(value, list) or not all(isinstance(b, dict) for b in value):
                raise ProfileError("bindings must be a list of tables (gesture, action, ...)")
            aot = tomlkit.aot()
            for binding in value:
                table = tomlkit.table()
                table.update({k: v for k, v in binding.items() if v is not None})
                aot.append(table)
            doc["bindings"] = aot
            continue
        node = doc
        for step in steps[:-1]:
            m = _STEP.match(step)
            if not m or m.group(1) not in SECTIONS:
                raise ProfileError(f"{dotted}: {step!r} is not a section; sections: "
                                   f"{', '.join(s for s in SECTIONS if s)}")
            name, index = m.group(1), m.group(2)
            if index is not None:
                items = node.get(name)
                if items is None or int(index) >= len(items):
                    raise ProfileError(f"{dotted}: there is no {name}[{index}] in {path}")
                node = items[int(index)]
            else:
                if name not in node:
                    node[name] = tomlkit.table()
                node = node[name]
        node[steps[-1]] = value
    out = tomlkit.dumps(doc)
    try:
        data = tomllib.loads(out)
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(f"{path}: the change does not make valid TOML ({exc})") from None
    validate(data, out, path)
    return out


def set_value(path: str, dotted: str, value_text: str,
              check: Callable[[dict], list[str]] | None = None) -> list[str]:
    """Set one field (e.g. pointer.gain_px_per_deg, bindings[0].key); the file keeps its
    comments and layout, and is only replaced if the result is a valid profile and passes
    ``check`` (the live session's own checks, given by the caller), whose notes are returned."""
    load(path)  # the file must be valid to begin with
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    value = _parse_value(value_text)
    old = flatten(tomllib.loads(text)).get(dotted, "<default>")
    text = changed_text(text, path, [(dotted, value)])  # raises before anything is written
    notes = check(validate(tomllib.loads(text), text, path)) if check is not None else []
    replace_keeping_previous(path, [text])  # the version it replaced stays as PATH.bak
    return [f"{dotted}: {old!r} -> {value!r} in {path}", *notes]
