"""Motion scripts: what a simulated WISP goes through, as exact ground truth.

A script is a function of time giving the sensor's orientation (sensor frame to earth
frame) and the position of its centre. Rates and specific force follow by differentiation,
so every script is physically consistent. Frames:

- Earth frame ``NWU``: North (X), West (Y), Up (Z).
- Sensor frame: the WISP case; X, Y along the long and short edges of the board, Z out of
  the top face. The simulated accelerometer chip defines it (see sensors.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from hmi.io.parts import GRAVITY_MPS2  # the paper's |g|

GRAVITY_NWU_MPS2 = np.array([0.0, 0.0, -GRAVITY_MPS2])
# Victoria, BC (the paper's lab): about 53 uT with a 71 degree dip below north
FIELD_UT = 53.0
FIELD_DIP_DEG = 71.0
FIELD_NWU_UT = FIELD_UT * np.array(
    [np.cos(np.radians(FIELD_DIP_DEG)), 0.0, -np.sin(np.radians(FIELD_DIP_DEG))]
)

_H_ROT_S = 1e-4
_H_POS_S = 2e-3


@dataclass(frozen=True)
class MotionTruth:
    """Ground truth at sample instants."""

    t_s: np.ndarray
    """(n,) float64 seconds on the simulation clock."""
    q_wxyz: np.ndarray
    """(n, 4) float64 unit quaternion, sensor frame to earth (NWU) frame, scalar first."""
    gyro_dps: np.ndarray
    """(n, 3) float64 angular rate of the sensor frame, in the sensor frame, deg/s."""
    acc_mps2: np.ndarray
    """(n, 3) float64 specific force (acceleration minus gravity), sensor frame, m/s^2."""
    mag_ut: np.ndarray
    """(n, 3) float64 magnetic field in the sensor frame, microtesla."""


class MotionScript:
    """Base: subclasses give ``rotation(t_s) -> Rotation`` and ``position_m(t_s) -> (n, 3)``."""

    def rotation(self, t_s: np.ndarray) -> Rotation:  # pragma: no cover - interface
        raise NotImplementedError("abstract")

    def position_m(self, t_s: np.ndarray) -> np.ndarray:
        return np.zeros((len(t_s), 3))

    def truth(self, t_s: np.ndarray, field_nwu_ut: np.ndarray = FIELD_NWU_UT) -> MotionTruth:
        t_s = np.asarray(t_s, dtype=float)
        r = self.rotation(t_s)
        r_a = self.rotation(t_s - _H_ROT_S / 2)
        r_b = self.rotation(t_s + _H_ROT_S / 2)
        gyro_dps = np.degrees((r_a.inv() * r_b).as_rotvec() / _H_ROT_S)
        p = self.position_m
        accel_nwu = (p(t_s + _H_POS_S) - 2 * p(t_s) + p(t_s - _H_POS_S)) / _H_POS_S**2
        inv = r.inv()
        q_xyzw = r.as_quat()
        return MotionTruth(
            t_s=t_s,
            q_wxyz=np.column_stack([q_xyzw[:, 3], q_xyzw[:, :3]]),
            gyro_dps=gyro_dps,
            acc_mps2=inv.apply(accel_nwu - GRAVITY_NWU_MPS2),
            mag_ut=inv.apply(np.tile(field_nwu_ut, (len(t_s), 1))),
        )


def _min_jerk(x: np.ndarray) -> np.ndarray:
    """Smooth 0 -> 1 profile with zero rate and acceleration at both ends."""
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (10 - 15 * x + 6 * x**2)


@dataclass(frozen=True)
class Rest(MotionScript):
    """Held still in one orientation."""

    orientation: Rotation = Rotation.identity()

    def rotation(self, t_s):
        return Rotation.from_quat(np.tile(self.orientation.as_quat(), (len(t_s), 1)))


class Sequence(MotionScript):
    """Segments one after another; each segment's motion starts where the last one ended.

    Segments are ``(duration_s, step)`` where ``step(tau_s) -> Rotation`` is a relative
    rotation in the sensor frame (identity at ``tau_s = 0``)."""

    def __init__(self, start: Rotation, segments: list[tuple[float, object]],
                 lever_arm_m=(0.0, 0.0, 0.0)):
        self._start = start
        self._lever = np.asarray(lever_arm_m, dtype=float)
        self._durations = np.array([d for d, _ in segments], dtype=float)
        self._steps = [s for _, s in segments]
        self._t0 = np.concatenate(([0.0], np.cumsum(self._durations)))
        ends = [start]
        for d, step in zip(self._durations, self._steps):
            ends.append(ends[-1] * step(np.array([d]))[0])
        self._begin = ends[:-1]
        self.duration_s = float(self._t0[-1])

    def rotation(self, t_s):
        t_s = np.asarray(t_s, dtype=float)
        k = np.clip(np.searchsorted(self._t0, t_s, side="right") - 1, 0, len(self._steps) - 1)
        quats = np.empty((len(t_s), 4))
        for i in np.unique(k):
            sel = k == i
            tau = np.clip(t_s[sel] - self._t0[i], 0.0, self._durations[i])
            quats[sel] = (self._begin[i] * self._steps[i](tau)).as_quat()
        return Rotation.from_quat(quats)

    def position_m(self, t_s):
        if not self._lever.any():
            return np.zeros((len(t_s), 3))
        return self.rotation(t_s).apply(self._lever)


def hold():
    """A Sequence step that stays put."""
    return lambda tau: Rotation.from_rotvec(np.zeros((len(tau), 3)))


def turn(axis_sensor, angle_deg: float, duration_s: float):
    """A Sequence step: rotate by angle_deg about a sensor-frame axis, minimum-jerk."""
    axis = np.asarray(axis_sensor, dtype=float)
    axis = axis / np.linalg.norm(axis)
    angle = np.radians(angle_deg)
    return lambda tau: Rotation.from_rotvec(
        np.outer(_min_jerk(np.asarray(tau) / duration_s) * angle, axis))


def spin(axis_sensor, rate_dps: float, ramp_s: float = 0.5):
    """A Sequence step: spin up to a constant rate about a sensor-frame axis."""
    axis = np.asarray(axis_sensor, dtype=float)
    axis = axis / np.linalg.norm(axis)
    rate = np.radians(rate_dps)

    def step(tau):
        tau = np.asarray(tau, dtype=float)
        # integral of rate * min_jerk(t / ramp) for the ramp, then constant rate
        x = np.clip(tau / ramp_s, 0, 1)
        ramp_angle = rate * ramp_s * (2.5 * x**4 - 3 * x**5 + x**6)
        angle = np.where(tau < ramp_s, ramp_angle, rate * ramp_s * 0.5 + rate * (tau - ramp_s))
        return Rotation.from_rotvec(np.outer(angle, axis))

    return step


class BodySegment(MotionScript):
    """A body segment (head, forearm, ...) moving about a joint as a sum of smooth random
    sinusoids, with the sensor at a lever arm from the joint centre.

    Angles are intrinsic Z-Y-X (turn, nod, tilt) about the segment's neutral pose."""

    def __init__(self, rng: np.random.Generator, neutral: Rotation = Rotation.identity(),
                 amplitude_deg=(30.0, 20.0, 10.0), frequency_hz=(0.1, 0.8), n_components=4,
                 lever_arm_m=(0.0, 0.0, 0.12)):
        self._neutral = neutral
        self._lever = np.asarray(lever_arm_m, dtype=float)
        lo, hi = frequency_hz
        self._f = rng.uniform(lo, hi, (3, n_components))
        self._phase = rng.uniform(0, 2 * np.pi, (3, n_components))
        weights = rng.uniform(0.3, 1.0, (3, n_components))
        weights /= weights.sum(axis=1, keepdims=True)
        self._amp = np.radians(np.asarray(amplitude_deg, dtype=float))[:, None] * weights

    def _angles(self, t_s):
        t = np.asarray(t_s, dtype=float)[:, None, None]
        return np.sum(self._amp * np.sin(2 * np.pi * self._f * t + self._phase), axis=2)

    def rotation(self, t_s):
        return self._neutral * Rotation.from_euler("ZYX", self._angles(t_s))

    def position_m(self, t_s):
        return self.rotation(t_s).apply(self._lever)


