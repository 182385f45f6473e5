"""hmi gait: strides and gait events, on real motion-capture-scored data and a simulated walk."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np
import pytest

from hmi.app.gait import analyse
from hmi.cli import main
from hmi.gait.events import detect
from hmi.gait.scoring import match, score
from hmi.simulator.walker import WalkingUser

DATA = Path(__file__).parent / "data" / "gaitmap"


def _walk():
    a = np.genfromtxt(DATA / "left_foot_14s.csv", delimiter=",", names=True)
    ref = np.genfromtxt(DATA / "left_foot_14s.strides.csv", delimiter=",", names=True)
    return a["t_s"], np.column_stack([a[f"gyro_{c}_dps"] for c in "xyz"]), ref


@pytest.mark.parametrize("average", [1, 5])
def test_real_walk_meets_the_targets_at_its_rate_and_at_40_hz(average):
    t_s, gyro, ref = _walk()
    if average > 1:  # as a 40 Hz sensor sees it: the mean of every 5 samples (40.96 Hz)
        n = len(t_s) // average * average
        t_s = t_s[:n].reshape(-1, average).mean(axis=1)
        gyro = gyro[:n].reshape(-1, average, 3).mean(axis=1)
    events, _, said = analyse(t_s, gyro, "foot", None)
    assert "sagittal axis" in said
    sc = score(events, ref["ic_s"], ref["tc_s"])
    assert sc.found == len(ref)  # every reference stride, one to one within 100 ms
    assert sc.ic_mae_s <= 0.030 and sc.tc_mae_s <= 0.050 and sc.stride_time_mae_s <= 0.020
    # the stride rows are consistent: stance + swing = stride, the terminal contact inside
    for s in events.strides:
        assert s.ic_s < s.tc_s < s.next_ic_s
        assert s.stance_time_s + s.swing_time_s == pytest.approx(s.stride_time_s)


def test_the_given_axis_and_the_found_axis_agree():
    t_s, gyro, ref = _walk()
    found, _, _ = analyse(t_s, gyro, "foot", None)
    given, _, said = analyse(t_s, gyro, "foot", "-y")  # gaitmap's foot frame: y points left
    assert "given" in said
    a = np.array([s.ic_s for s in found.strides])
    b = np.array([s.ic_s for s in given.strides])
    assert len(a) == len(b) and np.abs(a - b).max() < 0.02
    wrong, _, _ = analyse(t_s, gyro, "foot", "y")  # the swing upside down: not the same events
    assert score(wrong, ref["ic_s"], ref["tc_s"]).found < len(ref) // 2


@pytest.mark.parametrize("site", ["foot", "shank"])
def test_the_simulated_walker_events_are_found_from_its_exact_motion(site):
    walker = WalkingUser(np.random.default_rng(4), site=site, strides=12)
    t = np.arange(0.0, walker.end_s, 1 / 40.0)
    truth = walker.truth(t)
    events = detect(t, -truth.gyro_dps[:, 1], site)  # the segment's left axis: swing positive
    sc = score(events, walker.ic_s, walker.tc_s)
    assert sc.found == len(walker.ic_s) and sc.extra == 0
    assert sc.ic_mae_s < 0.015 and sc.tc_mae_s < 0.015


def test_match_is_one_to_one_within_the_tolerance():
    got = match(np.array([1.0, 1.05, 2.5, np.nan]), np.array([1.04, 2.0, 2.45]))
    assert got == {0: pytest.approx(1.05), 2: pytest.approx(2.5)}  # nearest, each used once


def test_gait_command_on_a_recording_writes_strides_plot_and_a_session(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    out, png = tmp_path / "strides.csv", tmp_path / "walk.png"
    assert main(["gait", str(DATA / "left_foot_14s.csv"), "--out", str(out), "--plot", str(png),
                 "--user", "ann"]) == 0
    text = capsys.readouterr().out
    assert "cadence" in text and "steps/min" in text and "stored as" in text
    rows = list(csv.DictReader(out.open()))
    assert list(rows[0]) == ["ic_s", "tc_s", "stride_time_s", "stance_time_s", "swing_time_s"]
    assert len(rows) >= 10 and png.stat().st_size > 10_000
    stored = list((tmp_path / "home" / "users" / "ann" / "gait").glob("gait-foot-*.json"))
    assert len(stored) == 1
    # the same output again is refused, untouched; --force replaces it
    before = out.read_bytes()
    assert main(["gait", str(DATA / "left_foot_14s.csv"), "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err and out.read_bytes() == before
    assert main(["gait", str(DATA / "left_foot_14s.csv"), "--out", str(out), "--force"]) == 0


def test_simulated_gait_sessions_over_days_compare(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    for seed, site in ((1, "foot"), (2, "shank")):
        assert main(["gait", "--simulate", "--site", site, "--seed", str(seed), "--user", "bo",
                     "--out", str(tmp_path / f"s{seed}.csv")]) == 0
        text = capsys.readouterr().out
        assert "simulated, against the simulator's events: 31 of 31" in text
    assert main(["gait-history", "--user", "bo", "--plot", str(tmp_path / "h.png")]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:3] == ["date", "site", "strides"]
    assert [ln.split()[1] for ln in lines[1:3]] == ["foot", "shank"]
    assert os.path.getsize(tmp_path / "h.png") > 10_000
    assert main(["gait-history", "--user", "bo", "--site", "shank"]) == 0
    assert len(capsys.readouterr().out.splitlines()) == 2


def test_gait_refuses_what_it_cannot_use(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    out = tmp_path / "s.csv"
    assert main(["gait", "--out", str(out)]) == 2
    assert "either a recording" in capsys.readouterr().err
    assert main(["gait", str(DATA / "left_foot_14s.csv"), "--simulate", "--out", str(out)]) == 2
    assert "either a recording" in capsys.readouterr().err
    still = tmp_path / "still.csv"
    t = np.arange(0, 20, 0.025)
    with still.open("w") as f:
        f.write("t_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyro_x_dps,gyro_y_dps,gyro_z_dps\n")
        rng = np.random.default_rng(0)
        for ti in t:
            g = rng.normal(0, 0.2, 3)
            f.write(f"{ti:.3f},0,0,9.81,{g[0]:.3f},{g[1]:.3f},{g[2]:.3f}\n")
    assert main(["gait", str(still), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "no strides found" in err and "--site" in err and not out.exists()
    assert main(["gait-history", "--user", "nobody"]) == 2
    assert "no gait sessions stored" in capsys.readouterr().err
    assert main(["gait", "--simulate", "--user", "../x", "--out", str(out)]) == 2
    assert not out.exists()
    bad = tmp_path / "home" / "users" / "cy" / "gait"
    bad.mkdir(parents=True)
    (bad / "gait-foot-1.json").write_text("{not json")
    assert main(["gait-history", "--user", "cy"]) == 2
    assert "not a readable gait session" in capsys.readouterr().err
