"""Gesture datasets from the simulator: takes, rest and labelled streams of simulated
users, written in the dataset format (docs/recognition.md), calibrated the clinic's way
(the simulated WISP calibrated on the simulated rigs)."""

from __future__ import annotations

import os

import numpy as np

from hmi.calibration.apply import StreamCalibrator
from hmi.files import atomic_write
from hmi.io.samples import SampleBlock
from hmi.simulator.calibrated_wisp import calibrate_simulated_wisp
from hmi.simulator.gestures import GESTURES, SimulatedUser, daily_activity, stream_session, take_session
from hmi.simulator.system import VirtualWisp, wisp_errors

COLUMNS = ("t_s", "acc_x_mps2", "acc_y_mps2", "acc_z_mps2", "gyro_x_dps", "gyro_y_dps", "gyro_z_dps")


class SimulatedRecorder:
    """One simulated WISP on one simulated user, recording calibrated CSV files."""

    def __init__(self, seed: int, sensor: int = 1, session: int = 0):
        """``session``: a recording session of its own, with noise of its own (session 0 keeps
        the noise the bundled model was trained with)."""
        self.seed, self.sensor, self.session = seed, sensor, session
        self.calibration = calibrate_simulated_wisp(seed, sensor)
        self._run = 0

    def record(self, motion, seconds: float):
        self._run += 1
        wisp = VirtualWisp(self.sensor, 0, 0, wisp_errors(self.seed, self.sensor), motion,
                           np.random.default_rng([self.seed, self.sensor, 5000 + self._run]
                                                 + ([self.session] if self.session else [])), 4.1)
        t = np.arange(int(seconds * 40)) / 40.0
        counts, _ = wisp.sample(t)
        block = SampleBlock(self.sensor, np.arange(len(t)), t, t.copy(), counts,
                            np.full(len(t), 4.1, np.float32), np.zeros(len(t), np.uint8))
        cal = StreamCalibrator({self.sensor: self.calibration}).process(block)
        return t, np.hstack([cal.acc_mps2, cal.gyro_dps])

    @staticmethod
    def write(path: str, t: np.ndarray, x: np.ndarray) -> None:
        atomic_write(path, [",".join(COLUMNS) + "\n",
                            *(f"{a:.3f}," + ",".join(f"{v:.4f}" for v in row) + "\n"
                              for a, row in zip(t, x))])


def write_dataset(folder: str, *, seed: int = 1, gestures=GESTURES, takes: int = 6,
                  rest_takes: int = 4, streams: int = 1, stream_s: float = 120.0,
                  user: SimulatedUser | None = None, session: int = 0) -> SimulatedUser:
    """``seed`` picks the user (and their WISP); ``session`` a new recording session of the
    same user (new takes and streams), for held-out evaluation."""
    rng = np.random.default_rng([seed, 42])
    user = user or SimulatedUser.draw(rng)
    if session:
        rng = np.random.default_rng([seed, 42, session])
    rec = SimulatedRecorder(seed, session=session)  # an evaluation session's noise is its own
    for label in gestures:
        os.makedirs(os.path.join(folder, label), exist_ok=True)
        for k in range(takes):
            script, seconds = take_session(label, user, rng)
            rec.write(os.path.join(folder, label, f"take{k:02d}.csv"), *rec.record(script, seconds))
    os.makedirs(os.path.join(folder, "rest"), exist_ok=True)
    for k in range(rest_takes):
        script = daily_activity(rng, 8.0, hold_s=(1.0, 4.0))
        rec.write(os.path.join(folder, "rest", f"rest{k:02d}.csv"), *rec.record(script, 8.0))
    if streams:
        os.makedirs(os.path.join(folder, "streams"), exist_ok=True)
    for k in range(streams):
        script = stream_session(list(gestures), user, rng, stream_s)
        base = os.path.join(folder, "streams", f"stream{k:02d}")
        rec.write(base + ".csv", *rec.record(script, stream_s))
        atomic_write(base + ".labels.csv", ["start_s,end_s,label\n",
                                            *(f"{a:.3f},{b:.3f},{lab}\n" for a, b, lab in script.labels)])
    return user
