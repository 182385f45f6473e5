"""The workbench's profile store and trial (hmi/app/profile_store.py, profile_trial.py) and the
screen-reach check (hmi/app/reach.py): versions, conflicts, history, rollback, bundles, the
safety net, and the refusals that keep the user in control."""

import json

import pytest

from hmi.app.profile_store import ConflictError, ProfileStore
from hmi.app.profile_trial import ProfileTrial
from hmi.app.reach import reach_problems
from hmi.errors import HmiError
from hmi.profiles import schema


@pytest.fixture
def store(tmp_path, monkeypatch):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path))
    s = ProfileStore("carer-test")
    s.copy_example("head-mouse", "mine")
    return s


def _rom(tmp_path, turn=(-30.0, 30.0), nod=(-20.0, 20.0), tilt=(-15.0, 15.0)):
    folder = tmp_path / "users" / "carer-test" / "rom"
    folder.mkdir(parents=True, exist_ok=True)
    axes = [{"name": n, "min_deg": lo - 5, "max_deg": hi + 5, "comfortable_min_deg": lo,
             "comfortable_max_deg": hi, "repetitions": 3}
            for n, (lo, hi) in (("turn", turn), ("nod", nod), ("tilt", tilt))]
    (folder / "rom-head-20261201-100000.json").write_text(json.dumps(
        {"format": "wisp-hmi rom", "version": 1, "site": "head", "complete": True, "axes": axes,
         "alignment": {}}))


def test_a_change_is_written_checked_and_kept_in_the_history(store):
    first = store.read("mine")
    saved = store.save("mine", version=first["version"], changes=[("pointer.gain_px_per_deg", 20.0)])
    assert saved["profile"]["pointer"]["gain_px_per_deg"] == 20.0
    assert "# the bundled model" in saved["text"]  # comments kept
    assert schema.load(saved["path"])["pointer"]["gain_px_per_deg"] == 20.0
    history = store.history("mine")
    assert [h["why"] for h in history][:2] == ["saved", "copied from the example head-mouse"]
    assert store.diff("mine", history[1]["id"]) == ["pointer.gain_px_per_deg: 14.0 -> 20.0"]


def test_a_write_on_an_old_version_is_a_conflict_and_changes_nothing(store):
    old = store.read("mine")
    store.save("mine", version=old["version"], changes=[("pointer.gain_px_per_deg", 20.0)])
    with pytest.raises(ConflictError, match="changed since you opened it"):
        store.save("mine", version=old["version"], changes=[("pointer.gain_px_per_deg", 30.0)])
    assert store.read("mine")["profile"]["pointer"]["gain_px_per_deg"] == 20.0


def test_an_invalid_change_is_refused_with_the_field_and_the_file_stays(store):
    before = store.read("mine")
    with pytest.raises(HmiError, match="gain_px_per_deg is 900.*between 0.1 and 200"):
        store.save("mine", version=before["version"], changes=[("pointer.gain_px_per_deg", 900.0)])
    assert store.read("mine")["text"] == before["text"]


def test_a_change_that_leaves_no_way_to_pause_is_refused(store):
    before = store.read("mine")
    with pytest.raises(HmiError, match="no way to pause"):
        store.save("mine", version=before["version"],
                   changes=[("safety.pause_gesture", ""), ("safety.pause_hotkey", "")])
    assert store.read("mine")["version"] == before["version"]


def test_rollback_brings_an_old_version_back_as_a_new_one(store):
    v1 = store.read("mine")
    v2 = store.save("mine", version=v1["version"], changes=[("pointer.dead_zone_dps", 5.0)])
    store.save("mine", version=v2["version"], changes=[("pointer.dead_zone_dps", 8.0)])
    first = store.history("mine")[-1]["id"]
    back = store.rollback("mine", first, store.read("mine")["version"])
    assert back["text"] == v1["text"]
    assert store.history("mine")[0]["why"] == f"rolled back to version {first}"


def test_an_example_is_never_edited_and_a_taken_name_never_overwritten(store):
    example = store.read("head-mouse")
    assert not example["editable"]
    with pytest.raises(HmiError, match="example that ships"):
        store.save("head-mouse", version=example["version"], changes=[])
    with pytest.raises(HmiError, match="has a profile 'mine' already"):
        store.copy_example("head-mouse", "mine")
    with pytest.raises(HmiError, match="profile name"):
        store.copy_example("head-mouse", "../escape")


def test_a_bundle_exports_and_imports_and_a_wrong_file_is_refused(store):
    bundle = store.export("mine")
    assert bundle["format"] == "wisp-hmi profile bundle" and bundle["history"]
    copy = store.import_bundle(json.loads(json.dumps(bundle)), "moved")
    assert copy["text"] == store.read("mine")["text"]
    with pytest.raises(HmiError, match="not a wisp-hmi profile bundle"):
        store.import_bundle({"name": "x"}, "other")
    broken = {**bundle, "text": bundle["text"].replace('mode = "rate"', 'mode = "fast"')}
    with pytest.raises(HmiError, match="pointer.mode is 'fast'"):
        store.import_bundle(broken, "broken")
    assert not (store.folder / "broken.toml").exists()


class _Timer:
    def __init__(self, seconds, callback):
        self.seconds, self.callback, self.cancelled = seconds, callback, False

    def cancel(self):
        self.cancelled = True


