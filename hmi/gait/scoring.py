"""Detected gait events against reference ones (motion capture, or the simulator's truth):
one to one within a tolerance, as the gait literature scores them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from hmi.gait.events import GaitEvents

MATCH_S = 0.1


@dataclass(frozen=True)
class GaitScore:
    """Detected against reference events: how many found, and the mean absolute errors."""

    reference_strides: int
    found: int
    """Reference initial contacts with a detected one within MATCH_S (one to one)."""
    ic_mae_s: float
    tc_mae_s: float
    stride_time_mae_s: float
    extra: int
    """Detected initial contacts that match no reference one."""

    @property
    def found_fraction(self) -> float:
        return self.found / self.reference_strides if self.reference_strides else float("nan")

    def line(self) -> str:
        return (f"{self.found} of {self.reference_strides} initial contacts found "
                f"({100 * self.found_fraction:.1f} %), {self.extra} extra; mean absolute error: "
                f"initial contact {1e3 * self.ic_mae_s:.1f} ms, terminal contact "
                f"{1e3 * self.tc_mae_s:.1f} ms, stride time {1e3 * self.stride_time_mae_s:.1f} ms")


def match(detected: np.ndarray, reference: np.ndarray, tol_s: float = MATCH_S) -> dict[int, float]:
    """Reference index -> the detected time paired with it (one to one, nearest overall)."""
    detected = np.asarray(detected, dtype=float)
    detected = detected[np.isfinite(detected)]
    if not len(detected) or not len(reference):
        return {}
    cost = np.abs(detected[:, None] - np.asarray(reference)[None, :])
    far = cost > tol_s
    cost[far] = 1e6
    rows, cols = linear_sum_assignment(cost)
    ok = ~far[rows, cols]
    return {int(c): float(detected[r]) for r, c in zip(rows[ok], cols[ok])}


def score(events: GaitEvents, ref_ic_s: np.ndarray, ref_tc_s: np.ndarray,
          consecutive: np.ndarray | None = None) -> GaitScore:
    """``consecutive[k]``: reference initial contacts k and k+1 bound one stride (default:
    all of them do)."""
    ref_ic_s, ref_tc_s = np.asarray(ref_ic_s, float), np.asarray(ref_tc_s, float)
    det_ic = np.array([s.ic_s for s in events.strides]
                      + ([events.strides[-1].next_ic_s] if events.strides else []))
    det_tc = np.array([s.tc_s for s in events.strides])
    ic, tc = match(det_ic, ref_ic_s), match(det_tc, ref_tc_s)
    if consecutive is None:
        consecutive = np.ones(max(len(ref_ic_s) - 1, 0), dtype=bool)
    stride_errors = [(ic[k + 1] - ic[k]) - (ref_ic_s[k + 1] - ref_ic_s[k])
                     for k in np.flatnonzero(consecutive) if k in ic and k + 1 in ic]

    def mae(values):
        return float(np.mean(np.abs(values))) if len(values) else float("nan")

    return GaitScore(reference_strides=len(ref_ic_s), found=len(ic),
                     ic_mae_s=mae([ic[k] - ref_ic_s[k] for k in ic]),
                     tc_mae_s=mae([tc[k] - ref_tc_s[k] for k in tc]),
                     stride_time_mae_s=mae(stride_errors), extra=len(det_ic) - len(ic))
