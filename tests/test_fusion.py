"""Orientation, body frames, joint angles and range of motion against simulated truth."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hmi.calibration.apply import CalibratedBlock, StreamCalibrator
from hmi.cli import main
from hmi.fusion.body import (
    AnatomicalAngles,
    BodySite,
    align_from_guided_step,
    joint_angles_deg,
)
from hmi.fusion.orientation import (
    FLAG_GYRO_SATURATED,
    FLAG_MAG_DISTURBED,
    FLAG_NAN_DROPPED,
    FLAG_STALLED,
    FusionSettings,
    OrientationEstimator,
)
from hmi.io.samples import SampleBlock
from hmi.simulator.calibrated_wisp import calibrate_simulated_wisp
from hmi.simulator.motion import (
    MagneticDisturbance,
    MotionScript,
    Rest,
    ScriptedSegment,
    activity_session,
)
from hmi.simulator.system import VirtualWisp, wisp_errors

SEED, SID = 2, 5


@pytest.fixture(scope="module")
def calibration():
    return calibrate_simulated_wisp(SEED, SID)


def simulate(calibration, motion, seconds, run=0, sid=SID):
    wisp = VirtualWisp(sid, 0, 0, wisp_errors(SEED, sid), motion,
                       np.random.default_rng([SEED, sid, 50 + run]), 4.1)
    t = np.arange(int(seconds * 40)) / 40.0
    counts, truth = wisp.sample(t)
    block = SampleBlock(sid, np.arange(len(t)), t, t.copy(), counts,
                        np.full(len(t), 4.1, np.float32), np.zeros(len(t), np.uint8))
    return StreamCalibrator({sid: calibration}).process(block), truth


def angle_error_deg(q, truth, skip_s=20.0):
    est = Rotation.from_quat(q[:, [1, 2, 3, 0]])
    true = Rotation.from_quat(truth.q_wxyz[:, [1, 2, 3, 0]])
    sel = truth.t_s >= skip_s
    return np.degrees((true[sel] * est[sel].inv()).magnitude())


def test_earth_frame_is_north_west_up(calibration):
    yaw = Rotation.from_euler("Z", 90, degrees=True)  # sensor X points west
    block, truth = simulate(calibration, Rest(yaw), 30)
    out = OrientationEstimator().update(block)
    x_axis = Rotation.from_quat(out.q_wxyz[-1, [1, 2, 3, 0]]).apply([1.0, 0, 0])
    np.testing.assert_allclose(x_axis, [0, 1, 0], atol=0.02)


def test_accuracy_at_rest_and_in_motion(calibration):
    block, truth = simulate(calibration, Rest(Rotation.from_euler("ZYX", [40, 10, -5], degrees=True)), 60)
    assert np.sqrt(np.mean(angle_error_deg(OrientationEstimator().update(block).q_wxyz, truth) ** 2)) < 0.5
    block, truth = simulate(calibration, activity_session(np.random.default_rng(4), 180), 180, 1)
    err = angle_error_deg(OrientationEstimator().update(block).q_wxyz, truth)
    assert np.sqrt(np.mean(err**2)) < 1.5


def test_heading_drift_without_magnetometer_is_small(calibration):
    block, truth = simulate(calibration, activity_session(np.random.default_rng(5), 180), 180, 2)
    out = OrientationEstimator(FusionSettings(use_magnetometer=False)).update(block)
    est = Rotation.from_quat(out.q_wxyz[:, [1, 2, 3, 0]])
    true = Rotation.from_quat(truth.q_wxyz[:, [1, 2, 3, 0]])
    heading = np.degrees(np.unwrap((true * est.inv()).as_euler("ZYX")[:, 0]))
    sel = truth.t_s > 20
    assert abs(np.polyfit(truth.t_s[sel] / 60, heading[sel], 1)[0]) < 2.0


def test_bad_samples_are_flagged_not_passed_on(calibration):
    block, _ = simulate(calibration, Rest(), 10)
    acc, gyro, mag = block.acc_mps2.copy(), block.gyro_dps.copy(), block.mag_norm.copy()
    acc[100:110] = np.nan
    est = OrientationEstimator()
    out = est.update(CalibratedBlock(SID, block.t_s, block.host_t_s, acc, gyro, mag))
    assert len(out.t_s) == len(block.t_s) - 10 and np.all(np.isfinite(out.q_wxyz))
    assert np.all(out.flags & FLAG_NAN_DROPPED)
    frozen = CalibratedBlock(SID, block.t_s + 10, block.t_s, np.tile(acc[0], (400, 1)),
                             np.tile(gyro[0], (400, 1)), np.tile(mag[0], (400, 1)))
    flags = est.update(frozen).flags
    assert not flags[:30].any() or not (flags[:30] & FLAG_STALLED).any()
    assert (flags[50:] & FLAG_STALLED).all()
    spin = gyro[:40].copy()
    spin[:, 2] = 499.0
    flags = OrientationEstimator().update(CalibratedBlock(SID, block.t_s[:40], block.t_s[:40],
                                                          acc[:40], spin, mag[:40])).flags
    assert (flags & FLAG_GYRO_SATURATED).all()


def test_magnetic_disturbance_is_detected_and_rejected(calibration):
    motion = MagneticDisturbance(activity_session(np.random.default_rng(6), 120),
                                 [(60.0, 20.0, (15.0, -10.0, 8.0))])
    block, truth = simulate(calibration, motion, 120, 3)
    out = OrientationEstimator().update(block)
    inside = (truth.t_s > 62) & (truth.t_s < 79)
    assert (out.flags[inside] & FLAG_MAG_DISTURBED).mean() > 0.8
    assert angle_error_deg(out.q_wxyz, truth)[(truth.t_s[truth.t_s >= 20] > 60)].max() < 3.0


def guided_session(mounting, neutral, reach=(40.0, 30.0, 20.0)):
    phases = [(4.0, None, 0, 0), (4.0, 1, 20.0, 0.5), (12.0, 0, reach[0], 3),
              (12.0, 1, reach[1], 3), (12.0, 2, reach[2], 3)]
    return ScriptedSegment(neutral, mounting, phases)


def test_guided_step_finds_the_mounting(calibration):
    mounting = Rotation.from_rotvec([0.4, -0.9, 0.3]).as_matrix()
    motion = guided_session(mounting, Rotation.from_euler("Z", 70, degrees=True))
    block, truth = simulate(calibration, motion, 44, 4)
    out = OrientationEstimator().update(block)
    alignment = align_from_guided_step(BodySite.HEAD, block.acc_mps2[:150],
                                       out.gyro_dps[160:320], "Y")
    error = Rotation.from_matrix(alignment.segment_to_sensor.T @ mounting).magnitude()
    assert np.degrees(error) < 1.0
    angles = AnatomicalAngles(alignment)
    angles.capture_neutral(out.q_wxyz[:150])
    got = angles.angles_deg(out.q_wxyz)
    true = motion.segment_angles_deg(block.t_s)
    assert np.sqrt(np.mean((got - true)[400:] ** 2)) < 1.5


class _Forearm(MotionScript):
    """The forearm hangs from the elbow: upper arm's segment, then elbow flexion about Y."""

    def __init__(self, upper, flexion_deg, mounting):
        self.upper, self.flexion, self.mounting = upper, flexion_deg, Rotation.from_matrix(mounting)

    def rotation(self, t_s):
        segment = (self.upper.rotation(t_s) * self.upper.mounting *
                   Rotation.from_euler("Y", self.flexion(np.asarray(t_s))[:, None], degrees=True))
        return segment * self.mounting.inv()


