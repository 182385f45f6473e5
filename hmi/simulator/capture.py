"""A byte capture of the simulated base station, written as fast as the machine runs, with
the ground truth beside it (``FILE.truth.csv``: one row per sample and sensor;
``FILE.truth.json``: every simulated sensor's errors)."""

from __future__ import annotations

import json

import numpy as np

from hmi.files import atomic_write
from hmi.simulator.system import SimulationSettings, WispSystem

TRUTH_HEADER = ("t_s,sensor,sample_index,q_w,q_x,q_y,q_z,gyro_x_dps,gyro_y_dps,gyro_z_dps,"
                "acc_x_mps2,acc_y_mps2,acc_z_mps2,mag_x_ut,mag_y_ut,mag_z_ut\n")


def write_capture(out: str, seconds: float, settings: SimulationSettings,
                  steps_per_write: int = 20) -> tuple[int, int]:
    """Write ``seconds`` of the base station's bytes to ``out`` and the truth beside it;
    returns (bytes, frames)."""
    system = WispSystem(settings)
    n_frames = int(round(seconds / system.frame_period_host_s))
    data = bytearray()
    truth_rows = []
    done = 0
    while done < n_frames:
        n = min(steps_per_write, n_frames - done)
        step = system.step(n)
        data += step.data
        for sid, t in step.truth.items():
            index = step.first_frame * 2 + np.arange(len(t.t_s))
            truth_rows.append(np.column_stack([
                t.t_s, np.full(len(t.t_s), sid), index, t.q_wxyz, t.gyro_dps, t.acc_mps2,
                t.mag_ut]))
        done += n
    atomic_write(out, [bytes(data)], binary=True)
    table = np.concatenate(truth_rows)
    table = table[np.lexsort((table[:, 1], table[:, 0]))]
    fmt = "%.4f,%d,%d" + ",%.7f" * 4 + ",%.5f" * 9
    atomic_write(out + ".truth.csv", [TRUTH_HEADER, *(fmt % tuple(r) + "\n" for r in table)])
    atomic_write(out + ".truth.json", [json.dumps(system.ground_truth_dict(), indent=2)])
    return len(data), n_frames
