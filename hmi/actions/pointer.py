"""Continuous control: the pointer from a body segment's motion.

Rate mode: the segment's angular rate moves the pointer - turning (about the segment's Z)
moves it left and right, nodding (about its Y, chin down positive) down and up. Each axis
is smoothed with the 1-euro filter (tremor is fast and small, intent slow or large), a dead
zone keeps it still below ``dead_zone_dps``, an acceleration curve makes slow motion fine
and quick motion far, and the speed is capped. Joystick mode: velocity from the angle
beyond a dead zone - sideways from tilting (ear to shoulder) by default, because
inclination is fixed by gravity and never drifts, or from turning. Precision mode scales
everything down. Dwell: resting within a radius
for ``dwell_s`` clicks, then waits ``dwell_pause_s`` and for the pointer to move away
before it can click again. While a discrete gesture is under way the pointer is frozen,
and when one is recognised it goes back to where it was before the gesture began.

Gains in pixels per degree come from the user's range of motion when there is one: the
comfortable range of turning, times ``screen_fraction_of_rom``, spans the screen
(:func:`gains_from_rom`).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from OneEuroFilter import OneEuroFilter

from hmi.profiles.sections import POINTER

_REFERENCE_DPS = 10.0
"""The speed at which the acceleration curve equals the plain gain."""


@dataclass(frozen=True)
class PointerSettings:
    """How motion moves the pointer: mode (rate or joystick), gains in px/deg, dead zones,
    acceleration, speed cap, 1-euro smoothing, precision factor and dwell clicks."""

    # the defaults are the profile's (hmi/profiles/sections.py: one definition each)
    mode: str = POINTER.mode
    gain_x_px_per_deg: float = POINTER.gain_px_per_deg
    gain_y_px_per_deg: float = POINTER.gain_px_per_deg
    acceleration: float = POINTER.acceleration
    dead_zone_dps: float = POINTER.dead_zone_dps
    joystick_dead_zone_deg: float = POINTER.joystick_dead_zone_deg
    joystick_px_per_s_per_deg: float = POINTER.joystick_px_per_s_per_deg
    joystick_x_from: str = POINTER.joystick_x_from
    """'tilt' (about the segment's X, drift-free: gravity fixes it) or 'turn' (about Z:
    drifts slowly without the magnetometer)."""
    max_speed_px_per_s: float = POINTER.max_speed_px_per_s
    smoothing_min_cutoff_hz: float = POINTER.smoothing_min_cutoff_hz
    smoothing_beta: float = POINTER.smoothing_beta
    precision_factor: float = POINTER.precision_factor
    dwell_s: float = POINTER.dwell_s
    dwell_radius_px: float = POINTER.dwell_radius_px
    dwell_pause_s: float = POINTER.dwell_pause_s


def gains_from_rom(rom: dict, screen_px: tuple[int, int], fraction: float) -> tuple[float, float]:
    """(x, y) px/deg so that ``fraction`` of the comfortable turn (nod) range spans the
    screen's width (height). ``rom`` is a saved ROM (hmi rom): axes 0 and 1 are turn and nod."""
    spans = [a["comfortable_max_deg"] - a["comfortable_min_deg"] for a in rom["axes"][:2]]
    return tuple(float(size / (fraction * max(span, 1.0))) for size, span in zip(screen_px, spans))