def activity_session(rng: np.random.Generator, duration_s: float, *,
                     neutral: Rotation = Rotation.identity(), reach_deg=(40.0, 25.0, 15.0),
                     move_s=(0.8, 3.0), hold_s=(0.5, 5.0), lever_arm_m=(0.0, 0.0, 0.12)
                     ) -> Sequence:
    """A body segment in use: moves to random poses within reach of neutral (turn, nod,
    tilt up to reach_deg), minimum-jerk, each followed by a hold; the way a person looks
    around, gestures and pauses, rather than moving without end."""
    segments, current, t = [], neutral, 0.0
    while t < duration_s:
        angles = np.radians(rng.uniform(-1, 1, 3) * np.asarray(reach_deg))
        target = neutral * Rotation.from_euler("ZYX", angles)
        step = (current.inv() * target).as_rotvec()
        angle = np.linalg.norm(step)
        d_move = rng.uniform(*move_s)
        if angle > 1e-6:
            segments.append((d_move, turn(step / angle, np.degrees(angle), d_move)))
        d_hold = rng.uniform(*hold_s)
        segments.append((d_hold, hold()))
        current, t = target, t + d_move + d_hold
    return Sequence(neutral, segments, lever_arm_m=lever_arm_m)


class MagneticDisturbance(MotionScript):
    """A script moved through places where the field is bent: near a steel desk, a
    wheelchair's frame, a radiator. Each episode ``(start_s, duration_s, vector_ut)`` adds a
    fixed earth-frame vector to the field, ramped in and out over a second."""

    def __init__(self, script: MotionScript, episodes: list[tuple[float, float, tuple]]):
        self.script = script
        self.episodes = [(float(a), float(d), np.asarray(v, dtype=float)) for a, d, v in episodes]

    def rotation(self, t_s):
        return self.script.rotation(t_s)

    def position_m(self, t_s):
        return self.script.position_m(t_s)

    def field_nwu_ut(self, t_s: np.ndarray) -> np.ndarray:
        t = np.asarray(t_s, dtype=float)
        field = np.tile(FIELD_NWU_UT, (len(t), 1))
        for start, duration, vector in self.episodes:
            ramp = np.clip(np.minimum(t - start, start + duration - t), 0, 1.0)
            field += ramp[:, None] * vector
        return field

    def truth(self, t_s, field_nwu_ut=None):
        t_s = np.asarray(t_s, dtype=float)
        base = MotionScript.truth(self, t_s)
        field = self.field_nwu_ut(t_s)
        inv = Rotation.from_quat(base.q_wxyz[:, [1, 2, 3, 0]]).inv()
        return MotionTruth(base.t_s, base.q_wxyz, base.gyro_dps, base.acc_mps2, inv.apply(field))


