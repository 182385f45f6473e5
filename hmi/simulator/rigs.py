"""The paper's calibration rigs, simulated (paper: "Calibration hardware").

- ``static_fixture``: 18 lockable orientations held still, with smooth moves between.
- ``pendulum_run``: the WISP in a two-axis gimbal on the pendulum's shaft (so only gravity
  acts on it), one of the 18 orientations; rest vertical, raised and held horizontal,
  dropped; damped pendulum physics; a 200 Hz angular encoder with finite resolution on a
  clock of its own (unknown offset and drift against the WISP's).
- ``hand_rotation``: the run-time magnetometer procedure by hand: point each axis to
  magnetic north and south as well as a person can, wobbling, then tumble a while.
- ``motorised_gimbal``: one axis turned by a motor through full rotations at a constant
  rate, with an encoder, in three mountings so that every axis turns in the horizontal
  plane in two of them.

Each returns a :class:`RigRecording`: 40 Hz raw counts with exact truth, plus encoder
samples where the rig has an encoder.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from hmi.io.protocol import SAMPLE_RATE_HZ
from hmi.simulator.motion import (
    GRAVITY_MPS2,
    MotionScript,
    MotionTruth,
    Sequence,
    hold,
    turn,
)
from hmi.simulator.system import VirtualWisp, wisp_errors

ENCODER_RATE_HZ = 200.0
ENCODER_COUNTS_PER_REV = 1 << 15  # 0.011 degrees


def fixture_orientations() -> list[Rotation]:
    """The 18 orientations: each axis up and down (6), and the 12 halfway between two
    neighbouring faces (45 degree tilts)."""
    faces = [np.array(v, dtype=float) for v in
             ([0, 0, 1], [0, 0, -1], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0])]
    ups = list(faces)
    for i, a in enumerate(faces):
        for b in faces[i + 1:]:
            if abs(a @ b) < 0.5:
                ups.append((a + b) / np.linalg.norm(a + b))
    # orientation whose sensor-frame 'up' (the direction of specific force) is u
    out = []
    for u in ups:
        r, _ = Rotation.align_vectors([[0, 0, 1]], [u])
        out.append(r)
    assert len(out) == 18
    return out


@dataclass(frozen=True)
class RigRecording:
    """A rig run: raw counts at 40 Hz with the truth behind them."""

    t_s: np.ndarray
    """(n,) float64 WISP clock, seconds."""
    counts: np.ndarray
    """(n, 9) uint16 raw counts, acc_x .. mag_z."""
    truth: MotionTruth
    static: np.ndarray | None = None
    """(n,) bool samples where the rig holds the sensor still (when the rig knows)."""
    encoder_t_s: np.ndarray | None = None
    """(m,) float64 encoder clock, seconds (its own offset and drift)."""
    encoder_angle_deg: np.ndarray | None = None
    """(m,) float64 encoder angle, quantised."""
    axis_sensor: np.ndarray | None = None
    """(3,) the rig's rotation axis in the sensor frame (pendulum, gimbal)."""


def rig_wisp(seed: int, sensor_id: int, motion: MotionScript, run: int) -> VirtualWisp:
    """WISP ``sensor_id`` of world ``seed`` (the same errors as in the streaming simulator),
    with fresh noise for each ``run``."""
    return VirtualWisp(sensor_id, 0, 0, wisp_errors(seed, sensor_id), motion,
                       np.random.default_rng([seed, sensor_id, 100 + run]), 4.1)


def _sample(wisp: VirtualWisp, duration_s: float, t0_s: float = 0.0):
    t_s = t0_s + np.arange(int(round(duration_s * SAMPLE_RATE_HZ))) / SAMPLE_RATE_HZ
    counts, truth = wisp.sample(t_s)
    return t_s, counts, truth


def static_fixture(seed: int, sensor_id: int, *, hold_s: float = 5.0, move_s: float = 2.0,
                   run: int = 0, order: list[int] | None = None) -> RigRecording:
    """One continuous recording through the 18 fixture orientations."""
    poses = fixture_orientations()
    order = list(range(18)) if order is None else order
    segments = [(1.0 + hold_s, hold())]
    for a, b in zip(order[:-1], order[1:]):
        step = (poses[a].inv() * poses[b]).as_rotvec()
        angle = np.linalg.norm(step)
        segments.append((move_s, turn(step / angle, np.degrees(angle), move_s)))
        segments.append((hold_s, hold()))
    script = Sequence(poses[order[0]], segments)
    t_s, counts, truth = _sample(rig_wisp(seed, sensor_id, script, run), script.duration_s)
    # still = not within a move (with 0.25 s of margin either side)
    period = move_s + hold_s
    k = t_s - (1.0 + hold_s)
    phase = np.mod(k, period)
    static = (k < -0.25) | ((phase > move_s + 0.25) & (phase < period - 0.25))
    return RigRecording(t_s, counts, truth, static=static)


