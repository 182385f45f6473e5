"""Applying a calibration: raw counts to m/s^2, deg/s and unit field, offline and live.

The gyroscope's bias is the one thing a stored calibration cannot know (it wanders): as
the paper does in the field, a recording or stream that starts at rest takes its bias from
that rest, and while in use :class:`RestBiasTracker` follows it whenever the sensor is
still. Without a rest at the start, the stored bias is used and the notes say so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hmi.calibration.bias_tracker import BiasTrackerSettings, RestBiasTracker, tracker_settings
from hmi.calibration.calibration_file import WispCalibration
from hmi.calibration.gyroscope import rest_at_start
from hmi.calibration.recording_csv import RawRecording
from hmi.errors import CalibrationError
from hmi.io.protocol import SAMPLE_RATE_HZ
from hmi.io.samples import SampleBlock

CALIBRATED_COLUMNS = {
    "accelerometer": ("acc_x_mps2", "acc_y_mps2", "acc_z_mps2"),
    "gyroscope": ("gyro_x_dps", "gyro_y_dps", "gyro_z_dps"),
    "magnetometer": ("mag_x_norm", "mag_y_norm", "mag_z_norm"),
}
_GROUP = {"accelerometer": slice(0, 3), "gyroscope": slice(3, 6), "magnetometer": slice(6, 9)}


def calibrate_recording(cal: WispCalibration, rec: RawRecording,
                        track_gyro_bias: bool = True) -> tuple[dict[str, np.ndarray], list[str]]:
    """Calibrated (n, 3) arrays per section present in both the file and the recording,
    and notes for the user."""
    out, notes = {}, []
    groups = {"accelerometer": "acc", "gyroscope": "gyro", "magnetometer": "mag"}
    for section, group in groups.items():
        sc = cal.get(section)
        if sc is None:
            notes.append(f"no {section} calibration: its columns are left out")
            continue
        if not rec.has(group):
            notes.append(f"the recording has no {group} columns: no {section} output")
            continue
        counts = rec.group(group)
        if section != "gyroscope":
            out[section] = sc.apply(counts)
            continue
        try:
            a, b = rest_at_start(rec)
            bias = counts[a:b].mean(axis=0)
            notes.append(f"gyroscope bias from the rest in the first {rec.t_s[b - 1] - rec.t_s[0]:.1f} s")
            from_rest = False
        except CalibrationError:
            bias, from_rest = sc.bias_counts, True
            notes.append("the recording does not start at rest: the stored gyroscope bias is "
                         "used until the first still second (start recordings with 3 s of rest)")
        if track_gyro_bias:
            tracker = RestBiasTracker(bias, sc.counts_per_unit, tracker_settings(cal.fusion),
                                      from_first_rest=from_rest)
            acc = cal.get("accelerometer")
            biases = tracker.update(rec.t_s, counts, acc.apply(rec.group("acc"))
                                    if acc is not None and rec.has("acc") else None)
            out[section] = np.einsum("ij,nj->ni", sc.matrix, counts - biases)
        else:
            out[section] = sc.apply(counts, bias)
    return out, notes


@dataclass(frozen=True)
class CalibratedBlock:
    """One sensor's samples in physical units (sensor = accelerometer frame)."""

    sensor_id: int
    t_s: np.ndarray
    """(n,) float64 sensor clock, seconds."""
    host_t_s: np.ndarray
    """(n,) float64 host monotonic seconds."""
    acc_mps2: np.ndarray
    """(n, 3) float64 specific force, m/s^2."""
    gyro_dps: np.ndarray
    """(n, 3) float64 angular rate, deg/s."""
    mag_norm: np.ndarray | None
    """(n, 3) float64 unit field (|m| = 1, towards magnetic north), or None when the
    magnetometer is not calibrated (or the sensor has none)."""
    rate_hz: float = SAMPLE_RATE_HZ
    """The sensor's nominal sample rate, Hz (from its SampleBlock)."""

    def __post_init__(self) -> None:
        _check_rows("CalibratedBlock", len(self.t_s), t_s=(self.t_s, 1), host_t_s=(self.host_t_s, 1),
                    acc_mps2=(self.acc_mps2, 3), gyro_dps=(self.gyro_dps, 3),
                    mag_norm=(self.mag_norm, 3))


