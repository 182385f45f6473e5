"""Strides and gait events from one foot- or shank-worn sensor's sagittal angular rate.

The sagittal rate ``s`` is the rate about the segment's medio-lateral axis, signed so that
the swing (the foot or shank rotating forward) is positive. Each swing is one broad peak of
``s`` (the mid-swing); the events are found around it (after Aminian 2002, Salarian 2004,
Rampp 2015, ideas only):

- terminal contact (toe off): the minimum of ``s`` before the mid-swing, inside
  ``tc_search_s`` (on the foot it is the push-off's peak, on the shank the local minimum),
  refined between samples by a parabola through the three samples around it;
- initial contact (heel strike): on the foot, where ``s`` crosses zero after the mid-swing
  (the foot stops rotating forward as the heel lands; interpolated between samples); on
  the shank, the first local minimum of ``s`` after the mid-swing (Aminian 2002).

A stride runs from one initial contact to the next of the same foot, with the terminal
contact between them; strides longer than ``max_stride_s`` (a pause, a turn on the spot)
are not counted. Everything is in seconds, so any sample rate works; at 40 Hz the events
are quantised to 25 ms before refinement (docs/gait.md gives the errors measured).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, find_peaks, sosfiltfilt

SITES = ("foot", "shank")


@dataclass(frozen=True)
class GaitSettings:
    """Detection settings, in seconds and deg/s."""

    min_swing_peak_dps: float = 40.0
    """A mid-swing peak is at least this fast (slow, shuffling walkers: about 100 deg/s)."""
    peak_fraction: float = 0.3
    """... and at least this fraction of the walk's typical mid-swing peak."""
    min_stride_s: float = 0.5
    max_stride_s: float = 2.5
    tc_search_s: float = 0.5
    ic_search_s: float = 0.5
    swing_band_hz: float = 3.0
    """The swing is a broad lobe: peaks are found on ``s`` low-passed at this frequency (the
    events on ``s`` itself)."""


@dataclass(frozen=True)
class Stride:
    """One stride: its initial contact, the terminal contact inside it, the next initial
    contact of the same foot."""

    ic_s: float
    tc_s: float
    next_ic_s: float

    @property
    def stride_time_s(self) -> float:
        return self.next_ic_s - self.ic_s

    @property
    def stance_time_s(self) -> float:
        return self.tc_s - self.ic_s

    @property
    def swing_time_s(self) -> float:
        return self.next_ic_s - self.tc_s


@dataclass(frozen=True)
class GaitEvents:
    """Every event found, and the strides made of them."""

    swing_peak_s: np.ndarray
    ic_s: np.ndarray
    """One per swing (NaN where the swing had no initial contact after it)."""
    tc_s: np.ndarray
    """One per swing (NaN where none was found before it)."""
    strides: list[Stride]

    def cadence_steps_per_min(self) -> float:
        """Two steps per stride: 120 / mean stride time."""
        if not self.strides:
            return float("nan")
        return 120.0 / float(np.mean([s.stride_time_s for s in self.strides]))


def _lowpass(x: np.ndarray, rate_hz: float, cutoff_hz: float) -> np.ndarray:
    if cutoff_hz >= 0.45 * rate_hz or len(x) < 30:
        return x
    sos = butter(2, cutoff_hz / (rate_hz / 2), output="sos")
    return sosfiltfilt(sos, x)


def sagittal_axis(gyro_dps: np.ndarray, rate_hz: float, settings: GaitSettings = GaitSettings()
                  ) -> tuple[np.ndarray, float]:
    """The medio-lateral axis in the sensor's frame, found from the walk itself: the
    principal axis of the rotation, signed so that the swing lobe (broad, found low-passed)
    is positive. Returns the unit axis and the share of the rotation about it."""
    g = np.asarray(gyro_dps, dtype=float)
    _, sv, vt = np.linalg.svd(g - g.mean(axis=0), full_matrices=False)
    axis = vt[0]
    share = float(sv[0] ** 2 / np.sum(sv**2))
    lobe = _lowpass(g @ axis, rate_hz, settings.swing_band_hz)
    if np.percentile(lobe, 99) < -np.percentile(lobe, 1):
        axis = -axis
    return axis, share


