"""`hmi calibrate` as a user runs it, on the project's rigs and on recordings made outside
the project (written here by a generator that shares no code with the simulator)."""

import csv
import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hmi.cli import main

G = 9.81


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def rig_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rigs")

    def rig(*argv):
        assert main(["rig", *map(str, argv), "--sensor", "4", "--seed", "3"]) == 0

    rig("fixture", "--out", folder / "fix")
    for k in (0, 3, 6, 9, 12, 15):
        rig("pendulum", "--orientation", k, "--out", folder / f"p{k}")
    rig("hand", "--feedback", "--out", folder / "hand")
    for m in ("z-up", "x-up", "y-up"):
        rig("gimbal", "--mounting", m, "--out", folder / f"g{m}")
    return folder


def pendulum_args(folder):
    return [x for k in (0, 3, 6, 9, 12, 15) for x in ("--run", folder / f"p{k}.csv", folder / f"p{k}.enc.csv")]


def test_the_whole_procedure_on_the_rigs(rig_files, tmp_path, capsys):
    f, cal = rig_files, tmp_path / "cal.json"
    code, out, _ = run(capsys, "calibrate", "accel", f / "fix.csv", "--out", cal)
    assert code == 0 and "18 still poses" in out
    code, out, _ = run(capsys, "calibrate", "gyro", "--cal", cal, *pendulum_args(f), "--out", cal)
    assert code == 0 and "6 pendulum runs" in out
    code, out, _ = run(capsys, "calibrate", "mag", f / "hand.csv", "--cal", cal, "--align",
                       f / "fix.csv", "--out", cal)
    assert code == 0 and "aligned to the accelerometer" in out
    stored = json.loads(cal.read_text())
    truth = json.loads((f / "fix.truth.json").read_text())
    assert stored["format"] == "wisp-hmi calibration" and stored["version"] == 1
    for section, key in (("accelerometer", "acc"), ("gyroscope", "gyro")):
        product = np.array(stored[section]["matrix"]) @ np.array(truth[key]["counts_per_unit"])
        np.testing.assert_allclose(product, np.eye(3), atol=2e-3)
        assert stored[section]["provenance"]["sources"]
    out_csv = tmp_path / "p3cal.csv"
    code, out, _ = run(capsys, "calibrate", "apply", "--cal", cal, f / "p3.csv", "--out", out_csv)
    assert code == 0 and "gyroscope bias from the rest" in out
    with open(out_csv) as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0])[:10] == ["t_s", "acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z",
                                  "mag_x", "mag_y", "mag_z"]
    assert list(rows[0])[10:] == ["acc_x_mps2", "acc_y_mps2", "acc_z_mps2", "gyro_x_dps",
                                  "gyro_y_dps", "gyro_z_dps", "mag_x_norm", "mag_y_norm", "mag_z_norm"]
    with open(f / "p3.truth.csv") as fh:
        truth_rows = list(csv.DictReader(fh))
    err = [float(r["gyro_x_dps"]) - float(t["gyro_x_dps"]) for r, t in zip(rows, truth_rows)]
    assert np.sqrt(np.mean(np.square(err))) < 0.3
    acc = np.array([[float(r[f"acc_{a}_mps2"]) for a in "xyz"] for r in rows[:40]])
    assert np.linalg.norm(acc, axis=1).mean() == pytest.approx(G, abs=0.01)
    mag = np.array([[float(r[f"mag_{a}_norm"]) for a in "xyz"] for r in rows])
    assert np.linalg.norm(mag, axis=1).mean() == pytest.approx(1.0, abs=0.01)

    report = tmp_path / "report"
    code, out, _ = run(capsys, "calibrate", "report", "--cal", cal, "--accel", f / "fix.csv",
                       *pendulum_args(f), "--mag", f / "hand.csv",
                       *[x for m in ("z-up", "x-up", "y-up")
                         for x in ("--gimbal", m, f / f"g{m}.csv", f / f"g{m}.enc.csv")],
                       "--out", report)
    assert code == 0
    assert {p.name for p in report.iterdir()} == {"report.md", "accel_poses.png",
                                                  "gyro_pendulum.png", "mag_coverage.png"}
    text = (report / "report.md").read_text()
    assert "| Gyro mean error (°/s) |" in text and "| Mag. mean error |" in text
    code, _, err = run(capsys, "calibrate", "report", "--cal", cal, "--accel", f / "fix.csv",
                       "--out", report)
    assert code == 2 and "exists already" in err and (report / "report.md").read_text() == text


