"""A device's own calibration as the start of its calibration file: a game controller's factory
calibration (read from it at start-up) becomes the accelerometer and gyroscope sections of a
calibration file that names the device, so that the paper's procedures refine it and the live
pipeline never applies it to another device."""

from __future__ import annotations

import numpy as np

from hmi.calibration import calibration_file as cf
from hmi.io.counts import HID_COUNTS


def from_device(kind: str, serial: str, calibration, sensor_id: int) -> cf.WispCalibration:
    """``calibration``: the device's :class:`hmi.io.hid_reports.Calibration` (per axis,
    physical = (raw - bias) x scale)."""
    origin = cf.provenance("the device's own calibration, read from it at start-up",
                           [f"{kind} {serial}".strip()], detail=calibration.source)
    sections = {
        "accelerometer": cf.SensorCalibration(
            np.asarray(calibration.acc_bias, float), np.diag(calibration.acc_scale), "m/s^2",
            cf.FACTORY_MODEL, float("nan"), origin),
        "gyroscope": cf.SensorCalibration(
            np.asarray(calibration.gyro_bias, float), np.diag(calibration.gyro_scale), "deg/s",
            cf.FACTORY_MODEL, float("nan"), origin),
    }
    # a controller's and a board's raw counts are signed 16-bit; a phone's values are not counts
    return cf.WispCalibration(sensor_id=sensor_id, sections=sections,
                              counts=HID_COUNTS.to_dict() if calibration.raw_counts else None,
                              device={"kind": kind, "serial": serial})
