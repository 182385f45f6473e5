"""Every subcommand that reads a file, driven with a matrix of bad inputs: missing, empty,
truncated, binary, the wrong kind of file, a folder; plus bad numbers and existing outputs.

For each case: no traceback (anything but a one-line ``hmi JOB: ...`` message fails the test),
an exit status other than 0 wherever the input cannot be used, every input file unchanged, and
nothing written where the command refused.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from hmi.cli import main

ROOT = Path(__file__).parent.parent
MODEL = ROOT / "models" / "default.onnx"
PROFILE = ROOT / "profiles" / "head-mouse.toml"


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    """One good file of each kind the commands read."""
    d = tmp_path_factory.mktemp("good")
    assert main(["simulate", "--wisps", "1", "--seconds", "4", "--out", str(d / "capture.bin")]) == 0
    assert main(["record", "--source", "sim:?wisps=1", "--out", str(d / "session.wlog"), "--seconds", "1"]) == 0
    assert main(["rig", "fixture", "--sensor", "1", "--out", str(d / "fix")]) == 0
    cal = str(d / "cal.json")
    assert main(["calibrate", "accel", str(d / "fix.csv"), "--sensor", "1", "--out", cal]) == 0
    assert main(["calibrate", "gyro", "--cal", cal, "--poses", str(d / "fix.csv"), "--out", cal]) == 0
    assert main(["calibrate", "apply", "--cal", cal, str(d / "fix.csv"), "--out", str(d / "calibrated.csv")]) == 0
    shutil.copy(MODEL, d / "model.onnx")
    shutil.copy(PROFILE, d / "profile.toml")
    return d


KINDS = {"csv": "fix.csv", "calibrated": "calibrated.csv", "cal": "cal.json", "log": "session.wlog",
         "capture": "capture.bin", "model": "model.onnx", "profile": "profile.toml", "dataset": "dataset"}


def bad_file(kind: str, how: str, good: Path, folder: Path) -> Path:
    """A bad stand-in for a file of ``kind``."""
    rng = np.random.default_rng([len(kind), len(how), 7])  # seeded: the same bytes every run
    path = folder / f"bad-{how}{Path(KINDS[kind]).suffix}"
    source = (good / KINDS[kind]).read_bytes() if (good / KINDS[kind]).is_file() else b"take"
    if how == "missing":
        return path
    if how == "folder":
        path.mkdir()
        return path
    data = {"empty": b"",
            "truncated": source[: len(source) // 3],
            "binary": rng.integers(0, 256, 3000, dtype=np.uint8).tobytes(),
            "wrong-kind": (good / ("cal.json" if kind != "cal" else "fix.csv")).read_bytes()}[how]
    path.write_bytes(data)
    return path


def commands(slot: Path, good: Path, out: Path) -> dict[str, tuple[str, list[str]]]:
    """Each command with ``slot`` (the bad file) where a file of a kind goes: name -> (kind, argv)."""
    g = {k: str(good / v) for k, v in KINDS.items()}
    s, o = str(slot), str(out)
    return {
        "export log": ("log", ["export", s, "--csv", o]),
        "export capture": ("capture", ["export", s, "--csv", o]),
        "replay": ("log", ["replay", s, "--fast"]),
        "calibrate accel": ("csv", ["calibrate", "accel", s, "--out", o]),
        "calibrate gyro --poses": ("csv", ["calibrate", "gyro", "--cal", g["cal"], "--poses", s, "--out", o]),
        "calibrate gyro --cal": ("cal", ["calibrate", "gyro", "--cal", s, "--poses", g["csv"], "--out", o]),
        "calibrate mag": ("csv", ["calibrate", "mag", s, "--out", o]),
        "calibrate apply IN": ("csv", ["calibrate", "apply", "--cal", g["cal"], s, "--out", o]),
        "calibrate apply --cal": ("cal", ["calibrate", "apply", "--cal", s, g["csv"], "--out", o]),
        "calibrate report": ("cal", ["calibrate", "report", "--cal", s, "--accel", g["csv"], "--out", o]),
        "fuse": ("calibrated", ["fuse", s, "--out", o]),
        "fuse --cal": ("cal", ["fuse", g["csv"], "--cal", s, "--out", o]),
        "fuse --live": ("calibrated", ["fuse", s, "--out", o, "--live"]),
        "calibrate noise": ("csv", ["calibrate", "noise", s, "--cal", g["cal"], "--out", o]),
        "calibrate noise --cal": ("cal", ["calibrate", "noise", g["csv"], "--cal", s, "--out", o]),
        "gait": ("calibrated", ["gait", s, "--out", o]),
        "gait --cal": ("cal", ["gait", g["csv"], "--cal", s, "--out", o]),
        "recognize --model": ("model", ["recognize", "--model", s, "--input", g["calibrated"], "--out", o]),
        "recognize --input": ("calibrated", ["recognize", "--model", g["model"], "--input", s, "--out", o]),
        "profile show": ("profile", ["profile", "show", s]),
        "profile validate": ("profile", ["profile", "validate", s]),
        "profile diff": ("profile", ["profile", "diff", s, g["profile"]]),
        "profile set": ("profile", ["profile", "set", s, "pointer.gain_px_per_deg", "10"]),
        "run --profile": ("profile", ["run", "--profile", s, "--source", "sim:", "--output", "dry-run",
                                      "--seconds", "1", "--no-hotkeys"]),
        "run --source replay": ("log", ["run", "--profile", g["profile"], "--source", f"replay:{s}",
                                        "--output", "dry-run", "--fast", "--no-hotkeys"]),
        "rom --cal": ("cal", ["rom", "--source", f"replay:{g['log']}", "--sensor", "1", "--cal", s]),
        "evaluate --model": ("model", ["evaluate", "--model", s, "--data", str(good)]),
        "evaluate --data": ("dataset", ["evaluate", "--model", g["model"], "--data", s]),
    }


HOWS = ("missing", "empty", "truncated", "binary", "wrong-kind", "folder")
NAMES = list(commands(Path("x"), Path("g"), Path("o")))


def fingerprint(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` and its content's hash."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def call(capsys, argv: list[str]) -> tuple[int, str, str]:
    try:
        code = main(argv)
    except SystemExit as stop:  # argparse refusing an argument
        code = stop.code
    out, err = capsys.readouterr()
    return code, out, err


def one_line_refusal(code: int, err: str, job: str) -> None:
    lines = [line for line in err.strip().splitlines() if line]
    assert code != 0
    assert "Traceback" not in err and len(lines) >= 1
    assert lines[-1].startswith(f"hmi {job}: ") or "error: argument" in lines[-1], err
    assert len([line for line in lines if line.startswith("hmi ")]) == 1, err


@pytest.mark.parametrize("how", HOWS)
@pytest.mark.parametrize("name", NAMES)
def test_every_command_refuses_bad_files_in_one_line(good, tmp_path, capsys, monkeypatch, name, how):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    work = tmp_path / "work"
    work.mkdir()
    before_good = fingerprint(good)
    kind, _ = commands(Path("x"), good, work / "out")[name]
    slot = bad_file(kind, how, good, work)
    out = work / ("report" if name == "calibrate report" else "out.csv" if "calibrate" not in name
                  or "apply" in name else "out.json")
    _, argv = commands(slot, good, out)[name]
    before = fingerprint(work)
    code, _, err = call(capsys, argv)
    job = argv[0]
    assert "Traceback" not in err
    if how == "truncated" and code == 0:
        # a file cut short can still be one: a log reads back every whole record, the first
        # third of a profile can be a smaller valid profile, fuse skips (and counts) a torn row
        assert kind in ("log", "capture", "profile", "calibrated"), f"{name} took a truncated {kind}"
        assert not name.startswith("gait")  # a third of a still recording has no strides
    else:
        one_line_refusal(code, err, job)
        after = fingerprint(work)
        assert after == before, f"{name} with a {how} file changed or wrote {set(after) ^ set(before)}"
    assert fingerprint(good) == before_good  # no input of any case was touched


@pytest.mark.parametrize("argv", [
    ["demo", "--seconds", "0"], ["demo", "--seconds", "-1"], ["demo", "--seconds", "nan"],
    ["run", "--profile", "head-mouse", "--source", "sim:", "--screen", "0x-5"],
    ["fuse", "IN", "--out", "OUT", "--rate", "-50"], ["fuse", "IN", "--out", "OUT", "--rate", "0"],
    ["record-gestures", "--simulate", "--data", "D", "--gestures", "nod", "--takes", "0", "--sensor", "1"],
    ["record-gestures", "--simulate", "--data", "D", "--gestures", "../escaped", "--sensor", "1"],
    ["calibrate", "accel", "IN", "--out", "OUT", "--gravity", "98.1"],
    ["calibrate", "accel", "IN", "--out", "OUT", "--sensor", "x"],
    ["monitor", "--wisps", "16"], ["simulate", "--loss", "1.5"],
    ["rom", "--simulate", "--sensor", "300"],
])
def test_bad_numbers_and_names_are_refused_before_any_work(tmp_path, capsys, monkeypatch, argv):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    monkeypatch.chdir(tmp_path)
    code, _, err = call(capsys, argv)
    lines = err.strip().splitlines()
    assert code == 2 and "Traceback" not in err
    assert lines[-1].startswith(f"hmi {argv[0]}") or "error: argument" in lines[-1]
    assert list(tmp_path.iterdir()) == []  # nothing made, not even the data home


def test_every_existing_output_is_kept_without_force(good, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    g = {k: str(good / v) for k, v in KINDS.items()}
    before_good = fingerprint(good)
    out = tmp_path / "existing"
    for argv in (["export", g["log"], "--csv", str(out)],
                 ["calibrate", "apply", "--cal", g["cal"], g["csv"], "--out", str(out)],
                 ["fuse", g["calibrated"], "--out", str(out)],
                 ["recognize", "--model", g["model"], "--input", g["calibrated"], "--out", str(out)],
                 ["simulate", "--seconds", "1", "--out", str(out)],
                 ["record", "--source", "sim:", "--out", str(out), "--seconds", "1"],
                 ["rig", "fixture", "--out", str(out).removesuffix(".csv")],
                 ["demo", "--seconds", "1", "--output", "dry-run", "--actions", str(out)]):
        target = Path(str(out) + ".csv") if argv[0] == "rig" else out
        target.write_text("kept\n")
        code, _, err = call(capsys, argv)
        assert code == 2 and "exists already" in err and "--force" in err, (argv, err)
        assert target.read_text() == "kept\n"
        target.unlink()
    assert fingerprint(good) == before_good
    assert not [p for p in tmp_path.iterdir() if p.name != "home" and os.path.exists(p)]
