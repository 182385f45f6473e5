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
    """Turn and nod angles joined linearly between points; held after the last one."""

    def __init__(self, t_s=(0.0,), turn_deg=(0.0,), nod_deg=(0.0,)):
        self.t_s = list(t_s)
        self.turn_deg = list(turn_deg)
        self.nod_deg = list(nod_deg)

    def append(self, t_s: float, turn_deg: float, nod_deg: float) -> None:
        self.t_s.append(t_s)
        self.turn_deg.append(turn_deg)
        self.nod_deg.append(nod_deg)

    def angles_deg(self, t_s) -> np.ndarray:
        t = np.asarray(t_s, dtype=float)
        return np.column_stack([np.interp(t, self.t_s, self.turn_deg),
                                np.interp(t, self.t_s, self.nod_deg)])

    def rotation(self, t_s):
        a = self.angles_deg(t_s)
        return Rotation.from_euler("ZYX", np.radians(np.column_stack([a, np.zeros(len(a))])))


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

    Every frame they look at where the pointer was ``reaction_s`` ago and turn their head
    to bring it to the target (a proportional controller with their own rough idea of the
    gain, as people have). Their range of motion is limited to ``reach_deg`` (turn, nod)
    either way: at the limit they move their head back slowly, below the dead zone, so the
    pointer stays while they re-centre (as with a mouse lifted off the table). Close to the
    target they hold still, and the dwell click fires. Tremor rides on everything.
    """

    def __init__(self, gains_px_per_deg, reach_deg, dead_zone_dps: float, *, tremor_deg=0.3,
                 reaction_s=0.15, time_constant_s=0.35, max_rate_dps=25.0, seed=0):
        self.head = HeadTrajectory()
        self.gains = np.asarray(gains_px_per_deg, dtype=float)
        self.reach = np.asarray(reach_deg, dtype=float)
        self.dead_zone = dead_zone_dps
        self.reaction_s, self.tau, self.max_rate = reaction_s, time_constant_s, max_rate_dps
        self._angles = np.zeros(2)
        self._seen: list[tuple[float, np.ndarray]] = []
        rng = np.random.default_rng(seed)
        self._tremor = (tremor_deg, rng.uniform(4, 8, 2), rng.uniform(0, 2 * np.pi, 2))
        self._recentring = np.zeros(2, dtype=bool)

    def angles_deg(self, t_s):
        base = self.head.angles_deg(t_s)
        a, f, ph = self._tremor
        return base + a * np.sin(2 * np.pi * f * np.asarray(t_s, dtype=float)[:, None] + ph)

    def rotation(self, t_s):
        a = self.angles_deg(t_s)
        return Rotation.from_euler("ZYX", np.radians(np.column_stack([a, np.zeros(len(a))])))

    def see(self, t_s: float, pointer_px) -> None:
        self._seen.append((t_s, np.asarray(pointer_px, dtype=float)))

    def plan(self, t_s: float, dt_s: float, target_px) -> None:
        """Decide the head motion for the next dt_s from what was seen reaction_s ago."""
        seen = [p for t, p in self._seen if t <= t_s - self.reaction_s]
        if not seen:
            self.head.append(t_s + dt_s, *self._angles)
            return
        error = np.asarray(target_px, dtype=float) - seen[-1]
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
        self.head.append(t_s + dt_s, *self._angles)
