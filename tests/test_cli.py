"""The hmi command as a user runs it: captures, export, replay, record, clear errors."""

import csv
import errno
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import serial

from hmi.cli import main
from hmi.io.recording import read_log
from hmi.io.serial_port import open_error_message


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def capture(tmp_path, capsys):
    path = tmp_path / "cap.bin"
    code, out, _ = run(capsys, "simulate", "--wisps", "3", "--seconds", "2", "--seed", "4",
                       "--loss", "0.05", "--out", str(path))
    assert code == 0 and "cap.bin" in out
    return path


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def test_capture_is_reproducible_and_has_truth_beside_it(tmp_path, capsys, capture):
    again = tmp_path / "again.bin"
    run(capsys, "simulate", "--wisps", "3", "--seconds", "2", "--seed", "4", "--loss", "0.05",
        "--out", str(again))
    assert capture.read_bytes() == again.read_bytes()
    header, rows = read_csv(str(capture) + ".truth.csv")
    assert header[:3] == ["t_s", "sensor", "sample_index"] and "gyro_x_dps" in header
    assert len(rows) == 3 * 80
    truth = json.loads(open(str(capture) + ".truth.json").read())
    assert set(truth["wisps"]) == {"1", "2", "3"}


def test_export_of_a_capture_has_the_documented_columns(tmp_path, capsys, capture):
    out = tmp_path / "cap.csv"
    code, text, _ = run(capsys, "export", str(capture), "--csv", str(out))
    assert code == 0
    header, rows = read_csv(out)
    assert header == ["t_s", "sensor", "acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y",
                      "gyro_z", "mag_x", "mag_y", "mag_z"]
    t = np.array([float(r[0]) for r in rows])
    assert np.all(np.diff(t) >= 0)  # ordered by time
    assert 0.9 * 240 < len(rows) < 240  # 5 % of packets were lost
    truth_header, truth_rows = read_csv(str(capture) + ".truth.csv")
    truth_t = {(round(float(r[0]), 4), int(r[1])) for r in truth_rows}
    assert {(round(float(r[0]), 4), int(r[1])) for r in rows} <= truth_t


def test_record_from_a_replay_exports_the_same_rows_as_the_capture(tmp_path, capsys, capture):
    log = tmp_path / "rec.wlog"
    code, _, _ = run(capsys, "record", "--source", f"replay:{capture}", "--out", str(log))
    assert code == 0
    run(capsys, "export", str(capture), "--csv", str(tmp_path / "a.csv"))
    run(capsys, "export", str(log), "--csv", str(tmp_path / "b.csv"))
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text()
    contents = read_log(str(log))
    assert contents.gaps  # the lost packets are in the log as gaps


def test_replay_fast_of_a_log_and_a_capture(tmp_path, capsys, capture):
    code, out, _ = run(capsys, "replay", "--fast", str(capture))
    assert code == 0 and "3 WISPs" in out
    log = tmp_path / "rec.wlog"
    run(capsys, "record", "--source", f"replay:{capture}", "--out", str(log))
    code, out, _ = run(capsys, "replay", "--fast", str(log))
    assert code == 0 and "3 WISPs" in out


def test_missing_port_says_what_to_do(capsys, tmp_path):
    code, _, err = run(capsys, "record", "--source", "/dev/ttyNOPE99", "--out",
                       str(tmp_path / "x.wlog"))
    assert code == 2
    assert "no serial port at /dev/ttyNOPE99" in err and "hmi ports" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.wlog").exists() or read_log(str(tmp_path / "x.wlog")).blocks == []


def test_permission_and_busy_messages():
    denied = serial.SerialException(errno.EACCES, "could not open port /dev/ttyUSB0: "
                                    "[Errno 13] Permission denied: '/dev/ttyUSB0'")
    assert "add your user to the dialout group" in open_error_message("/dev/ttyUSB0", denied)
    busy = serial.SerialException(errno.EBUSY, "could not open port: busy")
    assert "in use by another program" in open_error_message("/dev/ttyUSB0", busy)