def test_gyroscope_without_a_pendulum_from_the_command_line(rig_files, tmp_path, capsys):
    cal = tmp_path / "cal.json"
    run(capsys, "calibrate", "accel", rig_files / "fix.csv", "--out", cal)
    code, out, _ = run(capsys, "calibrate", "gyro", "--cal", cal, "--poses", rig_files / "fix.csv",
                       "--out", cal)
    assert code == 0 and "17 moves" in out
    # a pendulum fit is another method: it does not silently replace this one
    code, _, err = run(capsys, "calibrate", "gyro", "--cal", cal, *pendulum_args(rig_files), "--out", cal)
    assert code == 2 and "made another way" in err and "--keep-worse" in err


def test_a_failed_fit_writes_nothing_and_a_worse_fit_keeps_the_old(rig_files, tmp_path, capsys):
    cal = tmp_path / "cal.json"
    head = (rig_files / "fix.csv").read_text().splitlines()
    short = tmp_path / "short.csv"
    short.write_text("\n".join(head[:1 + 40 * 30]) + "\n")  # 30 s: only a few poses
    code, _, err = run(capsys, "calibrate", "accel", short, "--out", cal)
    assert code == 2 and "need at least" in err and not cal.exists()
    assert list(tmp_path.iterdir()) == [short]  # no temporary file left behind

    run(capsys, "calibrate", "accel", rig_files / "fix.csv", "--out", cal)
    before = cal.read_text()
    noisy = tmp_path / "noisy.csv"
    rng = np.random.default_rng(5)
    lines = [head[0]] + [",".join([r.split(",")[0]] + [str(int(v) + int(rng.integers(-3, 4)))
                                                       for v in r.split(",")[1:]]) for r in head[1:]]
    noisy.write_text("\n".join(lines) + "\n")
    code, _, err = run(capsys, "calibrate", "accel", noisy, "--out", cal)
    assert code == 2 and "worse than the stored one" in err and cal.read_text() == before
    code, _, err = run(capsys, "calibrate", "accel", noisy, "--out", cal, "--force")
    assert code == 2 and "--keep-worse" in err and cal.read_text() == before  # --force is for --out
    code, _, _ = run(capsys, "calibrate", "accel", noisy, "--out", cal, "--keep-worse")
    assert code == 0 and cal.read_text() != before


@pytest.mark.parametrize("content, message", [
    ("t_s,acc_x,acc_y\n0,1,2\n1,1,2\n", "has no column acc_z"),
    ("time,acc_x,acc_y,acc_z\n0,1,2,3\n", "first column must be t_s"),
    ("t_s,acc_x,acc_y,acc_z\n0,1,2,3\n0.1,nan,2,3\n", "line 3: acc_x is NaN"),
    ("t_s,acc_x,acc_y,acc_z\n0,1,2,3\n0,1,2,3\n", "t_s does not increase"),
    ("t_s,acc_x,acc_y,acc_z\n0,1,2,x\n", "line 2: column acc_z is not a number"),
    ("", "is empty"),
])
def test_bad_recordings_get_a_clear_message(tmp_path, capsys, content, message):
    bad = tmp_path / "bad.csv"
    bad.write_text(content)
    code, _, err = run(capsys, "calibrate", "accel", bad, "--out", tmp_path / "cal.json")
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "cal.json").exists()


def test_encoder_file_that_does_not_overlap(rig_files, tmp_path, capsys):
    cal = tmp_path / "cal.json"
    run(capsys, "calibrate", "accel", rig_files / "fix.csv", "--out", cal)
    enc = tmp_path / "far.enc.csv"
    rows = (rig_files / "p0.enc.csv").read_text().splitlines()
    enc.write_text(rows[0] + "\n" + "\n".join(
        f"{float(r.split(',')[0]) + 5000:.6f},{r.split(',')[1]}" for r in rows[1:400]) + "\n")
    code, _, err = run(capsys, "calibrate", "gyro", "--cal", cal, "--run", rig_files / "p0.csv",
                       enc, "--out", cal)
    assert code == 2 and "does not overlap" in err


def test_gyro_needs_an_accelerometer_calibration(rig_files, tmp_path, capsys):
    empty = tmp_path / "nothing.json"
    empty.write_text('{"format": "wisp-hmi calibration", "version": 1, "sensor_id": 4}')
    code, _, err = run(capsys, "calibrate", "gyro", "--cal", empty, *pendulum_args(rig_files),
                       "--out", tmp_path / "o.json")
    assert code == 2 and "no accelerometer calibration" in err and "hmi calibrate accel" in err


