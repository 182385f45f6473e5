"""`hmi fuse IN.csv --out OUT.csv`: orientation, anatomical angles and rates for a recording.

Input: calibrated columns ``t_s, acc_x_mps2.., gyro_x_dps.., [mag_x_norm..]`` (as
``hmi calibrate apply`` writes them), or raw counts with ``--cal``. Any sample rate,
stated (``--rate``) or taken from ``t_s``. By default the whole recording is fused looking
ahead (forward and backward); ``--live`` runs the causal filter ``hmi run`` uses. One output
row per input row: a row with a missing or non-finite value has empty estimates and flag 1
(docs/fusion.md). The noise-dependent settings come from the calibration file (``--cal``),
else from the recording's own still start, else the defaults; the job says which.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hmi.calibration import calibration_file as cf
from hmi.calibration.apply import CALIBRATED_COLUMNS, CalibratedBlock, calibrate_recording
from hmi.calibration.bias_tracker import RestBiasTracker
from hmi.calibration.noise import white_noise
from hmi.calibration.recording_csv import check_time, read_recording, read_table, rows_of_sensor
from hmi.errors import HmiError
from hmi.files import atomic_write
from hmi.fusion.body import AnatomicalAngles, BodySite, SegmentAlignment
from hmi.fusion.noise_settings import LIVE_FUSION, ChainSettings, defaults, from_noise
from hmi.fusion.orientation import FLAG_NAN_DROPPED, FLAG_REST, FusionSettings, OrientationEstimator

NEUTRAL_S = 1.0


def _lenient(path, header, rows, names):
    """Columns as floats; empty or bad cells become NaN (they are skipped and counted)."""
    index = {h: i for i, h in enumerate(header)}
    out = {}
    for name in names:
        col = index[name]
        values = np.full(len(rows), np.nan)
        for k, row in enumerate(rows):
            try:
                values[k] = float(row[col])
            except (ValueError, IndexError):
                pass
        out[name] = values
    return out


def chain_settings(t_s, acc, gyro, ok, cal_path: str | None, *, rate_hz: float, use_mag: bool,
                   live: bool) -> tuple[ChainSettings, np.ndarray]:
    """The settings for one recording and the gyroscope bias of its still start (as the
    calibration stage takes it): the calibration file's settings, else those of the still
    start's noise, else the defaults (``source`` says which). Live: the chain of ``hmi run``
    (the bias tracker, the filter without a bias estimate of its own); looking ahead: the
    offline filter, with its own forward-backward bias estimate. ``ok``: the rows with every
    accelerometer and gyroscope value."""
    fusion = dataclasses.replace(LIVE_FUSION if live else FusionSettings(),
                                 sample_rate_hz=rate_hz, use_magnetometer=use_mag)
    cal = cf.load(cal_path) if cal_path else None
    noise, rest = white_noise(t_s[ok], gyro[ok], acc[ok], source="the recording's still start")
    bias = gyro[ok][rest].mean(axis=0) if noise is not None else np.zeros(3)
    if cal is not None and cal.fusion:
        return ChainSettings.from_dict(cal.fusion, fusion), bias
    if noise is not None:
        return from_noise(noise, fusion), bias
    return defaults(fusion, "the defaults (the recording does not start still and no "
                            "calibration file gives the sensor's noise)"), bias


def load_calibrated(path: str, cal_path: str | None, sensor: int | None):
    """A recording's calibrated columns (or raw counts calibrated with ``cal_path``, the
    gyroscope's bias then tracked already, with the file's tracker settings) for one sensor,
    and whether the bias was tracked. A game controller's text HID capture gives its
    factory-calibrated values (docs/sensors.md)."""
    from hmi.io.hid_capture import is_capture, read_capture

    if is_capture(path):
        if cal_path or sensor is not None:
            raise HmiError(f"{path} is a controller capture: it carries its own calibration and "
                           "one device; leave out --cal and --sensor")
        cap = read_capture(path)
        return cap.t_s, cap.acc_mps2, cap.gyro_dps, None, False
    header, rows = read_table(path)
    acc, gyro, mag = (CALIBRATED_COLUMNS[s] for s in ("accelerometer", "gyroscope", "magnetometer"))
    if header[0] != "t_s":
        raise HmiError(f"{path}: the first column must be t_s (seconds)")
    if all(c in header for c in (*acc, *gyro)):
        rows, _ = rows_of_sensor(path, header, rows, sensor)
        names = ["t_s", *acc, *gyro] + ([*mag] if all(c in header for c in mag) else [])
        v = _lenient(path, header, rows, names)
        if mag[0] in v and all(np.isnan(v[c]).all() for c in mag):
            for c in mag:  # empty columns (an export where this sensor has no magnetometer fit)
                del v[c]
        t_s = v["t_s"]
        if np.isnan(t_s).any():
            raise HmiError(f"{path}: some t_s values are missing: every row needs its time")
        check_time(path, t_s)
        return (t_s, np.column_stack([v[c] for c in acc]), np.column_stack([v[c] for c in gyro]),
                np.column_stack([v[c] for c in mag]) if mag[0] in v else None, False)
    if cal_path is None:
        raise HmiError(f"{path} has no calibrated columns ({', '.join((*acc, *gyro))}): give "
                       "--cal CAL.json to calibrate its raw counts, or run hmi calibrate apply")
    cal = cf.load(cal_path)
    rec = read_recording(path, sensor, cal.count_format)
    arrays, _ = calibrate_recording(cal, rec)
    if "accelerometer" not in arrays or "gyroscope" not in arrays:
        raise HmiError(f"{cal_path} lacks the accelerometer or gyroscope calibration")
    return rec.t_s, arrays["accelerometer"], arrays["gyroscope"], arrays.get("magnetometer"), True


def fuse_csv(path: str, out: str, *, cal_path: str | None, sensor: int | None,
             rate_hz: float | None, use_mag: bool, site: str, live: bool = False) -> list[str]:
    """``hmi fuse``: orientation, angles and rates per sample of a recording, written to
    ``out``: looking ahead, or with ``live`` the causal filter of ``hmi run``."""
    t_s, acc, gyro, mag, tracked = load_calibrated(path, cal_path, sensor)
    notes = []
    steps = np.diff(t_s)
    inferred = 1.0 / np.median(steps)
    rate = rate_hz or inferred
    if rate_hz is not None and abs(rate_hz - inferred) > 0.1 * inferred:
        raise HmiError(f"--rate {rate_hz:g} Hz disagrees with the file's sample times "
                       f"({inferred:.1f} Hz): leave --rate out, or give the rate the sensor ran at")
    if rate_hz is None and np.std(steps) / np.median(steps) > 0.2:
        notes.append(f"the sample times are irregular (steps {steps.min() * 1e3:.0f}-"
                     f"{steps.max() * 1e3:.0f} ms): fused at the median rate {rate:.1f} Hz")
    if use_mag and mag is None:
        notes.append("no magnetometer columns: heading is relative to the start and drifts slowly")
    ok = np.isfinite(gyro).all(axis=1) & np.isfinite(acc).all(axis=1)
    chain, bias_dps = chain_settings(t_s, acc, gyro, ok, cal_path, rate_hz=rate, use_mag=use_mag,
                                     live=live)
    if live and not tracked:  # the calibration stage's bias tracker, as hmi run has it
        tracker = RestBiasTracker(bias_dps, 1.0, chain.tracker, from_first_rest=True)
        gyro = gyro.copy()
        gyro[ok] -= tracker.update(t_s[ok], gyro[ok], acc[ok], rate_hz=rate)
    elif not live:
        gyro = gyro - bias_dps
    notes.append(("live: the causal chain of hmi run" if live else
                  "looking ahead: forward and backward over the whole recording")
                 + "; " + chain.describe())
    block = CalibratedBlock(0, t_s, t_s, acc, gyro, mag if use_mag else None, rate_hz=rate)
    estimator = OrientationEstimator(chain.fusion)
    result = estimator.update(block) if live else estimator.smooth(block)
    if not len(result.t_s):
        raise HmiError(f"{path}: no row has every value: nothing to fuse")
    with_mag = ok & np.isfinite(mag).all(axis=1) if use_mag and mag is not None else ok
    rows = np.flatnonzero(with_mag)  # the rows the filter estimated
    skipped = len(t_s) - len(rows)
    if skipped:
        notes.append(f"{skipped} rows with a missing or non-finite value have no estimate (flag 1)")
    angles = AnatomicalAngles(SegmentAlignment.identity(BodySite.named(site)))
    rel = result.t_s - result.t_s[0]
    still = (result.flags & FLAG_REST).astype(bool) & (rel < 10.0)
    neutral = still if still.sum() >= 5 else rel < NEUTRAL_S
    angles.capture_neutral(result.q_wxyz[neutral])
    deg = angles.angles_deg(result.q_wxyz)
    rates = angles.rates_dps(result.gyro_dps)
    flags = result.flags & ~np.uint8(FLAG_NAN_DROPPED)  # per row here: set on rows without one
    columns = ["t_s", "q_w", "q_x", "q_y", "q_z", *(f"{n}_deg" for n in angles.names),
               "rate_x_dps", "rate_y_dps", "rate_z_dps", "flags"]
    blank = "," * 10 + f",{FLAG_NAN_DROPPED}\n"

    def lines():
        yield ",".join(columns) + "\n"
        k = 0
        for i in range(len(t_s)):
            if k >= len(rows) or rows[k] != i:
                yield f"{t_s[i]:.4f}" + blank
                continue
            yield (f"{t_s[i]:.4f}," + ",".join(f"{v:.6f}" for v in result.q_wxyz[k]) + ","
                   + ",".join(f"{v:.3f}" for v in deg[k]) + ","
                   + ",".join(f"{v:.3f}" for v in rates[k]) + f",{int(flags[k])}\n")
            k += 1

    atomic_write(out, lines())
    return [*notes, f"wrote {len(t_s)} rows ({', '.join(columns[1:])}) to {out}"]