def lying_still(seed: int, sensor_id: int, duration_s: float, *, run: int = 0) -> RigRecording:
    """The sensor lying still on a table (for its noise: ``hmi calibrate noise``)."""
    from hmi.simulator.motion import Rest

    script = Rest(Rotation.from_euler("ZYX", [20.0, 3.0, -2.0], degrees=True))
    t_s, counts, truth = _sample(rig_wisp(seed, sensor_id, script, 500 + run), duration_s)
    return RigRecording(t_s, counts, truth, static=np.ones(len(t_s), dtype=bool))


class _Pendulum(MotionScript):
    """Rest vertical, raised to horizontal and held, dropped: theta(t) about earth X."""

    def __init__(self, gimbal: Rotation, rest_s, raise_s, hold_s, swing_s, rng):
        self.gimbal = gimbal
        self.rest_s, self.raise_s, self.hold_s = rest_s, raise_s, hold_s
        self.t_drop = rest_s + raise_s + hold_s
        self.duration_s = self.t_drop + swing_s
        length_m = rng.uniform(0.45, 0.55)  # equivalent length of the physical pendulum
        w0 = np.sqrt(GRAVITY_MPS2 / length_m)
        zeta = rng.uniform(0.015, 0.03)
        self.start = np.radians(90.0)
        sol = solve_ivp(lambda t, y: [y[1], -w0**2 * np.sin(y[0]) - 2 * zeta * w0 * y[1]],
                        (0.0, swing_s + 1.0), [self.start, 0.0], dense_output=True,
                        rtol=1e-11, atol=1e-12, method="DOP853")
        self._swing = sol.sol

    def angle_rad(self, t_s):
        t = np.asarray(t_s, dtype=float)
        x = np.clip((t - self.rest_s) / self.raise_s, 0, 1)
        raised = self.start * x**3 * (10 - 15 * x + 6 * x**2)
        swing = self._swing(np.clip(t - self.t_drop, 0, None))[0]
        return np.where(t < self.t_drop, raised, swing)

    def rotation(self, t_s):
        return Rotation.from_rotvec(np.outer(self.angle_rad(t_s), [1.0, 0, 0])) * self.gimbal


def _encoder(angle_of_true_t, duration_s, rng):
    offset_s = rng.uniform(-30.0, 30.0)
    drift = rng.normal(0.0, 20e-6)
    t_enc = offset_s + np.arange(0.0, duration_s * (1 + drift), 1.0 / ENCODER_RATE_HZ)
    t_true = (t_enc - offset_s) / (1 + drift)
    step = 360.0 / ENCODER_COUNTS_PER_REV
    angle = np.round(np.degrees(angle_of_true_t(t_true)) / step) * step
    return t_enc, angle


def pendulum_run(seed: int, sensor_id: int, orientation: int, *, run: int | None = None,
                 rest_s: float = 3.0, raise_s: float = 2.0, hold_s: float = 2.0,
                 swing_s: float = 15.0) -> RigRecording:
    """One pendulum run with the gimbal locked in fixture orientation ``orientation``."""
    run = orientation if run is None else run
    rng = np.random.default_rng([seed, sensor_id, 200 + run])
    gimbal = fixture_orientations()[orientation]
    script = _Pendulum(gimbal, rest_s, raise_s, hold_s, swing_s, rng)
    t_s, counts, truth = _sample(rig_wisp(seed, sensor_id, script, 200 + run), script.duration_s)
    t_enc, angle = _encoder(script.angle_rad, script.duration_s, rng)
    static = t_s < rest_s - 0.25
    return RigRecording(t_s, counts, truth, static=static, encoder_t_s=t_enc,
                        encoder_angle_deg=angle, axis_sensor=gimbal.inv().apply([1.0, 0, 0]))