class PointerControl:
    """Continuous pointer control from angular rate (rate mode) or from the angle off the neutral
    pose (joystick mode), smoothed against tremor, frozen while a gesture is coming, with dwell
    clicks; keeps the pointer's position on the screen."""

    def __init__(self, settings: PointerSettings, screen_px: tuple[int, int]):
        self.settings = settings
        self.screen_px = screen_px
        s = settings
        # the filters take the rate from the samples' timestamps (the first sample passes
        # through unfiltered, so the starting guess of 1 Hz never shows): any sensor rate works
        self._filters = [OneEuroFilter(1.0, s.smoothing_min_cutoff_hz, s.smoothing_beta, 1.0)
                         for _ in range(2)]
        self.x_px, self.y_px = screen_px[0] / 2, screen_px[1] / 2
        self._sent = [round(self.x_px), round(self.y_px)]
        self.precision = False
        self.frozen = False
        self._last_t: float | None = None
        self._history: deque[tuple[float, float, float]] = deque(maxlen=400)
        self._dwell_anchor = (self.x_px, self.y_px, -np.inf)
        self._dwell_armed = False
        self._dwell_quiet_until = -np.inf

    def toggle_precision(self, _t_s: float) -> None:
        self.precision = not self.precision

    def _velocity(self, t_s: float, rates_dps: np.ndarray, angles_deg: np.ndarray) -> np.ndarray:
        s = self.settings
        gains = np.array([s.gain_x_px_per_deg, s.gain_y_px_per_deg])
        if s.mode == "joystick":
            x = angles_deg[2] if s.joystick_x_from == "tilt" else -angles_deg[0]
            a = np.array([x, angles_deg[1]])
            size = float(np.hypot(*a))
            if size <= s.joystick_dead_zone_deg:
                return np.zeros(2)
            return a / size * (size - s.joystick_dead_zone_deg) * s.joystick_px_per_s_per_deg \
                * gains / gains.mean()
        w = np.array([self._filters[0](-rates_dps[2], t_s), self._filters[1](rates_dps[1], t_s)])
        speed = float(np.hypot(*w))
        if speed <= s.dead_zone_dps:
            return np.zeros(2)
        # a soft knee: from nothing at the dead zone to the full speed at twice it, so that
        # deliberate motion keeps all of its gain (a low-range user needs every degree)
        effective = min(2.0 * (speed - s.dead_zone_dps), speed)
        curve = (effective / _REFERENCE_DPS) ** (s.acceleration - 1.0)
        return gains * w / speed * effective * curve

    def update(self, t_s: float, rates_dps: np.ndarray, angles_deg: np.ndarray,
               active: bool = True) -> tuple[int, int, bool]:
        """One sample of the pointer segment; returns (dx_px, dy_px, dwell_click)."""
        s = self.settings
        dt = 0.0 if self._last_t is None else min(max(t_s - self._last_t, 0.0), 0.1)
        self._last_t = t_s
        if s.mode == "off":
            return 0, 0, False
        v = self._velocity(t_s, rates_dps, angles_deg)
        if not active or self.frozen:
            v = np.zeros(2)
        if self.precision:
            v = v * s.precision_factor
        speed = float(np.hypot(*v))
        if speed > s.max_speed_px_per_s:
            v = v * (s.max_speed_px_per_s / speed)
        self.x_px = float(np.clip(self.x_px + v[0] * dt, 0, self.screen_px[0] - 1))
        self.y_px = float(np.clip(self.y_px + v[1] * dt, 0, self.screen_px[1] - 1))
        self._history.append((t_s, self.x_px, self.y_px))
        dx, dy = self._step()
        return dx, dy, active and self._dwell(t_s)

    def _step(self) -> tuple[int, int]:
        target = [round(self.x_px), round(self.y_px)]
        dx, dy = target[0] - self._sent[0], target[1] - self._sent[1]
        self._sent = target
        return dx, dy

    def rewind_to(self, t_s: float) -> tuple[int, int]:
        """Put the pointer back where it was at t_s (before a gesture began)."""
        for t, x, y in reversed(self._history):
            if t <= t_s:
                self.x_px, self.y_px = x, y
                break
        return self._step()

    def _dwell(self, t_s: float) -> bool:
        s = self.settings
        if s.dwell_s <= 0:
            return False
        ax, ay, at = self._dwell_anchor
        if np.hypot(self.x_px - ax, self.y_px - ay) > s.dwell_radius_px:
            self._dwell_anchor = (self.x_px, self.y_px, t_s)
            self._dwell_armed = t_s >= self._dwell_quiet_until
            return False
        if self._dwell_armed and t_s - at >= s.dwell_s:
            self._dwell_armed = False
            self._dwell_quiet_until = t_s + s.dwell_pause_s
            return True
        return False
