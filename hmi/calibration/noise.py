"""A sensor's measured noise: white noise from any rest, bias instability from a long one.

The rest recordings calibration already makes (the accelerometer's static poses, the rest
before each pendulum run, the still phase a recording starts with) give the white noise of
gyroscope and accelerometer: the standard deviation of each axis about its mean. Bias
instability needs a long still recording (``LONG_REST_S`` or more, ``hmi calibrate noise``):
the floor of the gyroscope's Allan deviation (``allantools``, overlapping), divided by
0.664 (IEEE Std 952). The fusion settings that follow from these are
:func:`hmi.fusion.noise_settings.settings_from_noise`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from hmi.calibration.static_detector import StaticDetectorSettings, still_mask
from hmi.errors import CalibrationError
from hmi.io import parts

LONG_REST_S = 20 * 60.0
"""Bias instability is measured from a still recording at least this long."""
MIN_REST_S = 2.0


@dataclass(frozen=True)
class NoiseFigures:
    """One sensor's noise, per axis averaged, at the rate it was measured."""

    rate_hz: float
    rest_s: float
    gyro_white_dps: float
    """White noise: one standard deviation per sample at ``rate_hz``, deg/s."""
    acc_white_mps2: float
    source: str
    """How it was measured (which rest, which file)."""
    gyro_arw_dps_per_sqrt_hz: float | None = None
    """Angle random walk: the Allan deviation at 1 s (long rests only)."""
    gyro_bias_instability_dps: float | None = None
    """The Allan deviation's floor / 0.664 (long rests only)."""
    gyro_rate_walk_dps_per_sqrt_s: float | None = None
    """Rate random walk K: where the Allan deviation rises again, ADEV(tau) = K sqrt(tau / 3)
    (long rests only; the largest averaging times measured, an upper bound when it has not
    risen yet)."""

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict, where: str) -> "NoiseFigures":
        try:
            return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})
        except TypeError as exc:
            raise CalibrationError(f"{where}: the noise section is incomplete ({exc}): "
                                   "measure it again with `hmi calibrate noise`") from None


def rest_rows(t_s: np.ndarray, gyro_dps: np.ndarray, acc_mps2: np.ndarray) -> np.ndarray:
    """(n,) bool: the still rows (both sensors), by the adaptive static detector."""
    settings = StaticDetectorSettings(window_s=1.0, floor_percentile=5.0, min_floor_counts=1e-4)
    return still_mask(t_s, [gyro_dps, acc_mps2], settings)


def white_noise(t_s: np.ndarray, gyro_dps: np.ndarray, acc_mps2: np.ndarray, *,
                source: str, rows: np.ndarray | None = None
                ) -> tuple[NoiseFigures | None, np.ndarray]:
    """White noise over the given still rows (default: the rest the recording starts with),
    and those rows; None when there is no rest of ``MIN_REST_S``."""
    t_s = np.asarray(t_s, dtype=float)
    rate = 1.0 / float(np.median(np.diff(t_s)))
    if rows is None:
        still = rest_rows(t_s, gyro_dps, acc_mps2)
        moving = np.flatnonzero(~still)
        end = int(moving[0]) if len(moving) else len(t_s)
        rows = np.zeros(len(t_s), dtype=bool)
        rows[:max(0, end - int(0.5 * rate))] = True
    if rows.sum() * (1.0 / rate) < MIN_REST_S:
        return None, rows
    pairs = rows[:-1] & rows[1:]  # successive still samples
    # white noise from successive differences: a slow bias wander inside the rest is not in it
    return NoiseFigures(rate_hz=rate, rest_s=float(rows.sum() / rate),
                        gyro_white_dps=_white_sd(gyro_dps, pairs),
                        acc_white_mps2=_white_sd(acc_mps2, pairs), source=source), rows


def _white_sd(x: np.ndarray, pairs: np.ndarray) -> float:
    """Per-axis white noise (averaged over axes): sd of successive differences / sqrt 2."""
    d = np.diff(np.asarray(x, dtype=float), axis=0)[pairs]
    return float(np.mean(np.std(d, axis=0)) / np.sqrt(2.0))


