"""The second activity generator (hmi/simulator/everyday.py), for evaluation only: it makes
what the training generator never makes, deterministically, with the sensor slipped and the
gestures at another day's size."""

from collections import Counter

import numpy as np

from hmi.simulator.everyday import KINDS, EverydayHead, EverydaySession
from hmi.simulator.gestures import SimulatedUser, daily_activity

T = np.arange(0.0, 600.0, 1 / 40.0)


def _rates(script) -> np.ndarray:
    return np.linalg.norm(script.truth(T).gyro_dps, axis=1)


def test_ten_minutes_hold_every_kind_of_episode_and_are_the_same_for_a_seed():
    head = EverydayHead(np.random.default_rng(3), 600.0)
    kinds = Counter(k for k, _, _ in head.episodes)
    assert set(kinds) == set(KINDS) and kinds["glance"] >= 10 and kinds["talking"] >= 10
    again = EverydayHead(np.random.default_rng(3), 600.0)
    assert np.array_equal(head.angles_deg(T), again.angles_deg(T))
    assert not np.array_equal(head.angles_deg(T), EverydayHead(np.random.default_rng(4), 600.0).angles_deg(T))


def test_it_moves_in_ways_the_training_generator_never_does():
    everyday = _rates(EverydayHead(np.random.default_rng(3), 600.0))
    daily = _rates(daily_activity(np.random.default_rng(3), 600.0))
    assert daily.max() < 60.0  # slow looks about
    assert everyday.max() > 200.0 and np.percentile(everyday, 99) > 2 * daily.max()  # glances, coughs


def test_the_posture_stays_within_reach_and_each_glance_comes_back():
    head = EverydayHead(np.random.default_rng(5), 1200.0)
    angles = head.angles_deg(np.arange(0.0, 1200.0, 0.05))
    assert np.abs(angles[:, 1:]).max() < 15.0 + 16.0 + 3.0  # posture clip + a cough + talking
    for kind, start, end in head.episodes:
        if kind == "glance":
            before, after = head.angles_deg(np.array([start, end]))
            assert abs(after[0] - before[0]) < 1e-6


def test_a_session_slips_the_sensor_and_changes_the_gestures_size():
    user = SimulatedUser(amplitude=0.8, speed=1.0, tremor_deg=0.3)
    factors = []
    for seed in range(12):
        s = EverydaySession(["nod", "shake"], user, np.random.default_rng(seed), 120.0)
        assert 10.0 <= s.slip_deg <= 20.0
        assert abs(np.degrees(s.slip.magnitude()) - s.slip_deg) < 1e-9
        assert 0.7 <= s.amplitude_factor <= 0.85 or 1.15 <= s.amplitude_factor <= 1.3
        assert s.labels and all(0 < a < b <= 120.0 for a, b, _ in s.labels)
        factors.append(s.amplitude_factor)
    assert min(factors) < 1.0 < max(factors)  # smaller and larger days both drawn
    alone = EverydaySession([], user, np.random.default_rng(0), 60.0)
    assert alone.labels == []
