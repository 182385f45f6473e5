"""A second activity generator, for evaluation only: what a head does in a day that the
training generator (:func:`hmi.simulator.gestures.daily_activity`: slow looks about, held
poses) never does. Nothing under ``training/`` may use it (an import contract in
``pyproject.toml``), so a model is never tuned to it.

Episodes, each drawn at random, one after another with pauses:

- **talking**: small fast nods and turns (0.5-2.5 deg at 2.5-5 Hz) for 2-8 s;
- **coughing**: 1-3 sharp forward flexions (8-16 deg down in 0.15-0.3 s, back in 0.3-0.5 s);
- **quick glances**: a fast turn of 20-45 deg in 0.2-0.4 s, a hold of 0.3-1.5 s, and back;
- **posture changes**: a slow shift of the nod and tilt (3-12 deg over 2-4 s) that stays;
- **stillness** between them.

:class:`EverydaySession` puts a user's gestures on that background, with the sensor slipped
10-20 deg on the head (the headband moved since the training day) and the gestures made at
another day's size (x0.7-0.85 or x1.15-1.3 of the user's amplitude).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial.transform import Rotation

from hmi.simulator.gestures import GestureSession, SimulatedUser, perform
from hmi.simulator.motion import MotionScript

KINDS = ("talking", "coughing", "glance", "posture", "still")
_WEIGHTS = (0.3, 0.1, 0.25, 0.1, 0.25)


def _smooth_step(x: np.ndarray) -> np.ndarray:
    """0 -> 1 with zero velocity at both ends (minimum jerk)."""
    x = np.clip(x, 0.0, 1.0)
    return x ** 3 * (10 - 15 * x + 6 * x ** 2)


class EverydayHead(MotionScript):
    """The head through ``duration_s`` of everyday episodes (turn, nod, tilt angles from
    neutral, deg); ``episodes`` lists (kind, start_s, end_s)."""

    def __init__(self, rng: np.random.Generator, duration_s: float):
        self._pieces: list[tuple[float, float, object]] = []
        self.episodes: list[tuple[str, float, float]] = []
        posture = np.zeros(3)
        t = 0.0
        while t < duration_s:
            kind = str(rng.choice(KINDS, p=_WEIGHTS))
            length, piece, posture = self._episode(kind, rng, posture)
            self._pieces.append((t, t + length, piece))
            self.episodes.append((kind, t, t + length))
            t += length + rng.uniform(0.5, 3.0)

    @staticmethod
    def _episode(kind: str, rng: np.random.Generator, posture: np.ndarray):
        """(length, angles(u) for u in seconds from the episode's start, posture after it)."""
        if kind == "talking":
            length = rng.uniform(2.0, 8.0)
            f = rng.uniform(2.5, 5.0, 3)
            amp = np.array([rng.uniform(0.5, 2.0), rng.uniform(0.5, 2.5), rng.uniform(0.3, 1.0)])
            phase = rng.uniform(0, 2 * np.pi, 3)
            envelope = lambda u: np.sin(np.pi * np.clip(u / length, 0, 1))[:, None]  # noqa: E731
            return length, lambda u: posture + envelope(u) * amp * np.sin(2 * np.pi * f * u[:, None] + phase), posture
        if kind == "coughing":
            n = int(rng.integers(1, 4))
            down, up = rng.uniform(0.15, 0.3, n), rng.uniform(0.3, 0.5, n)
            depth = rng.uniform(8.0, 16.0, n)
            gaps = rng.uniform(0.3, 0.8, n)
            starts = np.concatenate([[0.0], np.cumsum(down + up + gaps)[:-1]])

            def cough(u):
                nod = np.zeros(len(u))
                for s, d, r, a in zip(starts, down, up, depth):
                    rel = u - s
                    nod += a * np.where(rel < d, _smooth_step(rel / d), 1.0 - _smooth_step((rel - d) / r)) \
                        * ((rel >= 0) & (rel <= d + r))
                return posture + np.column_stack([np.zeros(len(u)), nod, np.zeros(len(u))])
            return float(starts[-1] + down[-1] + up[-1]), cough, posture
        if kind == "glance":
            side = rng.choice([-1.0, 1.0])
            angle, move, hold = side * rng.uniform(20.0, 45.0), rng.uniform(0.2, 0.4), rng.uniform(0.3, 1.5)
            back = rng.uniform(0.25, 0.5)

            def glance(u):
                turn = angle * np.where(u < move + hold, _smooth_step(u / move),
                                        1.0 - _smooth_step((u - move - hold) / back))
                return posture + np.column_stack([turn, np.zeros(len(u)), np.zeros(len(u))])
            return move + hold + back, glance, posture
        if kind == "posture":
            length = rng.uniform(2.0, 4.0)
            shift = np.array([0.0, *rng.uniform(-1, 1, 2) * rng.uniform(3.0, 12.0)])
            new = np.clip(posture + shift, -15.0, 15.0)  # a person does not drift without end
            return length, lambda u: posture + (new - posture) * _smooth_step(u / length)[:, None], new
        length = rng.uniform(1.0, 4.0)
        return length, lambda u: np.tile(posture, (len(u), 1)), posture

    def angles_deg(self, t_s: np.ndarray) -> np.ndarray:
        """(n, 3) turn, nod, tilt from neutral: inside an episode its motion, between two the
        pose the last one ended in."""
        t = np.asarray(t_s, dtype=float)
        out = np.zeros((len(t), 3))
        starts = np.array([start for start, _, _ in self._pieces])
        which = np.searchsorted(starts, t, side="right") - 1
        for k in np.unique(which[which >= 0]):
            start, end, piece = self._pieces[k]
            at = which == k
            out[at] = piece(np.minimum(t[at], end) - start)
        return out

    def rotation(self, t_s):
        return Rotation.from_euler("ZYX", np.radians(self.angles_deg(t_s)))


class EverydaySession(MotionScript):
    """A user's gestures on the everyday background, the sensor slipped ``slip`` from where it
    sat when the model was trained, the gestures at ``amplitude_factor`` of the user's size."""

    def __init__(self, labels: list[str], user: SimulatedUser, rng: np.random.Generator, duration_s: float,
                 *, gap_s: tuple[float, float] = (4.0, 10.0), lever_arm_m=(0.0, 0.0, 0.12)):
        self.slip_deg = float(rng.uniform(10.0, 20.0))
        axis = rng.normal(size=3)
        self.slip = Rotation.from_rotvec(np.radians(self.slip_deg) * axis / np.linalg.norm(axis))
        smaller = rng.random() < 0.5
        self.amplitude_factor = float(rng.uniform(0.7, 0.85) if smaller else rng.uniform(1.15, 1.3))
        day = dataclasses.replace(user, amplitude=user.amplitude * self.amplitude_factor)
        performances, t = [], rng.uniform(*gap_s)
        while labels and t < duration_s - 3.0:
            p = perform(str(rng.choice(labels)), t, day, rng)
            performances.append(p)
            t += p.duration_s + rng.uniform(*gap_s)
        self.background = EverydayHead(rng, duration_s)
        self._session = GestureSession(performances, day, rng, background=self.background)
        self._lever = np.asarray(lever_arm_m, dtype=float)

    @property
    def labels(self) -> list[tuple[float, float, str]]:
        return self._session.labels

    def rotation(self, t_s):
        return self._session.rotation(t_s) * self.slip

    def position_m(self, t_s):
        return self._session.rotation(t_s).apply(self._lever)
