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


def test_the_documented_field_tables_are_the_schema():
    import re

    from hmi.profiles.schema import markdown_tables

    text = (Path(__file__).parent.parent / "docs" / "profiles.md").read_text(encoding="utf-8")
    block = re.search(r"<!-- fields -->\n(.*)<!-- /fields -->", text, re.S)
    assert block and block.group(1) == markdown_tables(), \
        "docs/profiles.md's field tables are stale: paste hmi.profiles.schema.markdown_tables()"


def test_every_setting_has_one_default_the_stages_start_from():
    import dataclasses

    from hmi.actions.bindings import Binding
    from hmi.actions.engine import EngineSettings
    from hmi.actions.pointer import PointerSettings
    from hmi.actions.safety import SafetySettings
    from hmi.fusion.body import BodySite
    from hmi.live.pipeline import PipelineSettings
    from hmi.profiles import sections
    from hmi.profiles.schema import SECTIONS

    tables = {name: {k: f.default for k, f in fields.items()} for name, fields in SECTIONS.items()}
    pairs = [(PointerSettings, "pointer"), (SafetySettings, "safety"), (EngineSettings, "safety"),
             (EngineSettings, "sensitivity"), (PipelineSettings, "safety"), (PipelineSettings, "pointer"),
             (Binding, "bindings")]
    checked = 0
    for cls, section in pairs:
        for f in dataclasses.fields(cls):
            if f.name in tables[section] and f.default is not dataclasses.MISSING and f.name != "keys":
                assert f.default == tables[section][f.name], (cls.__name__, f.name)
                checked += 1
    assert checked >= 30
    assert PointerSettings().gain_x_px_per_deg == tables["pointer"]["gain_px_per_deg"]
    assert PipelineSettings(1, None, (1,)).dropout_s == tables["safety"]["dropout_release_ms"] / 1000
    assert set(sections.SITES) == {s.label for s in BodySite}
    for fields in SECTIONS.values():
        for name, f in fields.items():
            assert f.help, f"{name} has no help text"


def _rom(folder, name, turn, nod):
    import json

    folder.mkdir(parents=True, exist_ok=True)
    axes = [{"comfortable_min_deg": -turn / 2, "comfortable_max_deg": turn / 2},
            {"comfortable_min_deg": -nod / 2, "comfortable_max_deg": nod / 2}]
    (folder / name).write_text(json.dumps({"axes": axes}))


def test_rom_file_chooses_the_session_the_gains_come_from(tmp_path, monkeypatch):
    import io

    from hmi.app import live_session
    from hmi.errors import HmiError
    from hmi.feedback.events import EventStream
    from hmi.output.dry_run import DryRunOutput

    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path))
    rom = tmp_path / "users" / "r" / "rom"
    _rom(rom, "rom-head-20260101-000000.json", 40.0, 20.0)
    _rom(rom, "rom-head-20260202-000000.json", 80.0, 40.0)  # the latest
    text = (Path(__file__).parent.parent / "profiles" / "head-mouse.toml").read_text()
    path = tmp_path / "p.toml"

    def gains(rom_file):
        edited = text.replace("[sensitivity]", f'[sensitivity]\nrom_file = "{rom_file}"', 1)
        path.write_text(edited)
        built = live_session.build(load(str(path)), user="r", backend=DryRunOutput(io.StringIO()),
                                   events=EventStream(), simulated_seed=1)
        return built.pipeline.pointer.settings.gain_x_px_per_deg

    fraction = load(str(Path(__file__).parent.parent / "profiles" / "head-mouse.toml"))[
        "sensitivity"]["screen_fraction_of_rom"]
    assert gains("latest") == pytest.approx(1920 / (fraction * 80.0))
    assert gains("rom-head-20260101-000000.json") == pytest.approx(1920 / (fraction * 40.0))
    with pytest.raises(HmiError, match="no such file"):
        gains("rom-head-1999.json")
    with pytest.raises(HmiError, match="without a folder"):
        gains("../../elsewhere.json")


def test_status_line_false_shows_no_status_line(tmp_path, monkeypatch):
    import io

    from rich.console import Console

    from hmi.app import live_session
    from hmi.feedback.events import EventStream
    from hmi.output.dry_run import DryRunOutput
    from hmi.simulator.head_user import demo_system
    from hmi.simulator.source import SimulatedSource

    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path))
    text = (Path(__file__).parent.parent / "profiles" / "head-mouse.toml").read_text()
    shown = {}
    for on in (True, False):
        path = tmp_path / f"p{on}.toml"
        path.write_text(text.replace("[feedback]", f"[feedback]\nstatus_line = {str(on).lower()}", 1)
                        if "[feedback]" in text else text + f"\n[feedback]\nstatus_line = {str(on).lower()}\n")
        out = io.StringIO()
        live_session.run_live(profile_path=str(path), backend=DryRunOutput(io.StringIO()), user="s",
                              source=SimulatedSource(demo_system(seed=1, n_wisps=1), seconds=4.0,
                                                     realtime=False),
                              console=Console(file=out, width=200), events=EventStream(),
                              simulated_seed=1, hotkeys=False)
        shown[on] = out.getvalue()
    assert "mode " in shown[True] and "held:" in shown[True]
    assert "held:" not in shown[False]


@pytest.mark.parametrize("make, message", [
    (lambda d: d / "missing.toml", "no profile"),
    (lambda d: d, "is a folder: give a profile file"),
    (lambda d: (d / "bin.toml").write_bytes(b"\xff\xfe\x00") and d / "bin.toml", "is not text (UTF-8)"),
    (lambda d: (d / "t.toml").write_text("x = [") and d / "t.toml", "not valid TOML"),
])
def test_profile_commands_answer_bad_files_in_one_line(tmp_path, capsys, make, message):
    target = make(tmp_path)
    for step in ("show", "validate"):
        code, _, err = run(capsys, "profile", step, target)
        assert code == 2 and message in err and "Traceback" not in err
        assert len(err.strip().splitlines()) == 1


