"""Each procedure's quality limit: a fit whose own residual is past it is not stored.

The limits come from the paper's Table 1 (the errors its calibrated WISPs 3-6 reach) with
headroom for the WISP's noise floor, so a sound recording of a sound sensor passes and a
recording that cannot describe the sensor (the wrong encoder file, a sensor that moved in a
pose, iron beside the rotation) is refused. ``--accept-poor-fit`` stores it anyway.
"""

from __future__ import annotations

from dataclasses import dataclass

from hmi.errors import CalibrationError


@dataclass(frozen=True)
class QualityLimit:
    """The largest ``residual_rms`` a section's fit may have, and what usually breaks it."""

    residual_limit: float
    unit: str
    basis: str
    usual_causes: str


LIMITS = {
    "accelerometer": QualityLimit(
        0.05, "m/s^2",
        "Table 1: mean error 0.010-0.016 m/s^2 with sd 0.011-0.016; 0.05 is above the worst "
        "WISP's mean + 2 sd",
        "a pose that was not held still, the sensor knocked during the recording, clipped "
        "samples, or --gravity far from the local value"),
    "gyroscope": QualityLimit(
        5.0, "deg/s",
        "Table 1: mean error 1.43-2.82 deg/s with sd 0.52-0.80; 5 deg/s is above the worst "
        "WISP's mean + 2.5 sd",
        "an encoder file from another run, a WISP that slipped on the pendulum, or a run "
        "without its 3 s of rest at the start"),
    "magnetometer": QualityLimit(
        0.05, "of |m|",
        "Table 1: mean error 0.010-0.035 with sd 0.003-0.007; 0.05 is above the worst "
        "WISP's mean + 2 sd",
        "iron or a magnet near the rotation (a desk frame, a chair, a phone, a speaker), or a "
        "rotation that covered too few directions"),
}


WISP_NOISE = {"accelerometer": ("acc_white_mps2", 0.016), "gyroscope": ("gyro_white_dps", 0.2)}
"""The WISP's white noise per sample (docs/simulator.md, measured against real sensors), which
the limits' headroom was made for: a noisier sensor's limit grows in proportion."""
NOISE_HEADROOM = 1.5
"""Up to this multiple of a WISP's noise (the spread between sensors of one kind and between
measurements: a simulated WISP's poses measure 0.23 deg/s), the limits stay as they are."""


def noise_factor(section: str, noise: dict | None) -> float:
    """How much noisier than a WISP this sensor measured (at least 1): its limits scale by it."""
    if not noise or section not in WISP_NOISE:
        return 1.0
    key, wisp = WISP_NOISE[section]
    value = noise.get(key)
    return max(1.0, float(value) / (NOISE_HEADROOM * wisp)) if value else 1.0


def check_quality(section: str, residual_rms: float, *, accept_poor_fit: bool,
                  noise: dict | None = None) -> None:
    """Raise a :class:`CalibrationError` that says what usually causes it when the fit is past
    its section's limit (unless ``accept_poor_fit``); ``noise``: the sensor's measured noise
    (the calibration file's), which scales the limit for a sensor noisier than a WISP."""
    limit = LIMITS[section]
    factor = noise_factor(section, noise)
    allowed = limit.residual_limit * factor
    scaled = f" (x{factor:.2g} for this sensor's noise)" if factor > 1 else ""
    if residual_rms > allowed and not accept_poor_fit:
        raise CalibrationError(
            f"the {section} fit's residual {residual_rms:.4g} {limit.unit} is past its limit "
            f"{allowed:.3g} {limit.unit}{scaled}, so nothing was stored; usually {limit.usual_causes}: "
            "check the inputs and record again, or add --accept-poor-fit to store it anyway")