def test_a_change_on_trial_reverts_when_its_time_runs_out(store):
    timers = []
    trial = ProfileTrial(store, timer=lambda s, cb: timers.append(_Timer(s, cb)) or timers[-1])
    before = store.read("mine")
    on_trial = trial.start("mine", version=before["version"], changes=[("pointer.gain_px_per_deg", 25.0)],
                           trial_s=5.0)
    assert on_trial["profile"]["pointer"]["gain_px_per_deg"] == 25.0
    assert trial.status()["name"] == "mine" and timers[0].seconds == 5.0
    with pytest.raises(HmiError, match="a trial of mine runs"):
        trial.start("mine", version=on_trial["version"], changes=[], trial_s=5.0)
    timers[0].callback()  # the countdown ends
    assert store.read("mine")["text"] == before["text"]
    assert trial.status() is None and "ran out" in trial.last
    assert store.history("mine")[0]["why"].startswith("the trial's time ran out")


def test_a_kept_trial_stays_and_a_trial_overtaken_by_another_edit_is_not_reverted(store):
    timers = []
    trial = ProfileTrial(store, timer=lambda s, cb: timers.append(_Timer(s, cb)) or timers[-1])
    v = store.read("mine")["version"]
    kept = trial.start("mine", version=v, changes=[("pointer.gain_px_per_deg", 25.0)], trial_s=5.0)
    trial.keep()
    assert timers[0].cancelled and store.read("mine")["version"] == kept["version"]
    on_trial = trial.start("mine", version=kept["version"], changes=[("pointer.gain_px_per_deg", 30.0)],
                           trial_s=5.0)
    other = store.save("mine", version=on_trial["version"], changes=[("pointer.gain_px_per_deg", 40.0)])
    timers[1].callback()
    assert store.read("mine")["version"] == other["version"]  # the other edit is not lost
    assert "not reverted" in trial.last


def test_closing_the_workbench_reverts_a_change_still_on_trial(store):
    trial = ProfileTrial(store, timer=lambda s, cb: _Timer(s, cb))
    before = store.read("mine")
    trial.start("mine", version=before["version"], changes=[("pointer.gain_px_per_deg", 25.0)], trial_s=5.0)
    trial.close()
    assert store.read("mine")["text"] == before["text"]


def test_the_screen_must_stay_reachable_at_the_measured_range(store, tmp_path):
    _rom(tmp_path, turn=(-30.0, 30.0))
    before = store.read("mine")
    assert any("reachable at the measured range" in n for n in before["notes"])
    # the gain from the ROM spans the screen; a fixed small gain does not
    with pytest.raises(HmiError, match="could not reach the whole screen: one comfortable turn"):
        store.save("mine", version=before["version"],
                   changes=[("sensitivity.scale_from_rom", False), ("pointer.gain_px_per_deg", 10.0)])
    with pytest.raises(HmiError, match="needs 19 s to cross"):
        store.save("mine", version=before["version"], changes=[("pointer.max_speed_px_per_s", 100.0)])
    assert store.read("mine")["version"] == before["version"]


def test_reach_in_joystick_mode_needs_an_extreme_beyond_the_dead_zone():
    profile = schema.validate({"schema": 1, "name": "j", "sensors": [{"id": 1, "site": "head"}],
                               "pointer": {"mode": "joystick", "joystick_dead_zone_deg": 12.0}}, "", "j")
    rom = {"axes": [{"name": n, "comfortable_min_deg": -lo, "comfortable_max_deg": hi}
                    for n, lo, hi in (("turn", 30, 30), ("nod", 20, 20), ("tilt", 10, 25))]}
    problems, _ = reach_problems(profile, rom, (1920, 1080))
    assert len(problems) == 1 and "tilt reaches 10.0 deg one way, inside the 12 deg dead zone" in problems[0]
    profile["pointer"]["joystick_dead_zone_deg"] = 3.0
    assert reach_problems(profile, rom, (1920, 1080))[0] == []
    profile["pointer"]["mode"] = "off"
    assert reach_problems(profile, rom, (1920, 1080)) == ([], "pointer off: no screen to reach")


def test_a_preview_checks_a_change_without_writing_it(store, tmp_path):
    _rom(tmp_path)
    before = store.read("mine")
    fine = store.preview("mine", [("pointer.dead_zone_dps", 4.0)])
    assert fine["ok"] and any("reachable" in n for n in fine["notes"])
    refused = store.preview("mine", [("pointer.max_speed_px_per_s", 100.0)])
    assert not refused["ok"] and "needs 19 s to cross the screen's width" in refused["refusal"]
    assert store.read("mine")["text"] == before["text"]


def test_a_profile_that_fails_a_check_since_is_still_read_and_can_be_mended(store, tmp_path):
    slow = store.save("mine", version=store.read("mine")["version"],
                      changes=[("pointer.max_speed_px_per_s", 100.0)])  # no ROM yet: not checked
    assert slow["problem"] is None
    _rom(tmp_path)  # a range of motion measured since: that speed cannot cross the screen in 10 s
    now = store.read("mine")
    assert "needs 19 s to cross" in now["problem"] and now["profile"]["pointer"]["max_speed_px_per_s"] == 100.0
    mended = store.save("mine", version=now["version"], changes=[("pointer.max_speed_px_per_s", 1500.0)])
    assert mended["problem"] is None and any("reachable" in n for n in mended["notes"])