def test_calibration_file_that_is_not_one_is_never_overwritten(rig_files, tmp_path, capsys):
    other = tmp_path / "notes.json"
    other.write_text('{"shopping": ["milk"]}')
    code, _, err = run(capsys, "calibrate", "accel", rig_files / "fix.csv", "--out", other)
    assert code == 2 and "not a wisp-hmi calibration file" in err
    assert other.read_text() == '{"shopping": ["milk"]}'


# -- recordings made outside the project ------------------------------------------------

def write_csv(path, header, rows):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)


def outside_sensor():
    """A made-up sensor: its own biases and matrices, 100 Hz, and a column order, an extra
    column and a time origin that the simulator never uses."""
    acc_b = np.array([1990.0, 2105.0, 2010.0])
    acc_a = np.array([[80.0, 0, 0], [0.6, 86.0, 0], [-0.9, 0.5, 83.0]])  # counts per m/s^2
    gyro_b = np.array([2070.0, 2020.0, 2040.0])
    r = Rotation.from_rotvec([0.012, -0.02, 0.015]).as_matrix()
    gyro_a = np.diag([2.6, 2.8, 2.7]) @ r  # counts per deg/s
    return acc_b, acc_a, gyro_b, gyro_a


HEADER = ["t_s", "temperature_c", "gyro_z", "acc_y", "mag_x", "acc_x", "gyro_x", "mag_z",
          "acc_z", "gyro_y", "mag_y"]


def rows_for(t, acc, gyro, rng):
    acc_b, acc_a, gyro_b, gyro_a = outside_sensor()
    ac = np.rint(acc_b + acc @ acc_a.T + rng.normal(0, 0.7, acc.shape))
    gc = np.rint(gyro_b + gyro @ gyro_a.T + rng.normal(0, 0.3, gyro.shape))
    out = []
    for k in range(len(t)):
        v = {"acc_x": ac[k, 0], "acc_y": ac[k, 1], "acc_z": ac[k, 2], "gyro_x": gc[k, 0],
             "gyro_y": gc[k, 1], "gyro_z": gc[k, 2], "mag_x": 2000, "mag_y": 2000, "mag_z": 2000}
        out.append([f"{t[k]:.3f}", "21.5", *(int(v[h]) for h in HEADER[2:])])
    return out


def test_an_outside_accelerometer_recording_calibrates_as_accurately(tmp_path, capsys):
    rng = np.random.default_rng(99)
    n = 20
    k = np.arange(n) + 0.5
    phi, theta = np.arccos(1 - 2 * k / n), np.pi * (1 + 5**0.5) * k
    ups = np.column_stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)])
    t, acc = [], []
    rate = 100.0
    for i, u in enumerate(ups):
        hold = np.arange(0, 3.0, 1 / rate)
        t.append(1000.0 + i * 4.5 + hold)
        acc.append(np.tile(G * u, (len(hold), 1)))
        if i + 1 < n:  # a 1.5 s move to the next pose
            move = np.arange(0, 1.5, 1 / rate)
            w = (move / 1.5)[:, None]
            path = (1 - w) * u + w * ups[i + 1]
            t.append(1000.0 + i * 4.5 + 3.0 + move)
            acc.append(G * path / np.linalg.norm(path, axis=1, keepdims=True) + 0.5 * np.sin(8 * move)[:, None])
    t, acc = np.concatenate(t), np.vstack(acc)
    path = tmp_path / "outside.csv"
    write_csv(path, HEADER, rows_for(t, acc, np.zeros_like(acc), rng))
    cal = tmp_path / "cal.json"
    code, out, err = run(capsys, "calibrate", "accel", path, "--out", cal)
    assert code == 0, err
    assert "20 still poses" in out
    stored = json.loads(cal.read_text())["accelerometer"]
    np.testing.assert_allclose(np.array(stored["matrix"]) @ outside_sensor()[1], np.eye(3), atol=5e-4)
    np.testing.assert_allclose(stored["bias_counts"], outside_sensor()[0], atol=0.5)