def test_elbow_flexion_from_two_sensors(calibration):
    other = calibrate_simulated_wisp(SEED, SID + 1)
    hanging = Rotation.from_euler("Y", 90, degrees=True)  # segment X pointing down
    upper_mount = Rotation.from_rotvec([0.2, 0.5, -0.3]).as_matrix()
    fore_mount = Rotation.from_rotvec([-0.6, 0.1, 0.4]).as_matrix()
    upper = ScriptedSegment(hanging, upper_mount, [(4.0, None, 0, 0), (4.0, 1, 25.0, 0.5),
                                                   (52.0, 0, 15.0, 4)])

    def flexion(t):  # 0 while the arm is straight, then 0-110 degrees, smoothly
        t = np.asarray(t, dtype=float)
        return np.where(t < 14, 0.0, 55 * (1 - np.cos(2 * np.pi * 0.15 * (t - 14))))

    fore = _Forearm(upper, flexion, fore_mount)
    up_block, _ = simulate(calibration, upper, 60, 5)
    fo_block, _ = simulate(other, fore, 60, 6, sid=SID + 1)
    up_out, fo_out = OrientationEstimator().update(up_block), OrientationEstimator().update(fo_block)
    up_align = align_from_guided_step(BodySite.UPPER_ARM, up_block.acc_mps2[:150], up_out.gyro_dps[160:320], "Y")
    # the straight arm's guided step (shoulder flexion, 4-8 s) aligns both segments: the
    # elbow's hinge is parallel to that axis while the arm hangs straight
    fo_align = align_from_guided_step(BodySite.UPPER_ARM, fo_block.acc_mps2[:150], fo_out.gyro_dps[160:320], "Y")
    joint = joint_angles_deg(AnatomicalAngles(up_align), up_out.q_wxyz,
                             AnatomicalAngles(fo_align), fo_out.q_wxyz, neutral_rows=slice(0, 150))
    sel = up_block.t_s > 16
    err = joint[sel, 0] - flexion(up_block.t_s[sel])
    print(f"elbow flexion RMS error {np.sqrt(np.mean(err**2)):.2f} deg")
    assert np.sqrt(np.mean(err**2)) < 2.0


