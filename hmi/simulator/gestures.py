"""Simulated gestures: parametric body-segment trajectories performed by simulated users.

A gesture is a short angle trajectory of a segment (head by default) about its neutral
pose: ``nod`` (chin down and back), ``shake`` (turn left, right, left, back), ``tilt``
(right ear down and back), ``flick`` (a quick small turn and back), ``circle`` (the nose
draws a circle). A user has their own amplitude (a low-strength user's gestures are
small), speed and tremor; every take varies a little around them. Sessions put gestures
between rest and daily activity, with the labels beside.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from hmi.simulator.motion import MotionScript, activity_session

GESTURES = ("nod", "shake", "tilt", "flick", "circle")
_BASE_S = {"nod": 1.0, "shake": 1.6, "tilt": 1.1, "flick": 0.5, "circle": 1.8}
_BASE_DEG = {"nod": 18.0, "shake": 18.0, "tilt": 15.0, "flick": 12.0, "circle": 12.0}


@dataclass(frozen=True)
class SimulatedUser:
    """A simulated user's way of moving: amplitude, speed, tremor and variability of their
    gestures."""

    amplitude: float = 1.0
    """Fraction of a typical gesture's size (0.3 for a user with a third of the range)."""
    speed: float = 1.0
    tremor_deg: float = 0.3
    """Tremor amplitude at 4-8 Hz, degrees."""

    @classmethod
    def draw(cls, rng: np.random.Generator) -> "SimulatedUser":
        return cls(amplitude=float(rng.uniform(0.35, 1.0)), speed=float(rng.uniform(0.7, 1.3)),
                   tremor_deg=float(rng.uniform(0.1, 0.8)))


def gesture_angles(name: str, tau: np.ndarray, duration_s: float, amp_deg: float) -> np.ndarray:
    """(n, 3) Z, Y, X angles (turn, nod, tilt) of a gesture at tau in [0, duration_s]."""
    x = np.clip(tau / duration_s, 0, 1)
    bump = np.sin(np.pi * x) ** 2  # out and back, smooth at both ends
    out = np.zeros((len(tau), 3))
    if name == "nod":
        out[:, 1] = amp_deg * bump
    elif name == "tilt":
        out[:, 2] = amp_deg * bump
    elif name == "shake":
        out[:, 0] = amp_deg * np.sin(2 * np.pi * 1.5 * x) * np.sin(np.pi * x)
    elif name == "flick":
        out[:, 0] = amp_deg * np.sin(np.pi * x) ** 4
    elif name == "circle":
        env = np.sin(np.pi * x) ** 0.5
        out[:, 0] = amp_deg * env * np.sin(2 * np.pi * x)
        out[:, 1] = amp_deg * env * (1 - np.cos(2 * np.pi * x)) / 2
    else:
        raise ValueError(f"unknown gesture {name!r}; known: {', '.join(GESTURES)}")
    return out


@dataclass(frozen=True)
class Performance:
    """One simulated performance of a gesture: its label, start time and shape."""

    label: str
    start_s: float
    duration_s: float
    amp_deg: float


class GestureSession(MotionScript):
    """A segment at neutral, doing daily activity or resting, with gestures placed on it."""

    def __init__(self, performances: list[Performance], user: SimulatedUser,
                 rng: np.random.Generator, *, background=None, neutral=Rotation.identity(),
                 lever_arm_m=(0.0, 0.0, 0.12)):
        self.performances = performances
        self.user = user
        self.background = background
        self.neutral = neutral
        self._lever = np.asarray(lever_arm_m, dtype=float)
        self._tremor_f = rng.uniform(4, 8, 3)
        self._tremor_phase = rng.uniform(0, 2 * np.pi, 3)

    def angles_deg(self, t_s: np.ndarray) -> np.ndarray:
        t = np.asarray(t_s, dtype=float)
        out = self.user.tremor_deg * np.sin(2 * np.pi * self._tremor_f * t[:, None] + self._tremor_phase)
        for p in self.performances:
            inside = (t >= p.start_s) & (t <= p.start_s + p.duration_s)
            if inside.any():
                out[inside] += gesture_angles(p.label, t[inside] - p.start_s, p.duration_s, p.amp_deg)
        return out

    def rotation(self, t_s):
        base = self.background.rotation(t_s) if self.background is not None else self.neutral
        gesture = Rotation.from_euler("ZYX", np.radians(self.angles_deg(t_s)))
        return base * gesture

    def position_m(self, t_s):
        return self.rotation(t_s).apply(self._lever)

    @property
    def labels(self) -> list[tuple[float, float, str]]:
        return [(p.start_s, p.start_s + p.duration_s, p.label) for p in self.performances]


def perform(label: str, start_s: float, user: SimulatedUser, rng: np.random.Generator) -> Performance:
    """One take of a gesture by a user: their size and speed, varied a little."""
    duration = _BASE_S[label] / user.speed * rng.uniform(0.85, 1.15)
    amp = _BASE_DEG[label] * user.amplitude * rng.uniform(0.8, 1.2)
    return Performance(label, start_s, duration, amp)


def take_session(label: str, user: SimulatedUser, rng: np.random.Generator,
                 rest_s: tuple[float, float] = (0.8, 1.5)) -> tuple[GestureSession, float]:
    """One take: rest, the gesture, rest. Returns the script and its duration."""
    before = rng.uniform(*rest_s)
    p = perform(label, before, user, rng)
    return GestureSession([p], user, rng), before + p.duration_s + rng.uniform(*rest_s)


def daily_activity(rng: np.random.Generator, duration_s: float, hold_s=(2.0, 8.0)):
    """The head in daily use between gestures: looks about (turns up to 25°, nods 12°,
    tilts 8°, each move 1.5-4 s) and holds each pose ``hold_s``."""
    return activity_session(rng, duration_s, reach_deg=(25.0, 12.0, 8.0), move_s=(1.5, 4.0),
                            hold_s=hold_s)


def stream_session(labels: list[str], user: SimulatedUser, rng: np.random.Generator,
                   duration_s: float, gap_s: tuple[float, float] = (4.0, 10.0),
                   activity: bool = True) -> GestureSession:
    """Gestures at random times, between rest and (optionally) daily activity."""
    performances, t = [], rng.uniform(*gap_s)
    while t < duration_s - 3.0:
        p = perform(str(rng.choice(labels)), t, user, rng)
        performances.append(p)
        t += p.duration_s + rng.uniform(*gap_s)
    background = daily_activity(rng, duration_s) if activity else None
    return GestureSession(performances, user, rng, background=background)
