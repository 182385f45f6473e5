"""Range of motion: how far a user moves along each axis of a body segment.

A ROM session follows :data:`PROTOCOL`: hold the neutral pose, make the guided alignment
move, then move as far as is comfortable along each axis, both ways, a few times. The
result per axis: the extremes reached, and the comfortable range (the median of the
repeated extremes, which one over-reach does not move).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass

import numpy as np
from scipy.signal import find_peaks

from hmi.files import atomic_write
from hmi.io.figures import pyplot, save

PARTIAL = "-partial"
"""The file-name suffix of a partial (interrupted) ROM session."""


@dataclass(frozen=True)
class Phase:
    """One phase of the guided range-of-motion session: its prompt, length and the axis it moves."""

    name: str
    duration_s: float
    prompt: str
    axis: int | None = None
    """Angle index (0: about Z, 1: about Y, 2: about X) the phase moves along, if any."""


def protocol(names: tuple[str, str, str], align_axis: str = "Y") -> list[Phase]:
    """The guided session for a site whose angles are ``names`` (about Z, Y, X)."""
    return [
        Phase("neutral", 4.0, "hold still in your neutral pose"),
        Phase("align", 4.0, f"{names[1]} once, slowly, and come back (this finds the "
                            f"{align_axis} axis)"),
        *(Phase(f"range {name}", 14.0, f"{name} as far as is comfortable, both ways, three "
                                       "times", axis=i) for i, name in enumerate(names)),
        Phase("done", 1.0, "rest"),
    ]


def phase_at(phases: list[Phase], t_s: float) -> tuple[Phase, float]:
    """The phase running at t_s seconds into the session, and the seconds left in it."""
    end = 0.0
    for phase in phases:
        end += phase.duration_s
        if t_s < end:
            return phase, end - t_s
    return phases[-1], 0.0


def complete_phases(phases: list[Phase], elapsed_s: float) -> set[str]:
    """The phases a session that ran ``elapsed_s`` seconds (from its first sample) went
    through whole."""
    done, end = set(), 0.0
    for phase in phases:
        end += phase.duration_s
        if end <= elapsed_s:
            done.add(phase.name)
    return done


def phase_slices(phases: list[Phase], t_s: np.ndarray) -> dict[str, np.ndarray]:
    """Sample indices of each phase, by time since the first sample."""
    rel = t_s - t_s[0]
    out, start = {}, 0.0
    for phase in phases:
        out[phase.name] = np.flatnonzero((rel >= start) & (rel < start + phase.duration_s))
        start += phase.duration_s
    return out


@dataclass(frozen=True)
class AxisRange:
    """The range of one anatomical angle: the extremes and the comfortable range (deg), over the
    repetitions."""

    name: str
    min_deg: float
    max_deg: float
    comfortable_min_deg: float
    comfortable_max_deg: float
    repetitions: int


def axis_range(name: str, angle_deg: np.ndarray, rate_hz: float) -> AxisRange:
    """Extremes and comfortable range of one angle over a 'both ways, several times' phase."""
    x = np.asarray(angle_deg, dtype=float)
    reps = []
    for sign in (1.0, -1.0):
        y = sign * x
        peaks, _ = find_peaks(y, height=0.5 * max(y.max(), 1e-9), distance=max(1, int(rate_hz)))
        reps.append(sign * np.median(y[peaks]) if len(peaks) else sign * y.max())
    return AxisRange(name, float(x.min()), float(x.max()), float(reps[1]), float(reps[0]),
                     int(min(len(find_peaks(x, height=0.5 * x.max())[0]),
                             len(find_peaks(-x, height=0.5 * (-x).max())[0]))))


def save_rom(folder: str, site: str, ranges: list[AxisRange], alignment: dict,
             t_s: np.ndarray, angles_deg: np.ndarray, names, *, complete: bool = True) -> tuple[str, str]:
    """The ROM as JSON (and a plot beside it) in the user's rom folder. A partial session (an
    interrupted one: some axes only) is ``rom-SITE-STAMP-partial.json``, which the pointer's
    gains never come from."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    path = f"{folder}/rom-{site}-{stamp}{'' if complete else PARTIAL}.json"
    atomic_write(path, [json.dumps({"format": "wisp-hmi rom", "version": 1, "site": site,
                                    "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                                    "complete": complete,
                                    "axes": [asdict(r) for r in ranges],
                                    "alignment": alignment}, indent=2) + "\n"])
    fig, ax = pyplot().subplots(figsize=(10, 4))
    for i, name in enumerate(names):
        ax.plot(t_s - t_s[0], angles_deg[:, i], label=name)
    for r in ranges:
        ax.axhline(r.comfortable_max_deg, ls=":", lw=0.8, color="gray")
        ax.axhline(r.comfortable_min_deg, ls=":", lw=0.8, color="gray")
    ax.set(xlabel="s", ylabel="degrees from neutral", title=f"range of motion: {site}")
    ax.legend()
    return path, save(fig, path.replace(".json", ".png"))
