"""The hmi command as a user runs it: captures, export, replay, record, clear errors."""

import csv
import errno
import json
import subprocess
import sys

import numpy as np
import pytest
import serial

from hmi.cli import main
from hmi.io.recording import read_log
from hmi.io.serial_port import open_error_message


def run(capsys, *argv):
    code = main(list(argv))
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
