"""Any sensor's counts: a 16-bit IMU at 100 Hz calibrates with --bits (and --signed), the paper's
procedures unchanged; counts that do not fit the stated width are refused with what to give."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hmi.cli import main
from hmi.simulator.motion import Sequence, hold, turn
from hmi.simulator.rigs import fixture_orientations

RATE_HZ = 100.0


def sixteen_bit_poses(tmp_path, signed: bool, seed: int = 4):
    """The 18 fixture poses held 4 s with 2-s moves, as a 16-bit chip (+-4 g in 8192 counts per g,
    +-500 deg/s in 65.5 counts per deg/s) with its own bias, scale and misalignment would count them."""
    rng = np.random.default_rng(seed)
    poses = fixture_orientations()
    order = [0, 6, 2, 10, 4, 14, 1, 8, 3, 12, 5, 16, 7, 9, 11, 13, 15, 17]
    segments = [(6.0, hold())]
    for a, b in zip(order[:-1], order[1:]):
        step = (poses[a].inv() * poses[b]).as_rotvec()
        angle = np.linalg.norm(step)
        segments += [(2.0, turn(step / angle, np.degrees(angle), 2.0)), (4.0, hold())]
    script = Sequence(poses[order[0]], segments)
    t = np.arange(int(script.duration_s * RATE_HZ)) / RATE_HZ
    truth = script.truth(t)
    zero = 0.0 if signed else 32768.0
    acc_m = (np.eye(3) + rng.normal(0, 0.01, (3, 3))) * 8192 / 9.81
    gyro_m = (np.eye(3) + rng.normal(0, 0.01, (3, 3))) * 65.5
    acc = truth.acc_mps2 @ acc_m.T + zero + rng.normal(0, 300, 3) + rng.normal(0, 4, (len(t), 3))
    gyro = truth.gyro_dps @ gyro_m.T + zero + rng.normal(0, 60, 3) + rng.normal(0, 3, (len(t), 3))
    counts = np.rint(np.hstack([acc, gyro])).astype(int)
    path = tmp_path / "imu16.csv"
    lines = ["t_s,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z"]
    lines += [f"{ti:.3f}," + ",".join(map(str, row)) for ti, row in zip(t, counts)]
    path.write_text("\n".join(lines) + "\n")
    return path, acc_m, gyro_m


@pytest.mark.parametrize("signed", [False, True])
def test_a_16_bit_imu_at_100_hz_calibrates(tmp_path, capsys, signed):
    rec, acc_m, gyro_m = sixteen_bit_poses(tmp_path, signed)
    cal = tmp_path / "cal.json"
    width = ["--bits", "16"] + (["--signed"] if signed else [])
    assert main(["calibrate", "accel", str(rec), "--out", str(cal), *width]) == 0
    out = capsys.readouterr().out
    residual = float(out.split("residual ")[1].split(" mm/s^2")[0])
    assert residual <= 2.0, out
    saved = json.loads(cal.read_text())
    assert saved["counts"] == {"bits": 16, "signed": signed}
    # the gyroscope from the same recording, its width read from the file
    assert main(["calibrate", "gyro", "--cal", str(cal), "--poses", str(rec), "--out", str(cal)]) == 0
    saved = json.loads(cal.read_text())
    matrix = np.array(saved["gyroscope"]["matrix"])
    # deg/s per count: the chip's own inverse, up to the small turn between the accelerometer's
    # fitted frame (lower triangular) and the chip's gyroscope axes
    product = matrix @ gyro_m
    np.testing.assert_allclose(np.linalg.svd(product)[1], 1.0, atol=0.005)
    u, _, vt = np.linalg.svd(product)
    assert np.degrees(Rotation.from_matrix(u @ vt).magnitude()) < 2.0
    capsys.readouterr()


def test_counts_that_do_not_fit_are_refused_with_what_to_give(tmp_path, capsys):
    rec, _, _ = sixteen_bit_poses(tmp_path, signed=True)
    cal = tmp_path / "cal.json"
    assert main(["calibrate", "accel", str(rec), "--out", str(cal)]) == 2
    err = capsys.readouterr().err
    assert "outside 12-bit unsigned counts" in err and "--signed" in err and len(err.strip().splitlines()) == 1
    assert main(["calibrate", "accel", str(rec), "--out", str(cal), "--bits", "16"]) == 2
    assert "--signed" in capsys.readouterr().err
    assert main(["calibrate", "accel", str(rec), "--out", str(cal), "--signed"]) == 2
    assert "--signed goes with --bits" in capsys.readouterr().err
    assert not cal.exists()


def test_quality_limits_grow_with_a_noisier_sensor_s_measured_noise():
    from hmi.calibration.quality import check_quality
    from hmi.errors import CalibrationError

    check_quality("accelerometer", 0.04, accept_poor_fit=False)  # within the paper's 0.05
    with pytest.raises(CalibrationError, match="past its limit 0.05 m/s"):
        check_quality("accelerometer", 0.08, accept_poor_fit=False)
    phone = {"acc_white_mps2": 0.048, "gyro_white_dps": 0.1}  # 3x a WISP's accelerometer noise
    check_quality("accelerometer", 0.08, accept_poor_fit=False, noise=phone)  # 2x: 1.5x is headroom
    with pytest.raises(CalibrationError, match=r"past its limit 0.1 m/s\^2 \(x2 for this sensor's noise\)"):
        check_quality("accelerometer", 0.2, accept_poor_fit=False, noise=phone)
    with pytest.raises(CalibrationError, match="past its limit 5 deg/s"):  # quieter: never tighter
        check_quality("gyroscope", 6.0, accept_poor_fit=False, noise=phone)
    check_quality("gyroscope", 4.0, accept_poor_fit=False, noise={"gyro_white_dps": 0.25})  # a WISP