def test_profiles_are_found_by_name_as_run_finds_them_and_examples_are_not_edited(tmp_path, capsys,
                                                                                  monkeypatch):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path))
    code, out, _ = run(capsys, "profile", "show", "head-mouse")
    assert code == 0 and "pointer.gain_px_per_deg" in out
    example = EXAMPLES[0].read_bytes()
    code, _, err = run(capsys, "profile", "set", "head-mouse", "pointer.gain_px_per_deg", "10")
    assert code == 2 and "copy it into the user's profiles folder" in err
    assert EXAMPLES[0].read_bytes() == example
    mine = tmp_path / "users" / "default" / "profiles"
    mine.mkdir(parents=True)
    shutil.copy(Path(__file__).parent.parent / "profiles" / "head-mouse.toml", mine / "mine.toml")
    before = (mine / "mine.toml").read_text()
    code, _, _ = run(capsys, "profile", "set", "mine", "pointer.gain_px_per_deg", "10")
    assert code == 0 and "gain_px_per_deg = 10" in (mine / "mine.toml").read_text()
    assert (mine / "mine.toml.bak").read_text() == before  # the version it replaced is kept


HEAD = Path(__file__).parent.parent / "profiles" / "head-mouse.toml"


SET_ALSO = {"wink": ("bindings[1].gesture", "wink"), "blink": ("safety.pause_gesture", "blink"),
            "entr": ("bindings[2].key", "entr")}
"""Problems that ``profile set`` must refuse to write into a good profile, too."""


@pytest.mark.parametrize("edit, message", [
    (('gesture = "tilt"', 'gesture = "wink"'),
     "bindings[1].gesture = 'wink': the model default.onnx knows circle, flick, nod, shake, tilt"),
    (('pause_gesture = "shake"', 'pause_gesture = "blink"'), "safety.pause_gesture = 'blink'"),
    (('key = "enter"', 'key = "entr"'), "unknown key 'entr'"),
    (('[safety]', '[safety]\npause_hotkey = "ctrl+alt+pp"'), "safety.pause_hotkey: unknown key 'pp'"),
    (('pause_gesture = "shake"', 'pause_gesture = ""\npause_hotkey = ""'),
     "leaves the user no way to pause"),
    (('sensor = 1\n\n[[bindings]]', 'sensor = 4\n\n[[bindings]]'), "[model] sensor = 4 is not in [[sensors]]"),
    (('calibration = "calibrations/wisp-1.json"', 'calibration = "../../elsewhere/wisp-1.json"'),
     "sensors[0].calibration = '../../elsewhere/wisp-1.json' leaves the user's data folder"),
    (('calibration = "calibrations/wisp-1.json"', 'calibration = "/etc/passwd"'), "is an absolute path"),
    (('path = "default"', 'path = "../other-user/models/m.onnx"'), "model.path = '../other-user"),
    (('[safety]', '[feedback]\nevents_file = "/tmp/events.jsonl"\n\n[safety]'),
     "feedback.events_file = '/tmp/events.jsonl' is an absolute path"),
])
def test_validate_and_set_check_everything_run_would(tmp_path, capsys, monkeypatch, edit, message):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    good = tmp_path / "good.toml"
    good.write_text(HEAD.read_text())
    bad = tmp_path / "bad.toml"
    assert edit[0] in HEAD.read_text()
    bad.write_text(HEAD.read_text().replace(edit[0], edit[1], 1))
    code, _, err = run(capsys, "profile", "validate", bad)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err
    # hmi run refuses it the same way, before it opens any source or output
    code, _, err = run(capsys, "run", "--profile", bad, "--source", "sim:", "--output", "dry-run",
                       "--seconds", "1")
    assert code == 2 and message in err, err
    # profile set refuses to write the same problem into a good profile
    word = next((w for w in SET_ALSO if w in edit[1]), None)
    if word:
        before = good.read_bytes()
        code, _, err = run(capsys, "profile", "set", good, *SET_ALSO[word])
        assert code == 2 and message in err and good.read_bytes() == before  # the same check, word for word
        assert not (tmp_path / "good.toml.bak").exists()


def test_a_profile_waiting_for_its_model_says_the_gestures_were_not_checked(tmp_path, capsys,
                                                                          monkeypatch):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path))
    wrist = Path(__file__).parent.parent / "profiles" / "one-wrist.toml"
    code, out, _ = run(capsys, "profile", "validate", wrist)
    assert code == 0 and "does not exist yet (hmi train): the gesture names were not checked" in out
    assert "pause: the hotkey ctrl+alt+p" in out


def test_a_bare_name_is_the_users_profile_never_a_file_in_the_current_folder(tmp_path, capsys,
                                                                             monkeypatch):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    monkeypatch.chdir(tmp_path)
    (tmp_path / "head-mouse.toml").write_text("not = [a profile")
    (tmp_path / "mine.toml").write_text(HEAD.read_text())
    code, out, _ = run(capsys, "profile", "validate", "head-mouse")
    assert code == 0 and str(HEAD.resolve().parent) in out  # the example, not ./head-mouse.toml
    code, _, err = run(capsys, "profile", "validate", "mine")
    assert code == 2 and "give ./mine" in err
    assert run(capsys, "profile", "validate", "./mine.toml")[0] == 0
