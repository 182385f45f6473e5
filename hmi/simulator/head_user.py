"""A simulated user who points with the head: scripted for the demo, or in closed loop
with the pointer for the pointing task.

The head's turn and nod angles (degrees from neutral, about the head's Z and Y) are
given as points in time and joined linearly; gestures (hmi.simulator.gestures) are laid
on top. The WISP is strapped on aligned with the head.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from hmi.simulator.gestures import GestureSession, Performance, SimulatedUser, perform
from hmi.simulator.motion import MotionScript


class HeadTrajectory(MotionScript):
    """Turn, nod and tilt angles joined linearly between points; held after the last one."""

    def __init__(self):
        self.t_s = [0.0]
        self.points = [np.zeros(3)]

    def append(self, t_s: float, turn_deg: float, nod_deg: float, tilt_deg: float = 0.0) -> None:
        self.t_s.append(t_s)
        self.points.append(np.array([turn_deg, nod_deg, tilt_deg]))

    def angles_deg(self, t_s) -> np.ndarray:
        """(n, 3) turn, nod, tilt (about the head's Z, Y, X), degrees."""
        t = np.asarray(t_s, dtype=float)
        p = np.array(self.points)
        return np.column_stack([np.interp(t, self.t_s, p[:, i]) for i in range(3)])

    def rotation(self, t_s):
        return Rotation.from_euler("ZYX", np.radians(self.angles_deg(t_s)))


DEMO_SCRIPT = (  # (start_s, what): head moves and gestures of the demo's user
    (2.5, "look right"), (5.5, "nod"), (8.0, "look down-left"), (11.0, "tilt"),
    (14.0, "look back"), (17.0, "circle"), (20.0, "nod"), (23.0, "shake"), (26.0, "shake"),
)
_LOOKS = {"look right": (-14.0, 0.0), "look down-left": (8.0, 6.0), "look back": (0.0, 0.0)}


DEMO_PERIOD_S = 30.0


def demo_session(seed: int, user: SimulatedUser | None = None,
                 repeats: int = 1) -> tuple[GestureSession, list]:
    """The demo's user: looks about (the pointer follows), nods (click), tilts (right
    click), draws a circle (Enter, which asks for a confirming nod), shakes twice (pause,
    resume); ``repeats`` times, every 30 s."""
    rng = np.random.default_rng([seed, 6])
    user = user or SimulatedUser.draw(np.random.default_rng([1, 42]))  # the bundled model's user
    head = HeadTrajectory()
    turn, nod = 0.0, 0.0
    performances: list[Performance] = []
    script = [(k * DEMO_PERIOD_S + start, what) for k in range(repeats) for start, what in DEMO_SCRIPT]
    for start, what in script:
        if what in _LOOKS:
            head.append(start, turn, nod)
            turn, nod = _LOOKS[what]
            head.append(start + 1.6, turn, nod)
        else:
            performances.append(perform(what, start, user, rng))
    return GestureSession(performances, user, rng, background=head), performances


class PointingUser(MotionScript):
    """A person pointing with the head at targets on the screen, in closed loop.

    In rate mode they turn and nod; in joystick mode they tilt and nod (``reach_deg`` is
    then tilt and nod). Every frame they look at where the pointer was ``reaction_s`` ago and turn their head
    to bring it to the target (a proportional controller with their own rough idea of the
    gain, as people have). Their range of motion is limited to ``reach_deg`` (turn, nod)
    either way: at the limit they move their head back slowly, below the dead zone, so the
    pointer stays while they re-centre (as with a mouse lifted off the table). Close to the
    target they hold still, and the dwell click fires. Tremor rides on everything.
    """

    def __init__(self, gains_px_per_deg, reach_deg, dead_zone_dps: float, *, tremor_deg=0.3,
                 reaction_s=0.15, time_constant_s=0.35, max_rate_dps=25.0, seed=0,
                 joystick: tuple[float, float] | None = None):
        """``joystick`` = (dead zone deg, px/s per deg) when the pointer is in joystick
        mode: then the head is held at the angle whose velocity the user wants."""
        self.head = HeadTrajectory()
        self.gains = np.asarray(gains_px_per_deg, dtype=float)
        self.reach = np.asarray(reach_deg, dtype=float)
        self.dead_zone = dead_zone_dps
        self.reaction_s, self.tau, self.max_rate = reaction_s, time_constant_s, max_rate_dps
        self._angles = np.zeros(2)
        self._seen: list[tuple[float, np.ndarray]] = []
        rng = np.random.default_rng(seed)
        self._tremor = (tremor_deg, rng.uniform(4, 8, 3), rng.uniform(0, 2 * np.pi, 3))
        self._recentring = np.zeros(2, dtype=bool)
        self.joystick = joystick
        self._effort = 0.0
        self._errors: list[tuple[float, float]] = []

    def angles_deg(self, t_s):
        base = self.head.angles_deg(t_s)
        a, f, ph = self._tremor
        return base + a * np.sin(2 * np.pi * f * np.asarray(t_s, dtype=float)[:, None] + ph)

    def rotation(self, t_s):
        return Rotation.from_euler("ZYX", np.radians(self.angles_deg(t_s)))

    def see(self, t_s: float, pointer_px) -> None:
        self._seen.append((t_s, np.asarray(pointer_px, dtype=float)))

    def plan(self, t_s: float, dt_s: float, target_px) -> None:
        """Decide the head motion for the next dt_s from what was seen reaction_s ago."""
        seen = [p for t, p in self._seen if t <= t_s - self.reaction_s]
        if not seen:
            self.head.append(t_s + dt_s, 0.0, 0.0, 0.0)
            return
        error = np.asarray(target_px, dtype=float) - seen[-1]
        if self.joystick is not None:
            return self._plan_joystick(t_s, dt_s, error)
        # screen x right is a turn right (negative turn angle); screen y down is chin down
        wanted = np.array([-error[0] / self.gains[0], error[1] / self.gains[1]]) / self.tau
        rate = np.zeros(2)
        for i in range(2):
            if abs(error[i]) < 3.0:
                continue
            r = float(np.clip(wanted[i], -self.max_rate, self.max_rate))
            rate[i] = np.sign(r) * max(abs(r), self.dead_zone * 1.5)  # push past the dead zone
        outward = (np.sign(rate) == np.sign(self._angles)) & (rate != 0)
        if not self._recentring.any():
            self._recentring = outward & (np.abs(self._angles) >= self.reach)
        elif np.all(np.abs(self._angles[self._recentring]) < 0.4 * self.reach[self._recentring]):
            self._recentring[:] = False
        if self._recentring.any():  # one thing at a time: both axes drift home, slowly
            rate = -np.sign(self._angles) * self.dead_zone * 0.4
        self._angles = np.clip(self._angles + rate * dt_s, -self.reach, self.reach)
        self.head.append(t_s + dt_s, *self._angles)  # turn, nod

    def _plan_joystick(self, t_s: float, dt_s: float, error: np.ndarray) -> None:
        dead_zone_deg, px_per_s_per_deg = self.joystick
        speed = min(float(np.hypot(*error)) / self.tau, 1200.0)
        distance = float(np.hypot(*error))
        self._errors.append((t_s, distance))
        if distance < 8.0:
            wanted = np.zeros(2)  # there: back to neutral, inside the dead zone
            self._effort = 0.0
        else:
            # not getting closer (the sensed neutral drifts a little): lean further
            before = [d for t, d in self._errors if t <= t_s - 0.5]
            if before and before[-1] - distance < 2.0:
                self._effort = min(self._effort + 2.0 * dt_s, 6.0)
            direction = np.array([error[0], error[1]]) / distance  # tilt right, chin down
            wanted = direction * (dead_zone_deg + 0.3 + self._effort + speed / px_per_s_per_deg)
        wanted = np.clip(wanted, -self.reach, self.reach)
        step = np.clip(wanted - self._angles, -self.max_rate * dt_s, self.max_rate * dt_s)
        self._angles = self._angles + step  # tilt, nod
        self.head.append(t_s + dt_s, 0.0, self._angles[1], self._angles[0])
