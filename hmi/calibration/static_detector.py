"""Finds the intervals in one continuous recording where the sensor was held still.

A moving-window standard deviation of the accelerometer (and the gyroscope, when given) is
compared with an adaptive threshold: a multiple of the recording's own noise floor (a low
percentile of the windowed deviation), so the same settings work for any sensor's noise
and any sample rate (after Tedaldi et al. 2014, who scale the threshold from a rest period).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StaticDetectorSettings:
    """How still periods are found: the window, the shortest still period, and the threshold as a
    multiple of the recording's own noise floor."""

    window_s: float = 1.0
    min_duration_s: float = 1.5
    threshold_factor: float = 3.0
    """Still = windowed deviation below this multiple of the noise floor."""
    floor_percentile: float = 10.0
    min_floor_counts: float = 0.5
    """The floor never drops below half a count (quantisation)."""
    trim_s: float = 0.25
    """Cut this much off both ends of every interval."""


def moving_std(x: np.ndarray, window: int) -> np.ndarray:
    """(n, k) -> (n,) root of the summed per-axis variance over a centred window."""
    x = np.asarray(x, dtype=float)
    x = x - x.mean(axis=0)
    pad = window // 2
    xp = np.pad(x, ((pad, window - 1 - pad), (0, 0)), mode="edge")
    c1 = np.cumsum(np.vstack([np.zeros((1, x.shape[1])), xp]), axis=0)
    c2 = np.cumsum(np.vstack([np.zeros((1, x.shape[1])), xp**2]), axis=0)
    s1 = c1[window:] - c1[:-window]
    s2 = c2[window:] - c2[:-window]
    var = np.maximum(s2 / window - (s1 / window) ** 2, 0.0)
    return np.sqrt(var.sum(axis=1))


def still_mask(t_s: np.ndarray, signals: list[np.ndarray],
               settings: StaticDetectorSettings = StaticDetectorSettings()) -> np.ndarray:
    """(n,) bool: still in every signal (each (n, k) counts)."""
    rate = 1.0 / np.median(np.diff(t_s))
    window = max(3, int(round(settings.window_s * rate)))
    mask = np.ones(len(t_s), dtype=bool)
    for x in signals:
        score = moving_std(x, window)
        floor = max(np.percentile(score, settings.floor_percentile), settings.min_floor_counts)
        mask &= score < settings.threshold_factor * floor
    return mask


def static_intervals(t_s: np.ndarray, signals: list[np.ndarray],
                     settings: StaticDetectorSettings = StaticDetectorSettings()
                     ) -> list[tuple[int, int]]:
    """Index ranges [start, end) of still intervals at least min_duration_s long."""
    mask = still_mask(t_s, signals, settings)
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(np.int8), [0]))))
    out = []
    for a, b in zip(edges[::2], edges[1::2]):
        ta, tb = t_s[a] + settings.trim_s, t_s[b - 1] - settings.trim_s
        if tb - ta >= settings.min_duration_s:
            lo, hi = np.searchsorted(t_s, [ta, tb], side="left")
            out.append((int(lo), int(hi) + 1))
    return out
