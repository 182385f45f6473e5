"""Magnetometer calibration (paper: "Magnetometer 'run time' calibration").

The field changes from room to room, so the paper calibrates at run time: rotate until
each axis has pointed to magnetic north and south; the minimum and maximum of each axis
give bias and scale, normalised so that |m| = 1, positive towards north. Here:

- ``MinMaxCalibrator``: exactly that, with ``direction_coverage`` telling how close each
  axis came to north and south (live feedback while rotating).
- ``EllipsoidCalibrator``: hard and soft iron from every sample (an ellipsoid through all
  readings, refined by Levenberg-Marquardt), used only when the readings cover enough
  directions; otherwise it falls back to min/max and says so.
- ``align_to_accelerometer``: the magnetometer's axes turned onto the accelerometer's, from
  still poses (the angle between gravity and field is the same in every pose).
- ``GimbalReference``: the paper's precision reference, a biased sinusoid fitted over full
  rotations on the motorised gimbal, in three mountings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from hmi.calibration.accelerometer import ellipsoid_start
from hmi.errors import CalibrationError

_AXES = {"+X": (1, 0, 0), "-X": (-1, 0, 0), "+Y": (0, 1, 0), "-Y": (0, -1, 0),
         "+Z": (0, 0, 1), "-Z": (0, 0, -1)}
MIN_COVERAGE = 0.8


def direction_coverage(m: np.ndarray) -> dict[str, float]:
    """For calibrated readings (n, 3): per axis direction, the smallest angle (degrees)
    between that axis and the field reached so far (0 = pointed exactly at north)."""
    unit = m / np.linalg.norm(m, axis=1, keepdims=True)
    return {name: float(np.degrees(np.arccos(np.clip((unit @ np.array(d, float)).max(), -1, 1))))
            for name, d in _AXES.items()}


def sphere_coverage(m: np.ndarray, n_bins: int = 64, max_angle_deg: float = 20.0) -> float:
    """Fraction of evenly spread directions that have a reading within max_angle_deg."""
    k = np.arange(n_bins) + 0.5
    phi = np.arccos(1 - 2 * k / n_bins)
    theta = np.pi * (1 + 5**0.5) * k
    bins = np.column_stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)])
    unit = m / np.linalg.norm(m, axis=1, keepdims=True)
    near = (unit @ bins.T).max(axis=0) > np.cos(np.radians(max_angle_deg))
    return float(near.mean())


def sphere_centre(x: np.ndarray) -> np.ndarray:
    """Least-squares centre of a sphere through the points: |x|^2 = 2 c.x + k is linear."""
    design = np.column_stack([2 * x, np.ones(len(x))])
    sol, *_ = np.linalg.lstsq(design, np.sum(x**2, axis=1), rcond=None)
    return sol[:3]


class _Fitted:
    def _check(self):
        if not hasattr(self, "matrix_"):
            raise CalibrationError(f"{type(self).__name__} is not fitted: call fit() first")

    def transform(self, counts: np.ndarray) -> np.ndarray:
        """(n, 3) counts -> (n, 3) unitless, |m| = 1."""
        self._check()
        return (np.asarray(counts, dtype=float) - self.bias_counts_) @ self.matrix_.T

    @property
    def residual_rms(self) -> float:
        """RMS of |m| - 1 over the fitted readings."""
        self._check()
        return self.residual_rms_


class MinMaxCalibrator(_Fitted):
    """The paper's run-time procedure."""

    model = "min/max (paper)"

    def fit(self, counts: np.ndarray) -> "MinMaxCalibrator":
        x = np.asarray(counts, dtype=float)
        if len(x) < 40:
            raise CalibrationError("too few magnetometer readings: rotate the sensor for "
                                   "at least 20 s")
        lo, hi = x.min(axis=0), x.max(axis=0)
        half = (hi - lo) / 2
        if np.any(half < 1):
            raise CalibrationError("an axis of the magnetometer never changed: rotate the "
                                   "sensor so that every axis points north and south")
        weak = [axis for axis, h in zip("XYZ", half) if h < 0.3 * half.max()]
        if weak:
            raise CalibrationError(f"the magnetometer's {', '.join(weak)} axis barely changed: "
                                   "rotate until that axis has pointed north and south too")
        self.bias_counts_ = (hi + lo) / 2
        self.matrix_ = np.diag(1.0 / half)
        self.residual_rms_ = float(np.sqrt(np.mean((np.linalg.norm(self.transform(x), axis=1) - 1) ** 2)))
        self.coverage_ = direction_coverage(self.transform(x))
        return self


