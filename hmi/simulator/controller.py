"""A simulated PlayStation controller speaking its own wire format: a text HID capture
(docs/sensors.md) of its input reports and its calibration feature reply, from a simulated
person's head motion, with the truth beside it — so that the decoders run end to end without
a controller. The report layout is written out here from the documented offsets, separately
from the decoder in ``hmi/io/hid_reports.py``."""

from __future__ import annotations

import struct
import zlib

import numpy as np

from hmi.simulator.motion import activity_session

RATE_HZ = 250.0
"""The controllers' report rate over USB (Bluetooth full reports come as fast or faster)."""
_G = 9.80665
# (report id, size, timestamp offset, timestamp bytes, steps per second, gyro offset, status)
_LAYOUT = {
    "dualshock4-usb": (0x01, 64, 10, 2, 3e6 / 16, 13, 30),
    "dualshock4-bt": (0x11, 78, 12, 2, 3e6 / 16, 15, 32),
    "dualsense-usb": (0x01, 64, 28, 4, 3e6, 16, 53),
    "dualsense-bt": (0x31, 78, 29, 4, 3e6, 17, 54),
}
SWITCH = ("joycon-l", "joycon-r", "procontroller-usb", "procontroller-bt")
SWITCH_REPORT_S = 0.015
"""A Switch controller sends report 0x30 every 15 ms with three IMU frames 5 ms apart."""
KINDS = tuple(_LAYOUT) + SWITCH