def detect(t_s: np.ndarray, s_dps: np.ndarray, site: str = "foot",
           settings: GaitSettings = GaitSettings()) -> GaitEvents:
    """Events and strides from the sagittal rate ``s_dps`` (swing positive)."""
    if site not in SITES:
        raise ValueError(f"site must be one of {SITES}")
    t_s = np.asarray(t_s, dtype=float)
    s = np.asarray(s_dps, dtype=float)
    rate = 1.0 / float(np.median(np.diff(t_s)))
    lobe = _lowpass(s, rate, settings.swing_band_hz)
    candidates, props = find_peaks(lobe, height=settings.min_swing_peak_dps,
                                   distance=max(1, int(settings.min_stride_s * rate)))
    if len(candidates):
        typical = float(np.median(np.sort(props["peak_heights"])[-max(1, len(candidates) // 2):]))
        candidates = candidates[props["peak_heights"] >= settings.peak_fraction * typical]
    # the mid-swing on s itself: its highest sample near the lobe's peak
    half = max(1, int(0.1 * rate))
    peaks = np.array([max(0, c - half) + int(np.argmax(s[max(0, c - half):c + half + 1]))
                      for c in candidates], dtype=int)
    tc = np.full(len(peaks), np.nan)
    ic = np.full(len(peaks), np.nan)
    tc_n, ic_n = int(settings.tc_search_s * rate), int(settings.ic_search_s * rate)
    for k, p in enumerate(peaks):
        lo = max(0, p - tc_n, int(peaks[k - 1]) + 1 if k else 0)
        if p - lo >= 2:
            j = lo + int(np.argmin(s[lo:p]))
            tc[k] = _parabola_time(t_s, s, j)
        hi = min(len(s), p + ic_n, int(peaks[k + 1]) if k + 1 < len(peaks) else len(s))
        ic[k] = (_zero_crossing(t_s, s, p, hi) if site == "foot" else _first_minimum(t_s, s, p, hi))
    strides = []
    for k in range(len(peaks) - 1):
        a, tc_next, b = ic[k], tc[k + 1], ic[k + 1]
        if np.isfinite([a, tc_next, b]).all() and a < tc_next < b and \
                settings.min_stride_s <= b - a <= settings.max_stride_s:
            strides.append(Stride(float(a), float(tc_next), float(b)))
    return GaitEvents(t_s[peaks] if len(peaks) else np.empty(0), ic, tc, strides)


def _parabola_time(t_s, s, j) -> float:
    """The time of the extremum through samples j-1, j, j+1 (j itself at the edges)."""
    if j <= 0 or j >= len(s) - 1:
        return float(t_s[j])
    y0, y1, y2 = s[j - 1], s[j], s[j + 1]
    den = y0 - 2 * y1 + y2
    shift = 0.5 * (y0 - y2) / den if den != 0 else 0.0
    shift = float(np.clip(shift, -0.5, 0.5))
    step = t_s[j + 1] - t_s[j] if shift > 0 else t_s[j] - t_s[j - 1]
    return float(t_s[j] + shift * step)


def _zero_crossing(t_s, s, p, hi) -> float:
    below = np.flatnonzero(s[p:hi] <= 0)
    if not len(below):
        return float("nan")
    k = p + int(below[0])
    if k == 0:
        return float(t_s[0])
    y0, y1 = s[k - 1], s[k]
    return float(t_s[k - 1] + (t_s[k] - t_s[k - 1]) * y0 / (y0 - y1))


def _first_minimum(t_s, s, p, hi) -> float:
    seg = s[p:hi]
    for k in range(1, len(seg) - 1):
        if seg[k] <= seg[k - 1] and seg[k] < seg[k + 1] and seg[k] < 0.5 * seg[0]:
            return _parabola_time(t_s, s, p + k)
    return float("nan")
