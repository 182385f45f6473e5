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


def _switch_capture(kind: str, seconds: float, seed: int):
    """A Switch controller: report 0x30 every 15 ms, three frames each; the factory IMU
    calibration as the SPI read at 0x6020 (accelerometer origin and coefficient, gyroscope
    offset and coefficient per axis, after dekuNukem's notes)."""
    rng = np.random.default_rng([seed, 0x5C])
    acc_origin = rng.integers(-80, 80, 3)
    gyro_offset = rng.integers(-20, 20, 3)
    spi = struct.pack("<12h", *acc_origin, 16384, 16384, 16384, *gyro_offset, 13371, 13371, 13371)
    acc_scale = 4.0 / (16384 - acc_origin) * _G  # m/s^2 per count
    gyro_scale = 936.0 / (13371 - gyro_offset)  # deg/s per count
    t = np.arange(int(seconds / 0.005)) * 0.005
    truth = activity_session(rng, seconds + 1.0).truth(t)
    gyro = np.rint(truth.gyro_dps / gyro_scale + gyro_offset + rng.normal(0, 1.5, (len(t), 3)))
    acc = np.rint(truth.acc_mps2 / acc_scale + rng.normal(0, 8, (len(t), 3)))
    gyro, acc = np.clip(gyro, -32768, 32767).astype(int), np.clip(acc, -32768, 32767).astype(int)
    lines = [f"# device={kind}", f"# spi=6020:{spi.hex()}"]
    n = len(t) // 3 * 3
    for k in range(0, n, 3):
        r = bytearray(49)
        r[0], r[1], r[2] = 0x30, (k // 3 * 3) & 0xFF, 0x80
        for j, at in enumerate((13, 25, 37)):
            struct.pack_into("<6h", r, at, *acc[k + j], *gyro[k + j])
        lines.append(f"{1000.0 + t[k + 2]:.6f},{bytes(r).hex()}")  # it leaves with its newest frame
    return lines, (t[:n], truth.gyro_dps[:n], truth.acc_mps2[:n])


def simulated_capture(kind: str, seconds: float, seed: int, corrupt: float = 0.0):
    """(text lines of the capture, truth (t_s, gyro_dps, acc_mps2)); ``corrupt``: the fraction
    of Bluetooth reports with a byte flipped after their CRC was made (PlayStation)."""
    if kind in SWITCH:
        return _switch_capture(kind, seconds, seed)
    if kind not in _LAYOUT:
        raise ValueError(f"the simulator speaks {', '.join(KINDS)}")
    rid, size, ts_at, ts_bytes, steps, gyro_at, status_at = _LAYOUT[kind]
    rng = np.random.default_rng([seed, 0xD5])
    cal = _factory(rng)
    bias, plus, minus, speed, acc_plus, acc_minus = cal
    gyro_scale = 2 * speed / (plus - minus)  # deg/s per count
    acc_bias = (acc_plus + acc_minus) / 2
    acc_scale = 2 * _G / (acc_plus - acc_minus)
    t = np.arange(int(seconds * RATE_HZ)) / RATE_HZ
    truth = activity_session(rng, seconds + 1.0).truth(t)
    gyro = np.rint(truth.gyro_dps / gyro_scale + bias + rng.normal(0, 1.5, (len(t), 3)))
    acc = np.rint(truth.acc_mps2 / acc_scale + acc_bias + rng.normal(0, 6, (len(t), 3)))
    gyro, acc = np.clip(gyro, -32768, 32767).astype(int), np.clip(acc, -32768, 32767).astype(int)
    lines = [f"# device={kind}", f"# feature={_feature(kind, cal).hex()}"]
    host = 1000.0 + t + rng.normal(0, 0.0005, len(t))  # the host's clock: jittered arrivals
    stamp0 = int(rng.integers(0, 1 << (8 * ts_bytes)))
    for i in range(len(t)):
        r = bytearray(size)
        r[0] = rid
        stamp = (stamp0 + int(round(t[i] * steps))) % (1 << (8 * ts_bytes))
        struct.pack_into("<H" if ts_bytes == 2 else "<I", r, ts_at, stamp)
        struct.pack_into("<6h", r, gyro_at, *gyro[i], *acc[i])
        r[status_at] = 8
        if size == 78:
            struct.pack_into("<I", r, 74, zlib.crc32(bytes(r[:74]), zlib.crc32(b"\xa1")))
            if corrupt and rng.random() < corrupt:
                r[int(rng.integers(1, 74))] ^= 0x5A
        lines.append(f"{host[i]:.6f},{bytes(r).hex()}")
    return lines, (t, truth.gyro_dps, truth.acc_mps2)
