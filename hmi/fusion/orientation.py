"""Orientation per sensor from calibrated gyroscope, accelerometer and magnetometer.

The filter is VQF (Laidig & Seel 2023, the `vqf` package), chosen over Madgwick/Mahony-style
filters and x-io's imufusion by measurement on this project's simulated WISPs
(benchmarks/bench_fusion.py, docs/fusion.md). Settings are explicit: the 40 Hz rate,
rest and motion gyroscope-bias estimation, magnetic disturbance rejection, time constants.

Frames: the earth frame is **NWU** — North (X), West (Y), Up (Z); quaternions are scalar
first, sensor frame to earth frame. VQF itself works in ENU (East, North, Up); the
conversion happens once, here. Without the magnetometer, heading is relative to the
sensor's heading at the start and drifts slowly (VQF's rest bias estimation keeps the
drift small).

Bad input is flagged, never passed on as silent garbage: rows with NaN are dropped (the
filter state is kept), a stalled sensor (no noise at all for a second) and a saturated
gyroscope are flagged per sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation
from vqf import VQF, offlineVQF

from hmi.calibration.apply import CalibratedBlock
from hmi.fusion import quaternion
from hmi.io import parts
from hmi.io.protocol import SAMPLE_RATE_HZ

# ENU -> NWU: north is ENU's +Y, west is ENU's -X
ENU_TO_NWU = Rotation.from_matrix([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
_ENU_TO_NWU_LEFT = quaternion.left_matrix(quaternion.from_rotation(ENU_TO_NWU)[0])

FLAG_NAN_DROPPED = 1
FLAG_STALLED = 2
FLAG_GYRO_SATURATED = 4
FLAG_MAG_DISTURBED = 8
FLAG_REST = 16


@dataclass(frozen=True)
class FusionSettings:
    """VQF's settings as wisp-hmi uses them; the defaults are documented in docs/fusion.md
    (VQF's own, which held on real recordings where settings tuned on the simulator did not)."""

    sample_rate_hz: float | None = None
    """None: the rate of the first block (``CalibratedBlock.rate_hz``): any sensor's."""
    use_magnetometer: bool = True
    tau_acc_s: float = 3.0
    """Accelerometer correction time constant (larger: trusts the gyroscope longer)."""
    tau_mag_s: float = 9.0
    rest_bias_estimation: bool = True
    motion_bias_estimation: bool = True
    mag_disturbance_rejection: bool = True
    rest_gyro_dps: float = 2.0
    """Rest: the rate's deviation from its low-pass stays below this (VQF's restThGyr)."""
    rest_acc_mps2: float = 0.5
    """Rest: the accelerometer's deviation from its low-pass stays below this (restThAcc)."""
    bias_vertical_forgetting: float = 0.0001
    """How fast the motion bias estimate forgets its vertical part, which motion cannot
    observe (VQF's biasVerticalForgettingFactor)."""
    saturation_dps: float = 0.97 * parts.GYRO_RANGE_DPS
    stall_s: float = 1.0

    def vqf_params(self) -> dict:
        return dict(tauAcc=self.tau_acc_s, tauMag=self.tau_mag_s,
                    restBiasEstEnabled=self.rest_bias_estimation,
                    motionBiasEstEnabled=self.motion_bias_estimation,
                    magDistRejectionEnabled=self.mag_disturbance_rejection,
                    restThGyr=self.rest_gyro_dps, restThAcc=self.rest_acc_mps2,
                    biasVerticalForgettingFactor=self.bias_vertical_forgetting)


_FEW_ROWS = 8


class RateIncrements:
    """Angular rate samples turned into the rate whose one-step integration is the rotation
    between two samples to second order: the trapezoid of the two samples plus the coning
    term ``T^2/12 w0 x w1`` (Bortz 1971; the rotation vector of a linearly varying rate).
    VQF integrates each sample as a constant rate over the step before it, which is half a
    sample late and first order: at 40 Hz a fast turn turns 10-25 deg between samples.
    Keeps the last sample, so blocks can come one by one."""

    def __init__(self) -> None:
        self._last: np.ndarray | None = None

    def __call__(self, gyro_rps: np.ndarray, dt_s: float) -> np.ndarray:
        if not len(gyro_rps):
            return gyro_rps
        if len(gyro_rps) <= _FEW_ROWS:  # a live block: plain floats beat numpy's overheads
            return self._few(gyro_rps, dt_s)
        prev = np.empty_like(gyro_rps)
        prev[0] = gyro_rps[0] if self._last is None else self._last
        prev[1:] = gyro_rps[:-1]
        self._last = gyro_rps[-1].copy()
        return np.ascontiguousarray(0.5 * (prev + gyro_rps)
                                    + np.cross(prev, gyro_rps) * (dt_s / 12.0))

    def _few(self, gyro_rps: np.ndarray, dt_s: float) -> np.ndarray:
        rows = gyro_rps.tolist()
        a = rows[0] if self._last is None else self._last.tolist()
        k = dt_s / 12.0
        out = []
        for b in rows:
            out.append([0.5 * (a[0] + b[0]) + k * (a[1] * b[2] - a[2] * b[1]),
                        0.5 * (a[1] + b[1]) + k * (a[2] * b[0] - a[0] * b[2]),
                        0.5 * (a[2] + b[2]) + k * (a[0] * b[1] - a[1] * b[0])])
            a = b
        self._last = gyro_rps[-1].copy()
        return np.array(out)


@dataclass(frozen=True)
class OrientationBlock:
    """One sensor's orientation, samples as in the CalibratedBlock they came from (rows
    with NaN removed)."""

    sensor_id: int
    t_s: np.ndarray
    """(n,) float64 sensor clock, seconds."""
    host_t_s: np.ndarray
    q_wxyz: np.ndarray
    """(n, 4) float64 unit quaternion, sensor to earth (NWU), scalar first."""
    gyro_dps: np.ndarray
    """(n, 3) float64 angular rate in the sensor frame, deg/s: the calibration stage's (its
    bias tracker is the one bias estimate every later stage reads; VQF's own estimate stays
    inside the filter's orientation)."""
    flags: np.ndarray
    """(n,) uint8 FLAG_* bits."""
    rate_hz: float = SAMPLE_RATE_HZ
    """The sensor's nominal sample rate, Hz."""

    def __post_init__(self) -> None:
        n = len(self.t_s)
        for name, want in (("host_t_s", (n,)), ("q_wxyz", (n, 4)), ("gyro_dps", (n, 3)),
                           ("flags", (n,))):
            if getattr(self, name).shape != want:
                raise ValueError(f"OrientationBlock.{name} must have shape {want}")

    @property
    def rotation(self) -> Rotation:
        return quaternion.to_rotation(self.q_wxyz)


class OrientationEstimator:
    """One sensor's filter; feed it blocks in time order."""

    def __init__(self, settings: FusionSettings = FusionSettings()):
        self.settings = settings
        self._vqf: VQF | None = None
        self.rate_hz: float | None = None
        self._same_since = 0
        self._last_raw: np.ndarray | None = None

    def _start(self, rate_hz: float) -> None:
        self.rate_hz = self.settings.sample_rate_hz or rate_hz
        self._vqf = VQF(1.0 / self.rate_hz, **self.settings.vqf_params())
        self._increments = RateIncrements()

    def update(self, block: CalibratedBlock) -> OrientationBlock:
        """Fuse the next block (in time order); the filter starts at the first block's rate."""
        if self._vqf is None:
            self._start(block.rate_hz)
        return self._fuse(block, self._vqf.updateBatch)

    def smooth(self, block: CalibratedBlock) -> OrientationBlock:
        """A whole recording at once, looking ahead: VQF's offline estimator (bias and
        orientation forward and backward) on the same second-order rate increments. For
        recordings (``hmi fuse``); the live stage uses :meth:`update`."""
        self._start(block.rate_hz)
        dt_s = 1.0 / self.rate_hz
        params = self.settings.vqf_params()

        def offline(gyro, acc, mag=None):
            return offlineVQF(gyro, acc, mag, dt_s, params)

        return self._fuse(block, offline)

    def _fuse(self, block: CalibratedBlock, run) -> OrientationBlock:
        s = self.settings
        use_mag = s.use_magnetometer and block.mag_norm is not None
        values = np.concatenate([block.gyro_dps, block.acc_mps2] + ([block.mag_norm] if use_mag else []),
                                axis=1)
        finite = np.isfinite(values).all(axis=1)
        whole = bool(finite.all())
        keep = slice(None) if whole else np.flatnonzero(finite)
        gyro_dps, acc = block.gyro_dps[keep], block.acc_mps2[keep]
        n = len(gyro_dps)
        if n == 0:
            return self._empty(block)
        flags = np.zeros(n, dtype=np.uint8)
        if not whole:
            flags[:] |= FLAG_NAN_DROPPED  # the block lost samples
        gyro = self._increments(np.radians(gyro_dps), 1.0 / self.rate_hz)
        acc = np.ascontiguousarray(acc)
        if use_mag:
            out = run(gyro, acc, np.ascontiguousarray(block.mag_norm[keep]))
            q = out["quat9D"]
            flags[out["magDistDetected"].astype(bool)] |= FLAG_MAG_DISTURBED
        else:
            out = run(gyro, acc)
            q = out["quat6D"]
        flags[out["restDetected"].astype(bool)] |= FLAG_REST
        flags[(np.abs(gyro_dps) > s.saturation_dps).any(axis=1)] |= FLAG_GYRO_SATURATED
        flags[self._stalled(values[keep, :6])] |= FLAG_STALLED
        # VQF gives (w, x, y, z) in East-North-Up; turned to North-West-Up
        q_nwu = q @ _ENU_TO_NWU_LEFT.T
        return OrientationBlock(
            sensor_id=block.sensor_id, t_s=block.t_s[keep], host_t_s=block.host_t_s[keep],
            q_wxyz=q_nwu, gyro_dps=gyro_dps, flags=flags,
            rate_hz=block.rate_hz)

    def _stalled(self, values: np.ndarray) -> np.ndarray:
        """A real sensor always shows noise; identical readings for stall_s mean it froze."""
        limit = int(self.settings.stall_s * self.rate_hz)
        same = np.empty(len(values), dtype=bool)
        same[0] = self._last_raw is not None and bool((values[0] == self._last_raw).all())
        same[1:] = (values[1:] == values[:-1]).all(axis=1)
        out = np.zeros(len(values), dtype=bool)
        run = self._same_since
        for i, s in enumerate(same.tolist()):
            run = run + 1 if s else 0
            out[i] = run >= limit
        self._same_since, self._last_raw = run, values[-1].copy()
        return out

    def _empty(self, block: CalibratedBlock) -> OrientationBlock:
        return OrientationBlock(block.sensor_id, np.empty(0), np.empty(0), np.empty((0, 4)),
                                np.empty((0, 3)), np.empty(0, dtype=np.uint8), rate_hz=block.rate_hz)


class FusionStage:
    """The live fusion stage: one estimator per sensor, created on first sight, with that
    sensor's settings (``per_sensor``) or ``settings``."""

    def __init__(self, settings: FusionSettings = FusionSettings(),
                 per_sensor: dict[int, FusionSettings] | None = None):
        self.settings = settings
        self._per_sensor = per_sensor or {}
        self._filters: dict[int, OrientationEstimator] = {}

    def process(self, block: CalibratedBlock) -> OrientationBlock:
        est = self._filters.get(block.sensor_id)
        if est is None:
            est = self._filters[block.sensor_id] = OrientationEstimator(
                self._per_sensor.get(block.sensor_id, self.settings))
        return est.update(block)