def hand_rotation(seed: int, sensor_id: int, *, run: int = 0, aim_error_deg: float = 8.0,
                  feedback: bool = False, tumble_s: float = 20.0) -> RigRecording:
    """The run-time magnetometer procedure: each axis to north and south, then tumbling.

    Without ``feedback`` a person aims each axis at the field line and misses by about
    ``aim_error_deg``, as in the paper. With it, live coverage feedback guides them: they
    circle the field line with a shrinking radius until the feedback says 'reached'."""
    rng = np.random.default_rng([seed, sensor_id, 300 + run])
    from hmi.simulator.motion import FIELD_NWU_UT

    north = FIELD_NWU_UT / np.linalg.norm(FIELD_NWU_UT)
    spread = np.radians(aim_error_deg) / np.sqrt(2)
    targets = []
    for axis in rng.permutation(6):
        v = np.zeros(3)
        v[axis % 3] = 1.0 if axis < 3 else -1.0
        aim, _ = Rotation.align_vectors([north], [v])  # sensor axis v onto the field line
        miss = Rotation.from_rotvec(rng.normal(0, spread, 3))
        targets.append((aim if feedback else miss * aim, v))
    search_s = 4.0
    segments = [(1.0, hold())]
    current = Rotation.identity()
    for target, v in targets:
        start = target * Rotation.from_rotvec(_perpendicular(v) * 2 * spread) if feedback else target
        step = (current.inv() * start).as_rotvec()
        angle = np.linalg.norm(step)
        segments.append((2.0, turn(step / angle, np.degrees(angle), 2.0)))
        if feedback:
            segments.append((search_s, _spiral(v, 2 * spread, search_s)))
        segments.append((1.0, hold()))
        current = start * (_spiral(v, 2 * spread, search_s)(np.array([search_s]))[0]
                           if feedback else Rotation.identity())
    path = Sequence(Rotation.identity(), segments)

    tumble_axes = rng.normal(size=(3, 3))
    tumble_f = rng.uniform(0.05, 0.2, 3)

    class Hand(MotionScript):
        def rotation(self, t_s):
            t = np.asarray(t_s, dtype=float)
            base = path.rotation(np.minimum(t, path.duration_s))
            tau = np.clip(t - path.duration_s, 0, None)
            vec = sum(np.outer(np.sin(2 * np.pi * f * tau) * 2.0, a)
                      for f, a in zip(tumble_f, tumble_axes))
            wobble = np.outer(np.sin(2 * np.pi * 1.3 * t), [0.01, -0.008, 0.006])
            return base * Rotation.from_rotvec(vec + wobble)

    duration = path.duration_s + tumble_s
    t_s, counts, truth = _sample(rig_wisp(seed, sensor_id, Hand(), 300 + run), duration)
    return RigRecording(t_s, counts, truth)


def _perpendicular(v: np.ndarray) -> np.ndarray:
    e = np.array([1.0, 0, 0]) if abs(v[0]) < 0.9 else np.array([0, 1.0, 0])
    e = e - (e @ v) * v
    return e / np.linalg.norm(e)


def _spiral(v: np.ndarray, radius_rad: float, duration_s: float, turns_per_s: float = 1.0):
    """A Sequence step: the axis v circles its starting line with a shrinking radius; the
    step is relative to the start, which is offset from the centre by ``radius_rad``."""
    e1 = _perpendicular(v)
    e2 = np.cross(v, e1)
    offset = Rotation.from_rotvec(e1 * radius_rad)

    def step(tau):
        tau = np.asarray(tau, dtype=float)
        r = radius_rad * np.clip(1 - tau / duration_s, 0, 1)
        a = 2 * np.pi * turns_per_s * tau
        around = Rotation.from_rotvec(np.outer(r * np.cos(a), e1) + np.outer(r * np.sin(a), e2))
        return offset.inv() * around

    return step


GIMBAL_MOUNTINGS = {
    "z-up": Rotation.identity(),
    "x-up": Rotation.from_euler("y", -90, degrees=True),
    "y-up": Rotation.from_euler("x", 90, degrees=True),
}


def motorised_gimbal(seed: int, sensor_id: int, mounting: str, *, turns: float = 2.0,
                     period_s: float = 20.0, run: int = 0) -> RigRecording:
    """Full turns about the vertical at a constant rate, with an encoder on the motor."""
    rng = np.random.default_rng([seed, sensor_id, 400 + run])
    mount = GIMBAL_MOUNTINGS[mounting]
    lead_s = 2.0
    rate = 2 * np.pi / period_s

    def angle_rad(t_s):
        t = np.asarray(t_s, dtype=float) - lead_s
        return np.where(t > 0, rate * t, 0.0)

    class Gimbal(MotionScript):
        def rotation(self, t_s):
            return Rotation.from_rotvec(np.outer(angle_rad(t_s), [0, 0, 1.0])) * mount

    duration = lead_s + turns * period_s
    t_s, counts, truth = _sample(rig_wisp(seed, sensor_id, Gimbal(), 400 + run), duration)
    t_enc, angle = _encoder(angle_rad, duration, rng)
    return RigRecording(t_s, counts, truth, encoder_t_s=t_enc, encoder_angle_deg=angle,
                        axis_sensor=mount.inv().apply([0, 0, 1.0]))
