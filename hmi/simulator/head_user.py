"""A simulated user who points with the head: scripted for the demo, or in closed loop
with a head joystick for the pointing task.

The head's turn, nod and tilt angles (degrees from neutral, about the head's Z, Y and
X) are given as points in time and joined linearly; gestures (hmi.simulator.gestures) are laid
on top. The WISP is strapped on aligned with the head.
"""

from __future__ import annotations

from collections import deque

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
    """A person pointing at targets on the screen with a head joystick, in closed loop.

    Every frame they look at where the pointer was ``reaction_s`` ago and hold their head
    (tilt sideways, nod up and down) at the angle whose pointer velocity brings it to the
    target in about ``time_constant_s``, within their range ``reach_deg`` (tilt, nod)
    either way. When the pointer does not come closer (the sensed neutral is a little off)
    they lean further. Close to the target they go back inside the dead zone and hold
    still, and the dwell click fires. Tremor rides on everything.
    """

    def __init__(self, reach_deg, joystick: tuple[float, float], *, tremor_deg=0.3,
                 reaction_s=0.15, time_constant_s=0.35, max_rate_dps=25.0, seed=0):
        """``joystick`` = (dead zone deg, px/s per deg) of the pointer's joystick mode."""
        self.head = HeadTrajectory()
        self.reach = np.asarray(reach_deg, dtype=float)
        self.joystick = joystick
        self.reaction_s, self.tau, self.max_rate = reaction_s, time_constant_s, max_rate_dps
        self._angles = np.zeros(2)  # tilt, nod
        self._seen: deque[tuple[float, np.ndarray]] = deque(maxlen=40)
        self._errors: deque[tuple[float, float]] = deque(maxlen=40)
        self._effort = 0.0
        rng = np.random.default_rng(seed)
        self._tremor = (tremor_deg, rng.uniform(4, 8, 3), rng.uniform(0, 2 * np.pi, 3))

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
        dead_zone_deg, px_per_s_per_deg = self.joystick
        distance = float(np.hypot(*error))
        self._errors.append((t_s, distance))
        if distance < 8.0:
            wanted = np.zeros(2)  # there: back to neutral, inside the dead zone
            self._effort = 0.0
        else:
            before = [d for t, d in self._errors if t <= t_s - 0.5]
            if before and before[-1] - distance < 2.0:
                self._effort = min(self._effort + 2.0 * dt_s, 6.0)
            speed = min(distance / self.tau, 1200.0)
            direction = error / distance  # tilt right, chin down
            wanted = direction * (dead_zone_deg + 0.3 + self._effort + speed / px_per_s_per_deg)
        wanted = np.clip(wanted, -self.reach, self.reach)
        step = np.clip(wanted - self._angles, -self.max_rate * dt_s, self.max_rate * dt_s)
        self._angles = self._angles + step
        self.head.append(t_s + dt_s, 0.0, self._angles[1], self._angles[0])


def demo_system(seed: int, n_wisps: int, repeats: int = 20, packet_loss: float = 0.0,
                byte_error_rate: float = 0.0):
    """WISP 1 on the demo user's head (the script again and again); the others worn by
    people going about their day, for the load."""
    from hmi.simulator.system import SimulationSettings, WispSystem

    motion, _ = demo_session(seed, repeats=repeats)
    return WispSystem(SimulationSettings(n_wisps=n_wisps, seed=seed, packet_loss=packet_loss,
                                         byte_error_rate=byte_error_rate), motions={1: motion})
