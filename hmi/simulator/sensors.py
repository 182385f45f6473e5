"""The WISP's three chips as error models: physical quantity in, 12-bit counts out.

For each chip, ``counts = clip(round(b(t) + k * (1 + s) * clip(M @ x, +-range) + noise), 0, 4095)``
where ``x`` is the quantity in the sensor (case) frame, ``M`` holds the chip axes'
directions (misalignment and non-orthogonality), ``k`` the nominal sensitivity, ``s`` the
per-axis scale error, ``b(t)`` the bias with its random walk, and ``noise`` white Gaussian
noise per sample. Nominal figures follow the paper's parts (docs/simulator.md gives the
sources and the per-WISP spread); each WISP draws its own errors, unknown to the host.

The exact inverse, ``x = A^-1 (counts - b)`` with ``A = diag(k (1 + s)) @ M``, is what
calibration has to find; ``SensorErrors.as_dict`` records ``b`` and ``A`` as ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hmi.io import parts
from hmi.io.protocol import RAW_MAX


@dataclass(frozen=True)
class ChipModel:
    """Nominal behaviour of one sensor part."""

    part: str
    unit: str
    counts_per_unit: float
    zero_counts: float
    range_units: float
    """The chip's output saturates beyond +-range."""
    noise_units: float
    """White noise, one standard deviation per 40 Hz sample."""
    bias_walk_units_per_sqrt_s: float
    """Random-walk rate of the bias (its slow wander)."""
    bias_spread_counts: float
    scale_spread: float
    axis_spread_rad: float


# Kionix KXP74: +-2 g, ratiometric 0.66 V/g at 3.3 V into a 12-bit ADC -> 819 counts/g.
# White noise 0.016 m/s^2 per sample: it was 0.008, half the paper's Table 1 accelerometer
# error sd (0.011-0.016) and of the real BROAD sensor's (0.019 at 40 Hz, averaged; issue 14)
ACCELEROMETER = ChipModel(
    part="Kionix KXP74", unit="m/s^2", counts_per_unit=parts.ACC_COUNTS_PER_MPS2,
    zero_counts=parts.ZERO_COUNTS, range_units=parts.ACC_RANGE_MPS2, noise_units=0.016,
    bias_walk_units_per_sqrt_s=0.00005,
    bias_spread_counts=25.0, scale_spread=0.02, axis_spread_rad=0.004,
)
# InvenSense IDG-300: +-500 deg/s, 2 mV/(deg/s) into a 12-bit ADC at 3.0 V -> 2.73 counts.
# White noise: the datasheet's 0.014 deg/s/sqrt(Hz) over its 140 Hz bandwidth, 0.2 deg/s
# (it was 0.08, 4-6 x cleaner than the paper's Table 1 and too little to dither the ADC's
# 0.37 deg/s step: the bias seen at rest then differed from the one in motion; docs/simulator.md)
GYROSCOPE = ChipModel(
    part="InvenSense IDG-300 (x, y) + second chip (z)", unit="deg/s",
    counts_per_unit=parts.GYRO_COUNTS_PER_DPS, zero_counts=parts.ZERO_COUNTS,
    range_units=parts.GYRO_RANGE_DPS, noise_units=0.2,
    bias_walk_units_per_sqrt_s=0.02, bias_spread_counts=20.0, scale_spread=0.03,
    axis_spread_rad=0.012,
)
# Aichi AMI601: +-200 uT over the 12-bit range -> about 10 counts/uT
MAGNETOMETER = ChipModel(
    part="Aichi AMI601", unit="uT", counts_per_unit=parts.MAG_COUNTS_PER_UT,
    zero_counts=parts.ZERO_COUNTS, range_units=parts.MAG_RANGE_UT, noise_units=0.15, bias_walk_units_per_sqrt_s=0.0,
    bias_spread_counts=80.0, scale_spread=0.05, axis_spread_rad=0.02,
)


