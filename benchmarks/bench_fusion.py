"""Orientation accuracy and cost: ours (VQF, live and looking ahead) against imufusion and ahrs' Madgwick.

    .venv/bin/python benchmarks/bench_fusion.py [--seed 1] [--sensor 3] [--minutes 10]

A simulated WISP (documented noise, 40 Hz) is calibrated on the simulated rigs (so the
residual calibration errors are real ones), then goes through: 2 minutes at rest, ten
minutes of head activity (moves and holds, sensor 12 cm from the neck's pivot), ten of arm
activity (30 cm, larger reach). Every filter gets the identical calibrated samples.

Errors are against the simulator's exact orientation after the first 20 s, with each
filter's earth frame aligned to the truth by one constant rotation (the peers use their own
frame conventions); without the magnetometer, heading drift is the slope of the heading
error (deg/min) and the rest is inclination error. Cost: microseconds per sample fed two
samples at a time, as live, and the share of one core for 15 sensors at 40 Hz.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import imufusion
import numpy as np
from ahrs.filters import Madgwick
from scipy.spatial.transform import Rotation

from hmi.calibration.apply import StreamCalibrator
from hmi.calibration.calibration_file import WispCalibration
from hmi.fusion.noise_settings import LIVE_FUSION
from hmi.fusion.orientation import FusionSettings, OrientationEstimator
from hmi.io.samples import SampleBlock
from hmi.simulator.calibrated_wisp import calibrate_simulated_wisp
from hmi.simulator.motion import FIELD_UT, MagneticDisturbance, Rest, activity_session
from hmi.simulator.system import VirtualWisp, wisp_errors

RATE = 40.0


def calibrate(seed: int, sid: int) -> WispCalibration:
    """On the simulated rigs, with 9 pendulum runs."""
    return calibrate_simulated_wisp(seed, sid, pendulum_orientations=range(0, 18, 2))


def session(seed, sid, cal, motion, seconds, run):
    wisp = VirtualWisp(sid, 0, 0, wisp_errors(seed, sid), motion,
                       np.random.default_rng([seed, sid, 900 + run]), 4.1)
    t = np.arange(int(seconds * RATE)) / RATE
    counts, truth = wisp.sample(t)
    block = SampleBlock(sid, np.arange(len(t)), t, t.copy(), counts,
                        np.full(len(t), 4.1, np.float32), np.zeros(len(t), np.uint8))
    return StreamCalibrator({sid: cal}).process(block), truth


def run_vqf(cb, use_mag, live=False):
    """The live chain's filter (hmi run): after the calibration stage's bias tracker."""
    est = OrientationEstimator(dataclasses.replace(LIVE_FUSION, use_magnetometer=use_mag))
    t0 = time.perf_counter()
    if live:
        from hmi.calibration.apply import CalibratedBlock

        qs = []
        for i in range(0, len(cb.t_s), 2):
            sl = slice(i, i + 2)
            part = CalibratedBlock(cb.sensor_id, cb.t_s[sl], cb.host_t_s[sl], cb.acc_mps2[sl],
                                   cb.gyro_dps[sl], cb.mag_norm[sl])
            qs.append(est.update(part).q_wxyz)
        q = np.vstack(qs)
    else:
        q = est.update(cb).q_wxyz
    return q, time.perf_counter() - t0


def run_ahead(cb, use_mag):
    """Looking ahead over the whole recording (hmi fuse)."""
    est = OrientationEstimator(FusionSettings(use_magnetometer=use_mag))
    t0 = time.perf_counter()
    q = est.smooth(cb).q_wxyz
    return q, time.perf_counter() - t0


def run_imufusion(cb, use_mag):
    settings = imufusion.AhrsSettings()
    settings.convention = imufusion.CONVENTION_NWU
    settings.gain = 0.5
    settings.gyroscope_range = 500.0
    settings.acceleration_rejection = 10.0
    settings.magnetic_rejection = 10.0
    settings.rejection_timeout = 5 * int(RATE)
    settings.sample_rate = int(RATE)
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(settings)
    bias = imufusion.Bias()
    bias_settings = imufusion.BiasSettings()
    bias_settings.sample_rate = int(RATE)
    bias.set_settings(bias_settings)
    q = np.empty((len(cb.t_s), 4))
    g_units = cb.acc_mps2 / 9.81
    t0 = time.perf_counter()
    for i in range(len(cb.t_s)):
        gyro = bias.update(cb.gyro_dps[i])
        if use_mag:
            ahrs.update(gyro, g_units[i], cb.mag_norm[i] * FIELD_UT)
        else:
            ahrs.update_no_magnetometer(gyro, g_units[i])
        q[i] = ahrs.get_quaternion()
    return q, time.perf_counter() - t0


def run_madgwick(cb, use_mag):
    gyr = np.radians(cb.gyro_dps)
    f = Madgwick(frequency=RATE)
    q = np.empty((len(gyr), 4))
    q[0] = [1.0, 0, 0, 0]
    t0 = time.perf_counter()
    for i in range(1, len(gyr)):
        if use_mag:
            q[i] = f.updateMARG(q[i - 1], gyr=gyr[i], acc=cb.acc_mps2[i], mag=cb.mag_norm[i] * FIELD_UT * 1e3)
        else:
            q[i] = f.updateIMU(q[i - 1], gyr=gyr[i], acc=cb.acc_mps2[i])
    return q, time.perf_counter() - t0


def errors(q_est, truth, skip_s=20.0, heading_free=False):
    est = Rotation.from_quat(np.asarray(q_est)[:, [1, 2, 3, 0]])
    true = Rotation.from_quat(truth.q_wxyz[:, [1, 2, 3, 0]])
    sel = truth.t_s >= skip_s
    # one constant rotation between the filter's earth frame and NWU (Wahba, by SVD)
    u, _, vt = np.linalg.svd(np.einsum("nij,nkj->ik", true[sel].as_matrix(), est[sel].as_matrix()))
    d = np.diag([1, 1, np.sign(np.linalg.det(u @ vt))])
    align = Rotation.from_matrix(u @ d @ vt) if not heading_free else _first_heading(est, true, sel)
    err = true * (align * est).inv()  # earth-frame error
    angle = np.degrees(err.magnitude())[sel]
    incl = np.degrees(np.arccos(np.clip(err.apply([0, 0, 1.0])[:, 2], -1, 1)))[sel]
    heading = np.degrees(np.unwrap(err.as_euler("ZYX")[:, 0]))[sel]
    drift = np.polyfit(truth.t_s[sel] / 60.0, heading, 1)[0]
    return dict(rms=float(np.sqrt(np.mean(angle**2))), incl_rms=float(np.sqrt(np.mean(incl**2))),
                drift=float(drift))


def _first_heading(est, true, sel):
    """Without a magnetometer heading is arbitrary: align the earth frames by tilt-free
    heading over the first seconds used, so that later drift shows."""
    first = np.flatnonzero(sel)[:int(5 * RATE)]
    diff = true[first] * est[first].inv()
    yaw = np.angle(np.mean(np.exp(1j * diff.as_euler("ZYX")[:, 0])))
    return Rotation.from_euler("Z", yaw)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--sensor", type=int, default=3)
    parser.add_argument("--minutes", type=float, default=10.0)
    args = parser.parse_args()
    cal = calibrate(args.seed, args.sensor)
    rng = np.random.default_rng(args.seed)
    seconds = 60 * args.minutes
    sessions = {
        "rest (2 min)": (Rest(Rotation.from_euler("ZYX", [30, 10, -5], degrees=True)), 120.0),
        f"head ({args.minutes:g} min)": (activity_session(rng, seconds), seconds),
        f"arm ({args.minutes:g} min)": (activity_session(rng, seconds, reach_deg=(60, 45, 30),
                                                         lever_arm_m=(0.3, 0, 0)), seconds),
        f"arm near steel ({args.minutes:g} min, 3 disturbances of 20 s)": (MagneticDisturbance(
            activity_session(rng, seconds, reach_deg=(60, 45, 30), lever_arm_m=(0.3, 0, 0)),
            [(seconds * f, 20.0, v) for f, v in ((0.2, (12, -8, 5)), (0.5, (-6, 10, -9)),
                                                 (0.8, (9, 9, 9)))]), seconds),
    }
    filters = {"ours, live": run_vqf, "ours, ahead": run_ahead, "imufusion": run_imufusion,
               "ahrs Madgwick": run_madgwick}
    print(f"WISP {args.sensor} of seed {args.seed}, calibrated on the simulated rigs\n")
    costs = {}
    for k, (name, (motion, secs)) in enumerate(sessions.items()):
        cb, truth = session(args.seed, args.sensor, cal, motion, secs, k)
        print(name)
        for fname, fn in filters.items():
            q9, dt9 = fn(cb, True)
            q6, dt6 = fn(cb, False)
            e9, e6 = errors(q9, truth), errors(q6, truth, heading_free=True)
            costs.setdefault(fname, []).append(1e6 * dt9 / len(q9))
            print(f"  {fname:14s} with mag: RMS {e9['rms']:6.3f} deg   without: inclination RMS "
                  f"{e6['incl_rms']:6.3f} deg, heading drift {e6['drift']:+7.3f} deg/min")
    cb, _ = session(args.seed, args.sensor, cal, sessions["rest (2 min)"][0], 60.0, 9)
    _, dt_live = run_vqf(cb, True, live=True)
    per_sample = 1e6 * dt_live / len(cb.t_s)
    print("\ncost, microseconds per sample (whole session in one call)")
    for fname, c in costs.items():
        print(f"  {fname:14s} {np.mean(c):8.2f}   ratio to ours {np.mean(c) / np.mean(costs['ours, live']):6.1f}")
    print(f"VQF live, two samples per call: {per_sample:.1f} us per sample; 15 sensors x 40 Hz "
          f"= {100 * 15 * 40 * per_sample * 1e-6:.2f} % of one core (target < 5 %)")


if __name__ == "__main__":
    main()