def _check_rows(what: str, n: int, **arrays) -> None:
    """Every array (or None) has n rows of the given width (1: a plain (n,) vector)."""
    for name, (a, width) in arrays.items():
        if a is None:
            continue
        want = (n,) if width == 1 else (n, width)
        if a.shape != want:
            raise ValueError(f"{what}.{name} must have shape {want}, not {a.shape}")


class StreamCalibrator:
    """The live calibration stage: SampleBlock in, CalibratedBlock out, per sensor.

    The gyroscope bias starts from the stored one, is replaced by the first still second
    of the stream, and is tracked at rest from then on."""

    def __init__(self, calibrations: dict[int, WispCalibration],
                 tracker: BiasTrackerSettings | None = None):
        """The tracker's settings: ``tracker`` for every sensor, else those each sensor's
        calibration file holds (docs/fusion.md)."""
        self._cals = calibrations
        self._tracker_settings = tracker
        self._trackers: dict[int, RestBiasTracker] = {}

    def process(self, block: SampleBlock) -> CalibratedBlock | None:
        cal = self._cals.get(block.sensor_id)
        if cal is None:
            return None
        acc_cal, gyro_cal = cal.get("accelerometer"), cal.get("gyroscope")
        if acc_cal is None or gyro_cal is None:
            raise CalibrationError(f"the calibration of sensor {block.sensor_id} lacks the "
                                   "accelerometer or gyroscope: calibrate both")
        tracker = self._trackers.get(block.sensor_id)
        if tracker is None:
            tracker = self._trackers[block.sensor_id] = RestBiasTracker(
                gyro_cal.bias_counts, gyro_cal.counts_per_unit,
                self._tracker_settings or tracker_settings(cal.fusion), from_first_rest=True)
        counts = block.counts.astype(float)
        acc = acc_cal.apply(counts[:, 0:3])
        bias = tracker.update(block.t_s, counts[:, 3:6], acc, rate_hz=block.rate_hz)
        mag_cal = cal.get("magnetometer") if block.has_magnetometer else None
        return CalibratedBlock(
            sensor_id=block.sensor_id, t_s=block.t_s, host_t_s=block.host_t_s,
            acc_mps2=acc,
            gyro_dps=(counts[:, 3:6] - bias) @ gyro_cal.matrix.T,
            mag_norm=mag_cal.apply(counts[:, 6:9]) if mag_cal else None,
            rate_hz=block.rate_hz,
        )


def calibrated_columns(blocks: list[SampleBlock], cals: dict[int, WispCalibration]
                       ) -> tuple[tuple[str, ...], list[np.ndarray], list[str]]:
    """Calibrated columns for an export, per block: (column names, one (n, 9) float array
    per block, notes). Each sensor takes its own calibration; sensors without one (or
    sections a file lacks) get NaN."""
    from hmi.io.recording import join_blocks

    columns = tuple(c for names in CALIBRATED_COLUMNS.values() for c in names)
    per_sensor, notes = {}, []
    for sid, cal in cals.items():
        mine = [b for b in blocks if b.sensor_id == sid]
        if not mine:
            notes.append(f"sensor {sid} (from its calibration file) is not in the recording")
            continue
        joined = join_blocks(mine, sid)
        rec = RawRecording.from_counts(f"sensor {sid}", joined.t_s, joined.counts, cal.count_format)
        arrays, cal_notes = calibrate_recording(cal, rec)
        notes += [f"sensor {sid}: {note}" for note in cal_notes]
        values = np.full((len(joined), len(columns)), np.nan)
        for section, names in CALIBRATED_COLUMNS.items():
            if section in arrays:
                at = columns.index(names[0])
                values[:, at:at + 3] = arrays[section]
        per_sensor[sid] = iter(np.split(values, np.cumsum([len(b) for b in mine])[:-1]))
    extra = [next(per_sensor[b.sensor_id]) if b.sensor_id in per_sensor
             else np.full((len(b), len(columns)), np.nan) for b in blocks]
    return columns, extra, notes
