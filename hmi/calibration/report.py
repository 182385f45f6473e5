"""`hmi calibrate report`: a calibration measured as the paper's Table 1 does, with plots.

Metrics (paper: "Calibration results"):
- accelerometer: per sample of every still pose, | |a| - g |; mean and standard deviation;
- gyroscope: per sample of the pendulum swings (|rate| > 5 deg/s), the length of the error
  vector between the calibrated gyroscope and the encoder's rate about the run's axis;
- magnetometer: per sample, the length of the difference between the same raw data
  calibrated at run time and by the precision reference (the motorised gimbal).
"""

from __future__ import annotations

import os

import numpy as np

from hmi.calibration import calibration_file as cf
from hmi.calibration.accelerometer import find_poses
from hmi.calibration.gyroscope import PendulumCalibrator, PendulumRun
from hmi.calibration.magnetometer import GimbalReference, GimbalRun
from hmi.calibration.recording_csv import read_encoder, read_recording
from hmi.errors import CalibrationError
from hmi.files import atomic_write
from hmi.io.figures import pyplot, save

PAPER_TABLE_1 = {
    "Acc. mean error (m/s²)": (0.013, 0.016, 0.011, 0.010),
    "Acc. error std. dev. (m/s²)": (0.013, 0.016, 0.011, 0.011),
    "Gyro mean error (°/s)": (1.97, 2.82, 1.92, 1.43),
    "Gyro error std. dev. (°/s)": (0.52, 0.80, 0.54, 0.56),
    "Mag. mean error": (0.0345, 0.0218, 0.0097, 0.0165),
    "Mag. error std. dev.": (0.0070, 0.0034, 0.0028, 0.0042),
}


def accel_errors(cal: cf.SensorCalibration, rec, gravity_mps2: float = 9.81):
    """Per-sample and per-pose errors of the calibrated |a| against gravity over the still poses of
    a recording."""
    poses = find_poses(rec)
    acc = rec.group("acc")
    per_sample = np.concatenate([np.abs(np.linalg.norm(cal.apply(acc[a:b]), axis=1) - gravity_mps2)
                                 for a, b in poses.intervals])
    pose_means = np.array([cal.apply(acc[a:b]).mean(axis=0) for a, b in poses.intervals])
    return per_sample, pose_means


def gyro_errors(cal: cf.WispCalibration, runs: list[PendulumRun]):
    """Errors of the stored gyroscope matrix against the encoders (clocks aligned anew)."""
    fitter = PendulumCalibrator(cal.get("accelerometer"))
    matrix = cal.get("gyroscope").matrix
    prepared = [fitter._prepare(run) for run in runs]
    for (fit, spline, gyro), run in zip(prepared, runs):
        fitter._refine_clock(fit, spline, gyro, run.recording.t_s, matrix)
    errors = [np.linalg.norm(e, axis=1) for e in fitter._errors(runs, prepared, matrix)]
    example = None
    if runs:
        g, w = fitter._pairs(runs[0], prepared[0], moving_only=False)
        example = (g @ matrix.T @ prepared[0][0].axis, w @ prepared[0][0].axis)
    return np.concatenate(errors), example


def mag_errors(runtime: cf.SensorCalibration, reference: GimbalReference, counts: np.ndarray):
    """Per-sample distance between the run-time magnetometer calibration and the gimbal reference."""
    return np.linalg.norm(runtime.apply(counts) - reference.transform(counts), axis=1)