def test_guided_rom_session_stores_ranges_within_two_degrees(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path))
    assert main(["rom", "--simulate", "--fast", "--sensor", "3", "--site", "wrist"]) == 0
    out = capsys.readouterr().out
    assert "flexion" in out and "saved" in out
    stored = list((tmp_path / "users" / "default" / "rom").glob("rom-wrist-*.json"))
    assert len(stored) == 1 and stored[0].with_suffix(".png").exists()
    rom = json.loads(stored[0].read_text())
    for axis, reach in zip(rom["axes"], (50.0, 35.0, 25.0)):
        assert axis["max_deg"] == pytest.approx(reach, abs=2.0)
        assert axis["min_deg"] == pytest.approx(-reach, abs=2.0)
        assert axis["comfortable_max_deg"] == pytest.approx(reach, abs=2.0)
    # the alignment names the sensor it was measured with: the live run uses it for that one only
    assert rom["alignment"]["sensor"] == {"id": 3, "device": None}
    from hmi.app.sensor_setup import alignment_for
    from hmi.calibration.calibration_file import WispCalibration
    from hmi.fusion.body import BodySite

    same, note = alignment_for("default", 3, BodySite.named("wrist"), WispCalibration(3))
    np.testing.assert_allclose(same.segment_to_sensor, rom["alignment"]["segment_to_sensor"])
    assert "as measured in" in note
    other, note = alignment_for("default", 4, BodySite.named("wrist"),
                                WispCalibration(4, device={"kind": "joycon-r", "serial": "x"}))
    np.testing.assert_allclose(other.segment_to_sensor, np.eye(3))
    assert "measured with another sensor" in note


def test_fuse_command_columns_and_bad_input(tmp_path, capsys):
    main(["rig", "pendulum", "--sensor", "2", "--seed", "3", "--out", str(tmp_path / "p")])
    cal = tmp_path / "cal.json"
    main(["rig", "fixture", "--sensor", "2", "--seed", "3", "--out", str(tmp_path / "f")])
    main(["calibrate", "accel", str(tmp_path / "f.csv"), "--out", str(cal)])
    main(["calibrate", "gyro", "--cal", str(cal), "--poses", str(tmp_path / "f.csv"), "--out", str(cal)])
    capsys.readouterr()
    code = main(["fuse", str(tmp_path / "p.csv"), "--out", str(tmp_path / "o.csv")])
    assert code == 2 and "no calibrated columns" in capsys.readouterr().err
    assert main(["fuse", str(tmp_path / "p.csv"), "--cal", str(cal), "--out", str(tmp_path / "o.csv"),
                 "--site", "head"]) == 0
    header = (tmp_path / "o.csv").read_text().splitlines()[0].split(",")
    assert header == ["t_s", "q_w", "q_x", "q_y", "q_z", "turn_deg", "nod_deg", "tilt_deg",
                      "rate_x_dps", "rate_y_dps", "rate_z_dps", "flags"]
    main(["calibrate", "apply", "--cal", str(cal), str(tmp_path / "p.csv"), "--out", str(tmp_path / "c.csv")])
    rows = (tmp_path / "c.csv").read_text().splitlines()
    rows[50] = ",".join(v if i != 12 else "" for i, v in enumerate(rows[50].split(",")))
    (tmp_path / "c.csv").write_text("\n".join(rows) + "\n")
    capsys.readouterr()
    assert main(["fuse", str(tmp_path / "c.csv"), "--out", str(tmp_path / "o2.csv"), "--rate", "40"]) == 0
    text = capsys.readouterr().out
    assert "1 rows with a missing" in text and "no magnetometer columns" in text
    out_rows = (tmp_path / "o2.csv").read_text().splitlines()
    assert len(out_rows) == len(rows)  # one output row per input row
    # the row without a value has no estimate and flag 1; its neighbours have both
    assert out_rows[50].split(",")[1:] == [""] * 10 + ["1"]
    assert all(c for c in out_rows[49].split(",")[:11]) and int(out_rows[49].split(",")[-1]) & 1 == 0
    assert out_rows[50].split(",")[0] == rows[50].split(",")[0]
    # --live says it is the causal filter; both say where their settings came from
    assert "looking ahead" in text and "measured noise (the recording's still start" in text
    assert main(["fuse", str(tmp_path / "c.csv"), "--out", str(tmp_path / "o3.csv"), "--live"]) == 0
    assert "live: the causal chain of hmi run" in capsys.readouterr().out


