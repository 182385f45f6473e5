"""Simulated game controllers behind hidapi's own interface (``enumerate()``, ``device()`` with
``open_path``, ``read``, ``write``, ``get_feature_report``, ``close``): what ``hid:`` talks to in
the demo and the tests, in place of the ``hid`` module — the boundary where the real library
would be, with everything above it the real code.

Each controller speaks its family's protocol as docs/sensors.md describes it: a PlayStation
controller answers its calibration feature report (over Bluetooth it sends the reduced report
0x01 until that read switches it to full reports); a Switch controller sends its simple report
0x3F until subcommand 0x03 0x30, answers subcommands in report 0x21 (SPI reads of its
calibration, the IMU switched on with 0x40), and over USB the Pro Controller answers nothing
before its handshake. Reports come at the device's own pace on ``clock``: 250 a second
(PlayStation), one 0x30 with three frames every 15 ms (Switch). ``unplug()`` and
``plug_in()`` make it go and come back; ``permission_denied`` makes ``open_path`` fail as a
hidraw node without the udev rule does.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable

import numpy as np

from hmi.simulator.controller import (
    _LAYOUT,
    KINDS,
    SWITCH,
    playstation_model,
    playstation_report,
    switch_report,
    switch_spi_calibration,
)
from hmi.simulator.motion import MotionScript

_IDS = {"dualshock4-usb": (0x054C, 0x09CC, 1, 3), "dualshock4-bt": (0x054C, 0x09CC, 2, -1),
        "dualsense-usb": (0x054C, 0x0CE6, 1, 3), "dualsense-bt": (0x054C, 0x0CE6, 2, -1),
        "joycon-l": (0x057E, 0x2006, 2, -1), "joycon-r": (0x057E, 0x2007, 2, -1),
        "procontroller-usb": (0x057E, 0x2009, 1, 0), "procontroller-bt": (0x057E, 0x2009, 2, -1)}
"""vendor, product, hidapi bus type (1 USB, 2 Bluetooth), interface number."""


class SimulatedController:
    """One controller worn as ``motion`` says (its axes the sensor frame of the motion script)."""

    def __init__(self, kind: str, motion: MotionScript, *, seed: int = 1, serial: str = "",
                 clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep, battery_percent: float = 80.0,
                 corrupt: float = 0.0):
        """``corrupt``: the share of Bluetooth reports with a byte flipped after their CRC."""
        if kind not in KINDS:
            raise ValueError(f"the simulator speaks {', '.join(KINDS)}")
        self.kind, self.motion = kind, motion
        self.serial = serial or f"sim-{kind}-{seed}"
        self.clock, self.sleep = clock, sleep
        self.battery_percent = battery_percent
        self.corrupt = corrupt
        self.plugged = True
        self.permission_denied = False
        self.rng = np.random.default_rng([seed, 0x41D])
        self.switch = kind in SWITCH
        if self.switch:
            self.spi, self._acc_scale, self._gyro_scale, self._gyro_bias = switch_spi_calibration(self.rng)
            self._acc_bias = np.zeros(3)
            self.period_s = 0.015
        else:
            (self.feature, self._gyro_scale, self._gyro_bias, self._acc_scale,
             self._acc_bias) = playstation_model(kind, self.rng)
            self.period_s = 0.004
        self.reports_sent = 0
        self._session_start: float | None = None
        self._table: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def unplug(self) -> None:
        self.plugged = False

    def plug_in(self) -> None:
        self.plugged = True

    def counts(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(acc, gyro) int16 counts at the motion's times."""
        gyro_dps, acc_mps2 = self._truth(np.asarray(t_s, dtype=float))
        n = len(t_s)
        gyro = np.rint(gyro_dps / self._gyro_scale + self._gyro_bias + self.rng.normal(0, 1.5, (n, 3)))
        acc = np.rint(acc_mps2 / self._acc_scale + self._acc_bias + self.rng.normal(0, 6, (n, 3)))
        return (np.clip(acc, -32768, 32767).astype(int), np.clip(gyro, -32768, 32767).astype(int))

    def _truth(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The motion's rates and specific force at ``t_s``, from a table of the next TABLE_S on a
        1-ms grid: a report asks for one to three instants, and a long motion script costs
        milliseconds a call however few they are (the demo's 20 rounds: 7 ms, over the 4-ms report
        period, so the device fell behind the clock and the run's first seconds never came); the
        table about 0.07 ms an instant, a report then 0.3 ms."""
        if len(t_s) == 0 or t_s.max() - t_s.min() > TABLE_S / 2:
            truth = self.motion.truth(t_s)
            return truth.gyro_dps, truth.acc_mps2
        grid = self._table[0] if self._table else None
        if grid is None or t_s.min() < grid[0] or t_s.max() > grid[-1]:
            grid = float(t_s.min()) + np.arange(round(TABLE_S / TABLE_STEP_S) + 1) * TABLE_STEP_S
            truth = self.motion.truth(grid)
            self._table = (grid, truth.gyro_dps, truth.acc_mps2)
        grid, gyro, acc = self._table
        return tuple(np.stack([np.interp(t_s, grid, v[:, k]) for k in range(3)], axis=1) for v in (gyro, acc))


TABLE_S, TABLE_STEP_S = 0.5, 0.001
"""The simulated controller's table of its motion: its length and step (s)."""


class _Device:
    """hidapi's ``device`` object for a simulated controller."""

    def __init__(self, api: "SimulatedHidApi"):
        self._api = api
        self._c: SimulatedController | None = None
        self._full = False  # PlayStation over Bluetooth: switched to full reports
        self._imu = False
        self._mode_30 = False
        self._handshake = 0
        self._replies: list[bytes] = []
        self._next_s = 0.0
        self._t0 = 0.0

    def open_path(self, path: bytes) -> None:
        c = self._api.by_path.get(path)
        if c is None or not c.plugged:
            raise OSError("open failed")
        if c.permission_denied:
            raise OSError("open failed (permission denied)")
        self._c = c
        self._full = not c.kind.endswith("-bt") or c.switch
        self._t0 = self._next_s = c.clock()

    def _alive(self) -> SimulatedController:
        if self._c is None or not self._c.plugged:
            raise OSError("read error")
        return self._c

    def get_feature_report(self, report_id: int, max_length: int) -> list[int]:
        c = self._alive()
        if c.switch or report_id != c.feature[0]:
            raise OSError("get feature report failed")
        self._full = True  # the calibration read switches a Bluetooth controller to full reports
        return list(c.feature[:max_length])

    def write(self, data) -> int:
        c = self._alive()
        data = bytes(data)
        if not c.switch:
            return len(data)
        if data[0] == 0x80:  # the Pro Controller's USB commands
            if c.kind == "procontroller-usb" and data[1] in (0x02, 0x03):
                self._replies.append(bytes((0x81, data[1])) + bytes(62))
            if data[1] == 0x04:
                self._handshake = 4
            return len(data)
        if data[0] == 0x01 and len(data) >= 11:
            if c.kind == "procontroller-usb" and self._handshake < 4:
                return len(data)  # no answer before the handshake
            self._subcommand(data[10], data[11:])
        return len(data)

    def _subcommand(self, command: int, args: bytes) -> None:
        reply = bytearray(49)
        reply[0], reply[13], reply[14] = 0x21, 0x80, command
        if command == 0x10:
            address, length = struct.unpack_from("<IB", args)
            spi = {0x6020: self._c.spi, 0x8026: b"\xff" * 26}
            data = spi.get(address, b"\xff" * length)[:length]
            reply[13] = 0x90
            struct.pack_into("<IB", reply, 15, address, length)
            reply[20:20 + len(data)] = data
        elif command == 0x40:
            self._imu = args[:1] == b"\x01"
        elif command == 0x03:
            self._mode_30 = args[:1] == b"\x30"
        self._replies.append(bytes(reply))

    def read(self, max_length: int, timeout_ms: int = 0) -> list[int]:
        c = self._alive()
        if self._replies:
            return list(self._replies.pop(0)[:max_length])
        now = c.clock()
        if now < self._next_s:
            wait = self._next_s - now
            if wait > timeout_ms / 1000.0:
                c.sleep(timeout_ms / 1000.0)
                return []
            c.sleep(wait)
            c = self._alive()
        t = self._next_s - self._t0
        self._next_s += c.period_s
        c.reports_sent += 1
        return list(self._report(c, t)[:max_length])

    def _report(self, c: SimulatedController, t: float) -> bytes:
        level = int(np.clip(c.battery_percent // 10, 0, 10))
        if c.switch:
            if not self._mode_30:
                return bytes((0x3F,)) + bytes(11)
            times = t - np.array([0.010, 0.005, 0.0])
            acc, gyro = c.counts(times) if self._imu else (np.zeros((3, 3), int),) * 2
            nibble = 8 if c.battery_percent > 65 else 6 if c.battery_percent > 35 else \
                4 if c.battery_percent > 15 else 2 if c.battery_percent > 0 else 0
            return switch_report(c.reports_sent, acc, gyro, nibble)
        if not self._full:
            return bytes((0x01,)) + bytes(9)  # the reduced Bluetooth report: no motion data
        acc, gyro = c.counts(np.array([t]))
        steps = _LAYOUT[c.kind][4]
        on_cable = 0x10 if c.kind.endswith("-usb") else 0  # the cable charges it: on power
        report = playstation_report(c.kind, int(round(t * steps)), gyro[0], acc[0], level | on_cable)
        if c.corrupt and c.kind.endswith("-bt") and c.rng.random() < c.corrupt:
            damaged = bytearray(report)
            damaged[int(c.rng.integers(1, 74))] ^= 0x5A
            return bytes(damaged)
        return report

    def close(self) -> None:
        self._c = None


class SimulatedHidApi:
    """hidapi's module interface over simulated controllers."""

    def __init__(self, controllers: list[SimulatedController]):
        self.controllers = controllers
        self.by_path = {f"sim-hid/{i}".encode(): c for i, c in enumerate(controllers)}

    def enumerate(self, vendor_id: int = 0, product_id: int = 0) -> list[dict]:
        out = []
        for path, c in self.by_path.items():
            if not c.plugged:
                continue
            vendor, product, bus, interface = _IDS[c.kind]
            out.append({"path": path, "vendor_id": vendor, "product_id": product,
                        "serial_number": c.serial, "product_string": f"simulated {c.kind}",
                        "manufacturer_string": "wisp-hmi simulator", "interface_number": interface,
                        "bus_type": bus, "usage_page": 1, "usage": 5, "release_number": 0x100})
        return out

    def device(self) -> _Device:
        return _Device(self)
