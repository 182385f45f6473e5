"""The calibration commands, wired: read inputs, fit, store, say what happened.

Each job returns the lines it wants printed; the command line prints them.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hmi.calibration import calibration_file as cf
from hmi.calibration.accelerometer import (
    EightParameterCalibrator,
    NineParameterCalibrator,
    check_poses,
    find_poses,
)
from hmi.calibration.apply import CALIBRATED_COLUMNS, calibrate_recording
from hmi.calibration.gyro_from_poses import PoseGyroCalibrator
from hmi.calibration.gyroscope import PendulumCalibrator, PendulumRun
from hmi.calibration.magnetometer import (
    EllipsoidCalibrator,
    MinMaxCalibrator,
    align_to_accelerometer,
)
from hmi.calibration.noise import NoiseFigures, pose_noise
from hmi.calibration.recording_csv import read_encoder, read_recording
from hmi.errors import CalibrationError, OutputFileError
from hmi.files import atomic_write, check_output, same_file
from hmi.io.counts import WISP_COUNTS, CountFormat

MAX_MISS_DEG = 25.0


@dataclass(frozen=True)
class Storing:
    """How a procedure may store its fit: ``force`` replaces an existing ``--out`` that is not
    the file being extended; ``keep_worse`` stores a fit worse than (or made another way than)
    the stored one; ``accept_poor_fit`` stores one past its quality limit."""

    force: bool = False
    keep_worse: bool = False
    accept_poor_fit: bool = False


def start_file(out: str, base: str | None, inputs: list[str], storing: Storing) -> cf.WispCalibration:
    """What the new file builds on: ``--cal`` when given, else the existing ``--out`` (the file
    is extended in place, keeping its previous version). Checked before any work: ``--out``
    is none of the inputs, its folder exists, and an existing ``--out`` that is not the file
    being extended is replaced only with ``force``; a file there that is not a calibration
    file is never taken for one."""
    check_output(out, force=True, inputs=inputs)
    extending = base is None or same_file(base, out)
    if os.path.lexists(out) and not extending and not storing.force:
        raise OutputFileError(f"{out} exists already and is not the --cal file being extended: "
                              f"choose another --out, give --cal {out} to extend it, or add "
                              "--force to replace it")
    if base and not extending:
        return cf.load(base)
    if os.path.exists(out):
        try:
            return cf.load(out)
        except CalibrationError:
            if not storing.force or base:
                raise
            return cf.WispCalibration()
    return cf.load(base) if base else cf.WispCalibration()


def count_format(cal: cf.WispCalibration, given: CountFormat | None) -> CountFormat:
    """The counts' width and sign: as given (``--bits``, ``--signed``, then stored in the file),
    else as the calibration file says (a WISP's 12-bit unsigned when it says nothing). A file
    made for other counts is not extended with these."""
    if given is None:
        return cal.count_format
    if cal.counts is not None and cal.count_format != given:
        raise CalibrationError(f"the calibration file is for {cal.count_format.describe()} counts, "
                               f"not {given.describe()}: leave out --bits/--signed, or start a new --out")
    cal.counts = given.to_dict() if given != WISP_COUNTS else cal.counts
    return given


def claim_sensor(cal: cf.WispCalibration, rec, cal_path: str, rec_path: str) -> None:
    """A calibration file belongs to one sensor: a recording of another is refused, both ids
    named; a file that names none takes the recording's."""
    if rec.sensor_id is None:
        return
    if cal.sensor_id is not None and int(cal.sensor_id) != int(rec.sensor_id):
        raise CalibrationError(
            f"{cal_path} is sensor {cal.sensor_id}'s calibration, but {rec_path} is sensor "
            f"{rec.sensor_id}: use sensor {rec.sensor_id}'s file (or a new --out), or pick sensor "
            f"{cal.sensor_id} with --sensor")
    cal.sensor_id = rec.sensor_id


def calibrate_accel(rec_path: str, out: str, *, sensor: int | None, model: str,
                    gravity_mps2: float, storing: Storing, base: str | None = None,
                    settings_for: Callable[[NoiseFigures], dict] | None = None,
                    counts: CountFormat | None = None) -> list[str]:
    """``hmi calibrate accel``: find the still poses in one recording, fit the 8- and 9-parameter
    models, store the chosen one in the calibration file. With ``settings_for``, the white
    noise within the poses and the settings it gives are stored with it (in the same write),
    unless the file holds a measurement from a long still recording."""
    cal = start_file(out, base, [rec_path], storing)
    rec = read_recording(rec_path, sensor, count_format(cal, counts))
    claim_sensor(cal, rec, base or out, rec_path)
    poses = find_poses(rec)
    coverage = check_poses(poses, rec_path, min_poses=9 if model == "9" else 8)
    fits = {"8": EightParameterCalibrator(gravity_mps2).fit(poses.mean_counts, poses.zero_counts),
            "9": NineParameterCalibrator(gravity_mps2).fit(poses.mean_counts)}
    chosen = fits[model]
    section = cf.SensorCalibration(
        bias_counts=chosen.bias_counts_, matrix=chosen.matrix_, unit="m/s^2",
        model=chosen.model, residual_rms=chosen.residual_rms_mps2,
        provenance=cf.provenance(
            f"{coverage['n_poses']} static poses found in one recording", [rec_path],
            gravity_mps2=gravity_mps2, coverage=coverage,
            pose_residuals_mps2=chosen.residuals_mps2_.tolist(),
            compared={f.model: f.residual_rms_mps2 for f in fits.values()}))
    noise_lines = []
    if settings_for is not None:
        if cal.noise and cal.noise.get("gyro_rate_walk_dps_per_sqrt_s") is not None:
            noise_lines = ["(the noise measured on a long still recording is kept)"]
        else:
            with_new = cf.WispCalibration(cal.sensor_id, {**cal.sections, "accelerometer": section})
            noise = pose_noise(with_new, rec, poses.intervals, rec_path)
            if noise is not None:
                cal.noise, cal.fusion = noise.to_dict(), settings_for(noise)
                noise_lines = [f"settings from {cal.fusion['source']}"]
    cf.save(out, cal, "accelerometer", section, keep_worse=storing.keep_worse,
            accept_poor_fit=storing.accept_poor_fit)
    lines = [f"{coverage['n_poses']} still poses; {chosen.model}: residual "
             f"{chosen.residual_rms_mps2 * 1000:.2f} mm/s^2 RMS over the poses"]
    for f in fits.values():
        if f is not chosen:
            lines.append(f"(the {f.model} model: {f.residual_rms_mps2 * 1000:.2f} mm/s^2)")
    lines.append(f"wrote the accelerometer calibration to {out}")
    return lines + noise_lines


def calibrate_gyro(cal_path: str, runs: list[tuple[str, str]], out: str, *,
                   sensor: int | None, storing: Storing, poses_path: str | None = None,
                   counts: CountFormat | None = None) -> list[str]:
    """``hmi calibrate gyro``: fit the gyroscope against pendulum runs (or, with ``poses_path``,
    from still poses with moves between) and store it."""
    cal = start_file(out, cal_path, [poses_path or "", *(p for run in runs for p in run)], storing)
    acc = cal.require("accelerometer", cal_path, "hmi calibrate accel")
    fmt = count_format(cal, counts)
    if poses_path:
        rec = read_recording(poses_path, sensor, fmt)
        claim_sensor(cal, rec, cal_path, poses_path)
        fit = PoseGyroCalibrator(acc).fit(rec)
        section = fit.calibration([poses_path])
        what = f"{fit.n_moves_} moves between still poses (no pendulum)"
    else:
        if not runs:
            raise CalibrationError("give pendulum runs (--run REC.csv ENC.csv, repeated) or "
                                   "--poses REC.csv for the equipment-free method")
        pendulum = [PendulumRun(read_recording(r, sensor, fmt), read_encoder(e)) for r, e in runs]
        for (r, _), run in zip(runs, pendulum):
            claim_sensor(cal, run.recording, cal_path, r)
        fit = PendulumCalibrator(acc).fit(pendulum)
        section = fit.calibration([p for run in runs for p in run])
        what = f"{len(runs)} pendulum runs"
    cf.save(out, cal, "gyroscope", section, keep_worse=storing.keep_worse,
            accept_poor_fit=storing.accept_poor_fit)
    return [f"{what}: residual {section.residual_rms:.3f} deg/s RMS",
            f"wrote the accelerometer and gyroscope calibration to {out}"]


def calibrate_mag(rec_path: str, cal_path: str | None, out: str, *, sensor: int | None,
                  method: str, align_path: str | None, storing: Storing) -> list[str]:
    """``hmi calibrate mag``: fit the magnetometer (ellipsoid, or min/max), optionally aligned to
    the accelerometer's axes, and store it."""
    cal = start_file(out, cal_path, [rec_path, align_path or ""], storing)
    rec = read_recording(rec_path, sensor, cal.count_format)
    claim_sensor(cal, rec, cal_path or out, rec_path)
    counts = rec.group("mag")
    fit = MinMaxCalibrator().fit(counts) if method == "minmax" else EllipsoidCalibrator().fit(counts)
    worst = max(fit.coverage_, key=fit.coverage_.get)
    if fit.coverage_[worst] > MAX_MISS_DEG:
        raise CalibrationError(
            f"{rec_path}: {worst} came only within {fit.coverage_[worst]:.0f} degrees of magnetic "
            f"north (at most {MAX_MISS_DEG:.0f} allowed): rotate again, pointing every axis "
            "north and south along the field, which dips steeply")
    matrix, lines = fit.matrix_, []
    alignment = None
    acc = cal.get("accelerometer")
    if align_path and acc is None:
        raise CalibrationError("aligning needs the accelerometer calibration: give --cal "
                               "with one (hmi calibrate accel)")
    if acc is not None and align_path:
        poses_rec = read_recording(align_path, sensor, cal.count_format)
        poses = find_poses(poses_rec)
        up = np.array([acc.apply(poses_rec.group("acc")[a:b]).mean(axis=0) for a, b in poses.intervals])
        mu = np.array([fit.transform(poses_rec.group("mag")[a:b]).mean(axis=0)
                       for a, b in poses.intervals])
        rotation, cos_dip = align_to_accelerometer(mu, up)
        matrix = rotation @ matrix
        alignment = {"poses": len(up), "source": align_path,
                     "rotation_deg": float(np.degrees(np.arccos(np.clip((np.trace(rotation) - 1) / 2, -1, 1)))),
                     "dip_deg": float(np.degrees(np.arcsin(-cos_dip)))}
        lines.append(f"aligned to the accelerometer with {len(up)} still poses: turned by "
                     f"{alignment['rotation_deg']:.2f} degrees; dip {alignment['dip_deg']:.1f} degrees")
    coverage = fit.coverage_
    section = cf.SensorCalibration(
        bias_counts=fit.bias_counts_, matrix=matrix, unit="normalised", model=fit.model,
        residual_rms=fit.residual_rms,
        provenance=cf.provenance("run-time rotation", [rec_path], coverage_deg=coverage,
                                 alignment=alignment,
                                 sphere_coverage=getattr(fit, "sphere_coverage_", None)))
    cf.save(out, cal, "magnetometer", section, keep_worse=storing.keep_worse,
            accept_poor_fit=storing.accept_poor_fit)
    worst = max(coverage, key=coverage.get)
    lines.insert(0, f"{fit.model}: |m| residual {fit.residual_rms:.4f} RMS; closest approach "
                 "to north per axis: " + ", ".join(f"{k} {v:.1f} deg" for k, v in coverage.items()))
    if coverage[worst] > 10:
        lines.append(f"{worst} never came within 10 degrees of magnetic north: rotate again, "
                     "pointing that axis north, for a better fit")
    lines.append(f"wrote the magnetometer calibration to {out}")
    return lines


def apply_calibration(cal_path: str, in_path: str, out: str, *, sensor: int | None) -> list[str]:
    """``hmi calibrate apply``: a recording's columns plus the calibrated ones, written to ``out``."""
    cal = cf.load(cal_path)
    rec = read_recording(in_path, sensor, cal.count_format)
    claim_sensor(cal, rec, cal_path, in_path)
    arrays, notes = calibrate_recording(cal, rec)
    if not arrays:
        raise CalibrationError(f"nothing to calibrate: {cal_path} and {in_path} share no sensor")
    names = [c for section in CALIBRATED_COLUMNS if section in arrays for c in CALIBRATED_COLUMNS[section]]
    values = np.hstack([arrays[s] for s in CALIBRATED_COLUMNS if s in arrays])

    def lines():
        yield ",".join([*rec.header, *names]) + "\n"
        for row, cal_row in zip(rec.rows, values):
            yield ",".join([*row, *(f"{v:.5f}" for v in cal_row)]) + "\n"

    atomic_write(out, lines())
    return [*notes, f"wrote {len(rec.rows)} rows with {', '.join(names)} to {out}"]
