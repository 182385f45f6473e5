"""Settings from a sensor's measured noise; the bias tracker under tremor and slow turns; the
second-order rate increments; looking ahead against the live chain (simulated truth)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hmi.calibration import calibration_file as cf
from hmi.calibration.bias_tracker import BiasTrackerSettings, RestBiasTracker
from hmi.calibration.noise import LONG_REST_S, allan, white_noise
from hmi.cli import main
from hmi.errors import CalibrationError
from hmi.fusion.noise_settings import LIVE_FUSION, ChainSettings, for_sensor, from_noise
from hmi.fusion.orientation import FusionSettings, OrientationEstimator, RateIncrements


def test_white_noise_is_measured_on_the_still_start_whatever_wanders():
    rng = np.random.default_rng(3)
    t = np.arange(0, 60, 0.025)
    gyro = rng.normal(0, 0.3, (len(t), 3)) + 0.002 * t[:, None]  # a slow wander on top
    acc = rng.normal(0, 0.01, (len(t), 3)) + [0, 0, 9.81]
    gyro[t > 30] += 40 * np.sin(t[t > 30])[:, None]  # moving after 30 s
    noise, rows = white_noise(t, gyro, acc, source="test")
    assert noise.gyro_white_dps == pytest.approx(0.3, rel=0.05)
    assert noise.acc_white_mps2 == pytest.approx(0.01, rel=0.05)
    assert 25 < noise.rest_s <= 30 and not rows[t > 30].any()
    moving = gyro.copy()
    moving[:] += 40 * np.sin(t)[:, None]
    assert white_noise(t, moving, acc, source="test")[0] is None  # no still start


def test_allan_finds_the_bias_walk_of_a_long_still_recording():
    rng = np.random.default_rng(5)
    rate, k = 40.0, 0.01
    t = np.arange(0, LONG_REST_S + 60, 1 / rate)
    walk = np.cumsum(rng.normal(0, k / np.sqrt(rate), (len(t), 3)), axis=0)
    gyro = rng.normal(0, 0.2, (len(t), 3)) + walk
    acc = rng.normal(0, 0.01, (len(t), 3)) + [0, 0, 9.81]
    noise = allan(t, gyro, acc, source="test")
    assert noise.gyro_white_dps == pytest.approx(0.2, rel=0.05)
    assert noise.gyro_rate_walk_dps_per_sqrt_s == pytest.approx(k, rel=0.5)
    assert noise.gyro_bias_instability_dps > 0
    with pytest.raises(CalibrationError, match="20 min or more"):
        allan(t[: int(60 * rate)], gyro[: int(60 * rate)], acc[: int(60 * rate)], source="short")


def test_settings_follow_the_noise_and_survive_the_calibration_file(tmp_path):
    quiet, _ = white_noise(np.arange(0, 10, 0.025), np.random.default_rng(1).normal(0, 0.05, (400, 3)),
                           np.random.default_rng(2).normal(0, 0.005, (400, 3)) + [0, 0, 9.81],
                           source="quiet")
    loud, _ = white_noise(np.arange(0, 10, 0.025), np.random.default_rng(1).normal(0, 1.5, (400, 3)),
                          np.random.default_rng(2).normal(0, 0.2, (400, 3)) + [0, 0, 9.81],
                          source="loud")
    q, lo = from_noise(quiet), from_noise(loud)
    assert q.tracker.still_dps == BiasTrackerSettings().still_dps  # never below a person's floor
    assert lo.tracker.still_dps > 4 * 1.4 and lo.fusion.rest_gyro_dps > q.fusion.rest_gyro_dps
    assert lo.tracker.noise_dps == pytest.approx(1.5, rel=0.1)
    assert not lo.fusion.rest_bias_estimation and lo.fusion.bias_vertical_forgetting == 1.0
    assert "measured noise (loud" in lo.describe()
    path = tmp_path / "cal.json"
    cal = cf.WispCalibration(sensor_id=4)
    cf.store_noise(str(path), cal, loud.to_dict(), lo.to_dict())
    back = for_sensor(cf.load(str(path)))
    assert back.tracker == lo.tracker and back.fusion == lo.fusion
    assert back.source.startswith("the calibration file (measured noise (loud")
    assert for_sensor(cf.WispCalibration()).source.startswith("the defaults")
    data = json.loads(path.read_text())
    data["fusion"]["tracker_noise_dps"] = "loud"
    path.write_text(json.dumps(data))
    with pytest.raises(CalibrationError, match="fusion section is not a table of numbers"):
        cf.load(str(path))
    assert ChainSettings.from_dict({}).fusion == LIVE_FUSION


def test_the_noise_step_writes_noise_and_settings_and_fuse_reads_them(tmp_path, capsys):
    for rig, extra in (("fixture", []), ("still", ["--minutes", "1"]), ("pendulum", [])):
        assert main(["rig", rig, "--sensor", "2", "--seed", "3", "--out", str(tmp_path / rig), *extra]) == 0
    cal = tmp_path / "cal.json"
    assert main(["calibrate", "accel", str(tmp_path / "fixture.csv"), "--out", str(cal)]) == 0
    assert "the 18 still poses of" in capsys.readouterr().out
    assert main(["calibrate", "gyro", "--cal", str(cal), "--poses", str(tmp_path / "fixture.csv"),
                 "--out", str(cal)]) == 0
    assert json.loads(cal.read_text())["fusion"]["source"].startswith("measured noise (the 18 still poses")
    assert main(["calibrate", "noise", str(tmp_path / "still.csv"), "--cal", str(cal), "--out", str(cal)]) == 0
    out = capsys.readouterr().out
    assert "the white noise only" in out and "20 min" in out
    data = json.loads(cal.read_text())
    assert data["noise"]["source"].startswith(str(tmp_path / "still.csv"))
    assert 0.18 < data["noise"]["gyro_white_dps"] < 0.3  # the simulated WISP's 0.2 deg/s, quantised
    assert data["accelerometer"]  # the other sections are kept
    assert (tmp_path / "cal.json.bak").exists()
    capsys.readouterr()
    assert main(["fuse", str(tmp_path / "pendulum.csv"), "--cal", str(cal), "--out",
                 str(tmp_path / "o.csv"), "--live"]) == 0
    assert "settings from the calibration file (measured noise" in capsys.readouterr().out
    # a recording that moves is refused, the file untouched
    before = cal.read_bytes()
    assert main(["calibrate", "noise", str(tmp_path / "pendulum.csv"), "--cal", str(cal), "--out",
                 str(cal)]) == 2
    assert "the sensor moved" in capsys.readouterr().err and cal.read_bytes() == before


def _tracked(t, gyro_dps, acc, settings=BiasTrackerSettings()):
    tracker = RestBiasTracker(np.zeros(3), 1.0, settings, from_first_rest=True)
    return tracker.update(t, gyro_dps, acc)


def test_the_tracker_sees_rest_through_a_tremor_and_never_learns_a_slow_turn():
    rng = np.random.default_rng(8)
    t = np.arange(0, 120, 0.025)
    bias = np.array([0.5, -0.3, 0.2]) + 0.002 * t[:, None]  # it wanders by 0.24 deg/s
    tremor = 9.0 * np.sin(2 * np.pi * 6.0 * t[:, None] + np.array([0.0, 1.0, 2.0]))  # 0.24 deg
    acc = rng.normal(0, 0.008, (len(t), 3)) + [0, 0, 9.81]
    acc += 0.3 * np.sin(2 * np.pi * 6.0 * t)[:, None]  # the tremor shakes it too
    gyro = bias + tremor + rng.normal(0, 0.2, (len(t), 3))
    est = _tracked(t, gyro, acc)
    assert np.abs(est[-1] - bias[-1]).max() < 0.05  # followed the wander through the tremor
    raw = _tracked(t, gyro, acc, BiasTrackerSettings(tremor_lowpass_hz=None))
    assert np.abs(raw[-1]).max() == 0.0  # unfiltered, the tremor hid every rest
    # a slow deliberate turn (1.5 deg/s about the vertical, 30 s) after a rest is not bias
    turn = np.where((t > 20) & (t < 50), 1.5, 0.0)
    gyro = np.array([0.5, -0.3, 0.2]) + rng.normal(0, 0.2, (len(t), 3))
    gyro[:, 2] += turn
    est = _tracked(t, gyro, acc * 0 + [0, 0, 9.81])
    assert np.abs(est[(t > 20) & (t < 50)] - [0.5, -0.3, 0.2]).max() < 0.1


def test_second_order_increments_integrate_a_coning_motion():
    rate, w = 40.0, np.radians(200.0)  # a fast cone: 200 deg/s about a moving axis
    t = np.arange(0, 2, 1 / rate)

    def omega(tt):  # body rate of a coning motion (two rates in quadrature + a spin)
        return np.column_stack([w * np.cos(4 * tt), w * np.sin(4 * tt), 0.3 * w * np.ones_like(tt)])

    h = 2e-4
    fine = np.arange(0, t[-1] - 1e-9, h)  # the truth: fine midpoint integration
    exact = Rotation.identity()
    for step in Rotation.from_rotvec(omega(fine + h / 2) * h):
        exact = exact * step
    errors = {}
    for name, rates in (("rect", omega(t)), ("second", RateIncrements()(omega(t), 1 / rate))):
        q = Rotation.identity()
        for step in Rotation.from_rotvec(rates[1:] / rate):
            q = q * step
        errors[name] = np.degrees((q.inv() * exact).magnitude())
    assert errors["second"] < 0.3 * errors["rect"]
    # block by block equals all at once (the last sample is carried)
    inc = RateIncrements()
    parts = np.vstack([inc(omega(t)[i:i + 3], 1 / rate) for i in range(0, len(t), 3)])
    np.testing.assert_allclose(parts, RateIncrements()(omega(t), 1 / rate), atol=1e-12)


def test_looking_ahead_beats_the_live_chain_on_simulated_activity():
    from hmi.simulator.motion import activity_session
    from tests.test_fusion import angle_error_deg, calibrate_simulated_wisp, simulate

    cal = calibrate_simulated_wisp(2, 5)
    block, truth = simulate(cal, activity_session(np.random.default_rng(9), 240.0), 240.0, run=7)
    live = OrientationEstimator(FusionSettings()).update(block)
    ahead = OrientationEstimator(FusionSettings()).smooth(block)
    assert len(ahead.t_s) == len(block.t_s)
    e_live, e_ahead = angle_error_deg(live.q_wxyz, truth), angle_error_deg(ahead.q_wxyz, truth)
    assert np.sqrt(np.mean(e_ahead**2)) < np.sqrt(np.mean(e_live**2))
