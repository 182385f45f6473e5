"""Profiles: the examples validate, errors name file, line and field, set keeps comments."""

import shutil
from pathlib import Path

import pytest

from hmi.cli import main
from hmi.profiles.schema import ProfileError, load

EXAMPLES = sorted((Path(__file__).parent.parent / "profiles").glob("*.toml"))


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_every_example_profile_is_valid(path, capsys):
    code, out, _ = run(capsys, "profile", "validate", path)
    assert code == 0 and "is a valid profile" in out


def test_examples_cover_the_documented_users():
    assert {p.stem for p in EXAMPLES} >= {"head-mouse", "one-wrist", "two-sensor", "single-switch"}


@pytest.mark.parametrize("edit, message", [
    (("gain_px_per_deg = 14.0", "gain_px_per_deg = 900.0"),
     "line 36: pointer.gain_px_per_deg is 900.0; it must be between 0.1 and 200"),
    (('site = "head"', 'site = "elbow"'), "line 7: sensors[0].site is 'elbow'; choose one of"),
    (('action = "click"\nbutton = "left"', 'action = "klick"\nbutton = "left"'),
     "line 17: bindings[0].action is 'klick'"),
    (("dead_zone_dps = 2.5", "dead_zone_dps = 2.5\nspeed = 3"), "line 38: pointer.speed is not a field"),
    (("schema = 1", "schema = 2"), "schema 2; this wisp-hmi reads schema 1"),
    (("start_paused = true", "start_paused = yes"), "not valid TOML"),
    (('key = "enter"', 'key = ""'), "bindings[2] (circle -> key) needs key"),
])
def test_errors_name_the_file_line_and_field(tmp_path, capsys, edit, message):
    path = tmp_path / "p.toml"
    text = (Path(__file__).parent.parent / "profiles" / "head-mouse.toml").read_text()
    assert edit[0] in text
    path.write_text(text.replace(edit[0], edit[1], 1))
    code, _, err = run(capsys, "profile", "validate", path)
    assert code == 2 and message in err and str(path) in err
    assert len(err.strip().splitlines()) == 1


def test_set_keeps_comments_and_refuses_invalid_values(tmp_path, capsys):
    path = tmp_path / "p.toml"
    shutil.copy(Path(__file__).parent.parent / "profiles" / "head-mouse.toml", path)
    code, out, _ = run(capsys, "profile", "set", path, "pointer.gain_px_per_deg", "9.5")
    assert code == 0 and "14.0 -> 9.5" in out
    text = path.read_text()
    assert "# below this the pointer stays still (tremor)" in text and "gain_px_per_deg = 9.5" in text
    assert load(str(path))["pointer"]["gain_px_per_deg"] == 9.5
    run(capsys, "profile", "set", path, "bindings[2].key", "space")
    assert load(str(path))["bindings"][2]["key"] == "space"
    before = path.read_text()
    code, _, err = run(capsys, "profile", "set", path, "pointer.gain_px_per_deg", "-3")
    assert code == 2 and "between 0.1 and 200" in err and path.read_text() == before
    code, _, err = run(capsys, "profile", "set", path, "bindings[9].key", "a")
    assert code == 2 and "no bindings[9]" in err


def test_show_and_diff(tmp_path, capsys):
    head = Path(__file__).parent.parent / "profiles" / "head-mouse.toml"
    code, out, _ = run(capsys, "profile", "show", head)
    assert code == 0 and "pointer.gain_px_per_deg = 14.0" in out
    assert "pointer.max_speed_px_per_s = 1500.0   # default" in out
    other = tmp_path / "b.toml"
    other.write_text(head.read_text().replace("gain_px_per_deg = 14.0", "gain_px_per_deg = 10.0"))
    code, out, _ = run(capsys, "profile", "diff", head, other)
    assert code == 0 and out.strip() == "pointer.gain_px_per_deg: 14.0 -> 10.0"


def test_missing_profile(capsys):
    with pytest.raises(ProfileError, match="no profile at"):
        load("/nonexistent/p.toml")
