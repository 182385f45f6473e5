"""Calibration against the paper's Table 1, and against the truth Table 1 cannot show.

    .venv/bin/python benchmarks/bench_calibration.py [--seed 1] [--wisps 3 4 5 6]

Four simulated WISPs (documented noise model, docs/simulator.md) go through the paper's
rigs: the 18-pose fixture, 18 pendulum runs, the run-time hand rotation, the motorised
gimbal. Each is calibrated the paper's way (8-parameter Newton, pendulum, min/max) and the
better way (9-parameter LM, pendulum with fitted clocks, feedback-guided rotation +
ellipsoid + alignment to the accelerometer), timed, and measured both the paper's way
(against the references) and against the simulator's exact truth.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hmi.calibration.accelerometer import (
    EightParameterCalibrator,
    NineParameterCalibrator,
    find_poses,
)
from hmi.calibration.calibration_file import SensorCalibration
from hmi.calibration.gyro_from_poses import PoseGyroCalibrator
from hmi.calibration.gyroscope import PendulumCalibrator, PendulumRun
from hmi.calibration.magnetometer import (
    EllipsoidCalibrator,
    GimbalReference,
    GimbalRun,
    MinMaxCalibrator,
    align_to_accelerometer,
)
from hmi.calibration.recording_csv import EncoderRecording, RawRecording
from hmi.calibration.report import PAPER_TABLE_1
from hmi.simulator import rigs
from hmi.simulator.system import wisp_errors


def raw(run, name):
    return RawRecording.from_counts(name, run.t_s, run.counts)


def timed(fn):
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t


def angle_deg(a, b):
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1, 1)))


def section(c, unit):
    return SensorCalibration(c.bias_counts_, c.matrix_, unit, c.model, 0.0)


def one_wisp(seed: int, sid: int) -> dict:
    out = {}
    truth = wisp_errors(seed, sid)
    fixture = rigs.static_fixture(seed, sid)
    rec = raw(fixture, "fixture")
    poses = find_poses(rec)
    out["poses"] = len(poses.intervals)
    acc_fits = {}
    for name, cls in (("paper", EightParameterCalibrator), ("ours", NineParameterCalibrator)):
        fit, dt = timed(lambda cls=cls: cls().fit(poses.mean_counts))
        acc_fits[name] = fit
        per_sample = np.concatenate([np.abs(np.linalg.norm(fit.transform(fixture.counts[a:b, :3]), axis=1) - 9.81)
                                     for a, b in poses.intervals])
        cal_means = np.array([fit.transform(fixture.counts[a:b, :3]).mean(0) for a, b in poses.intervals])
        true_means = np.array([fixture.truth.acc_mps2[a:b].mean(0) for a, b in poses.intervals])
        vec = np.linalg.norm(cal_means - true_means, axis=1)
        out[f"acc {name}"] = dict(mean=per_sample.mean(), sd=per_sample.std(), vec_mean=vec.mean(),
                                  vec_max=vec.max(), tilt_mean=angle_deg(cal_means, true_means).mean(),
                                  tilt_max=angle_deg(cal_means, true_means).max(), fit_s=dt)
    acc = section(acc_fits["ours"], "m/s^2")

    pend = [rigs.pendulum_run(seed, sid, k) for k in range(18)]
    runs = [PendulumRun(raw(p, f"pendulum {k}"), EncoderRecording(f"enc {k}", p.encoder_t_s,
                                                                   p.encoder_angle_deg))
            for k, p in enumerate(pend)]
    gyro, dt = timed(lambda: PendulumCalibrator(acc).fit(runs))
    err = gyro.matrix_ @ truth.gyro.counts_per_unit - np.eye(3)
    true_rate = []
    for p, fit in zip(pend, gyro.runs_):
        moving = np.linalg.norm(p.truth.gyro_dps, axis=1) > 5
        cal = (p.counts[:, 3:6] - fit.bias_counts) @ gyro.matrix_.T
        true_rate.append(np.linalg.norm(cal[moving] - p.truth.gyro_dps[moving], axis=1))
    true_rate = np.concatenate(true_rate)
    out["gyro"] = dict(mean=gyro.reference_error_dps_.mean(), sd=gyro.reference_error_dps_.std(),
                       scale_max=np.abs(np.diag(err)).max(), misalign_max=np.abs(err - np.diag(np.diag(err))).max(),
                       rate_rms=np.sqrt(np.mean(true_rate**2)), fit_s=dt)
    poses_fit, dt = timed(lambda: PoseGyroCalibrator(acc).fit(rec))
    err = poses_fit.matrix_ @ truth.gyro.counts_per_unit - np.eye(3)
    out["gyro poses"] = dict(max=np.abs(err).max(), fit_s=dt)

    gimbal = []
    for mounting in ("z-up", "x-up", "y-up"):
        g = rigs.motorised_gimbal(seed, sid, mounting)
        gimbal.append(GimbalRun(g.t_s, g.counts[:, 6:9].astype(float), g.encoder_t_s,
                                g.encoder_angle_deg, mounting))
    reference, dt_ref = timed(lambda: GimbalReference().fit(gimbal))
    by_hand = rigs.hand_rotation(seed, sid)
    guided = rigs.hand_rotation(seed, sid, feedback=True)
    minmax, dt_mm = timed(lambda: MinMaxCalibrator().fit(by_hand.counts[:, 6:9]))
    ellipsoid, dt_el = timed(lambda: EllipsoidCalibrator().fit(guided.counts[:, 6:9]))
    up = np.array([acc.apply(fixture.counts[a:b, :3]).mean(0) for a, b in poses.intervals])
    mu = np.array([ellipsoid.transform(fixture.counts[a:b, 6:9]).mean(0) for a, b in poses.intervals])
    (rotation, _), dt_al = timed(lambda: align_to_accelerometer(mu, up))

    def ours(x):
        return ellipsoid.transform(x) @ rotation.T

    x = by_hand.counts[:, 6:9]
    d_paper = np.linalg.norm(minmax.transform(x) - reference.transform(x), axis=1)
    d_ours = np.linalg.norm(ours(x) - reference.transform(x), axis=1)
    out["mag"] = dict(paper_mean=d_paper.mean(), paper_sd=d_paper.std(), ours_mean=d_ours.mean(),
                      ours_sd=d_ours.std(),
                      dir_minmax=angle_deg(minmax.transform(x), by_hand.truth.mag_ut).mean(),
                      dir_ellipsoid=angle_deg(ellipsoid.transform(x), by_hand.truth.mag_ut).mean(),
                      dir_ours=angle_deg(ours(x), by_hand.truth.mag_ut).mean(),
                      dir_reference=angle_deg(reference.transform(x), by_hand.truth.mag_ut).mean(),
                      fit_s=dict(minmax=dt_mm, ellipsoid=dt_el, align=dt_al, gimbal=dt_ref),
                      coverage_ok=not ellipsoid.fell_back_)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--wisps", type=int, nargs="+", default=[3, 4, 5, 6])
    args = parser.parse_args()
    results = {sid: one_wisp(args.seed, sid) for sid in args.wisps}
    ids = args.wisps

    def row(label, values, fmt="{:.4f}"):
        print(f"{label:44s}" + "".join(f"{fmt.format(v):>10s}" for v in values))

    print(f"Table 1 side by side (seed {args.seed}; paper columns are its WISPs 3-6, ours are "
          f"simulated WISPs {', '.join(map(str, ids))})")
    row("", [f"WISP {i}" for i in (3, 4, 5, 6)], "{}")
    paper = list(PAPER_TABLE_1.values())
    row("paper  acc mean error (m/s2)", paper[0])
    row("ours   acc, paper's 8-param Newton", [results[i]["acc paper"]["mean"] for i in ids])
    row("ours   acc, 9-param LM", [results[i]["acc ours"]["mean"] for i in ids])
    row("paper  acc error sd (m/s2)", paper[1])
    row("ours   acc, 9-param LM", [results[i]["acc ours"]["sd"] for i in ids])
    row("paper  gyro mean error (deg/s)", paper[2], "{:.2f}")
    row("ours   gyro vs encoder", [results[i]["gyro"]["mean"] for i in ids], "{:.3f}")
    row("paper  gyro error sd (deg/s)", paper[3], "{:.2f}")
    row("ours   gyro vs encoder", [results[i]["gyro"]["sd"] for i in ids], "{:.3f}")
    row("paper  mag mean error (run-time vs gimbal)", paper[4])
    row("ours   paper's min/max by hand", [results[i]["mag"]["paper_mean"] for i in ids])
    row("ours   guided, ellipsoid, aligned", [results[i]["mag"]["ours_mean"] for i in ids])
    row("paper  mag error sd", paper[5])
    row("ours   guided, ellipsoid, aligned", [results[i]["mag"]["ours_sd"] for i in ids])

    print("\nAgainst the simulator's truth (targets of issue 3 in brackets)")
    for name in ("acc paper", "acc ours"):
        label = "8-param" if name == "acc paper" else "9-param"
        row(f"acc {label} window-mean vector error, mean", [results[i][name]["vec_mean"] for i in ids])
        row(f"acc {label} window-mean vector error, max  [0.003]", [results[i][name]["vec_max"] for i in ids])
        row(f"acc {label} tilt, mean (deg)", [results[i][name]["tilt_mean"] for i in ids])
        row(f"acc {label} tilt, max (deg) [0.02]", [results[i][name]["tilt_max"] for i in ids])
    row("gyro scale error, max (%) [0.2]", [100 * results[i]["gyro"]["scale_max"] for i in ids], "{:.3f}")
    row("gyro misalignment, max (%) [0.2]", [100 * results[i]["gyro"]["misalign_max"] for i in ids], "{:.3f}")
    row("gyro calibrated rate error, RMS (deg/s) [0.3]", [results[i]["gyro"]["rate_rms"] for i in ids], "{:.3f}")
    row("gyro without pendulum (poses), max (%)", [100 * results[i]["gyro poses"]["max"] for i in ids], "{:.3f}")
    row("mag direction, min/max by hand (deg)", [results[i]["mag"]["dir_minmax"] for i in ids], "{:.3f}")
    row("mag direction, guided ellipsoid (deg)", [results[i]["mag"]["dir_ellipsoid"] for i in ids], "{:.3f}")
    row("mag direction, + alignment (deg) [1]", [results[i]["mag"]["dir_ours"] for i in ids], "{:.3f}")
    row("mag direction, gimbal reference (deg)", [results[i]["mag"]["dir_reference"] for i in ids], "{:.3f}")

    print("\nFitting time on one core, seconds (target < 2 each)")
    row("acc 8-param Newton (paper)", [results[i]["acc paper"]["fit_s"] for i in ids])
    row("acc 9-param LM", [results[i]["acc ours"]["fit_s"] for i in ids])
    row("gyro pendulum, 18 runs", [results[i]["gyro"]["fit_s"] for i in ids])
    row("gyro from poses", [results[i]["gyro poses"]["fit_s"] for i in ids])
    for k in ("minmax", "ellipsoid", "align", "gimbal"):
        row(f"mag {k}", [results[i]["mag"]["fit_s"][k] for i in ids])
    r = {i: results[i]["acc ours"]["fit_s"] / results[i]["acc paper"]["fit_s"] for i in ids}
    row("ratio 9-param / 8-param time", list(r.values()), "{:.2f}")


if __name__ == "__main__":
    main()
