"""The gyroscope's bias during use (paper: "this practice continues during field
operation"): :class:`RestBiasTracker` follows its wander whenever the sensor is still.

The one bias estimate of the live chain (docs/fusion.md): the calibration stage subtracts
it, and every later stage reads the rate it leaves. Still is judged on the signals
low-passed below a tremor's frequencies, so that a person with a tremor holding still is
seen as still; how much each still sample moves the estimate follows from the gyroscope's
noise and bias walk (a scalar Kalman filter), so that a long rest averages the noise out and
a bias that wandered during a long movement is followed again at the next rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.signal import butter, sosfilt, sosfilt_zi


@dataclass(frozen=True)
class BiasTrackerSettings:
    """When the live bias tracker takes the gyroscope as still, and how much it trusts what
    it sees then (docs/fusion.md; :mod:`hmi.fusion.noise_settings` sets them from the
    sensor's measured noise)."""

    window_s: float = 1.0
    still_dps: float = 1.0
    """Still when every gyroscope axis' window deviation is below this (deg/s) ..."""
    still_acc_mps2: float = 0.05
    """... and every accelerometer axis' below this (a slow turn moves gravity)."""
    noise_dps: float = 0.2
    """The gyroscope's white noise, one standard deviation per sample (the WISP's)."""
    bias_walk_dps_per_sqrt_s: float = 0.02
    """How fast the bias wanders (its rate random walk; the WISP gyroscope's). With the noise
    it sets how much each still sample moves the estimate (a scalar Kalman filter: the
    estimate's variance grows at this squared per second, and each still sample weighs in as
    one measurement of the noise's variance; in a long rest the time constant is
    noise / sqrt(rate) / walk, 1.6 s for a WISP)."""
    max_offset_dps: float = 0.25
    """A still window whose mean differs from the bias by more than this (or by more than
    three standard deviations of the estimate, when it has gone unseen for long) is a slow
    turn, not bias."""
    first_rest_max_offset_dps: float = 10.0
    """The first rest replaces the stored bias only within this of it: a steady turn (a constant
    rate looks as still as a rest to the deviations) is not taken for a bias of 30 deg/s."""
    tremor_lowpass_hz: float | None = 1.5
    """The windows are of the signals low-passed here (4th-order Butterworth, causal): a
    tremor (4-12 Hz) does not make a person holding still look as if moving, while every
    deliberate movement (and a slow turn) still does. None: the raw signals."""


def tracker_settings(fusion: dict | None) -> BiasTrackerSettings:
    """The tracker's settings a calibration file's ``fusion`` section holds (its
    ``tracker_*`` entries, docs/fusion.md), else the defaults."""
    values = {k[len("tracker_"):]: float(v) for k, v in (fusion or {}).items()
              if k.startswith("tracker_") and k[len("tracker_"):] in BiasTrackerSettings.__dataclass_fields__}
    return BiasTrackerSettings(**values)


_FEW = 8
"""Blocks up to this many samples update running sums (live); longer ones are computed whole."""
_RESUM_EVERY = 2000
"""Running sums are computed afresh this often (calls), so that rounding cannot build up."""


class RestBiasTracker:
    """Follows the gyroscope bias during use: while the sensor is still (every axis'
    deviation over the last window of the low-passed signals below ``still_dps``, the
    accelerometer's below ``still_acc_mps2``, and the window's mean within the gate of the
    bias), the bias moves towards the window's mean by a Kalman gain; otherwise it is held
    (and its uncertainty grows with the bias walk)."""

    def __init__(self, bias_counts: np.ndarray, counts_per_dps: float,
                 settings: BiasTrackerSettings = BiasTrackerSettings(), *,
                 from_first_rest: bool = False):
        """``from_first_rest``: the given bias is only a stored one; the first still window
        replaces it outright (the bias wanders between sessions by more than the offset
        gate allows)."""
        self.bias_counts = np.asarray(bias_counts, dtype=float).copy()
        self._counts_per_dps = counts_per_dps
        self.settings = settings
        self._needs_rest = from_first_rest
        self._history_t = np.empty(0)
        self._history = np.empty((0, 3))
        self._sums: list | None = None
        self._window = 3
        self._lowpass: tuple | None = None  # (sos, state) once the rate is known
        self._first: np.ndarray | None = None
        self._p = 0.0
        """The bias estimate's variance, (deg/s)^2, as of ``_p_t``."""
        self._p_t: float | None = None
        self._run = 0

    def update(self, t_s: np.ndarray, gyro_counts: np.ndarray,
               acc_mps2: np.ndarray | None = None, rate_hz: float | None = None) -> np.ndarray:
        """Feed samples (in time order); returns (n, 3) the bias in force at each sample.
        With ``acc_mps2`` the accelerometer must be still too. The window's length in
        samples comes from the samples' times (``rate_hz``, the sensor's nominal rate, for a
        block of one sample)."""
        t_s = np.asarray(t_s, dtype=float)
        g = np.asarray(gyro_counts, dtype=float)
        if acc_mps2 is not None:
            g = np.concatenate([g, np.asarray(acc_mps2, dtype=float)], axis=1)
        n = len(t_s)
        if n == 0:
            return np.empty((0, 3))
        d = np.diff(t_s)
        if n > 1:
            rate = 1.0 / (d[0] if n == 2 else float(np.median(d)))
        elif rate_hz:
            rate = rate_hz
        elif len(self._history_t) and t_s[0] > self._history_t[-1]:
            rate = 1.0 / (t_s[0] - self._history_t[-1])
        else:
            rate = None
        window = max(3, int(round(self.settings.window_s * rate))) if rate else self._window
        self._window = window
        g = self._low_passed(g, rate)
        k = g.shape[1]
        if self._history.shape[1] != k:
            self._history = np.empty((0, k))
            self._history_t = np.empty(0)
        h = len(self._history_t)
        all_g = np.concatenate([self._history, g]) if h else g
        if n <= min(_FEW, window - 1) and h == window - 1:
            mean, still = self._few(g, window)
        else:
            mean, still = self._many(all_g, h, n, window)
        dt = np.concatenate([[t_s[0] - self._history_t[-1] if h else 0.0], d])
        out = np.empty((n, 3))
        bias = self.bias_counts
        max_offset = self.settings.max_offset_dps * self._counts_per_dps
        at = 0
        runs = self._still_runs(still)
        noise_var = self.settings.noise_dps**2  # (deg/s)^2, one sample
        walk_var = self.settings.bias_walk_dps_per_sqrt_s**2  # (deg/s)^2 per second
        p, p_t = self._p, self._p_t
        for i in np.flatnonzero(still).tolist():
            out[at:i] = bias
            now = float(t_s[i])
            if p_t is not None:
                p, p_t = p + walk_var * max(0.0, now - p_t), now
            if self._needs_rest:
                # the first rest replaces the bias outright: only once the window has been
                # still for a window's length more (not the tail of a movement)
                first_max = self.settings.first_rest_max_offset_dps * self._counts_per_dps
                if runs[i] >= 2 * window and np.all(np.abs(mean[i] - bias) < first_max):
                    bias, self._needs_rest = mean[i].copy(), False
                    p, p_t = noise_var / window, now
            elif dt[i] > 0:
                if p_t is None:  # a trusted stored bias: as good as one window's rest
                    p, p_t = noise_var / window, now
                gate = max(max_offset, 3.0 * np.sqrt(p + noise_var / window) * self._counts_per_dps)
                if np.all(np.abs(mean[i] - bias) < gate):
                    gain = p / (p + noise_var)
                    bias = bias + gain * (mean[i] - bias)
                    p = (1.0 - gain) * p
            out[i] = bias
            at = i + 1
        self._p, self._p_t = p, p_t
        out[at:] = bias
        self.bias_counts = bias
        keep = max(window - 1, 0)
        all_t = np.concatenate([self._history_t, t_s]) if h else t_s
        self._history_t, self._history = all_t[-keep:], all_g[-keep:]
        self._sums = None if n > min(_FEW, window - 1) or h != window - 1 else self._sums
        return out

    def _still_runs(self, still: np.ndarray) -> np.ndarray:
        """How many samples in a row (this one included) have been still."""
        out = np.empty(len(still), dtype=np.int64)
        run = self._run
        for i, s in enumerate(still.tolist()):
            run = run + 1 if s else 0
            out[i] = run
        self._run = run
        return out

    def _low_passed(self, g: np.ndarray, rate: float | None) -> np.ndarray:
        cutoff = self.settings.tremor_lowpass_hz
        if cutoff is None:
            return g
        if self._lowpass is None or self._lowpass[1].shape[2] != g.shape[1]:  # (sections, 2, k)
            if self._first is None or len(self._first) != g.shape[1]:
                self._first = g[0].copy()
            if not rate or cutoff >= 0.45 * rate:
                return g  # a first lone sample: the filter, started at rest on it, gives it back
            sos = butter(4, cutoff / (rate / 2), output="sos")
            self._lowpass = (sos, sosfilt_zi(sos)[:, :, None] * self._first[None, None, :])
        sos, state = self._lowpass
        out, state = sosfilt(sos, g, axis=0, zi=state)
        self._lowpass = (sos, state)
        return out

    def _still(self, sd: np.ndarray) -> np.ndarray:
        ok = np.all(sd[..., :3] < self.settings.still_dps * self._counts_per_dps, axis=-1)
        if sd.shape[-1] > 3:
            ok &= np.all(sd[..., 3:] < self.settings.still_acc_mps2, axis=-1)
        return ok

    def _many(self, all_g: np.ndarray, h: int, n: int, window: int):
        """Every new sample's trailing window at once (a recording, or the stream's start)."""
        n_short = min(n, max(0, window - 1 - h))
        still = np.zeros(n, dtype=bool)
        mean = np.zeros((n, 3))
        if n_short < n:
            windows = sliding_window_view(all_g, window, axis=0)[h + n_short - window + 1:]
            mean[n_short:] = windows[:, :3].mean(axis=-1)
            still[n_short:] = self._still(windows.std(axis=-1))
        return mean, still

    def _few(self, g: np.ndarray, window: int):
        """A few new samples (a live block) against running sums over the kept history: the
        same windows as :meth:`_many` without touching the whole history each time. The sums
        are of samples minus a reference (the first one), so that they do not lose digits."""
        history = self._history
        if self._sums is None or self._sums[3] != window or self._sums[4] >= _RESUM_EVERY:
            ref = history[0].copy()
            r = history - ref
            self._sums = [ref, r.sum(axis=0), (r * r).sum(axis=0), window, 0]
        ref, s1, s2, _, calls = self._sums
        n = len(g)
        r = g - ref
        leaving = history[:n] - ref  # the oldest samples leave as the new ones come
        c_in, c_out = np.cumsum(r, axis=0), np.cumsum(leaving, axis=0)
        c_in2, c_out2 = np.cumsum(r * r, axis=0), np.cumsum(leaving * leaving, axis=0)
        sum1 = s1 + c_in - (c_out - leaving)
        sum2 = s2 + c_in2 - (c_out2 - leaving * leaving)
        m = sum1 / window
        sd = np.sqrt(np.maximum(sum2 / window - m * m, 0.0))
        mean = m[:, :3] + ref[:3]
        self._sums = [ref, s1 + c_in[-1] - c_out[-1], s2 + c_in2[-1] - c_out2[-1], window, calls + 1]
        return mean, self._still(sd)
