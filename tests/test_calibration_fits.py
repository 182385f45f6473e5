"""Calibration fits against the simulator's exact truth, and their refusals."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hmi.calibration.accelerometer import (
    EightParameterCalibrator,
    NineParameterCalibrator,
    check_poses,
    ellipsoid_start,
    find_poses,
)
from hmi.calibration.bias_tracker import RestBiasTracker
from hmi.calibration.calibration_file import SensorCalibration
from hmi.calibration.gyro_from_poses import PoseGyroCalibrator
from hmi.calibration.gyroscope import PendulumCalibrator, PendulumRun
from hmi.calibration.magnetometer import (
    EllipsoidCalibrator,
    GimbalReference,
    GimbalRun,
    MinMaxCalibrator,
    align_to_accelerometer,
)
from hmi.calibration.recording_csv import EncoderRecording, RawRecording
from hmi.errors import CalibrationError
from hmi.io.protocol import CHANNELS
from hmi.simulator import rigs
from hmi.simulator.system import wisp_errors

SEED = 7


def raw(run, name="rec"):
    return RawRecording.from_counts(name, run.t_s, run.counts)


@pytest.fixture(scope="module")
def fixture_run():
    return rigs.static_fixture(SEED, 2)


@pytest.fixture(scope="module")
def acc_cal(fixture_run):
    fit = NineParameterCalibrator().fit(find_poses(raw(fixture_run)).mean_counts)
    return SensorCalibration(fit.bias_counts_, fit.matrix_, "m/s^2", fit.model, fit.residual_rms_mps2)


def pose_errors(fit, run, poses):
    cal = np.array([fit.transform(run.counts[a:b, :3]).mean(0) for a, b in poses.intervals])
    true = np.array([run.truth.acc_mps2[a:b].mean(0) for a, b in poses.intervals])
    tilt = np.degrees(np.arccos(np.clip(np.sum(cal * true, 1) / np.linalg.norm(cal, axis=1)
                                        / np.linalg.norm(true, axis=1), -1, 1)))
    return np.linalg.norm(cal - true, axis=1), tilt


def test_static_detector_finds_the_18_poses(fixture_run):
    poses = find_poses(raw(fixture_run))
    assert len(poses.intervals) == 18
    for a, b in poses.intervals:
        assert fixture_run.static[a:b].all()  # never inside a move


def test_nine_parameter_fit_meets_the_truth_targets(fixture_run):
    poses = find_poses(raw(fixture_run))
    fit = NineParameterCalibrator().fit(poses.mean_counts)
    # the fitted map on each pose's noise-free counts (the window means add the chip's white
    # noise, 0.016 m/s^2 / sqrt(n) per axis, which no calibration removes)
    chip = wisp_errors(SEED, 2).acc
    true = np.array([fixture_run.truth.acc_mps2[a:b].mean(0) for a, b in poses.intervals])
    clean = chip.bias_counts + true @ chip.counts_per_unit.T
    cal = fit.transform(clean)
    vec = np.linalg.norm(cal - true, axis=1)
    tilt = np.degrees(np.arccos(np.clip(np.sum(cal * true, 1) / np.linalg.norm(cal, axis=1)
                                        / np.linalg.norm(true, axis=1), -1, 1)))
    assert vec.max() < 0.003 and tilt.max() < 0.02
    noisy, _ = pose_errors(fit, fixture_run, poses)  # and the window means, noise included
    assert noisy.max() < 0.003 + 4 * np.sqrt(3) * chip.chip.noise_units / np.sqrt(min(poses.n_samples))
    # M is the inverse of the chip's counts-per-unit matrix, to a few parts in 10^4
    product = fit.matrix_ @ wisp_errors(SEED, 2).acc.counts_per_unit
    np.testing.assert_allclose(product, np.eye(3), atol=5e-4)


def test_eight_parameter_newton_converges_from_nominal_and_cannot_fit_xy(fixture_run):
    poses = find_poses(raw(fixture_run))
    eight = EightParameterCalibrator().fit(poses.mean_counts)
    nine = NineParameterCalibrator().fit(poses.mean_counts)
    assert eight.n_iter_ < 20
    assert eight.matrix_[1, 0] == 0 and np.count_nonzero(eight.matrix_) == 5
    assert nine.residual_rms_mps2 <= eight.residual_rms_mps2 + 1e-9


def test_ellipsoid_start_is_exact_on_noise_free_points(rng):
    m_true = np.array([[0.012, 0, 0], [0.0002, 0.0119, 0], [0.0001, -0.0003, 0.0121]])
    b_true = np.array([2040.0, 2060.0, 2030.0])
    up = rng.normal(size=(30, 3))
    up = 9.81 * up / np.linalg.norm(up, axis=1, keepdims=True)
    counts = up @ np.linalg.inv(m_true).T + b_true
    b, m = ellipsoid_start(counts, 9.81)
    m = m * np.sign(np.diag(m))[:, None]
    np.testing.assert_allclose(b, b_true, atol=1e-6)
    np.testing.assert_allclose(m, m_true, rtol=1e-6, atol=1e-12)


def test_too_few_poses_and_bad_coverage_say_what_to_add(fixture_run):
    poses = find_poses(raw(fixture_run))
    few = type(poses)(poses.mean_counts[:7], poses.intervals[:7], poses.n_samples[:7])
    with pytest.raises(CalibrationError, match="found 7 still poses, need at least 12"):
        check_poses(few, "rec.csv")
    up = poses.mean_counts[:, 2] > 2048 - 200  # drop every pose with Z pointing down
    one_sided = type(poses)(poses.mean_counts[up], [], poses.n_samples[up])
    with pytest.raises(CalibrationError, match=r"cover the sphere badly.*-Z"):
        check_poses(one_sided, "rec.csv", min_poses=5)


def test_clipped_pose_is_refused(fixture_run):
    rec = raw(fixture_run)
    a, b = find_poses(rec).intervals[3]
    rec.columns["acc_y"][a - 20:b + 20] = 4095  # a whole pose out of range
    with pytest.raises(CalibrationError, match="clipped"):
        find_poses(rec)


def test_unfitted_calibrators_raise():
    with pytest.raises(CalibrationError, match="not fitted"):
        NineParameterCalibrator().transform(np.zeros((1, 3)))
    with pytest.raises(CalibrationError, match="not fitted"):
        MinMaxCalibrator().transform(np.zeros((1, 3)))


@pytest.fixture(scope="module")
def pendulum_runs():
    return [rigs.pendulum_run(SEED, 2, k) for k in (0, 2, 4, 6, 9, 14)]


def as_runs(pend):
    return [PendulumRun(raw(p, f"p{k}"), EncoderRecording(f"e{k}", p.encoder_t_s, p.encoder_angle_deg))
            for k, p in enumerate(pend)]


def test_pendulum_fit_recovers_matrix_axes_and_clocks(acc_cal, pendulum_runs):
    fit = PendulumCalibrator(acc_cal).fit(as_runs(pendulum_runs))
    err = fit.matrix_ @ wisp_errors(SEED, 2).gyro.counts_per_unit - np.eye(3)
    assert np.abs(err).max() < 0.002  # scale and misalignment within 0.2 %
    assert fit.reference_error_dps_.mean() < 0.5
    for p, r in zip(pendulum_runs, fit.runs_):
        assert np.degrees(np.arccos(min(1.0, r.axis @ p.axis_sensor))) < 0.1
        moving = np.linalg.norm(p.truth.gyro_dps, axis=1) > 5
        cal = (p.counts[:, 3:6] - r.bias_counts) @ fit.matrix_.T
        assert np.sqrt(np.mean((cal[moving] - p.truth.gyro_dps[moving]) ** 2)) < 0.3  # per axis


def test_pendulum_run_without_rest_or_overlap_is_refused(acc_cal, pendulum_runs):
    p = pendulum_runs[0]
    late = RawRecording("late.csv", p.t_s[130:], {c: p.counts[130:, i].astype(float)
                                                  for i, c in enumerate(CHANNELS)}, [], [])
    enc = EncoderRecording("e.csv", p.encoder_t_s, p.encoder_angle_deg)
    with pytest.raises(CalibrationError, match="does not start with 1 s of rest"):
        PendulumCalibrator(acc_cal).fit([PendulumRun(late, enc)])
    far = EncoderRecording("far.csv", p.encoder_t_s + 1000.0, p.encoder_angle_deg)
    far_cut = EncoderRecording("far.csv", far.t_s[:400], far.angle_deg[:400])
    with pytest.raises(CalibrationError, match="does not overlap"):
        PendulumCalibrator(acc_cal).fit([PendulumRun(raw(p), far_cut)])


def test_gyroscope_without_a_pendulum(acc_cal, fixture_run):
    fit = PoseGyroCalibrator(acc_cal).fit(raw(fixture_run))
    err = fit.matrix_ @ wisp_errors(SEED, 2).gyro.counts_per_unit - np.eye(3)
    assert fit.n_moves_ == 17 and np.abs(err).max() < 0.003


def test_rest_bias_tracker_follows_a_wandering_bias_only_at_rest(rng):
    t = np.arange(0, 120, 0.025)
    drift = np.linspace(0, 6, len(t))[:, None]
    counts = 2048 + drift + rng.normal(0, 0.3, (len(t), 3))
    moving = (t > 60) & (t < 70)
    counts[moving] += 300 * np.sin(2 * np.pi * t[moving])[:, None]
    tracker = RestBiasTracker(np.full(3, 2048.0), 2.73)
    bias = np.vstack([tracker.update(t[i:i + 37], counts[i:i + 37]) for i in range(0, len(t), 37)])
    # it lags a steady drift by drift rate x time constant (0.05 counts/s x 2 s)
    assert np.abs(bias[-1] - (2048 + 6 - 0.1)).max() < 0.1
    held = bias[moving]
    assert np.ptp(held, axis=0).max() < 0.05  # frozen while moving


@pytest.fixture(scope="module")
def mag_runs():
    hand = rigs.hand_rotation(SEED, 2)
    guided = rigs.hand_rotation(SEED, 2, feedback=True)
    gimbal = []
    for mounting in ("z-up", "x-up", "y-up"):
        g = rigs.motorised_gimbal(SEED, 2, mounting)
        gimbal.append(GimbalRun(g.t_s, g.counts[:, 6:9].astype(float), g.encoder_t_s,
                                g.encoder_angle_deg, mounting))
    return hand, guided, gimbal


def direction_deg(m, truth_ut):
    m = m / np.linalg.norm(m, axis=1, keepdims=True)
    t = truth_ut / np.linalg.norm(truth_ut, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(m * t, 1), -1, 1)))


def test_magnetometer_min_max_ellipsoid_alignment_and_reference(mag_runs, fixture_run, acc_cal):
    hand, guided, gimbal = mag_runs
    minmax = MinMaxCalibrator().fit(hand.counts[:, 6:9])
    ellipsoid = EllipsoidCalibrator().fit(guided.counts[:, 6:9])
    assert not ellipsoid.fell_back_
    poses = find_poses(raw(fixture_run))
    up = np.array([acc_cal.apply(fixture_run.counts[a:b, :3]).mean(0) for a, b in poses.intervals])
    mu = np.array([ellipsoid.transform(fixture_run.counts[a:b, 6:9]).mean(0) for a, b in poses.intervals])
    rotation, cos_dip = align_to_accelerometer(mu, up)
    assert np.degrees(np.arcsin(-cos_dip)) == pytest.approx(71.0, abs=0.2)
    x = hand.counts[:, 6:9]
    aligned = direction_deg(ellipsoid.transform(x) @ rotation.T, hand.truth.mag_ut).mean()
    assert aligned < 1.0
    assert aligned < direction_deg(minmax.transform(x), hand.truth.mag_ut).mean()
    reference = GimbalReference().fit(gimbal)
    assert reference.dip_deg_ == pytest.approx(71.0, abs=0.2)
    assert direction_deg(reference.transform(x), hand.truth.mag_ut).mean() < 1.0
    # the paper's Table 1 metric, run-time against precision, beaten
    diff = np.linalg.norm(ellipsoid.transform(x) @ rotation.T - reference.transform(x), axis=1)
    assert diff.mean() < 0.0097
    assert set(minmax.coverage_) == {"+X", "-X", "+Y", "-Y", "+Z", "-Z"}


def test_ellipsoid_falls_back_when_coverage_is_poor(mag_runs):
    x = mag_runs[0].counts[:, 6:9].astype(float)
    half = x[x[:, 2] > np.median(x[:, 2])]  # readings from one half of the sphere only
    fit = EllipsoidCalibrator().fit(half)
    assert fit.fell_back_ and "fallback" in fit.model
    assert fit.sphere_coverage_ < 0.8
    np.testing.assert_array_equal(fit.matrix_, MinMaxCalibrator().fit(half).matrix_)


def test_min_max_refuses_an_axis_that_barely_moved():
    run = rigs.motorised_gimbal(SEED, 2, "z-up", turns=1.0)  # Z stays vertical throughout
    with pytest.raises(CalibrationError, match="Z axis barely changed"):
        MinMaxCalibrator().fit(run.counts[:, 6:9])


def test_gimbal_reference_needs_three_mountings(mag_runs):
    with pytest.raises(CalibrationError, match="three mountings"):
        GimbalReference().fit(mag_runs[2][:2])


def test_magnetometer_that_never_turned_is_refused():
    counts = np.full((400, 3), 2000.0)
    with pytest.raises(CalibrationError, match="never changed"):
        MinMaxCalibrator().fit(counts)


def test_alignment_recovers_a_known_rotation(rng):
    up = rng.normal(size=(12, 3))
    up /= np.linalg.norm(up, axis=1, keepdims=True)
    dip = np.radians(65)
    # field directions at the dip angle from 'down', each about its own up
    field = []
    for u in up:
        p = np.cross(u, rng.normal(size=3))
        p /= np.linalg.norm(p)
        field.append(-np.sin(dip) * u + np.cos(dip) * p)
    turn = Rotation.from_rotvec([0.01, -0.02, 0.015])
    measured = turn.inv().apply(np.array(field))
    rotation, cos_dip = align_to_accelerometer(measured, up)
    np.testing.assert_allclose(rotation, turn.as_matrix(), atol=1e-8)
    assert cos_dip == pytest.approx(-np.sin(dip))


def test_bias_tracker_takes_the_first_rest_when_the_stored_bias_is_stale(rng):
    t = np.arange(0, 20, 0.025)
    counts = 2060 + rng.normal(0, 0.3, (len(t), 3))  # 4 deg/s away from the stored bias
    moving = t < 3
    counts[moving] += 200 * np.sin(2 * np.pi * t[moving])[:, None]
    stale = RestBiasTracker(np.full(3, 2048.0), 2.73, from_first_rest=True)
    bias = stale.update(t, counts)
    assert np.abs(bias[-1] - 2060).max() < 0.1
    gated = RestBiasTracker(np.full(3, 2048.0), 2.73)  # a trusted bias: big jumps are motion
    assert np.abs(gated.update(t, counts)[-1] - 2048).max() < 1e-9


def _bias_reference(t_s, g, acc, bias0, cpd, s, from_first_rest):
    """RestBiasTracker, written out sample by sample: the low-passed signals' trailing window
    of each sample, the run of still samples, the scalar Kalman update."""
    from scipy.signal import butter, sosfilt, sosfilt_zi

    rate = 1.0 / np.median(np.diff(t_s))
    window = max(3, int(round(s.window_s * rate)))
    x = np.hstack([g, acc])
    sos = butter(4, s.tremor_lowpass_hz / (rate / 2), output="sos")
    x, _ = sosfilt(sos, x, axis=0, zi=sosfilt_zi(sos)[:, :, None] * x[0][None, None, :])
    bias, needs, out, run = np.array(bias0, float), from_first_rest, [], 0
    p, p_t, r = 0.0, None, s.noise_dps**2
    for i in range(len(t_s)):
        still = False
        if i + 1 >= window:
            w = x[i + 1 - window:i + 1]
            m, sd = w[:, :3].mean(0), w.std(0)
            still = np.all(sd[:3] / cpd < s.still_dps) and np.all(sd[3:] < s.still_acc_mps2)
        run = run + 1 if still else 0
        if still:
            if p_t is not None:
                p, p_t = p + s.bias_walk_dps_per_sqrt_s**2 * (t_s[i] - p_t), t_s[i]
            if needs:
                if run >= 2 * window:
                    bias, needs, p, p_t = m.copy(), False, r / window, t_s[i]
            elif i:
                if p_t is None:
                    p, p_t = r / window, t_s[i]
                gate = max(s.max_offset_dps, 3 * np.sqrt(p + r / window)) * cpd
                if np.all(np.abs(m - bias) < gate):
                    gain = p / (p + r)
                    bias, p = bias + gain * (m - bias), (1 - gain) * p
        out.append(bias)
    return np.array(out)


@pytest.mark.parametrize("block", [1, 2, 7, 10_000])
def test_rest_bias_tracker_in_any_block_size_matches_the_sample_by_sample_reference(block):
    from hmi.calibration.bias_tracker import BiasTrackerSettings, RestBiasTracker

    rng = np.random.default_rng(11)
    n, cpd = 1600, 2.0
    t = np.arange(n) / 40.0
    moving = ((t > 8) & (t < 14)) | ((t > 25) & (t < 27))
    g = rng.normal(0, 0.6, (n, 3)) + np.array([3.0, -2.0, 1.0]) + 0.002 * t[:, None] * cpd
    g[moving] += 40 * np.sin(t[moving, None] * [1.0, 2.0, 3.0])
    acc = rng.normal(0, 0.01, (n, 3)) + [0, 0, 9.81]
    acc[moving] += 0.5
    settings = BiasTrackerSettings()
    want = _bias_reference(t, g, acc, [2.0, -1.0, 0.0], cpd, settings, True)
    tracker = RestBiasTracker([2.0, -1.0, 0.0], cpd, settings, from_first_rest=True)
    got = np.vstack([tracker.update(t[a:a + block], g[a:a + block], acc[a:a + block])
                     for a in range(0, n, block)])
    np.testing.assert_allclose(got, want, atol=1e-9)
    assert not np.allclose(want[0], want[-1])  # it did follow the bias