def test_outside_pendulum_recordings_calibrate_as_accurately(tmp_path, capsys):
    rng = np.random.default_rng(7)
    acc_b, acc_a, _, gyro_a = outside_sensor()
    cal = tmp_path / "cal.json"
    cal.write_text(json.dumps({"format": "wisp-hmi calibration", "version": 1, "sensor_id": None,
                               "accelerometer": {"model": "given", "unit": "m/s^2",
                                                 "bias_counts": acc_b.tolist(),
                                                 "matrix": np.linalg.inv(acc_a).tolist(),
                                                 "residual_rms": 0.001}}))
    args = []
    for k in range(5):
        mount = Rotation.from_rotvec(rng.normal(0, 1.2, 3))
        rate = 50.0
        t = np.arange(0, 18, 1 / rate)

        def angle(tt):
            tau = np.clip(tt - 3.0, 0, None)
            return np.radians(70) * np.sin(2 * np.pi * 0.7 * tau) * np.exp(-tau / 9)

        h = 1e-4
        omega = np.degrees((angle(t + h) - angle(t - h)) / (2 * h))
        axis = mount.inv().apply([1.0, 0, 0])  # the horizontal shaft, in the sensor frame
        orient = Rotation.from_rotvec(np.outer(angle(t), [1.0, 0, 0])) * mount
        acc = orient.inv().apply([0, 0, G])
        rec = tmp_path / f"run{k}.csv"
        write_csv(rec, HEADER, rows_for(12.0 + t, acc, np.outer(omega, axis), rng))
        te = np.arange(-2.0, 19.0, 0.01)
        enc = tmp_path / f"run{k}.enc.csv"
        write_csv(enc, ["t_s", "angle_deg"],
                  [[f"{x + 57.321:.5f}", f"{np.round(np.degrees(angle(x)) / 0.01) * 0.01:.4f}"] for x in te])
        args += ["--run", rec, enc]
    code, out, err = run(capsys, "calibrate", "gyro", "--cal", cal, *args, "--out", cal)
    assert code == 0, err
    stored = json.loads(cal.read_text())["gyroscope"]
    np.testing.assert_allclose(np.array(stored["matrix"]) @ gyro_a, np.eye(3), atol=2e-3)
    offsets = stored["provenance"]["clock_offsets_s"]
    np.testing.assert_allclose(offsets, 57.321 - 12.0, atol=2e-3)


def test_live_magnetometer_calibration_refuses_poor_coverage(tmp_path, capsys):
    """Live mode records through the real source path; ordinary head motion is not a
    calibration rotation, so the fit is refused and no calibration is written."""
    out = tmp_path / "live.json"
    code, text, err = run(capsys, "calibrate", "mag", "--source", "sim:?wisps=2&seed=1&seconds=4",
                          "--sensor", "2", "--out", out)
    assert code == 2 and "came only within" in err and "rotate again" in err
    assert not out.exists()
    rec = tmp_path / "live.mag-rotation.csv"
    assert rec.exists() and len(rec.read_text().splitlines()) == 1 + 4 * 40
    assert "closest to north" in text


def test_magnetometer_from_the_hand_rig_without_feedback(rig_files, tmp_path, capsys):
    assert main(["rig", "hand", "--sensor", "4", "--seed", "3", "--out", str(tmp_path / "h")]) == 0
    code, out, _ = run(capsys, "calibrate", "mag", tmp_path / "h.csv", "--method", "minmax",
                       "--out", tmp_path / "m.json")
    assert code == 0 and "min/max (paper)" in out


def test_an_outside_magnetometer_recording_calibrates_as_accurately(tmp_path, capsys):
    """25 Hz, its own hard and soft iron, a 48 uT field dipping 65 degrees, tumbling."""
    rng = np.random.default_rng(11)
    t = np.arange(0, 60, 0.04)
    turns = Rotation.from_rotvec(np.cumsum(rng.normal(0, 0.08, (len(t), 3)), axis=0))
    field = 48.0 * np.array([np.cos(np.radians(65)), 0, -np.sin(np.radians(65))])
    truth = turns.inv().apply(field)
    soft = np.array([[9.5, 0.4, -0.2], [0.4, 10.6, 0.3], [-0.2, 0.3, 9.9]])  # counts per uT
    hard = np.array([2150.0, 1930.0, 2075.0])
    counts = np.rint(hard + truth @ soft.T + rng.normal(0, 1.2, truth.shape))
    header = ["t_s", "mag_y", "mag_x", "mag_z", "note"]
    rows = [[f"{a + 500:.3f}", int(c[1]), int(c[0]), int(c[2]), "x"] for a, c in zip(t, counts)]
    path = tmp_path / "mag.csv"
    write_csv(path, header, rows)
    out = tmp_path / "cal.json"
    code, text, err = run(capsys, "calibrate", "mag", path, "--out", out)
    assert code == 0, err
    assert "ellipsoid" in text
    stored = json.loads(out.read_text())["magnetometer"]
    m = (counts - np.array(stored["bias_counts"])) @ np.array(stored["matrix"]).T
    assert np.abs(np.linalg.norm(m, axis=1) - 1).mean() < 0.01
    # directions right up to one constant rotation (without --align the frame is the chip's)
    u, _, vt = np.linalg.svd((truth / 48.0).T @ m)
    best = m @ (u @ vt).T
    angle = np.degrees(np.arccos(np.clip(np.sum(best * truth / 48.0, 1) / np.linalg.norm(best, axis=1), -1, 1)))
    assert angle.mean() < 0.5


