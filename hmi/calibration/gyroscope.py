"""Gyroscope calibration (paper: "Gyroscope calibration").

- Bias: from the rest at the start of each run, as the paper does ("this practice
  continues during field operation"), and :class:`hmi.calibration.bias_tracker.RestBiasTracker` follows its wander
  during use whenever the sensor is still.
- Matrix (misalignment against the accelerometer frame, non-orthogonality, units): linear
  least squares against the pendulum's angular encoder. The encoder angle (200 Hz, its own
  clock) is differentiated with a Savitzky-Golay filter; instead of the paper's matching of
  peaks, each run's clock offset and rate against the WISP are fitted to a fraction of a
  sample; each run's rotation axis is found in the accelerometer frame from the calibrated
  accelerometer during the swing (gravity sweeps the plane normal to the axis), or given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import least_squares
from scipy.signal import correlate, savgol_filter

from hmi.calibration.calibration_file import SensorCalibration
from hmi.calibration.recording_csv import EncoderRecording, RawRecording
from hmi.calibration.static_detector import StaticDetectorSettings, still_mask
from hmi.errors import CalibrationError
from hmi.io import parts

MIN_REST_S = 1.0
_GRID_HZ = 200.0


def rest_at_start(rec: RawRecording, min_rest_s: float = MIN_REST_S) -> tuple[int, int]:
    """Index range [0, end) of the rest the recording starts with, or a clear error."""
    signals = [rec.group("gyro")] + ([rec.group("acc")] if rec.has("acc") else [])
    settings = StaticDetectorSettings(window_s=0.5, floor_percentile=5.0)
    still = still_mask(rec.t_s, signals, settings)
    moving = np.flatnonzero(~still)
    end = int(moving[0]) if len(moving) else len(still)
    # trim the half window around the first movement
    end = int(np.searchsorted(rec.t_s, rec.t_s[max(end - 1, 0)] - 0.25))
    if end < 2 or rec.t_s[end - 1] - rec.t_s[0] < min_rest_s:
        raise CalibrationError(
            f"{rec.path} does not start with {min_rest_s:.0f} s of rest: the gyroscope's bias "
            "comes from that rest; record again, holding the sensor still for 3 s first")
    return 0, end


def rest_bias_counts(rec: RawRecording) -> np.ndarray:
    """The gyroscope's bias in counts: the mean over the rest at the recording's start."""
    a, b = rest_at_start(rec)
    return rec.group("gyro")[a:b].mean(axis=0)


@dataclass(frozen=True)
class PendulumRun:
    """One pendulum run: the WISP's recording and the encoder's angle recording beside it."""

    recording: RawRecording
    encoder: EncoderRecording
    axis: np.ndarray | None = None
    """Known rotation axis in the accelerometer frame (from the gimbal setting), if any."""


@dataclass
class RunFit:
    """What the pendulum fit found for one run: bias, rotation axis, clock offset and rate error
    between WISP and encoder, and the rows used."""

    bias_counts: np.ndarray
    axis: np.ndarray
    offset_s: float
    """encoder time = offset_s + (1 + rate_error) * WISP time."""
    rate_error: float
    rows: np.ndarray
    """Samples used (moving, after the rest, unclipped)."""


class PendulumCalibrator:
    """Fits the gyroscope matrix to pendulum runs; scikit-learn contract (``fit`` sets
    ``matrix_``, ``runs_``, ``residual_rms_dps_``)."""

    model = "3x3 least squares against the pendulum encoder"

    def __init__(self, acc: SensorCalibration, savgol_window_s: float = 0.055,
                 n_rounds: int = 4, min_rate_dps: float = 5.0):
        self.acc = acc
        self.savgol_window_s = savgol_window_s
        self.n_rounds = n_rounds
        self.min_rate_dps = min_rate_dps

    def _encoder_rate(self, enc: EncoderRecording) -> CubicSpline:
        dt = float(np.median(np.diff(enc.t_s)))
        window = max(5, int(round(self.savgol_window_s / dt)) | 1)
        if len(enc.t_s) < 3 * window:
            raise CalibrationError(f"{enc.path} is too short to differentiate: record the "
                                   "whole pendulum run")
        rate = savgol_filter(enc.angle_deg, window, 3, deriv=1, delta=dt)
        return CubicSpline(enc.t_s, rate, extrapolate=False)

    def _prepare(self, run: PendulumRun) -> tuple[RunFit, CubicSpline, np.ndarray]:
        rec, enc = run.recording, run.encoder
        gyro = rec.group("gyro")
        bias = rest_bias_counts(rec)
        _, rest_end = rest_at_start(rec)
        nominal = (gyro - bias) / parts.GYRO_COUNTS_PER_DPS
        spline = self._encoder_rate(enc)

        # coarse clock offset: cross-correlate the rate magnitudes on a common grid
        t_grid = np.arange(rec.t_s[0], rec.t_s[-1], 1 / _GRID_HZ)
        w = np.interp(t_grid, rec.t_s, np.linalg.norm(nominal, axis=1))
        te = np.arange(enc.t_s[0], enc.t_s[-1], 1 / _GRID_HZ)
        e = np.abs(np.nan_to_num(spline(te)))
        xc = correlate(e - e.mean(), w - w.mean(), mode="full", method="fft")
        lag = (np.argmax(xc) - (len(w) - 1)) / _GRID_HZ
        offset = te[0] - t_grid[0] + lag

        axis = run.axis
        if axis is None:
            acc = self.acc.apply(rec.group("acc")[rest_end:])
            up = acc / np.linalg.norm(acc, axis=1, keepdims=True)
            axis = np.linalg.eigh(up.T @ up)[1][:, 0]  # normal of the plane gravity sweeps
        axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
        ref = spline(offset + rec.t_s)
        ok = np.isfinite(ref)
        if ok.sum() < 10 * _GRID_HZ / 40:
            raise CalibrationError(f"{enc.path} does not overlap {rec.path} in time: give the "
                                   "encoder file recorded with this run")
        if np.nansum(ref[ok] * (nominal[ok] @ axis)) < 0:
            axis = -axis
        clipped = rec.clipped("gyro")
        rows = np.flatnonzero((np.arange(len(rec.t_s)) >= rest_end) & ~clipped)
        if clipped[rest_end:].mean() > 0.2:
            raise CalibrationError(f"{rec.path}: {100 * clipped[rest_end:].mean():.0f} % of the "
                                   "swing is clipped: the gyroscope was out of range; drop "
                                   "the pendulum from lower")
        return RunFit(bias, axis, offset, 0.0, rows), spline, gyro

    def fit(self, runs: list[PendulumRun]) -> "PendulumCalibrator":
        if not runs:
            raise CalibrationError("give at least one pendulum run (--run REC.csv ENC.csv)")
        prepared = [self._prepare(run) for run in runs]
        matrix = np.eye(3) / parts.GYRO_COUNTS_PER_DPS
        for _ in range(self.n_rounds):
            matrix = self._solve_matrix(runs, prepared)
            for (fit, spline, gyro), run in zip(prepared, runs):
                self._refine_clock(fit, spline, gyro, run.recording.t_s, matrix)
        self.matrix_ = self._solve_matrix(runs, prepared)
        self.runs_ = [p[0] for p in prepared]
        errors = np.concatenate([e for e in self._errors(runs, prepared, self.matrix_)])
        self.residual_rms_dps_ = float(np.sqrt(np.mean(np.sum(errors**2, axis=1))))
        self.reference_error_dps_ = np.linalg.norm(errors, axis=1)
        return self  # whether the residual is good enough is the quality limit's to say

    def _pairs(self, run, prep, moving_only=True):
        fit, spline, gyro = prep
        t = run.recording.t_s[fit.rows]
        ref = spline(fit.offset_s + (1 + fit.rate_error) * t)
        good = np.isfinite(ref)
        if moving_only:
            good &= np.abs(ref) > self.min_rate_dps
        rows = fit.rows[good]
        return gyro[rows] - fit.bias_counts, np.outer(ref[good], fit.axis)

    def _solve_matrix(self, runs, prepared) -> np.ndarray:
        g = np.vstack([self._pairs(r, p)[0] for r, p in zip(runs, prepared)])
        w = np.vstack([self._pairs(r, p)[1] for r, p in zip(runs, prepared)])
        if len(g) < 50:
            raise CalibrationError("too little pendulum motion to fit the gyroscope: record "
                                   "whole swings")
        m_t, *_ = np.linalg.lstsq(g, w, rcond=None)
        return m_t.T

    def _refine_clock(self, fit, spline, gyro, t_s, matrix) -> None:
        rows = fit.rows
        measured = (gyro[rows] - fit.bias_counts) @ matrix.T @ fit.axis

        def residuals(p):
            ref = spline(p[0] + (1 + p[1]) * t_s[rows])
            return np.where(np.isfinite(ref), measured - ref, 0.0)

        result = least_squares(residuals, [fit.offset_s, fit.rate_error],
                               x_scale=[1e-3, 1e-5], method="lm")
        fit.offset_s, fit.rate_error = float(result.x[0]), float(result.x[1])

    def _errors(self, runs, prepared, matrix):
        for run, prep in zip(runs, prepared):
            g, w = self._pairs(run, prep)
            yield g @ matrix.T - w

    def calibration(self, sources: list[str]) -> SensorCalibration:
        from hmi.calibration.calibration_file import provenance

        if not hasattr(self, "matrix_"):
            raise CalibrationError("PendulumCalibrator is not fitted: call fit() first")
        return SensorCalibration(
            bias_counts=np.mean([r.bias_counts for r in self.runs_], axis=0),
            matrix=self.matrix_, unit="deg/s", model=self.model,
            residual_rms=self.residual_rms_dps_,
            provenance=provenance(
                "pendulum with angular encoder; bias from the rest at the start of each run",
                sources, n_runs=len(self.runs_),
                clock_offsets_s=[r.offset_s for r in self.runs_],
                clock_rate_errors_ppm=[1e6 * r.rate_error for r in self.runs_],
                axes=[r.axis.tolist() for r in self.runs_],
                reference_mean_error_dps=float(self.reference_error_dps_.mean()),
                reference_error_sd_dps=float(self.reference_error_dps_.std())))
