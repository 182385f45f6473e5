"""A simulated person walking, with a WISP on one foot (instep) or shank (front of the shin).

One gait cycle of the segment's sagittal angle (rotation about the segment's left axis,
positive toes/distal end down and back for the foot, forward for the shank's swing) is a
periodic spline through keyframes shaped after published averages (Perry's gait phases:
initial contact at 0 %, terminal contact at 60 % of the cycle). Every stride's time varies
(2 % by default, as healthy walkers' do), the walk starts and ends standing, and the segment
moves forward by a stride length during each swing, lifted a little. The events are known by
construction: ``WalkingUser.ic_s`` and ``tc_s``. Tremor is not modelled here.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from hmi.simulator.motion import MotionScript, _min_jerk

TC_PHASE = 0.6
"""Terminal contact at 60 % of the cycle."""
# (phase, sagittal angle deg): the foot is toes-down positive (it rotates about its left
# axis); the swing (60 % .. 100 %) brings the toes up, fastest mid-swing; push-off rotates
# it fastest at toe off. The shank's angle is its forward rotation (negative about left).
_KEYFRAMES = {
    "foot": [(0.0, -18.0), (0.061, -9.0), (0.131, 0.0), (0.361, 1.0), (0.491, 8.0),
             (0.571, 26.0), (0.611, 42.0), (0.651, 56.0), (0.711, 62.0), (0.791, 45.0),
             (0.891, 8.0), (0.961, -14.0)],
    "shank": [(0.0, 22.0), (0.057, 19.5), (0.137, 15.0), (0.317, 4.0), (0.47, -8.0),
              (0.58, -20.0), (0.63, -29.0), (0.68, -31.0), (0.757, -22.0), (0.837, 2.0),
              (0.917, 22.0), (0.982, 26.5)],
}
"""Placed so that, as in the shared real walk (docs/gait.md), the foot's push-off rotates
fastest at terminal contact and its toes are highest at initial contact; the shank's
forward rotation is slowest at terminal contact and dips just after initial contact."""
START_PHASE = 0.2
"""Walking starts and ends at mid-stance (the foot flat, the shank upright)."""


def _cycle(site: str) -> CubicSpline:
    frames = _KEYFRAMES[site]
    phase = [p for p, _ in frames] + [1.0]
    angle = [a for _, a in frames] + [frames[0][1]]
    return CubicSpline(phase, np.radians(angle), bc_type="periodic")


class WalkingUser(MotionScript):
    """``strides`` strides of one foot after ``stand_s`` standing, then standing again. The
    sensor sits on the segment rotated by ``mount`` (sensor axes in the segment's)."""

    def __init__(self, rng: np.random.Generator, *, site: str = "foot", strides: int = 30,
                 stride_s: float = 1.1, variability: float = 0.02, stride_m: float = 1.3,
                 stand_s: float = 3.0, mount: Rotation | None = None):
        if site not in _KEYFRAMES:
            raise ValueError(f"site must be one of {tuple(_KEYFRAMES)}")
        self.site = site
        self._cycle = _cycle(site)
        times = stride_s * (1 + variability * rng.standard_normal(strides))
        self.ic_s = stand_s + np.concatenate([[0.0], np.cumsum(times)])
        """Initial contacts: the first ends the standing, the last starts it again."""
        steps = np.diff(self.ic_s)
        self.tc_s = np.concatenate([[self.ic_s[0] - (1 - TC_PHASE) * steps[0]],
                                    self.ic_s[:-1] + TC_PHASE * steps])
        """Terminal contacts: the first before the first initial contact (the first swing)."""
        self.stride_m = stride_m
        self.heading = Rotation.from_euler("z", rng.uniform(0, 360), degrees=True)
        self.mount = mount if mount is not None else Rotation.identity()
        self.end_s = self.ic_s[-1] + stand_s

    def _cycles(self, t_s: np.ndarray) -> np.ndarray:
        """The gait cycle coordinate: stride index + phase, from mid-stance before the first
        initial contact to mid-stance after the last (constant while standing)."""
        ic, n = self.ic_s, len(self.ic_s) - 1
        first, last = ic[1] - ic[0], ic[-1] - ic[-2]
        c = np.interp(t_s, ic, np.arange(n + 1, dtype=float))
        before, after = t_s < ic[0], t_s > ic[-1]
        c[before] = (t_s[before] - ic[0]) / first
        c[after] = n + (t_s[after] - ic[-1]) / last
        return np.clip(c, START_PHASE - 1.0, n + START_PHASE)

    def sagittal_deg(self, t_s) -> np.ndarray:
        c = self._cycles(np.asarray(t_s, dtype=float))
        return np.degrees(self._cycle(np.mod(c, 1.0)))

    def rotation(self, t_s):
        t_s = np.asarray(t_s, dtype=float)
        a = np.radians(self.sagittal_deg(t_s))
        # foot: toes down is positive about its left (+Y) axis; shank: forward about -Y
        about_left = a if self.site == "foot" else -a
        segment = Rotation.from_rotvec(np.outer(about_left, [0.0, 1.0, 0.0]))
        return self.heading * segment * self.mount

    def position_m(self, t_s):
        c = self._cycles(np.asarray(t_s, dtype=float))
        k, phase = np.floor(c), np.mod(c, 1.0)
        swing = np.clip((phase - TC_PHASE) / (1 - TC_PHASE), 0.0, 1.0)
        ahead = k + 1 + _min_jerk(swing)
        lift = 0.08 * np.sin(np.pi * swing) ** 2
        local = np.column_stack([self.stride_m * ahead, np.zeros(len(c)), lift])
        return self.heading.apply(local)
