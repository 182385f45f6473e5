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
