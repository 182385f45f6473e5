"""`hmi fuse IN.csv --out OUT.csv`: orientation, anatomical angles and rates for a recording.

Input: calibrated columns ``t_s, acc_x_mps2.., gyro_x_dps.., [mag_x_norm..]`` (as
``hmi calibrate apply`` writes them), or raw counts with ``--cal``. Any sample rate,
stated (``--rate``) or taken from ``t_s``. Rows with a missing or non-finite value are
skipped and counted; output rows carry flags (docs/fusion.md).
"""

from __future__ import annotations

import numpy as np

from hmi.calibration import calibration_file as cf
from hmi.calibration.apply import CALIBRATED_COLUMNS, CalibratedBlock, calibrate_recording
from hmi.calibration.recording_csv import check_time, read_recording, read_table, rows_of_sensor
from hmi.errors import HmiError
from hmi.files import atomic_write
from hmi.fusion.body import AnatomicalAngles, BodySite, SegmentAlignment
from hmi.fusion.orientation import FLAG_REST, FusionSettings, OrientationEstimator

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


def load_calibrated(path: str, cal_path: str | None, sensor: int | None):
    """A recording's calibrated columns (or raw counts calibrated with ``cal_path``) for one
    sensor."""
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
                np.column_stack([v[c] for c in mag]) if mag[0] in v else None)
    if cal_path is None:
        raise HmiError(f"{path} has no calibrated columns ({', '.join((*acc, *gyro))}): give "
                       "--cal CAL.json to calibrate its raw counts, or run hmi calibrate apply")
    rec = read_recording(path, sensor)
    arrays, _ = calibrate_recording(cf.load(cal_path), rec)
    if "accelerometer" not in arrays or "gyroscope" not in arrays:
        raise HmiError(f"{cal_path} lacks the accelerometer or gyroscope calibration")
    return rec.t_s, arrays["accelerometer"], arrays["gyroscope"], arrays.get("magnetometer")


def fuse_csv(path: str, out: str, *, cal_path: str | None, sensor: int | None,
             rate_hz: float | None, use_mag: bool, site: str) -> list[str]:
    """``hmi fuse``: orientation, angles and rates per sample of a recording, written to ``out``."""
    t_s, acc, gyro, mag = load_calibrated(path, cal_path, sensor)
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
    block = CalibratedBlock(0, t_s, t_s, acc, gyro, mag if use_mag else None, rate_hz=rate)
    estimator = OrientationEstimator(FusionSettings(sample_rate_hz=rate, use_magnetometer=use_mag))
    result = estimator.update(block)
    skipped = len(t_s) - len(result.t_s)
    if skipped:
        notes.append(f"{skipped} rows with a missing or non-finite value were skipped (flag 1)")
    if not len(result.t_s):
        raise HmiError(f"{path}: no row has every value: nothing to fuse")
    angles = AnatomicalAngles(SegmentAlignment.identity(BodySite.named(site)))
    rel = result.t_s - result.t_s[0]
    still = (result.flags & FLAG_REST).astype(bool) & (rel < 10.0)
    neutral = still if still.sum() >= 5 else rel < NEUTRAL_S
    angles.capture_neutral(result.q_wxyz[neutral])
    deg = angles.angles_deg(result.q_wxyz)
    rates = angles.rates_dps(result.gyro_dps)
    columns = ["t_s", "q_w", "q_x", "q_y", "q_z", *(f"{n}_deg" for n in angles.names),
               "rate_x_dps", "rate_y_dps", "rate_z_dps", "flags"]

    def lines():
        yield ",".join(columns) + "\n"
        for i in range(len(result.t_s)):
            yield (f"{result.t_s[i]:.4f}," + ",".join(f"{v:.6f}" for v in result.q_wxyz[i]) + ","
                   + ",".join(f"{v:.3f}" for v in deg[i]) + ","
                   + ",".join(f"{v:.3f}" for v in rates[i]) + f",{int(result.flags[i])}\n")

    atomic_write(out, lines())
    return [*notes, f"wrote {len(result.t_s)} rows ({', '.join(columns[1:])}) to {out}"]