def check_still(t_s, gyro_dps, acc_mps2, source: str) -> None:
    """A recording meant to lie still must: one that moves is refused, saying so."""
    still = rest_rows(t_s, gyro_dps, acc_mps2)
    # the detector's floor is the recording's own: a moving one has moments of rest only
    moving = float(np.mean(np.abs(gyro_dps - np.median(gyro_dps, axis=0)) > 10.0))
    if still.mean() < 0.95 or moving > 0.01:
        share = max(1 - still.mean(), moving)
        raise CalibrationError(
            f"{source}: the sensor moved in {100 * share:.0f} % of the recording: put it "
            "down on something that does not shake, and record again")


def allan(t_s: np.ndarray, gyro_dps: np.ndarray, acc_mps2: np.ndarray, *, source: str
          ) -> NoiseFigures:
    """White noise, angle random walk, bias instability and rate random walk of a long still
    recording."""
    import allantools

    t_s = np.asarray(t_s, dtype=float)
    span = float(t_s[-1] - t_s[0])
    if span < LONG_REST_S:
        raise CalibrationError(
            f"{source} is {span / 60:.1f} min long: bias instability needs {LONG_REST_S / 60:.0f} "
            "min or more of the sensor lying still; record longer (the white noise alone comes "
            "from any rest)")
    check_still(t_s, gyro_dps, acc_mps2, source)
    base, _ = white_noise(t_s, gyro_dps, acc_mps2, source=source, rows=np.ones(len(t_s), bool))
    rate = base.rate_hz
    floors, arws, walks = [], [], []
    for axis in range(3):
        taus, adev = allantools.oadev(gyro_dps[:, axis], rate=rate, data_type="freq",
                                      taus="octave")[:2]
        floors.append(float(np.min(adev)))
        arws.append(float(np.interp(1.0, taus, adev)))
        long = taus >= taus[-1] / 4  # the last octaves
        walks.append(float(np.max(adev[long] * np.sqrt(3.0 / taus[long]))))
    return NoiseFigures(rate_hz=rate, rest_s=span, gyro_white_dps=base.gyro_white_dps,
                        acc_white_mps2=base.acc_white_mps2, source=source,
                        gyro_arw_dps_per_sqrt_hz=float(np.mean(arws)),
                        gyro_bias_instability_dps=float(np.mean(floors)) / 0.664,
                        gyro_rate_walk_dps_per_sqrt_s=float(np.mean(walks)))


def gyro_dps_of(cal, counts: np.ndarray) -> np.ndarray:
    """Gyroscope counts about their mean in deg/s: the calibration's matrix, else the
    nominal sensitivity."""
    gyro = cal.get("gyroscope")
    if gyro is not None:
        return gyro.apply(counts, counts.mean(axis=0))
    return (counts - counts.mean(axis=0)) / parts.GYRO_COUNTS_PER_DPS  # nominal sensitivity


def pose_noise(cal, rec, intervals: list[tuple[int, int]], source: str) -> NoiseFigures | None:
    """The white noise within the still poses (``intervals``, as ``find_poses`` gives them) of
    an accelerometer recording; None without a gyroscope. Successive differences inside each
    pose only, so a bias that steps between poses does not count."""
    if not (rec.has("gyro") and cal.get("accelerometer")):
        return None
    if cal.get("gyroscope") is None and (rec.counts.bits, rec.counts.signed) != (12, False):
        return None  # no sensitivity to read deg/s with: the WISP's datasheet is not this sensor's
    rows = np.zeros(len(rec.t_s), dtype=bool)
    for a, b in intervals:
        rows[a:b] = True
    noise, _ = white_noise(rec.t_s, gyro_dps_of(cal, rec.group("gyro").astype(float)),
                           cal.get("accelerometer").apply(rec.group("acc")), rows=rows,
                           source=f"the {len(intervals)} still poses of {source}")
    return noise
