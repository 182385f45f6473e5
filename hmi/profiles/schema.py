"""Profiles: what a caregiver tunes for one user, as a versioned TOML file (docs/profiles.md).

Validation names the file, the line and the field, and says what is allowed. Units are in
the key names. Writing goes through tomlkit so that hand-edits keep their comments, and a
change is validated before the file is replaced (a profile on disk is always valid).
"""

from __future__ import annotations

import dataclasses
import re
import tomllib
from dataclasses import dataclass
from typing import Any

from hmi.errors import HmiError
from hmi.profiles.sections import ARRAYS, SCHEMA_VERSION, SECTION_CLASSES, SITES  # noqa: F401
from hmi.vocabulary import SELECTABLE_MODES, ActionKind, Button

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
    unit: str = ""


_TYPES = {"int": int, "float": float, "str": str, "bool": bool, "list": list}


def _fields_of(cls: type) -> dict[str, Field]:
    out = {}
    for f in dataclasses.fields(cls):
        m = f.metadata
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else \
            (None if f.default is dataclasses.MISSING else f.default)
        out[f.name] = Field(_TYPES[str(f.type)], default=default, low=m["low"], high=m["high"],
                            choices=m["choices"], required=m["required"], help=m["help"],
                            unit=m["unit"])
    return out


SECTIONS: dict[str, dict[str, Field]] = {name: _fields_of(cls) for name, cls in SECTION_CLASSES.items()}
"""Every section's fields, made from the section dataclasses (``hmi.profiles.sections``)."""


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
    except IsADirectoryError:
        raise ProfileError(f"{path} is a folder: give a profile file (PROFILE.toml)") from None
    except UnicodeDecodeError:
        raise ProfileError(f"{path} is not text (UTF-8): give a profile file (PROFILE.toml)") from None
    except OSError as exc:
        raise ProfileError(f"cannot read {path} ({exc.strerror}): check the path and its "
                           "permissions") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(f"{path}: not valid TOML ({exc}): fix that line") from None
    return validate(data, text, path)


def _allowed(f: Field) -> str:
    if f.choices:
        return ", ".join(f.choices)
    if f.low is not None:
        return f"{f.low:g} – {f.high:g}"
    return ""


def markdown_tables() -> str:
    """The field tables of docs/profiles.md, made from the schema."""
    out = []
    for section, fields in SECTIONS.items():
        title = "top level" if not section else f"[[{section}]] (a list)" if section in ARRAYS \
            else f"[{section}]"
        out += [f"### {title}", "", "| field | type | default | allowed | unit | meaning |",
                "|---|---|---|---|---|---|"]
        for name, f in fields.items():
            default = "required" if f.required else repr(f.default)
            out.append(f"| `{name}` | {f.kind.__name__} | {default} | {_allowed(f)} | {f.unit} | "
                       f"{f.help} |")
        out.append("")
    return "\n".join(out)
