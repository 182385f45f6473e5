"""The calibration steps that measure a sensor's noise and store the live chain's settings
that follow from it (``noise`` and ``fusion`` in the calibration file, with their source):

- ``hmi calibrate noise REC.csv``: a recording of the sensor lying still. Twenty minutes or
  more give the Allan deviation (bias instability, rate random walk); a shorter one the
  white noise only, and says so.
- ``hmi calibrate accel`` measures the white noise on its still poses as well
  (:func:`hmi.calibration.noise.pose_noise`), and stores it with the settings from
  :func:`chain_dict` when nothing better (a long still recording) is stored yet.

``hmi fuse --cal`` and ``hmi run`` read the stored settings; they never measure them.
"""

from __future__ import annotations

import numpy as np

from hmi.calibration import calibration_file as cf
from hmi.calibration.jobs import Storing, claim_sensor, start_file
from hmi.calibration.noise import (
    LONG_REST_S,
    NoiseFigures,
    allan,
    check_still,
    gyro_dps_of,
    white_noise,
)
from hmi.calibration.recording_csv import read_recording
from hmi.errors import CalibrationError
from hmi.fusion.noise_settings import from_noise


def _store(out: str, cal: cf.WispCalibration, noise: NoiseFigures) -> list[str]:
    chain = from_noise(noise)
    cf.store_noise(out, cal, noise.to_dict(), chain.to_dict())
    return [chain.describe(), f"wrote the noise and the settings it gives to {out}"]


def calibrate_noise(rec_path: str, cal_path: str, out: str, *, sensor: int | None,
                    storing: Storing) -> list[str]:
    """``hmi calibrate noise``: the noise of a still recording, stored with its settings."""
    cal = start_file(out, cal_path, [rec_path], storing)
    acc = cal.require("accelerometer", cal_path, "hmi calibrate accel")
    rec = read_recording(rec_path, sensor, cal.count_format)
    claim_sensor(cal, rec, cal_path, rec_path)
    if not (rec.has("acc") and rec.has("gyro")):
        raise CalibrationError(f"{rec_path} lacks the accelerometer or gyroscope columns")
    t_s, acc_mps2 = rec.t_s, acc.apply(rec.group("acc"))
    gyro_dps = gyro_dps_of(cal, rec.group("gyro").astype(float))
    span = float(t_s[-1] - t_s[0])
    if span >= LONG_REST_S:
        noise = allan(t_s, gyro_dps, acc_mps2, source=f"{rec_path}, {span / 60:.0f} min still")
        lines = [f"Allan deviation over {span / 60:.0f} min: white noise "
                 f"{noise.gyro_white_dps:.3f} deg/s per sample, bias instability "
                 f"{noise.gyro_bias_instability_dps * 3600:.1f} deg/h, rate random walk "
                 f"{noise.gyro_rate_walk_dps_per_sqrt_s:.4f} deg/s/sqrt(s)"]
    else:
        rows = np.ones(len(t_s), dtype=bool)
        check_still(t_s, gyro_dps, acc_mps2, rec_path)
        noise, _ = white_noise(t_s, gyro_dps, acc_mps2, source=f"{rec_path}, {span:.0f} s still",
                               rows=rows)
        if noise is None:
            raise CalibrationError(f"{rec_path} is too short: record the sensor lying still "
                                   f"for {LONG_REST_S / 60:.0f} min (the white noise alone "
                                   "needs a few seconds)")
        lines = [f"{span / 60:.1f} min still: the white noise only (bias instability needs "
                 f"{LONG_REST_S / 60:.0f} min or more; the device's default bias walk is used)"]
    return lines + _store(out, cal, noise)


def chain_dict(noise: NoiseFigures) -> dict:
    """The ``fusion`` section that ``noise`` gives."""
    return from_noise(noise).to_dict()