class EllipsoidCalibrator(_Fitted):
    """Hard and soft iron from all readings, with coverage gating and a min/max fallback."""

    def __init__(self, min_coverage: float = MIN_COVERAGE):
        self.min_coverage = min_coverage

    def fit(self, counts: np.ndarray) -> "EllipsoidCalibrator":
        x = np.asarray(counts, dtype=float)
        fallback = MinMaxCalibrator().fit(x)
        # coverage about a fitted sphere's centre: well-posed even when the readings cover
        # only part of the sphere, where min/max's centre and the ellipsoid are not
        self.sphere_coverage_ = sphere_coverage(x - sphere_centre(x))
        self.fell_back_ = self.sphere_coverage_ < self.min_coverage
        if self.fell_back_:
            self.model = (f"min/max (fallback: readings cover {100 * self.sphere_coverage_:.0f} % "
                          f"of directions, the ellipsoid needs {100 * self.min_coverage:.0f} %)")
            self.bias_counts_, self.matrix_ = fallback.bias_counts_, fallback.matrix_
        else:
            self.model = "ellipsoid, hard and soft iron, Levenberg-Marquardt"
            b0, m0 = ellipsoid_start(x, 1.0)
            # symmetric square root: the soft-iron matrix that turns the axes least
            w, v = np.linalg.eigh(m0.T @ m0)
            s0 = v @ np.diag(np.sqrt(w)) @ v.T
            iu = np.triu_indices(3)

            def unpack(th):
                s = np.zeros((3, 3))
                s[iu] = th[3:]
                return th[:3], s + np.triu(s, 1).T

            def residuals(th):
                b, s = unpack(th)
                return np.linalg.norm((x - b) @ s.T, axis=1) - 1.0

            result = least_squares(residuals, np.concatenate([b0, s0[iu]]), method="lm",
                                   x_scale="jac")
            self.bias_counts_, self.matrix_ = unpack(result.x)
        self.residual_rms_ = float(np.sqrt(np.mean((np.linalg.norm(self.transform(x), axis=1) - 1) ** 2)))
        self.coverage_ = direction_coverage(self.transform(x))
        return self


def align_to_accelerometer(mag_unit: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, float]:
    """Rotation (3, 3) that turns calibrated magnetometer axes onto the accelerometer's, and
    the cosine between up and the field, from k >= 6 still poses: ``up`` (k, 3) the
    accelerometer's unit specific force, ``mag_unit`` (k, 3) the magnetometer's unit field."""
    if len(up) < 6:
        raise CalibrationError("aligning the magnetometer needs at least 6 still poses")
    u = up / np.linalg.norm(up, axis=1, keepdims=True)
    m = mag_unit / np.linalg.norm(mag_unit, axis=1, keepdims=True)
    c0 = float(np.mean(np.sum(u * m, axis=1)))

    def residuals(p):
        rm = Rotation.from_rotvec(p[:3]).apply(m)
        return np.sum(u * rm, axis=1) - p[3]

    result = least_squares(residuals, [0.0, 0.0, 0.0, c0], method="lm")
    return Rotation.from_rotvec(result.x[:3]).as_matrix(), float(result.x[3])


GIMBAL_MOUNTINGS = {
    # sensor frame -> gimbal frame (Z up, the motor's axis) for each documented mounting
    "z-up": Rotation.identity(),
    "x-up": Rotation.from_euler("y", -90, degrees=True),
    "y-up": Rotation.from_euler("x", 90, degrees=True),
}


@dataclass(frozen=True)
class GimbalRun:
    """One motorised gimbal run of the magnetometer, with its encoder angles and mounting."""

    t_s: np.ndarray
    """(n,) WISP clock, seconds."""
    mag_counts: np.ndarray
    """(n, 3) raw magnetometer counts."""
    encoder_t_s: np.ndarray
    encoder_angle_deg: np.ndarray
    mounting: str
    """One of GIMBAL_MOUNTINGS."""