class ScriptedSegment(MotionScript):
    """A body segment following a scripted session, the sensor strapped on it with an
    arbitrary mounting: ``phases`` are ``(duration_s, axis, amplitude_deg, cycles)`` with
    axis 0/1/2 = about the segment's Z/Y/X (or None to hold); each moving phase swings
    ``amplitude_deg`` both ways ``cycles`` times (a sine). ``segment_to_sensor`` holds the
    segment's axes in the sensor frame."""

    def __init__(self, neutral_segment: Rotation, segment_to_sensor: np.ndarray, phases,
                 lever_arm_m=(0.0, 0.0, 0.0)):
        self.neutral = neutral_segment
        self.mounting = Rotation.from_matrix(segment_to_sensor)
        self.phases = list(phases)
        self._lever = np.asarray(lever_arm_m, dtype=float)
        self._starts = np.concatenate(([0.0], np.cumsum([p[0] for p in self.phases])))

    def segment_angles_deg(self, t_s) -> np.ndarray:
        """(n, 3) the true Z, Y, X angles of the segment from neutral."""
        t = np.asarray(t_s, dtype=float)
        out = np.zeros((len(t), 3))
        for (duration, axis, amplitude, cycles), start in zip(self.phases, self._starts):
            if axis is None:
                continue
            tau = t - start
            inside = (tau >= 0) & (tau < duration)
            out[inside, axis] = amplitude * np.sin(2 * np.pi * cycles * tau[inside] / duration)
        return out

    def rotation(self, t_s):
        segment = self.neutral * Rotation.from_euler("ZYX", np.radians(self.segment_angles_deg(t_s)))
        return segment * self.mounting.inv()

    def position_m(self, t_s):
        if not self._lever.any():
            return np.zeros((len(t_s), 3))
        return self.rotation(t_s).apply(self._lever)