def _factory(rng: np.random.Generator):
    """A plausible factory calibration: the gyroscope's bias and its +-range per axis at the
    calibration speed, the accelerometer's +-1 g readings."""
    bias = rng.integers(-12, 12, 3)
    gyro_range = rng.integers(17400, 17800, 3)
    plus = (gyro_range // 2 + rng.integers(-50, 50, 3)).astype(int)
    minus = plus - gyro_range
    acc_bias = rng.integers(-60, 60, 3)
    acc_half = rng.integers(8100, 8290, 3)
    return bias, plus, minus, 540, acc_bias + acc_half, acc_bias - acc_half


def _feature(kind: str, cal) -> bytes:
    bias, plus, minus, speed, acc_plus, acc_minus = cal
    if kind == "dualshock4-bt":
        gyro = [*plus, *minus]
    else:
        gyro = [plus[0], minus[0], plus[1], minus[1], plus[2], minus[2]]
    acc = [v for pair in zip(acc_plus, acc_minus) for v in pair]
    report_id = 0x02 if kind == "dualshock4-usb" else 0x05
    body = struct.pack("<B17h", report_id, *bias, *gyro, speed, speed, *acc)
    return body + bytes((41 if report_id == 0x05 else 37) - len(body))


def switch_spi_calibration(rng: np.random.Generator):
    """A plausible factory IMU calibration as stored at SPI 0x6020 (accelerometer origin and
    coefficient, gyroscope offset and coefficient per axis, after dekuNukem's notes), with the
    scales it means (m/s^2 and deg/s per count) and the offset."""
    acc_origin = rng.integers(-80, 80, 3)
    gyro_offset = rng.integers(-20, 20, 3)
    spi = struct.pack("<12h", *acc_origin, 16384, 16384, 16384, *gyro_offset, 13371, 13371, 13371)
    return spi, 4.0 / (16384 - acc_origin) * _G, 936.0 / (13371 - gyro_offset), gyro_offset


def switch_report(timer: int, acc3, gyro3, battery_nibble: int = 0x8) -> bytes:
    """Report 0x30: the timer, the battery and connection byte, three frames at 13, 25, 37."""
    r = bytearray(49)
    r[0], r[1], r[2] = 0x30, timer & 0xFF, (battery_nibble << 4) | 0x0E
    for j, at in enumerate((13, 25, 37)):
        struct.pack_into("<6h", r, at, *acc3[j], *gyro3[j])
    return bytes(r)


def playstation_report(kind: str, stamp: int, gyro, acc, status: int) -> bytes:
    """A full input report of a DualShock 4 or DualSense (with its CRC-32 over Bluetooth)."""
    rid, size, ts_at, ts_bytes, _, gyro_at, status_at = _LAYOUT[kind]
    r = bytearray(size)
    r[0] = rid
    struct.pack_into("<H" if ts_bytes == 2 else "<I", r, ts_at, stamp % (1 << (8 * ts_bytes)))
    struct.pack_into("<6h", r, gyro_at, *gyro, *acc)
    r[status_at] = status
    if size == 78:
        struct.pack_into("<I", r, 74, zlib.crc32(bytes(r[:74]), zlib.crc32(b"\xa1")))
    return bytes(r)


def playstation_model(kind: str, rng: np.random.Generator):
    """(feature reply, deg/s per count, gyro bias, m/s^2 per count, accelerometer bias)."""
    cal = _factory(rng)
    bias, plus, minus, speed, acc_plus, acc_minus = cal
    return (_feature(kind, cal), 2 * speed / (plus - minus), bias,
            2 * _G / (acc_plus - acc_minus), (acc_plus + acc_minus) / 2)


def _switch_capture(kind: str, seconds: float, seed: int):
    """A Switch controller: report 0x30 every 15 ms, three frames each; the factory IMU
    calibration as the SPI read at 0x6020."""
    rng = np.random.default_rng([seed, 0x5C])
    spi, acc_scale, gyro_scale, gyro_offset = switch_spi_calibration(rng)
    t = np.arange(int(seconds / 0.005)) * 0.005
    truth = activity_session(rng, seconds + 1.0).truth(t)
    gyro = np.rint(truth.gyro_dps / gyro_scale + gyro_offset + rng.normal(0, 1.5, (len(t), 3)))
    acc = np.rint(truth.acc_mps2 / acc_scale + rng.normal(0, 8, (len(t), 3)))
    gyro, acc = np.clip(gyro, -32768, 32767).astype(int), np.clip(acc, -32768, 32767).astype(int)
    lines = [f"# device={kind}", f"# spi=6020:{spi.hex()}"]
    n = len(t) // 3 * 3
    for k in range(0, n, 3):
        r = switch_report(k // 3 * 3, acc[k:k + 3], gyro[k:k + 3])
        lines.append(f"{1000.0 + t[k + 2]:.6f},{r.hex()}")  # it leaves with its newest frame
    return lines, (t[:n], truth.gyro_dps[:n], truth.acc_mps2[:n])


def simulated_capture(kind: str, seconds: float, seed: int, corrupt: float = 0.0):
    """(text lines of the capture, truth (t_s, gyro_dps, acc_mps2)); ``corrupt``: the fraction
    of Bluetooth reports with a byte flipped after their CRC was made (PlayStation)."""
    if kind in SWITCH:
        return _switch_capture(kind, seconds, seed)
    if kind not in _LAYOUT:
        raise ValueError(f"the simulator speaks {', '.join(KINDS)}")
    _, size, _, ts_bytes, steps, _, _ = _LAYOUT[kind]
    rng = np.random.default_rng([seed, 0xD5])
    feature, gyro_scale, bias, acc_scale, acc_bias = playstation_model(kind, rng)
    t = np.arange(int(seconds * RATE_HZ)) / RATE_HZ
    truth = activity_session(rng, seconds + 1.0).truth(t)
    gyro = np.rint(truth.gyro_dps / gyro_scale + bias + rng.normal(0, 1.5, (len(t), 3)))
    acc = np.rint(truth.acc_mps2 / acc_scale + acc_bias + rng.normal(0, 6, (len(t), 3)))
    gyro, acc = np.clip(gyro, -32768, 32767).astype(int), np.clip(acc, -32768, 32767).astype(int)
    lines = [f"# device={kind}", f"# feature={feature.hex()}"]
    host = 1000.0 + t + rng.normal(0, 0.0005, len(t))  # the host's clock: jittered arrivals
    stamp0 = int(rng.integers(0, 1 << (8 * ts_bytes)))
    for i in range(len(t)):
        r = bytearray(playstation_report(kind, stamp0 + int(round(t[i] * steps)), gyro[i], acc[i], 8))
        if size == 78 and corrupt and rng.random() < corrupt:
            r[int(rng.integers(1, 74))] ^= 0x5A
        lines.append(f"{host[i]:.6f},{bytes(r).hex()}")
    return lines, (t, truth.gyro_dps, truth.acc_mps2)