def write_report(*, cal_path: str, out: str, sensor: int | None = None,
                 accel_path: str | None = None, runs: list[tuple[str, str]] = (),
                 mag_path: str | None = None,
                 gimbal: list[tuple[str, str, str]] = ()) -> list[str]:
    """``hmi calibrate report``: a Table-1-style report (report.md) with plots in ``out``, from
    whichever recordings are given."""
    cal = cf.load(cal_path)
    os.makedirs(out, exist_ok=True)
    rows, lines, figures = [], [], []
    plt = pyplot()
    if accel_path:
        acc = cal.require("accelerometer", cal_path, "hmi calibrate accel")
        rec = read_recording(accel_path, sensor, cal.count_format)
        err, means = accel_errors(acc, rec)
        rows += [("Acc. mean error (m/s²)", err.mean()), ("Acc. error std. dev. (m/s²)", err.std())]
        fig, ax = plt.subplots(1, 2, figsize=(10, 4))
        up = means / np.linalg.norm(means, axis=1, keepdims=True)
        ax[0].scatter(np.degrees(np.arctan2(up[:, 1], up[:, 0])),
                      np.degrees(np.arcsin(np.clip(up[:, 2], -1, 1))))
        ax[0].set(xlabel="azimuth of gravity (deg)", ylabel="elevation (deg)",
                  title="pose coverage", xlim=(-180, 180), ylim=(-90, 90))
        ax[1].bar(range(len(means)), 1000 * (np.linalg.norm(means, axis=1) - 9.81))
        ax[1].set(xlabel="pose", ylabel="|a| - g (mm/s²)", title="pose residuals")
        figures.append(_save(fig, out, "accel_poses.png"))
    if runs:
        cal.require("gyroscope", cal_path, "hmi calibrate gyro")
        runs = [PendulumRun(read_recording(r, sensor, cal.count_format), read_encoder(e)) for r, e in runs]
        err, example = gyro_errors(cal, runs)
        rows += [("Gyro mean error (°/s)", err.mean()), ("Gyro error std. dev. (°/s)", err.std())]
        fig, ax = plt.subplots(figsize=(10, 4))
        ax.plot(example[1], label="encoder rate about the axis")
        ax.plot(example[0], label="calibrated gyroscope about the axis", alpha=0.7)
        ax.set(xlabel="sample", ylabel="deg/s", title="pendulum alignment (first run)")
        ax.legend()
        figures.append(_save(fig, out, "gyro_pendulum.png"))
    if mag_path:
        mag = cal.require("magnetometer", cal_path, "hmi calibrate mag")
        counts = read_recording(mag_path, sensor, cal.count_format).group("mag")
        if gimbal:
            runs = []
            for mounting, rec_path, enc_path in gimbal:
                rec, enc = read_recording(rec_path, sensor, cal.count_format), read_encoder(enc_path)
                runs.append(GimbalRun(rec.t_s, rec.group("mag"), enc.t_s, enc.angle_deg, mounting))
            err = mag_errors(mag, GimbalReference().fit(runs), counts)
            rows += [("Mag. mean error", err.mean()), ("Mag. error std. dev.", err.std())]
        else:
            lines.append("no --gimbal runs: the magnetometer rows need the precision reference")
        m = mag.apply(counts)
        m /= np.linalg.norm(m, axis=1, keepdims=True)
        fig, ax = plt.subplots(figsize=(5, 4))
        ax.scatter(np.degrees(np.arctan2(m[:, 1], m[:, 0])),
                   np.degrees(np.arcsin(np.clip(m[:, 2], -1, 1))), s=2)
        ax.set(xlabel="azimuth of the field (deg)", ylabel="elevation (deg)",
               title="magnetometer coverage", xlim=(-180, 180), ylim=(-90, 90))
        figures.append(_save(fig, out, "mag_coverage.png"))
    if not rows:
        raise CalibrationError("nothing to report: give --accel, --run or --mag (with --gimbal)")
    table = ["| metric | this WISP | paper WISP 3 | 4 | 5 | 6 |", "|---|---|---|---|---|---|"]
    for name, value in rows:
        paper = " | ".join(f"{v:g}" for v in PAPER_TABLE_1[name])
        table.append(f"| {name} | {value:.4g} | {paper} |")
    text = [f"# Calibration report for {cal_path}", "", *table, "",
            *(f"![{f}]({f})" for f in figures), ""]
    atomic_write(os.path.join(out, "report.md"), ["\n".join(text)])
    return [*table, *lines, f"wrote {os.path.join(out, 'report.md')} and {len(figures)} plots"]


def _save(fig, folder: str, name: str) -> str:
    save(fig, os.path.join(folder, name))
    return name