def test_export_of_a_wrong_file_fails_clearly_and_writes_nothing(tmp_path, capsys):
    bogus = tmp_path / "notes.txt"
    bogus.write_text("this is not sensor data\n" * 100)
    out = tmp_path / "out.csv"
    code, _, err = run(capsys, "export", str(bogus), "--csv", str(out))
    assert code == 2 and "neither a wisp-hmi log nor a byte capture" in err
    assert not out.exists() and list(tmp_path.iterdir()) == [bogus]


def test_export_of_a_missing_file(tmp_path, capsys):
    code, _, err = run(capsys, "export", str(tmp_path / "none.bin"), "--csv", str(tmp_path / "o.csv"))
    assert code == 2 and "no file at" in err


def test_record_refuses_to_overwrite(tmp_path, capsys, capture):
    log = tmp_path / "keep.wlog"
    log.write_bytes(b"old")
    code, _, err = run(capsys, "record", "--source", f"replay:{capture}", "--out", str(log))
    assert code == 2 and "--force" in err and log.read_bytes() == b"old"


def test_bad_option_values_are_refused(capsys):
    with pytest.raises(SystemExit):
        main(["simulate", "--wisps", "16"])
    assert "1 to 15" in capsys.readouterr().err

def test_unknown_source_option_is_refused_before_anything_is_written(tmp_path, capsys):
    log = tmp_path / "x.wlog"
    code, _, err = run(capsys, "record", "--source", "sim:?wisp=3", "--seconds", "1", "--out",
                       str(log))
    assert code == 2
    assert "unknown option 'wisp'" in err and "known: wisps" in err
    assert not log.exists()


def test_paths_honour_wisp_hmi_home(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path))
    code, out, _ = run(capsys, "paths", "--user", "alice")
    assert code == 0 and f"recordings: {tmp_path}/users/alice/recordings" in out


def test_record_default_path_is_in_the_users_folder(tmp_path, capsys, monkeypatch, capture):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    code, _, _ = run(capsys, "record", "--source", f"replay:{capture}", "--user", "bob")
    assert code == 0
    logs = list((tmp_path / "home" / "users" / "bob" / "recordings").glob("*.wlog"))
    assert len(logs) == 1 and read_log(str(logs[0])).blocks