class Delayed(MotionScript):
    """A script that starts at ``start_s`` (held at its start pose before)."""

    def __init__(self, script: MotionScript, start_s: float):
        self.script, self.start_s = script, start_s

    def rotation(self, t_s):
        return self.script.rotation(np.maximum(np.asarray(t_s, dtype=float) - self.start_s, 0.0))

    def position_m(self, t_s):
        return self.script.position_m(np.maximum(np.asarray(t_s, dtype=float) - self.start_s, 0.0))


class Tremor(MotionScript):
    """``script`` with a tremor on top: three sinusoids per axis of the segment (4-8 Hz,
    ``amplitude_deg`` each, random phases), as a person with a head or hand tremor has."""

    def __init__(self, script: MotionScript, rng: np.random.Generator, amplitude_deg: float = 0.3):
        self._script = script
        self._amp = np.radians(amplitude_deg) / np.sqrt(3)
        self._f = rng.uniform(4.0, 8.0, (3, 3))
        self._phase = rng.uniform(0, 2 * np.pi, (3, 3))

    def rotation(self, t_s):
        t = np.asarray(t_s, dtype=float)[:, None, None]
        wobble = self._amp * np.sum(np.sin(2 * np.pi * self._f * t + self._phase), axis=2)
        return self._script.rotation(t_s) * Rotation.from_rotvec(wobble)

    def position_m(self, t_s):
        return self._script.position_m(t_s)


class SlowTurns(MotionScript):
    """``script`` turned slowly about the vertical now and then: every ``every_s`` (on
    average) a deliberate turn at ``rate_dps`` (1-2 deg/s) for 10-30 s, one way or the other,
    and back later: following a slow thing with the eyes, turning in a wheelchair."""

    def __init__(self, script: MotionScript, rng: np.random.Generator, duration_s: float,
                 rate_dps=(1.0, 2.0), every_s: float = 60.0):
        self._script = script
        starts, rates, lengths = [], [], []
        t = rng.uniform(10.0, every_s)
        sign = 1.0
        while t < duration_s:
            starts.append(t)
            rates.append(sign * rng.uniform(*rate_dps))
            lengths.append(rng.uniform(10.0, 30.0))
            sign = -sign
            t += lengths[-1] + rng.uniform(0.5, 1.5) * every_s
        self._turns = np.array([starts, rates, lengths]).reshape(3, -1)

    def heading_deg(self, t_s) -> np.ndarray:
        t = np.asarray(t_s, dtype=float)[:, None]
        start, rate, length = self._turns
        # each turn ramps its rate in and out over 1 s (no step in angular rate)
        into, out = np.clip(t - start, 0.0, 1.0), np.clip(t - start - length + 1.0, 0.0, 1.0)
        inside = np.clip(t - start, 0.0, length) - (into - into**2 / 2) - out**2 / 2
        return np.sum(rate * inside, axis=1)

    def rotation(self, t_s):
        yaw = Rotation.from_euler("z", self.heading_deg(t_s)[:, None], degrees=True)
        return yaw * self._script.rotation(t_s)

    def position_m(self, t_s):
        yaw = Rotation.from_euler("z", self.heading_deg(t_s)[:, None], degrees=True)
        return yaw.apply(self._script.position_m(t_s))