def test_a_calibration_file_belongs_to_one_sensor(rig_files, tmp_path, capsys):
    f, cal = rig_files, tmp_path / "cal.json"
    assert run(capsys, "calibrate", "accel", f / "fix.csv", "--sensor", "4", "--out", cal)[0] == 0
    before = cal.read_bytes()
    code, _, err = run(capsys, "calibrate", "accel", f / "fix.csv", "--sensor", "2", "--force",
                       "--out", cal)
    assert code == 2 and "is sensor 4's calibration" in err and "is sensor 2" in err
    assert cal.read_bytes() == before
    out = tmp_path / "o.csv"
    code, _, err = run(capsys, "calibrate", "apply", "--cal", cal, f / "fix.csv", "--sensor", "2",
                       "--out", out)
    assert code == 2 and "sensor 4's calibration" in err and not out.exists()
    assert run(capsys, "calibrate", "apply", "--cal", cal, f / "fix.csv", "--sensor", "4",
               "--out", out)[0] == 0
    # an update in place keeps the version it replaced
    assert run(capsys, "calibrate", "accel", f / "fix.csv", "--sensor", "4", "--model", "8",
               "--keep-worse", "--out", cal)[0] == 0
    assert (tmp_path / "cal.json.bak").read_bytes() == before


def test_a_fit_past_its_quality_limit_is_not_stored(rig_files, tmp_path, capsys):
    f, cal = rig_files, tmp_path / "cal.json"
    assert run(capsys, "calibrate", "accel", f / "fix.csv", "--out", cal)[0] == 0
    before = cal.read_bytes()
    # each run paired with another run's encoder file: the fit cannot describe the gyroscope
    swapped = [x for k, j in ((0, 3), (3, 6), (6, 9), (9, 12), (12, 15), (15, 0))
               for x in ("--run", f / f"p{k}.csv", f / f"p{j}.enc.csv")]
    code, _, err = run(capsys, "calibrate", "gyro", "--cal", cal, *swapped, "--out", cal)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "past its limit 5 deg/s" in err and "encoder file from another run" in err
    assert "--accept-poor-fit" in err and cal.read_bytes() == before
    code, out, _ = run(capsys, "calibrate", "gyro", "--cal", cal, *swapped, "--out", cal,
                       "--accept-poor-fit")
    assert code == 0 and json.loads(cal.read_text())["gyroscope"]["residual_rms"] > 5


def test_calibration_outputs_are_checked_before_any_work(rig_files, tmp_path, capsys):
    f, cal, other = rig_files, tmp_path / "cal.json", tmp_path / "other.json"
    assert run(capsys, "calibrate", "accel", f / "fix.csv", "--out", cal)[0] == 0
    assert run(capsys, "calibrate", "accel", f / "fix.csv", "--model", "8", "--out", other)[0] == 0
    kept = other.read_bytes()
    # --cal A --out B: B is replaced only with --force (and then holds A's sections and the new fit)
    code, _, err = run(capsys, "calibrate", "gyro", "--cal", cal, *pendulum_args(f), "--out", other)
    assert code == 2 and "not the --cal file being extended" in err and other.read_bytes() == kept
    assert run(capsys, "calibrate", "gyro", "--cal", cal, *pendulum_args(f), "--out", other,
               "--force")[0] == 0
    stored = json.loads(other.read_text())
    assert stored["accelerometer"] == json.loads(cal.read_text())["accelerometer"]
    assert "gyroscope" in stored
    # never over an input, not even with --force
    recording = (f / "fix.csv").read_bytes()
    code, _, err = run(capsys, "calibrate", "accel", f / "fix.csv", "--out", f / "fix.csv", "--force")
    assert code == 2 and "also an input" in err and (f / "fix.csv").read_bytes() == recording
    with pytest.raises(SystemExit) as stop:
        run(capsys, "calibrate", "accel", f / "fix.csv", "--gravity", "nan", "--out", cal)
    assert stop.value.code == 2 and "local gravity" in capsys.readouterr().err


def test_the_command_line_offers_the_gimbal_mountings_the_fit_and_the_rig_know():
    from hmi.calibration import GIMBAL_MOUNTING_NAMES
    from hmi.calibration.magnetometer import GIMBAL_MOUNTINGS
    from hmi.simulator.rigs import GIMBAL_MOUNTINGS as RIG_MOUNTINGS

    assert tuple(GIMBAL_MOUNTINGS) == GIMBAL_MOUNTING_NAMES == tuple(RIG_MOUNTINGS)
