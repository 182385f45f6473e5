"""PlayStation controllers' input reports and factory calibration, as hidapi reads them
(report id first, no Bluetooth 0xA1 prefix). Offsets and formulas after the Linux kernel's
``drivers/hid/hid-playstation.c`` (facts of the wire format; no code taken):

- DualShock 4, USB report 0x01 (64 bytes) and Bluetooth 0x11 (78 bytes, the common part two
  bytes later, CRC-32 over 0xA1 + the first 74 bytes in its last four): 16-bit sensor
  timestamp in 16/3 us steps (it wraps every 0.35 s), gyroscope pitch/yaw/roll and
  accelerometer x/y/z as signed 16-bit, battery level 0-10 in the low nibble of the status.
- DualSense, USB report 0x01 (64 bytes) and Bluetooth 0x31 (78 bytes, one byte later, the
  same CRC): gyroscope and accelerometer as above, a 32-bit timestamp in 1/3 us steps.
- Factory calibration: DualShock 4 feature 0x02 over USB, 0x05 over Bluetooth (the gyroscope's
  plus/minus pairs in another order), DualSense feature 0x05. deg/s = (raw - bias) x
  (speed_plus + speed_minus) / (plus - minus); g = (raw - bias) x 2 / (plus - minus) with
  bias = plus - (plus - minus) / 2. A zero range (clones, an all-zero reply) falls back, as
  the driver does, to the nominal scale: 2048 deg/s and 4 g over the 16-bit range.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

import numpy as np

from hmi.errors import SourceError

GRAVITY_MPS2 = 9.80665


@dataclass(frozen=True)
class Layout:
    """Where one kind's input report keeps its motion data, clock and battery."""

    report_id: int
    size: int
    common: int
    """Offset of the gyroscope (the accelerometer follows it)."""
    timestamp: int
    timestamp_bytes: int
    timestamp_s: float
    """Seconds per timestamp step."""
    status: int
    bluetooth: bool


LAYOUTS = {
    "dualshock4-usb": Layout(0x01, 64, 13, 10, 2, 16 / 3 * 1e-6, 30, False),
    "dualshock4-bt": Layout(0x11, 78, 15, 12, 2, 16 / 3 * 1e-6, 32, True),
    "dualsense-usb": Layout(0x01, 64, 16, 28, 4, 1 / 3 * 1e-6, 53, False),
    "dualsense-bt": Layout(0x31, 78, 17, 29, 4, 1 / 3 * 1e-6, 54, True),
}
CALIBRATION_FEATURE = {"dualshock4-usb": 0x02, "dualshock4-bt": 0x05, "dualsense-usb": 0x05,
                       "dualsense-bt": 0x05}


def bluetooth_crc_ok(report: bytes) -> bool:
    """The Bluetooth input report's CRC-32 (seeded with the 0xA1 input header)."""
    crc = zlib.crc32(report[:-4], zlib.crc32(b"\xa1"))
    return crc == struct.unpack_from("<I", report, len(report) - 4)[0]


@dataclass(frozen=True)
class Reading:
    """One input report's motion data."""

    timestamp: int
    gyro: tuple[int, int, int]
    accel: tuple[int, int, int]
    battery_level: int
    """0-10 (tenths of full); the DualShock 4 reports 11 while charging and full."""


def parse(kind: str, report: bytes) -> Reading | None:
    """One input report; None for another report id (e.g. the DualShock 4's reduced Bluetooth
    report before the switch to full reports). A Bluetooth report failing its CRC raises."""
    layout = LAYOUTS[kind]
    if not report or report[0] != layout.report_id:
        return None
    if len(report) < layout.size:
        raise ValueError(f"a {kind} report 0x{layout.report_id:02x} is {layout.size} bytes, not {len(report)}")
    if layout.bluetooth and not bluetooth_crc_ok(report[:layout.size]):
        raise ValueError("CRC-32 mismatch")
    values = struct.unpack_from("<6h", report, layout.common)
    fmt = "<H" if layout.timestamp_bytes == 2 else "<I"
    stamp = struct.unpack_from(fmt, report, layout.timestamp)[0]
    return Reading(stamp, values[:3], values[3:], report[layout.status] & 0x0F)


@dataclass(frozen=True)
class Calibration:
    """Per axis: physical = (raw - bias) x scale; gyroscope deg/s, accelerometer m/s^2."""

    gyro_bias: np.ndarray
    gyro_scale: np.ndarray
    acc_bias: np.ndarray
    acc_scale: np.ndarray
    source: str


def nominal(why: str) -> Calibration:
    """The driver's fallback: the full 16-bit range is 2048 deg/s and 4 g."""
    return Calibration(np.zeros(3), np.full(3, 2048.0 / 32767), np.zeros(3),
                       np.full(3, 4.0 * GRAVITY_MPS2 / 32767), f"nominal scale ({why})")


def calibration(kind: str, feature: bytes | None) -> Calibration:
    """The factory calibration from the feature report's reply, with the driver's fallbacks."""
    want = CALIBRATION_FEATURE[kind]
    if not feature:
        return nominal(f"no feature report 0x{want:02x} in the capture")
    if feature[0] != want or len(feature) < 35:
        raise SourceError(f"the calibration reply starts 0x{feature[0]:02x} and is {len(feature)} "
                          f"bytes: a {kind} answers feature 0x{want:02x} with 37 or more; "
                          "capture it again")
    v = struct.unpack_from("<17h", feature, 1)
    bias = np.array(v[0:3], dtype=float)
    if kind == "dualshock4-bt":  # pitch+, yaw+, roll+, pitch-, yaw-, roll-
        plus, minus = np.array(v[3:6], float), np.array(v[6:9], float)
    else:  # pitch+, pitch-, yaw+, yaw-, roll+, roll-
        plus, minus = np.array(v[3:9:2], float), np.array(v[4:9:2], float)
    speed_2x = float(v[9] + v[10])
    acc = np.array(v[11:17], dtype=float).reshape(3, 2)  # (x+, x-), (y+, y-), (z+, z-)
    gyro_range = plus - minus
    acc_range = acc[:, 0] - acc[:, 1]
    fallback = nominal("the calibration reply is all zeros or invalid")
    if not (gyro_range != 0).all() or speed_2x == 0:
        gyro_bias, gyro_scale = fallback.gyro_bias, fallback.gyro_scale
        gyro_from = "nominal gyroscope"
    else:
        gyro_bias, gyro_scale = bias, speed_2x / gyro_range
        gyro_from = "factory gyroscope"
    if not (acc_range != 0).all():
        acc_bias, acc_scale = fallback.acc_bias, fallback.acc_scale
        acc_from = "nominal accelerometer"
    else:
        acc_bias, acc_scale = acc[:, 0] - acc_range / 2, 2.0 * GRAVITY_MPS2 / acc_range
        acc_from = "factory accelerometer"
    return Calibration(gyro_bias, gyro_scale, acc_bias, acc_scale,
                       f"{gyro_from} and {acc_from} calibration (feature 0x{want:02x})")