class GimbalReference(_Fitted):
    """The precision reference: full turns at a constant rate on the motorised gimbal, in
    the three documented mountings.

    The paper fits a biased sinusoid to each axis over a full rotation. Here the same
    turning field is fitted with the full model ``counts = b + A f``: ``f`` is the unit field
    in the sensor frame, known from the mounting, the motor angle (rate from the encoder,
    phase fitted per run) and the dip (fitted), so the reference has misalignment and soft
    iron too, not just bias and scale."""

    model = "motorised gimbal, bias + full matrix over three mountings (precision reference)"

    def fit(self, runs: list[GimbalRun]) -> "GimbalReference":
        if {r.mounting for r in runs} != set(GIMBAL_MOUNTINGS):
            raise CalibrationError("the gimbal reference needs the three mountings "
                                   f"{', '.join(GIMBAL_MOUNTINGS)}, one run each")
        rates, kept = [], []
        for run in runs:
            turned = np.ptp(run.encoder_angle_deg)
            if turned < 360.0:
                raise CalibrationError(f"the gimbal turned {turned:.0f} degrees in the "
                                       f"{run.mounting} run: the reference needs a full rotation")
            moving = np.flatnonzero(np.diff(run.encoder_angle_deg) > 0)
            sel = slice(moving[0] + 1, moving[-1])
            rates.append(np.polyfit(run.encoder_t_s[sel], np.radians(run.encoder_angle_deg[sel]), 1)[0])
            kept.append(_turning_part(run))
        runs = [GimbalRun(r.t_s[k], r.mag_counts[k], r.encoder_t_s, r.encoder_angle_deg,
                          r.mounting) for r, k in zip(runs, kept)]
        mounts = [GIMBAL_MOUNTINGS[r.mounting] for r in runs]

        def field(params):
            dip = params[-1]
            f_e = np.array([np.cos(dip), 0.0, -np.sin(dip)])
            out = []
            for run, mount, rate, psi in zip(runs, mounts, rates, params[:-1]):
                phi = rate * run.t_s + psi
                turned = Rotation.from_rotvec(np.outer(-phi, [0, 0, 1.0])).apply(f_e)
                out.append(mount.inv().apply(turned))
            return np.vstack(out)

        counts = np.vstack([r.mag_counts for r in runs])

        def solve(params):
            design = np.column_stack([np.ones(len(counts)), field(params)])
            coef, *_ = np.linalg.lstsq(design, counts, rcond=None)
            return coef, (counts - design @ coef).ravel()

        dip0 = np.radians(60.0)
        psi0 = [self._phase_start(run, mount, rate, dip0) for run, mount, rate in zip(runs, mounts, rates)]
        result = least_squares(lambda p: solve(p)[1], [*psi0, dip0], method="lm")
        coef, resid = solve(result.x)
        self.bias_counts_ = coef[0]
        self.matrix_ = np.linalg.inv(coef[1:].T)
        self.dip_deg_ = float(np.degrees(result.x[-1]))
        self.residual_rms_ = float(np.sqrt(np.mean(resid**2)))
        return self

    @staticmethod
    def _phase_start(run, mount, rate, dip):
        """The run's motor phase, by correlating the readings with the model on a 1 degree
        grid (a start for the joint fit)."""
        x = run.mag_counts - run.mag_counts.mean(axis=0)
        f_e = np.array([np.cos(dip), 0.0, -np.sin(dip)])
        best, best_score = 0.0, -np.inf
        for psi in np.radians(np.arange(0, 360, 1.0)):
            phi = rate * run.t_s + psi
            pred = mount.inv().apply(Rotation.from_rotvec(np.outer(-phi, [0, 0, 1.0])).apply(f_e))
            score = np.sum(x * (pred - pred.mean(axis=0)))
            if score > best_score:
                best, best_score = psi, score
        return best


def _turning_part(run: GimbalRun) -> np.ndarray:
    """Samples from half a second after the motor starts (the readings leave their resting
    values) to the end: the constant-rate part, which the model describes."""
    rest = run.mag_counts[:20]
    noise = max(float(rest.std(axis=0).max()), 1.0)
    away = np.linalg.norm(run.mag_counts - rest.mean(axis=0), axis=1) > 8 * noise
    if not away.any():
        raise CalibrationError("the magnetometer readings never changed in a gimbal run: "
                               "check the motor and that the recording is of that run")
    start = np.searchsorted(run.t_s, run.t_s[np.argmax(away)] + 0.5)
    return np.arange(start, len(run.t_s))
