"""Gyroscope calibration without a pendulum (Tedaldi, Pretto & Menegatti 2014).

For users without the test set: one recording of still poses with moves between them (the
accelerometer recording serves). The calibrated accelerometer gives gravity's direction in
every pose; integrating the gyroscope over a move, with a candidate matrix, turns the
gravity of the pose before into a prediction for the pose after. Levenberg-Marquardt finds
the matrix that makes all the predictions right. The bias during a move is interpolated
between the still poses on either side (the gyroscope reads its bias when still).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from hmi.calibration.accelerometer import find_poses
from hmi.calibration.calibration_file import SensorCalibration, provenance
from hmi.calibration.recording_csv import RawRecording
from hmi.errors import CalibrationError
from hmi.io import parts

MIN_MOVES = 9


def _compose(steps: Rotation) -> Rotation:
    """steps[0] * steps[1] * ... in log2(n) vectorised rounds of pairwise products."""
    while len(steps) > 1:
        if len(steps) % 2:
            steps = Rotation.concatenate([steps, Rotation.identity()])
        steps = steps[0::2] * steps[1::2]
    return steps[0]


class PoseGyroCalibrator:
    """scikit-learn contract: ``fit(recording)`` sets ``matrix_``, ``n_moves_``,
    ``angle_residuals_deg_``."""

    model = "3x3 from moves between still poses (Tedaldi et al. 2014), no pendulum"

    def __init__(self, acc: SensorCalibration):
        self.acc = acc

    def fit(self, rec: RawRecording) -> "PoseGyroCalibrator":
        poses = find_poses(rec)
        if len(poses.intervals) < MIN_MOVES + 1:
            raise CalibrationError(
                f"{rec.path}: {len(poses.intervals)} still poses give "
                f"{max(len(poses.intervals) - 1, 0)} moves; the equipment-free gyroscope "
                f"calibration needs at least {MIN_MOVES}: record more poses")
        acc, gyro = rec.group("acc"), rec.group("gyro")
        if rec.clipped("gyro").any():
            raise CalibrationError(f"{rec.path}: the gyroscope clipped during a move: move "
                                   "more slowly between poses")
        up = [self.acc.apply(acc[a:b]).mean(axis=0) for a, b in poses.intervals]
        up = [u / np.linalg.norm(u) for u in up]
        still_bias = [gyro[a:b].mean(axis=0) for a, b in poses.intervals]
        moves = []
        for k in range(len(poses.intervals) - 1):
            a, b = poses.intervals[k][1] - 1, poses.intervals[k + 1][0] + 1
            t = rec.t_s[a:b]
            w = (t - t[0]) / (t[-1] - t[0])
            bias = np.outer(1 - w, still_bias[k]) + np.outer(w, still_bias[k + 1])
            moves.append((np.diff(t), gyro[a:b] - bias, up[k], up[k + 1]))

        def predict(matrix, move):
            dt, counts, u0, _ = move
            rate = np.radians(counts @ matrix.T)
            mid = 0.5 * (rate[1:] + rate[:-1])
            return _compose(Rotation.from_rotvec(mid * dt[:, None])).inv().apply(u0)

        def residuals(theta):
            m = theta.reshape(3, 3)
            return np.concatenate([predict(m, mv) - mv[3] for mv in moves])

        theta0 = (np.eye(3) * self._start_dps_per_count(moves, rec)).ravel()
        result = least_squares(residuals, theta0, method="lm", x_scale="jac")
        self.matrix_ = result.x.reshape(3, 3)
        err = residuals(result.x).reshape(-1, 3)
        self.angle_residuals_deg_ = np.degrees(np.linalg.norm(err, axis=1))
        self.n_moves_ = len(moves)
        self.bias_counts_ = still_bias[0]
        self.move_s_ = float(np.mean([mv[0].sum() for mv in moves]))
        return self

    @staticmethod
    def _start_dps_per_count(moves, rec: RawRecording) -> float:
        """Where the fit starts: the WISP's datasheet sensitivity; for another sensor's counts,
        the scale that makes the integrated turns as large as the gravity changes say (a turn
        about gravity does not show in it, so the median over the moves)."""
        if rec.counts.bits == 12 and not rec.counts.signed:
            return 1.0 / parts.GYRO_COUNTS_PER_DPS
        ratios = []
        for dt, counts, u0, u1 in moves:
            seen = np.degrees(np.arccos(np.clip(u0 @ u1, -1.0, 1.0)))
            integrated = np.linalg.norm((0.5 * (counts[1:] + counts[:-1]) * dt[:, None]).sum(axis=0))
            if seen > 10.0 and integrated > 0:
                ratios.append(seen / integrated)
        if not ratios:
            raise CalibrationError(f"{rec.path}: no move between poses tilts the sensor by more "
                                   "than 10 degrees: turn it between poses, not only about gravity")
        return float(np.median(ratios))

    def calibration(self, sources: list[str]) -> SensorCalibration:
        if not hasattr(self, "matrix_"):
            raise CalibrationError("PoseGyroCalibrator is not fitted: call fit() first")
        rms_deg = float(np.sqrt(np.mean(self.angle_residuals_deg_**2)))
        return SensorCalibration(
            bias_counts=self.bias_counts_, matrix=self.matrix_, unit="deg/s", model=self.model,
            # an angle error over a move, as a rate, so that fits of both methods compare
            residual_rms=rms_deg / self.move_s_,
            provenance=provenance("gravity change over moves between still poses", sources,
                                  n_moves=self.n_moves_, angle_residual_rms_deg=rms_deg))