def test_live_angle_stage_neutral_then_recapture(calibration):
    from hmi.fusion.body import AngleStage, SegmentAlignment
    from hmi.fusion.orientation import FusionStage
    from hmi.simulator.motion import Sequence, hold, turn

    motion = Sequence(Rotation.identity(), [(3.0, hold()), (4.0, turn([0, 0, 1], 30.0, 4.0)),
                                            (10.0, hold())])
    block, truth = simulate(calibration, motion, 17, 8)
    fuse, stage = FusionStage(), AngleStage({SID: SegmentAlignment.identity(BodySite.HEAD)})
    outs = []
    for i in range(0, len(block.t_s), 2):
        part = CalibratedBlock(SID, block.t_s[i:i + 2], block.host_t_s[i:i + 2], block.acc_mps2[i:i + 2],
                               block.gyro_dps[i:i + 2], block.mag_norm[i:i + 2])
        out = stage.process(fuse.process(part))
        if out is not None:
            outs.append(out)
        if i == 560:  # at 14 s, turned by 30 degrees and holding: make that the new neutral
            stage.recapture_neutral()
    t = np.concatenate([o.t_s for o in outs])
    turn = np.concatenate([o.angles_deg[:, 0] for o in outs])
    assert t[0] >= 1.0  # nothing before the first neutral second
    assert turn[(t > 8) & (t < 13)].mean() == pytest.approx(30.0, abs=1.0)
    assert abs(turn[t > 15.5].mean()) < 0.5  # relative to the new neutral
    assert outs[0].site is BodySite.HEAD and outs[0].rates_dps.shape[1] == 3


def test_quaternion_helpers_agree_with_scipy():
    from scipy.spatial.transform import Rotation

    from hmi.fusion import quaternion

    rng = np.random.default_rng(5)
    a, b = Rotation.random(200, random_state=rng), Rotation.random(200, random_state=rng)
    qa, qb = quaternion.from_rotation(a), quaternion.from_rotation(b)
    product = quaternion.to_rotation(quaternion.multiply(qa, qb))
    assert np.allclose((product.inv() * (a * b)).magnitude(), 0.0, atol=1e-9)
    assert np.allclose((quaternion.to_rotation(quaternion.conjugate(qa)) * a).magnitude(), 0, atol=1e-9)
    euler = quaternion.euler_zyx_deg(qa)
    ok = np.abs(euler[:, 1]) < 85  # away from gimbal lock, where the split is arbitrary
    np.testing.assert_allclose(euler[ok], a.as_euler("ZYX", degrees=True)[ok], atol=1e-7)
    pairwise = quaternion.multiply(qa, qb)
    fixed = [quaternion.multiply(qa[3], qb), quaternion.multiply(qa, qb[7])]
    assert np.allclose((quaternion.to_rotation(fixed[0]).inv() * (a[3] * b)).magnitude(), 0, atol=1e-9)
    assert np.allclose((quaternion.to_rotation(fixed[1]).inv() * (a * b[7])).magnitude(), 0, atol=1e-9)
    assert pairwise.shape == (200, 4)