@dataclass(frozen=True)
class SensorErrors:
    """One chip's actual errors in one WISP."""

    chip: ChipModel
    bias_counts: np.ndarray
    """(3,) float64 bias at power-up, counts."""
    axes: np.ndarray
    """(3, 3) float64, row i = direction of chip axis i in the sensor frame (unit vectors)."""
    scale: np.ndarray
    """(3,) float64 per-axis sensitivity, counts per unit."""

    @property
    def counts_per_unit(self) -> np.ndarray:
        """(3, 3) A: counts = b + A @ x."""
        return self.scale[:, None] * self.axes

    def as_dict(self) -> dict:
        return {
            "part": self.chip.part,
            "unit": self.chip.unit,
            "bias_counts": self.bias_counts.tolist(),
            "counts_per_unit": self.counts_per_unit.tolist(),
        }


def draw_errors(chip: ChipModel, rng: np.random.Generator, *, reference: bool = False,
                third_axis_spread_rad: float | None = None) -> SensorErrors:
    """Draw one chip's errors. ``reference`` chips define the sensor frame: their X axis is
    exact, Y lies in the X-Y plane (a tiny X-Y non-orthogonality, as the paper's
    accelerometer datasheet shows), Z leans freely."""
    bias = chip.zero_counts + rng.normal(0.0, chip.bias_spread_counts, 3)
    scale = chip.counts_per_unit * (1.0 + rng.normal(0.0, chip.scale_spread, 3))
    axes = np.eye(3)
    if reference:
        axes[1, 0] = rng.normal(0.0, chip.axis_spread_rad * 0.1)
        axes[2, :2] = rng.normal(0.0, chip.axis_spread_rad, 2)
    else:
        axes = axes + rng.normal(0.0, chip.axis_spread_rad, (3, 3)) * (1 - np.eye(3))
        if third_axis_spread_rad is not None:
            axes[2, :2] = rng.normal(0.0, third_axis_spread_rad, 2)
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return SensorErrors(chip=chip, bias_counts=bias, axes=axes, scale=scale)


class ChipSimulator:
    """Turns a physical quantity into counts, keeping the bias random walk as state."""

    def __init__(self, errors: SensorErrors, rng: np.random.Generator):
        self.errors = errors
        self._rng = rng
        self._bias_units = np.zeros(3)

    def counts(self, x: np.ndarray, dt_s: float) -> np.ndarray:
        """(n, 3) quantity in the sensor frame -> (n, 3) uint16 counts; samples dt_s apart."""
        e, chip = self.errors, self.errors.chip
        n = len(x)
        walk = self._rng.normal(0.0, chip.bias_walk_units_per_sqrt_s * np.sqrt(dt_s), (n, 3))
        drift = self._bias_units + np.cumsum(walk, axis=0)
        if n:
            self._bias_units = drift[-1]
        along = np.clip(x @ e.axes.T, -chip.range_units, chip.range_units)
        noise = self._rng.normal(0.0, chip.noise_units, (n, 3))
        raw = e.bias_counts + e.scale * (along + drift + noise)
        return np.clip(np.rint(raw), 0, RAW_MAX).astype(np.uint16)


@dataclass(frozen=True)
class WispErrors:
    """All of one WISP's sensor errors."""

    acc: SensorErrors
    gyro: SensorErrors
    mag: SensorErrors

    def as_dict(self) -> dict:
        return {"acc": self.acc.as_dict(), "gyro": self.gyro.as_dict(), "mag": self.mag.as_dict()}


def draw_wisp_errors(rng: np.random.Generator) -> WispErrors:
    """The errors of one simulated WISP (bias, scale, axes, noise) drawn for its three chips."""
    return WispErrors(
        acc=draw_errors(ACCELEROMETER, rng, reference=True),
        # the third gyroscope axis sits on a second board at a right angle: it leans more
        gyro=draw_errors(GYROSCOPE, rng, third_axis_spread_rad=0.025),
        mag=draw_errors(MAGNETOMETER, rng),
    )