def test_monitor_runs_and_shows_every_sensor(tmp_path):
    log = tmp_path / "demo.wlog"
    proc = subprocess.run([sys.executable, "-m", "hmi", "monitor", "--seconds", "3", "--wisps",
                           "4", "--record", str(log)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "4 WISPs" in proc.stdout
    contents = read_log(str(log))
    assert contents.sensor_ids() == [1, 2, 3, 4]
    assert sum(len(b) for b in contents.blocks) > 4 * 40


def test_every_job_has_help(capsys):
    for job in ("demo", "run", "monitor", "simulate", "record", "replay", "export", "ports", "paths"):
        with pytest.raises(SystemExit) as exit_info:
            main([job, "--help"])
        assert exit_info.value.code == 0
        text = capsys.readouterr().out
        assert text.startswith(f"usage: hmi {job}") and len(text.split("\n\n")[1]) > 40


def test_run_says_what_is_missing(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    code, _, err = run(capsys, "run", "--profile", "no-such-profile", "--source", "sim:")
    assert code == 2 and "no profile 'no-such-profile'" in err and "head-mouse" in err
    code, _, err = run(capsys, "run", "--profile", "head-mouse", "--source", "sim:?seconds=1",
                       "--output", "dry-run", "--no-hotkeys")
    assert code == 2 and "sensor 1 has no calibration" in err and "hmi calibrate" in err
    bad = tmp_path / "bad.toml"
    bad.write_text('schema = 1\nname = "x"\n[pointer]\ngain_px_per_deg = "fast"\n')
    code, _, err = run(capsys, "run", "--profile", str(bad), "--source", "sim:")
    assert code == 2 and "line 4: pointer.gain_px_per_deg must be float" in err
    monkeypatch.setenv("WISP_HMI_OUTPUT", "wayland")
    code, _, err = run(capsys, "run", "--profile", "head-mouse", "--source", "sim:")
    assert code == 2 and "unknown output 'wayland' (from WISP_HMI_OUTPUT)" in err


def test_gesture_names_are_names(tmp_path, capsys):
    for names, message in (("../escaped", "use letters, digits"), ("wave", "cannot perform wave")):
        code, _, err = run(capsys, "record-gestures", "--simulate", "--fast", "--auto", "--sensor", "1",
                           "--takes", "1", "--gestures", names, "--data", str(tmp_path / "ds"))
        assert code == 2 and message in err
    assert not (tmp_path / "ds").exists() and not (tmp_path / "escaped").exists()


@pytest.fixture(scope="module")
def two_wisp_export(tmp_path_factory):
    """A 2-WISP capture exported with both sensors' calibrations (a CSV with a sensor column)."""
    d = tmp_path_factory.mktemp("two")
    for sid in (1, 2):
        assert main(["rig", "fixture", "--sensor", str(sid), "--out", str(d / f"fx{sid}")]) == 0
        cal = str(d / f"cal{sid}.json")
        assert main(["calibrate", "accel", str(d / f"fx{sid}.csv"), "--sensor", str(sid), "--out", cal]) == 0
        assert main(["calibrate", "gyro", "--cal", cal, "--poses", str(d / f"fx{sid}.csv"),
                     "--sensor", str(sid), "--out", cal]) == 0
    assert main(["simulate", "--wisps", "2", "--seconds", "10", "--out", str(d / "m.cap")]) == 0
    assert main(["export", str(d / "m.cap"), "--csv", str(d / "m.csv"), "--cal", str(d / "cal1.json"),
                 "--cal", str(d / "cal2.json")]) == 0
    return d


def _commands(d, out):
    model = str(Path(__file__).parent.parent / "models" / "default.onnx")
    return {"fuse": ["fuse", str(d / "m.csv"), "--out", out],
            "recognize": ["recognize", "--model", model, "--input", str(d / "m.csv"), "--out", out],
            "calibrate apply": ["calibrate", "apply", "--cal", str(d / "cal1.json"), str(d / "m.csv"),
                                "--out", out]}


@pytest.mark.parametrize("command", ["fuse", "recognize", "calibrate apply"])
def test_sensor_picks_one_wisp_the_same_way_in_every_command(two_wisp_export, tmp_path, capsys, command):
    d, out = two_wisp_export, str(tmp_path / "out.csv")
    argv = _commands(d, out)[command]
    capsys.readouterr()
    code, _, err = run(capsys, *argv)
    assert code == 2 and "holds sensors 1, 2: choose one with --sensor ID" in err
    code, _, err = run(capsys, *argv, "--sensor", "3")
    assert code == 2 and "has no rows of sensor 3: it holds 1, 2" in err and not Path(out).exists()
    code, _, err = run(capsys, *argv, "--sensor", "1")
    assert code == 0, err
    if command != "recognize":  # one output row per row of sensor 1
        assert len(Path(out).read_text().splitlines()) - 1 == 400


def test_export_sensor_writes_only_that_sensor(two_wisp_export, tmp_path, capsys):
    d = two_wisp_export
    code, _, _ = run(capsys, "export", d / "m.cap", "--csv", tmp_path / "two.csv", "--sensor", "2")
    rows = (tmp_path / "two.csv").read_text().splitlines()[1:]
    assert code == 0 and len(rows) == 400 and {r.split(",")[1] for r in rows} == {"2"}
    code, _, err = run(capsys, "export", d / "m.cap", "--csv", tmp_path / "x.csv", "--sensor", "5")
    assert code == 2 and "no samples of sensor 5: it holds 1, 2" in err and not (tmp_path / "x.csv").exists()
