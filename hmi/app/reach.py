"""Can the user still reach the whole screen with this profile? The workbench refuses a change
that leaves the pointer unable to reach every edge at the user's measured range of motion, or
that needs more than :data:`CROSS_LIMIT_S` to cross the screen (Tracky Mouse #43 and #95,
OptiKey #693: settings that locked the user out).

The model, for one sweep of the comfortable range (``hmi rom``), no ratcheting:

- rate mode: turning (nodding) at :data:`COMFORTABLE_DPS` moves the pointer ``gain`` px/deg
  (the acceleration curve equals the plain gain there); one sweep of the comfortable turn
  (nod) range must span the screen's width (height), and crossing it at that speed (capped at
  ``max_speed_px_per_s``; nothing below the dead zone) must take at most the limit;
- joystick mode: holding the comfortable extreme of each direction gives
  ``(angle - dead zone) x px/s/deg`` (capped); every edge needs an extreme beyond the dead
  zone, and crossing at the slower direction's speed must take at most the limit.

Pointer off (a keyboard-only profile) has nothing to reach. Without a measured range of motion
nothing can be said, and the note says so.
"""

from __future__ import annotations

from hmi.actions.pointer import gains_from_rom

CROSS_LIMIT_S = 10.0
COMFORTABLE_DPS = 10.0
"""A slow, comfortable turn: the speed at which the rate mode's curve equals its plain gain."""


def reach_problems(profile: dict, rom: dict | None, screen_px: tuple[int, int]) -> tuple[list[str], str]:
    """(problems, note): each problem is one line saying what cannot be reached and what to
    change; the note says what was checked."""
    p, sens = profile["pointer"], profile["sensitivity"]
    if p["mode"] == "off":
        return [], "pointer off: no screen to reach"
    if rom is None:
        return [], "no range of motion measured yet (hmi rom): the screen reach was not checked"
    axes = rom["axes"]
    lo = [float(a["comfortable_min_deg"]) for a in axes]
    hi = [float(a["comfortable_max_deg"]) for a in axes]
    names = [a.get("name", f"axis {i}") for i, a in enumerate(axes)]
    problems = []
    if p["mode"] == "rate":
        gains = gains_from_rom(rom, screen_px, sens["screen_fraction_of_rom"]) \
            if sens["scale_from_rom"] else (p["gain_px_per_deg"],) * 2
        for axis, (size, gain, side) in enumerate(zip(screen_px, gains, ("width", "height"))):
            span = hi[axis] - lo[axis]
            if gain * span < size:
                problems.append(f"one comfortable {names[axis]} ({span:.0f} deg) moves the pointer "
                                f"{gain * span:.0f} px of the screen's {size} px {side}: raise the gain "
                                "or lower screen_fraction_of_rom")
            speed = 0.0 if p["dead_zone_dps"] >= COMFORTABLE_DPS else \
                min(gain * COMFORTABLE_DPS, p["max_speed_px_per_s"])
            problems += _crossing(size, speed, f"a {COMFORTABLE_DPS:g} deg/s {names[axis]}", side)
        return problems, f"rate mode: the screen is reachable at the measured range ({rom_summary(rom)})"
    x_axis = 2 if p["joystick_x_from"] == "tilt" else 0
    for axis, size, side in ((x_axis, screen_px[0], "width"), (1, screen_px[1], "height")):
        dz = p["joystick_dead_zone_deg"]
        reach = min(hi[axis], -lo[axis])
        if reach <= dz:
            problems.append(f"the comfortable {names[axis]} reaches {reach:.1f} deg one way, inside "
                            f"the {dz:g} deg dead zone: that edge cannot be reached; lower "
                            "joystick_dead_zone_deg")
            continue
        speed = min((reach - dz) * p["joystick_px_per_s_per_deg"], p["max_speed_px_per_s"])
        problems += _crossing(size, speed, f"the comfortable {names[axis]}", side)
    return problems, f"joystick mode: the screen is reachable at the measured range ({rom_summary(rom)})"


def _crossing(size: int, speed_px_per_s: float, how: str, side: str) -> list[str]:
    if speed_px_per_s <= 0:
        return [f"{how} does not move the pointer (dead zone): lower dead_zone_dps"]
    cross_s = size / speed_px_per_s
    if cross_s > CROSS_LIMIT_S:
        return [f"with {how} the pointer needs {cross_s:.0f} s to cross the screen's {side} (at most "
                f"{CROSS_LIMIT_S:g} s): raise the speed or the gain"]
    return []


def rom_summary(rom: dict) -> str:
    """The comfortable ranges in one phrase."""
    return ", ".join(f"{a.get('name', i)} {a['comfortable_min_deg']:.0f}..{a['comfortable_max_deg']:.0f} deg"
                     for i, a in enumerate(rom["axes"]))
