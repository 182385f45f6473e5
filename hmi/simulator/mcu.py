"""A simulated microcontroller board with an IMU on a pseudo-terminal, speaking the wisp-hmi line
protocol as the sketch in docs/mcu-imu/ does: its header at start and every second, then a line a
sample (``micros()``, the chip's counts). The MPU6050's datasheet figures: +-2 g in 16384 counts
per g, +-250 deg/s in 131 counts per deg/s, signed 16-bit."""

from __future__ import annotations

import threading
import time

import numpy as np

from hmi.simulator.motion import MotionScript
from hmi.simulator.pty_port import PseudoTerminalPort

HEADER = "# wisp-hmi imu 1 chip=mpu6050 units=counts acc_lsb_per_g=16384 gyro_lsb_per_dps=131"


class SimulatedBoard:
    """Writes lines to ``port`` in real time from when a reader opens it, until stopped;
    ``reset()`` starts its clock from 0 again (the board rebooted); ``junk`` lines of the board's
    own prints come between."""

    def __init__(self, motion: MotionScript, port: PseudoTerminalPort, *, rate_hz: float = 100.0,
                 seed: int = 1, start_us: int = 4_294_000_000):
        self.motion, self.port, self.rate_hz = motion, port, rate_hz
        self.rng = np.random.default_rng([seed, 0x3C])
        self.start_us = start_us  # close to the 32-bit wrap: the reader must unwrap it
        self.stop = threading.Event()
        self.lines_sent = 0
        self._reset_at: float | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def reset(self) -> None:
        self._reset_at = time.monotonic()

    def _run(self) -> None:
        if not self.port.wait_for_reader(self.stop):
            return
        t0 = time.monotonic()
        period = 1.0 / self.rate_hz
        k, clock0, last_header = 0, self.start_us, -1.0
        while not self.stop.is_set():
            t = k * period
            wait = t0 + t - time.monotonic()
            if wait > 0 and self.stop.wait(wait):
                return
            if self._reset_at is not None:
                clock0, self._reset_at = -int(t * 1e6), None
                self.port.write(b"board reset\n")
            lines = []
            if t - last_header >= 1.0:
                lines.append(HEADER)
                last_header = t
            truth = self.motion.truth(np.array([t]))
            acc = np.rint(truth.acc_mps2[0] / 9.80665 * 16384 + self.rng.normal(0, 8, 3)).astype(int)
            gyro = np.rint(truth.gyro_dps[0] * 131 + self.rng.normal(0, 4, 3)).astype(int)
            micros = (clock0 + int(t * 1e6)) % (1 << 32)
            lines.append(",".join(map(str, [micros, *acc, *gyro])))
            self.port.write(("\n".join(lines) + "\n").encode())
            self.lines_sent += 1
            k += 1

    def close(self) -> None:
        self.stop.set()
        self._thread.join(timeout=2)
