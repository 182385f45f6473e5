"""The simulator's physics and error model against closed-form truths."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hmi.io.protocol import CHANNELS
from hmi.simulator.motion import (
    FIELD_UT,
    GRAVITY_MPS2,
    BodySegment,
    Rest,
    Sequence,
    hold,
    spin,
    turn,
)
from hmi.simulator.sensors import ACCELEROMETER, ChipSimulator, draw_errors
from hmi.simulator.system import SimulationSettings, WispSystem

T = np.arange(0, 10, 0.025)


def test_rest_measures_gravity_up_and_the_field():
    tilt = Rotation.from_euler("x", 30, degrees=True)
    truth = Rest(tilt).truth(T)
    np.testing.assert_allclose(np.linalg.norm(truth.acc_mps2, axis=1), GRAVITY_MPS2)
    np.testing.assert_allclose(truth.acc_mps2[0], tilt.inv().apply([0, 0, GRAVITY_MPS2]), atol=1e-9)
    np.testing.assert_allclose(truth.gyro_dps, 0, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(truth.mag_ut, axis=1), FIELD_UT)


def test_spin_reaches_its_rate_about_its_axis():
    script = Sequence(Rotation.identity(), [(1.0, hold()), (5.0, spin([0, 0, 1], 90.0))])
    truth = script.truth(T[T < 6])
    steady = (truth.t_s > 2.0) & (truth.t_s < 5.9)
    np.testing.assert_allclose(truth.gyro_dps[steady] - [0, 0, 90.0], 0, atol=1e-4)
    np.testing.assert_allclose(truth.acc_mps2[steady] - [0, 0, GRAVITY_MPS2], 0, atol=1e-6)


def test_turn_ends_at_its_angle_and_rates_integrate_to_it():
    script = Sequence(Rotation.identity(), [(2.0, turn([1, 0, 0], 90.0, 2.0)), (1.0, hold())])
    t = np.arange(0, 3, 0.001)
    truth = script.truth(t)
    end = Rotation.from_quat(np.r_[truth.q_wxyz[-1, 1:], truth.q_wxyz[-1, 0]])
    assert end.magnitude() == pytest.approx(np.pi / 2, abs=1e-9)
    assert np.trapezoid(truth.gyro_dps[:, 0], t) == pytest.approx(90.0, abs=0.01)


def test_body_segment_specific_force_includes_the_lever_arm():
    rng = np.random.default_rng(1)
    segment = BodySegment(rng, amplitude_deg=(40, 0, 0), lever_arm_m=(0.5, 0, 0))
    truth = segment.truth(T)
    # |f| departs from g only through the centripetal and tangential terms of the arm
    assert np.abs(np.linalg.norm(truth.acc_mps2, axis=1) - GRAVITY_MPS2).max() > 0.05
    no_arm = BodySegment(np.random.default_rng(1), amplitude_deg=(40, 0, 0), lever_arm_m=(0, 0, 0))
    np.testing.assert_allclose(np.linalg.norm(no_arm.truth(T).acc_mps2, axis=1), GRAVITY_MPS2,
                               atol=1e-3)


def test_chip_model_inverts_exactly_without_noise():
    rng = np.random.default_rng(2)
    errors = draw_errors(ACCELEROMETER, rng, reference=True)
    chip = ChipSimulator(errors, rng)
    x = rng.normal(0, 5, (2000, 3))
    counts = chip.counts(x, 0.025).astype(float)
    back = np.linalg.solve(errors.counts_per_unit, (counts - errors.bias_counts).T).T
    # what is left is noise, bias wander and 1-count quantisation
    resid = back - x
    assert np.abs(resid.mean(axis=0)).max() < 0.01
    assert resid.std(axis=0).max() < 0.02
    # the reference chip defines the frame: X exact, Y in the X-Y plane
    assert errors.axes[0].tolist() == [1.0, 0.0, 0.0] and errors.axes[1, 2] == 0.0


def test_chips_clip_at_their_range_and_at_12_bits():
    import dataclasses

    rng = np.random.default_rng(3)
    errors = draw_errors(ACCELEROMETER, rng, reference=True)
    counts = ChipSimulator(errors, rng).counts(np.array([[100.0, -100.0, 0.0]]), 0.025).astype(int)
    # saturated at the chip's +-2 g (its own range, a few counts of noise), not at 12 bits
    full = errors.bias_counts + errors.scale * ACCELEROMETER.range_units
    empty = errors.bias_counts - errors.scale * ACCELEROMETER.range_units
    assert abs(counts[0, 0] - full[0]) < 5 and abs(counts[0, 1] - empty[1]) < 5
    assert 0 < counts.min() and counts.max() < 4095
    # a chip whose range reaches past the 12-bit converter clips at 0 and 4095
    wide = dataclasses.replace(errors, scale=errors.scale * 10)
    counts = ChipSimulator(wide, rng).counts(np.array([[100.0, -100.0, 0.0]]), 0.025).astype(int)
    assert counts[0, 0] == 4095 and counts[0, 1] == 0


def test_same_seed_same_bytes_and_different_seed_different_bytes():
    a = WispSystem(SimulationSettings(n_wisps=4, seed=5)).step(40).data
    b = WispSystem(SimulationSettings(n_wisps=4, seed=5)).step(40).data
    c = WispSystem(SimulationSettings(n_wisps=4, seed=6)).step(40).data
    assert a == b and a != c


def test_wisps_get_their_own_slots_and_errors():
    system = WispSystem(SimulationSettings(n_wisps=15, seed=7))
    assert {(w.channel, w.slot) for w in system.wisps} == {(c, s) for c in range(3) for s in range(5)}
    biases = {tuple(np.round(w.errors.gyro.bias_counts, 3)) for w in system.wisps}
    assert len(biases) == 15
    step = system.step(1)
    # base station order: slot by slot, the three channels of a slot together
    order = [(w.slot, w.channel) for w in sorted(system.wisps, key=lambda w: w.sensor_id)]
    sent = [order[i - 1] for i in step.sent.sensor_id]
    assert sent == sorted(sent)
    assert len(CHANNELS) == 9


def test_loss_and_corruption_rates_are_what_was_asked():
    system = WispSystem(SimulationSettings(n_wisps=15, seed=8, packet_loss=0.02,
                                           byte_error_rate=0.01))
    step = system.step(400)
    assert step.sent.dropped.mean() == pytest.approx(0.02, abs=0.004)
    damaged = step.sent.header_damaged | step.sent.body_damaged
    assert damaged[~step.sent.dropped].mean() == pytest.approx(1 - 0.99 ** 42, abs=0.02)


def test_truth_json_holds_the_hidden_parameters():
    system = WispSystem(SimulationSettings(n_wisps=2, seed=9))
    truth = system.ground_truth_dict()
    assert set(truth["wisps"]) == {"1", "2"}
    acc = truth["wisps"]["1"]["acc"]
    assert len(acc["bias_counts"]) == 3 and np.shape(acc["counts_per_unit"]) == (3, 3)
    assert abs(truth["clock_drift_ppm"]) < 100
