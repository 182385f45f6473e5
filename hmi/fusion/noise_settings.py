"""The settings of the live chain that follow from a sensor's measured noise (docs/fusion.md,
"Settings"): the calibration stage's bias tracker and the orientation filter.

In the live chain the calibration stage's :class:`RestBiasTracker` is the bias estimate at
rest; the filter's own rest estimate is off, and its motion estimate keeps only the part the
accelerometer observes (the horizontal one) and forgets the vertical part at once (VQF's
default keeps it: on the simulated head without a magnetometer that walked the heading by up
to 19 deg in 10 minutes with tremor and slow turns). From the noise:

- the tracker is a scalar Kalman filter of a bias that walks at K (deg/s/sqrt(s)) seen
  through the white noise: its gains follow from both (in a long rest the time constant is
  N / K for a noise density N);
- its stillness thresholds are ``STILL_SIGMAS`` x the noise, never below the defaults set for a
  person holding still (a head is never as still as a sensor on a table);
- K is the Allan deviation's rate random walk when a long still recording was measured, else
  the device kind's;
- the filter's rest thresholds likewise (they mark rest in the output).

The filter's time constants are VQF's own, which held on the shared real trials (leave one
out) where settings chosen on the simulator or on five of the six trials did not.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from hmi.calibration.bias_tracker import BiasTrackerSettings, tracker_settings
from hmi.calibration.noise import NoiseFigures
from hmi.fusion.orientation import FusionSettings
from hmi.io import parts

STILL_SIGMAS = 4.0
LIVE_FUSION = FusionSettings(rest_bias_estimation=False, bias_vertical_forgetting=1.0)
"""The filter of the live chain: the calibration stage's tracker is the bias estimate at
rest; in motion the filter estimates only what the accelerometer shows (the horizontal part)
and forgets the vertical part at once, which motion cannot observe."""


@dataclass(frozen=True)
class ChainSettings:
    """The live chain's settings for one sensor, and where they came from."""

    fusion: FusionSettings
    tracker: BiasTrackerSettings
    source: str

    def describe(self) -> str:
        f, t = self.fusion, self.tracker
        return (f"settings from {self.source}: filter tau_acc {f.tau_acc_s:g} s, tau_mag "
                f"{f.tau_mag_s:g} s, rest below {f.rest_gyro_dps:.3g} deg/s; bias tracker "
                f"noise {t.noise_dps:.3g} deg/s, still below {t.still_dps:.3g} deg/s and "
                f"{t.still_acc_mps2:.3g} m/s^2, bias walk {t.bias_walk_dps_per_sqrt_s:.3g} "
                "deg/s/sqrt(s)")

    def to_dict(self) -> dict:
        """What a calibration file stores under ``fusion``."""
        f, t = self.fusion, self.tracker
        return {"tau_acc_s": f.tau_acc_s, "tau_mag_s": f.tau_mag_s,
                "rest_gyro_dps": f.rest_gyro_dps, "rest_acc_mps2": f.rest_acc_mps2,
                "tracker_noise_dps": t.noise_dps, "tracker_still_dps": t.still_dps,
                "tracker_still_acc_mps2": t.still_acc_mps2,
                "tracker_bias_walk_dps_per_sqrt_s": t.bias_walk_dps_per_sqrt_s,
                "source": self.source}

    @classmethod
    def from_dict(cls, d: dict, fusion: FusionSettings = LIVE_FUSION) -> "ChainSettings":
        f = {k: float(d[k]) for k in ("tau_acc_s", "tau_mag_s", "rest_gyro_dps", "rest_acc_mps2")
             if k in d}
        return cls(dataclasses.replace(fusion, **f), tracker_settings(d),
                   f"the calibration file ({d.get('source', 'no source given')})")


def defaults(fusion: FusionSettings = LIVE_FUSION, why: str = "the defaults") -> ChainSettings:
    """The default settings, ``why`` saying why no measured ones were used."""
    return ChainSettings(fusion, BiasTrackerSettings(), why)


PHONE_GYRO_RANGE_DPS = 2000.0
"""A phone's gyroscope range when nothing says (Android's sensors are mostly +-2000 deg/s)."""


def gyro_range_dps(calibration) -> float:
    """How fast the sensor's gyroscope turns before it clips: a WISP's IDG-300 +-500 deg/s; a
    sensor whose counts the calibration file describes (a controller's, a board's, ``--bits``),
    the headroom of those counts from its bias at its scale; a phone, +-2000 deg/s."""
    gyro = calibration.get("gyroscope") if calibration is not None else None
    if gyro is None or (calibration.counts is None and calibration.device is None):
        return parts.GYRO_RANGE_DPS
    if calibration.counts is None:
        return PHONE_GYRO_RANGE_DPS
    fmt = calibration.count_format
    headroom = min(min(fmt.max - b, b - fmt.min) for b in gyro.bias_counts)
    return float(headroom / gyro.counts_per_unit)


def for_sensor(calibration, fusion: FusionSettings = LIVE_FUSION) -> ChainSettings:
    """The live chain's settings for one sensor: its calibration file's, else the defaults;
    the gyroscope's saturation at 97 % of its range (:func:`gyro_range_dps`)."""
    fusion = dataclasses.replace(fusion, saturation_dps=0.97 * gyro_range_dps(calibration))
    if calibration is not None and calibration.fusion:
        return ChainSettings.from_dict(calibration.fusion, fusion)
    return defaults(fusion, "the defaults (no noise measured for this sensor: hmi calibrate noise)")


def from_noise(noise: NoiseFigures, fusion: FusionSettings = LIVE_FUSION) -> ChainSettings:
    """The chain's settings for a sensor with this noise; without a measured bias walk, the
    tracker's default (the simulated WISP gyroscope's, docs/simulator.md)."""
    base_t = BiasTrackerSettings()
    if noise.gyro_rate_walk_dps_per_sqrt_s is not None:
        walk, walk_from = noise.gyro_rate_walk_dps_per_sqrt_s, "its Allan deviation"
    else:
        walk, walk_from = base_t.bias_walk_dps_per_sqrt_s, "the default, a WISP gyroscope's"
    tracker = dataclasses.replace(
        base_t, noise_dps=noise.gyro_white_dps, bias_walk_dps_per_sqrt_s=walk,
        still_dps=max(base_t.still_dps, STILL_SIGMAS * noise.gyro_white_dps),
        still_acc_mps2=max(base_t.still_acc_mps2, STILL_SIGMAS * noise.acc_white_mps2))
    three = STILL_SIGMAS * math.sqrt(3)
    fusion = dataclasses.replace(
        fusion, rest_gyro_dps=max(fusion.rest_gyro_dps, three * noise.gyro_white_dps),
        rest_acc_mps2=max(fusion.rest_acc_mps2, three * noise.acc_white_mps2))
    source = (f"measured noise ({noise.source}: gyroscope {noise.gyro_white_dps:.3f} deg/s, "
              f"accelerometer {noise.acc_white_mps2:.4f} m/s^2 per sample at "
              f"{noise.rate_hz:.0f} Hz; bias walk from {walk_from})")
    return ChainSettings(fusion, tracker, source)
