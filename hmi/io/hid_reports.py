"""PlayStation controllers' input reports and factory calibration, as hidapi reads them
(report id first, no Bluetooth 0xA1 prefix). Offsets and formulas after the Linux kernel's
``drivers/hid/hid-playstation.c`` (facts of the wire format; no code taken):

- DualShock 4, USB report 0x01 (64 bytes) and Bluetooth 0x11 (78 bytes, the common part two
  bytes later, CRC-32 over 0xA1 + the first 74 bytes in its last four): 16-bit sensor
  timestamp in 16/3 us steps (it wraps every 0.35 s), gyroscope pitch/yaw/roll and
  accelerometer x/y/z as signed 16-bit, battery level 0-10 in the low nibble of the status.
- DualSense, USB report 0x01 (64 bytes) and Bluetooth 0x31 (78 bytes, one byte later, the
  same CRC): gyroscope and accelerometer as above, a 32-bit timestamp in 1/3 us steps.
- Nintendo Joy-Con L/R and Pro Controller, report 0x30 (dekuNukem's
  Nintendo_Switch_Reverse_Engineering, ``imu_sensor_notes.md`` and ``spi_flash_notes.md``):
  three IMU frames 5 ms apart at bytes 13, 25 and 37 (accelerometer x/y/z then gyroscope,
  signed 16-bit), the battery in the high nibble of byte 2; calibration from the SPI flash:
  the user's at 0x8026 when its magic 0xB2 0xA1 is there (data at 0x8028), else the factory's at
  0x6020 — accelerometer origin and coefficient, gyroscope offset and coefficient per axis:
  g = raw x 4 / (16384 - origin); deg/s = (raw - offset) x 936 / (13371 - offset); without
  it the nominal 0.000244 g and 0.070 deg/s per count. The 8-bit timer of byte 1 is not a
  clock to trust, so these reports take the host's time.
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
SWITCH_KINDS = ("joycon-l", "joycon-r", "procontroller-usb", "procontroller-bt")
SWITCH_REPORT, SWITCH_FRAMES_AT, SWITCH_FRAME_S = 0x30, (13, 25, 37), 0.005
SWITCH_LEVELS = (0, 1, 3, 6, 10)
"""The Switch's five battery states (empty, critical, low, medium, full) on the 0-10 scale of the
PlayStation controllers: critical is 15 %, low 35 %, medium 65 % (our mapping; the controller
reports no finer level)."""
SPI_FACTORY_IMU, SPI_USER_IMU, SPI_USER_MAGIC = 0x6020, 0x8026, b"\xb2\xa1"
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
    on_power: bool = False
    """On a cable or charging: no low-battery warning then."""

    @property
    def battery_percent(self) -> float:
        """The charge in percent (the kernel drivers' level x 10 + 5, at most 100), NaN while
        on power (docs/sensors.md: the low-battery safety)."""
        return float("nan") if self.on_power else float(min(self.battery_level * 10 + 5, 100))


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
    status = report[layout.status]
    if layout.timestamp_bytes == 2:  # DualShock 4: bit 4 the cable
        on_power = bool(status & 0x10)
    else:  # DualSense: the high nibble 0 while discharging, else charging or full
        on_power = bool(status >> 4)
    return Reading(stamp, values[:3], values[3:], status & 0x0F, on_power)


@dataclass(frozen=True)
class Calibration:
    """Per axis: physical = (raw - bias) x scale; gyroscope deg/s, accelerometer m/s^2."""

    gyro_bias: np.ndarray
    gyro_scale: np.ndarray
    acc_bias: np.ndarray
    acc_scale: np.ndarray
    source: str
    raw_counts: bool = True
    """The device sends raw counts of a 16-bit signed converter (a controller, a board in
    counts); False: values it calibrated itself, travelling at a fixed resolution (a phone, a
    board in SI units), with no converter's limits to clip at."""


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


def parse_switch(report: bytes) -> list[Reading] | None:
    """A Switch controller's report 0x30: its three IMU frames, oldest first; None for another
    report id (0x3F before the IMU is switched on, subcommand replies 0x21)."""
    if not report or report[0] != SWITCH_REPORT:
        return None
    if len(report) < 49:
        raise ValueError(f"a Switch report 0x30 has 49 bytes or more, not {len(report)}")
    nibble = report[2] >> 4
    battery, charging = nibble >> 1, bool(nibble & 1)  # 0 empty, 1 critical .. 4 full
    frames = []
    for at in SWITCH_FRAMES_AT:
        v = struct.unpack_from("<6h", report, at)
        frames.append(Reading(0, v[3:], v[:3], SWITCH_LEVELS[min(battery, 4)], charging))
    return frames


def switch_calibration(spi: dict[int, bytes]) -> Calibration:
    """From the SPI reads in a capture: the user's calibration when stored, else the
    factory's, else the nominal scale."""
    user = spi.get(SPI_USER_IMU, b"")
    if len(user) >= 26 and user[:2] == SPI_USER_MAGIC:
        data, which = user[2:26], "user"
    elif len(spi.get(SPI_FACTORY_IMU, b"")) >= 24:
        data, which = spi[SPI_FACTORY_IMU][:24], "factory"
    else:
        return Calibration(np.zeros(3), np.full(3, 4588.0 / 65535), np.zeros(3),
                           np.full(3, 16.0 / 65535 * GRAVITY_MPS2),
                           "nominal scale (no SPI calibration read in the capture)")
    v = np.array(struct.unpack("<12h", data), dtype=float)
    acc_origin, _, gyro_offset, _ = v[0:3], v[3:6], v[6:9], v[9:12]
    if (16384 - acc_origin == 0).any() or (13371 - gyro_offset == 0).any():
        raise SourceError(f"the {which} IMU calibration in the SPI read is invalid: read it again")
    acc_scale = 4.0 / (16384 - acc_origin) * GRAVITY_MPS2
    gyro_scale = 936.0 / (13371 - gyro_offset)
    return Calibration(gyro_offset, gyro_scale, np.zeros(3), acc_scale,
                       f"{which} calibration (SPI 0x{SPI_USER_IMU + 2 if which == 'user' else SPI_FACTORY_IMU:04x})")
