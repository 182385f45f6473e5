"""Simulated rig runs written as the documented CSV files, with ground truth beside them."""

from __future__ import annotations

import json

import numpy as np

from hmi.calibration.recording_csv import write_encoder_csv, write_recording_csv
from hmi.files import atomic_write
from hmi.simulator import rigs
from hmi.simulator.system import wisp_errors

RIGS = ("fixture", "pendulum", "hand", "gimbal", "still")


def write_rig(rig: str, *, seed: int, sensor: int, out: str, orientation: int = 0,
              mounting: str = "z-up", feedback: bool = False, minutes: float = 21.0) -> list[str]:
    """Run one rig and write OUT.csv (raw counts), OUT.enc.csv (encoder, when the rig has
    one), OUT.truth.csv (per-sample truth) and OUT.truth.json (the WISP's hidden errors)."""
    if rig == "fixture":
        run = rigs.static_fixture(seed, sensor)
    elif rig == "pendulum":
        run = rigs.pendulum_run(seed, sensor, orientation)
    elif rig == "hand":
        run = rigs.hand_rotation(seed, sensor, feedback=feedback)
    elif rig == "still":
        run = rigs.lying_still(seed, sensor, minutes * 60.0)
    else:
        run = rigs.motorised_gimbal(seed, sensor, mounting)
    write_recording_csv(f"{out}.csv", run.t_s, run.counts)
    written = [f"{out}.csv"]
    if run.encoder_t_s is not None:
        write_encoder_csv(f"{out}.enc.csv", run.encoder_t_s, run.encoder_angle_deg)
        written.append(f"{out}.enc.csv")
    t = run.truth
    header = ("t_s,q_w,q_x,q_y,q_z,gyro_x_dps,gyro_y_dps,gyro_z_dps,acc_x_mps2,acc_y_mps2,"
              "acc_z_mps2,mag_x_ut,mag_y_ut,mag_z_ut,still\n")
    table = np.column_stack([t.t_s, t.q_wxyz, t.gyro_dps, t.acc_mps2, t.mag_ut,
                             run.static if run.static is not None else np.zeros(len(t.t_s))])
    atomic_write(f"{out}.truth.csv", [header, *(",".join(f"{v:.7g}" for v in row) + "\n"
                                                for row in table)])
    meta = {"rig": rig, "seed": seed, "sensor": sensor, **wisp_errors(seed, sensor).as_dict()}
    if run.axis_sensor is not None:
        meta["axis_sensor"] = run.axis_sensor.tolist()
    atomic_write(f"{out}.truth.json", [json.dumps(meta, indent=2) + "\n"])
    written += [f"{out}.truth.csv", f"{out}.truth.json"]
    return [f"wrote {', '.join(written)}"]
