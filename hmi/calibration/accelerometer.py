"""Accelerometer calibration from static poses (paper: "Accelerometer calibration").

Both models map ``a = M (raw - b)`` and make |a| equal to gravity in every pose. The
accelerometer frame is the reference frame, so ``M`` is lower triangular (its X axis
defines X, its Y axis lies in the X-Y plane):

- ``EightParameterCalibrator``, the paper's: M[1, 0] = 0 too (the datasheet shows no
  significant X-Y non-orthogonality), 3 biases + 5 matrix entries, Newton's method from the
  factory nominal bias and scale with perfectly orthogonal axes (Skog & Haendel 2006).
- ``NineParameterCalibrator``: also M[1, 0] (bias, scale, full non-orthogonality),
  Levenberg-Marquardt (scipy.optimize.least_squares) from a closed-form ellipsoid fit.

Both follow the scikit-learn contract: ``fit`` learns ``bias_counts_``, ``matrix_``,
``residuals_mps2_``; using an unfitted calibrator raises.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from hmi.calibration.recording_csv import RawRecording
from hmi.calibration.static_detector import StaticDetectorSettings, static_intervals
from hmi.errors import CalibrationError
from hmi.io import parts

MIN_POSES = 12
COVERAGE_MAX_ANGLE_DEG = 60.0
_LOWER = [(0, 0), (1, 0), (1, 1), (2, 0), (2, 1), (2, 2)]
_EIGHT = [(0, 0), (1, 1), (2, 0), (2, 1), (2, 2)]
_DIRECTIONS = {"+X": (1, 0, 0), "-X": (-1, 0, 0), "+Y": (0, 1, 0), "-Y": (0, -1, 0),
               "+Z": (0, 0, 1), "-Z": (0, 0, -1)}


@dataclass(frozen=True)
class StaticPoses:
    """Mean raw accelerometer counts of each still interval of a recording."""

    mean_counts: np.ndarray
    """(k, 3) float64."""
    intervals: list[tuple[int, int]]
    """Sample index ranges [start, end) of the poses in the recording."""
    n_samples: np.ndarray
    """(k,) samples per pose."""
    zero_counts: float = parts.ZERO_COUNTS
    """Where a zero reading sits in these counts (the WISP's mid-scale; 0 for signed counts)."""


def find_poses(rec: RawRecording,
               settings: StaticDetectorSettings = StaticDetectorSettings()) -> StaticPoses:
    """Still intervals of a continuous recording, their means, and checks of their quality."""
    acc = rec.group("acc")
    signals = [acc] + ([rec.group("gyro")] if rec.has("gyro") else [])
    intervals = static_intervals(rec.t_s, signals, settings)
    clipped = rec.clipped("acc")
    keep = []
    for a, b in intervals:
        if clipped[a:b].any():
            raise CalibrationError(
                f"{rec.path}: the pose at t = {rec.t_s[a]:.1f} s has clipped samples "
                f"({rec.counts.min} or {rec.counts.max}, the limits of {rec.counts.describe()} "
                "counts): the accelerometer was out of range (or the counts are wider: --bits); "
                "hold the sensor still and record that pose again")
        keep.append((a, b))
    means = np.array([acc[a:b].mean(axis=0) for a, b in keep]).reshape(-1, 3)
    return StaticPoses(means, keep, np.array([b - a for a, b in keep]), rec.counts.zero)


def check_poses(poses: StaticPoses, source: str, min_poses: int = MIN_POSES) -> dict:
    """Enough poses, covering the sphere; returns the coverage figures."""
    k = len(poses.mean_counts)
    if k < min_poses:
        raise CalibrationError(
            f"{source}: found {k} still poses, need at least {min_poses} (the paper uses 18): "
            "hold the sensor still for 3 s in more orientations, each axis up and down and "
            "the edges between")
    up = (poses.mean_counts - poses.zero_counts)
    up /= np.linalg.norm(up, axis=1, keepdims=True)
    gaps = {}
    for name, d in _DIRECTIONS.items():
        nearest = np.degrees(np.arccos(np.clip(up @ np.array(d, dtype=float), -1, 1))).min()
        gaps[name] = float(nearest)
    missing = [name for name, angle in gaps.items() if angle > COVERAGE_MAX_ANGLE_DEG]
    if missing:
        raise CalibrationError(
            f"{source}: the poses cover the sphere badly: no pose with {', '.join(missing)} "
            f"pointing up within {COVERAGE_MAX_ANGLE_DEG:.0f} degrees; add those poses")
    spread = np.linalg.eigvalsh(up.T @ up / k)
    return {"n_poses": k, "nearest_pose_deg": gaps, "min_eigenvalue": float(spread[0])}


class _Calibrator:
    gravity_mps2: float

    def _check_fitted(self) -> None:
        if not hasattr(self, "matrix_"):
            raise CalibrationError(f"{type(self).__name__} is not fitted: call fit() first")

    def transform(self, counts: np.ndarray) -> np.ndarray:
        """(n, 3) raw counts -> (n, 3) m/s^2."""
        self._check_fitted()
        return (np.asarray(counts, dtype=float) - self.bias_counts_) @ self.matrix_.T

    def _finish(self, pose_counts: np.ndarray, bias, matrix, n_iter: int):
        self.bias_counts_ = np.asarray(bias, dtype=float)
        self.matrix_ = np.asarray(matrix, dtype=float)
        self.n_iter_ = n_iter
        self.residuals_mps2_ = np.linalg.norm(self.transform(pose_counts), axis=1) - self.gravity_mps2
        if not np.all(np.isfinite(self.matrix_)) or np.abs(self.residuals_mps2_).max() > 0.5:
            raise CalibrationError(
                "the accelerometer fit did not converge (largest pose error "
                f"{np.abs(self.residuals_mps2_).max():.2f} m/s^2): check that the sensor was "
                "still in every pose and that the recording is of one WISP")
        return self

    @property
    def residual_rms_mps2(self) -> float:
        self._check_fitted()
        return float(np.sqrt(np.mean(self.residuals_mps2_**2)))


def _matrix(entries, values) -> np.ndarray:
    m = np.zeros((3, 3))
    for (i, j), v in zip(entries, values):
        m[i, j] = v
    return m


class EightParameterCalibrator(_Calibrator):
    """The paper's model, fitted by Newton's method from the factory nominal values."""

    model = "8-parameter, Newton (paper)"

    def __init__(self, gravity_mps2: float = parts.GRAVITY_MPS2, max_iter: int = 50,
                 tol: float = 1e-13):
        self.gravity_mps2 = gravity_mps2
        self.max_iter = max_iter
        self.tol = tol

    def _residuals_jacobian(self, theta, x):
        b, m = theta[:3], _matrix(_EIGHT, theta[3:])
        d = x - b
        a = d @ m.T
        norm = np.linalg.norm(a, axis=1)
        r = norm - self.gravity_mps2
        u = a / norm[:, None]
        jac = np.empty((len(x), 8))
        jac[:, :3] = -u @ m
        for k, (i, j) in enumerate(_EIGHT):
            jac[:, 3 + k] = u[:, i] * d[:, j]
        return r, jac

    def fit(self, pose_counts: np.ndarray, zero_counts: float = parts.ZERO_COUNTS
            ) -> "EightParameterCalibrator":
        """From the factory nominal values (paper): the WISP's datasheet figures; for another
        sensor's counts (``zero_counts`` not the WISP's), zero at ``zero_counts`` and the scale
        that puts the poses' median at g."""
        x = np.asarray(pose_counts, dtype=float)
        if zero_counts == parts.ZERO_COUNTS:
            s = 1.0 / parts.ACC_COUNTS_PER_MPS2
        else:
            s = self.gravity_mps2 / float(np.median(np.linalg.norm(x - zero_counts, axis=1)))
        self._s = s
        theta = np.array([zero_counts] * 3 + [s, s, 0.0, 0.0, s])
        # unit-free steps: counts for biases, relative for the matrix
        scale = np.array([1.0, 1.0, 1.0, s, s, s, s, s])

        def cost(th):
            return 0.5 * np.sum(self._residuals_jacobian(th, x)[0] ** 2)

        n_iter = 0
        for n_iter in range(1, self.max_iter + 1):  # noqa: B007 (reported after the loop)
            r, jac = self._residuals_jacobian(theta, x)
            grad = jac.T @ r
            hess = self._hessian(theta, x) * np.outer(scale, scale)
            step = -scale * np.linalg.solve(hess, grad * scale)
            f0, t = cost(theta), 1.0
            while cost(theta + t * step) > f0 and t > 1e-6:  # backtracking line search
                t *= 0.5
            theta = theta + t * step
            if abs(f0 - cost(theta)) <= self.tol * max(f0, 1e-30):
                break
        return self._finish(x, theta[:3], _matrix(_EIGHT, theta[3:]), n_iter)

    def _hessian(self, theta, x, h=1e-6):
        """Newton's Hessian of 1/2 sum r^2: J'J plus the second-order term, by central
        differences of the analytic gradient."""
        scale = np.array([1.0] * 3 + [self._s] * 5)
        hess = np.empty((8, 8))
        for k in range(8):
            e = np.zeros(8)
            e[k] = h * scale[k]
            rp, jp = self._residuals_jacobian(theta + e, x)
            rm, jm = self._residuals_jacobian(theta - e, x)
            hess[:, k] = (jp.T @ rp - jm.T @ rm) / (2 * e[k])
        return 0.5 * (hess + hess.T)


def ellipsoid_start(x: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form start: a quadric through the points, its centre as bias, and the lower
    triangular M with M'M = radius^2 * Q so that |M (x - b)| = radius on the ellipsoid."""
    design = np.column_stack([x**2, 2 * x[:, 0] * x[:, 1], 2 * x[:, 0] * x[:, 2],
                              2 * x[:, 1] * x[:, 2], 2 * x, np.ones(len(x))])
    # the quadric is the null vector of the design matrix (smallest singular value)
    p = np.linalg.svd(design)[2][-1]
    a = np.array([[p[0], p[3], p[4]], [p[3], p[1], p[5]], [p[4], p[5], p[2]]])
    if np.trace(a) < 0:
        a, p = -a, -p
    centre = -np.linalg.solve(a, p[6:9])
    q = a / (centre @ a @ centre - p[9])
    # lower-triangular square root: M = (J C J)' with C = chol(J Q J)
    flip = np.eye(3)[::-1]
    c = np.linalg.cholesky(flip @ (radius**2 * q) @ flip)
    return centre, (flip @ c @ flip).T


class NineParameterCalibrator(_Calibrator):
    """Bias, scale and non-orthogonality, Levenberg-Marquardt from a closed-form start."""

    model = "9-parameter, Levenberg-Marquardt"

    def __init__(self, gravity_mps2: float = parts.GRAVITY_MPS2):
        self.gravity_mps2 = gravity_mps2

    def fit(self, pose_counts: np.ndarray) -> "NineParameterCalibrator":
        x = np.asarray(pose_counts, dtype=float)
        if len(x) < 9:
            raise CalibrationError("the 9-parameter model needs at least 9 poses")
        b0, m0 = ellipsoid_start(x, self.gravity_mps2)
        m0 = m0 * np.sign(np.diag(m0))[:, None]  # axes point the way the chip's do
        theta0 = np.concatenate([b0, [m0[i, j] for i, j in _LOWER]])

        def residuals(th):
            return np.linalg.norm((x - th[:3]) @ _matrix(_LOWER, th[3:]).T, axis=1) - self.gravity_mps2

        result = least_squares(residuals, theta0, method="lm", x_scale="jac", xtol=1e-15,
                               ftol=1e-15, gtol=1e-15, max_nfev=2000)
        return self._finish(x, result.x[:3], _matrix(_LOWER, result.x[3:]), result.nfev)
