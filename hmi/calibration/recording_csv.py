"""Calibration inputs: CSV recordings of raw counts, and encoder files (docs/calibration.md).

A recording has a header, a first column ``t_s`` (seconds, increasing) and named raw-count
channels from acc_x .. mag_z (any order, extra columns ignored); an optional ``sensor``
column holding several WISPs needs a sensor chosen. An encoder file has ``t_s,angle_deg``.
Every problem is reported with the file and what to do.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass

import numpy as np

from hmi.errors import CalibrationError
from hmi.io.counts import WISP_COUNTS, CountFormat
from hmi.io.protocol import CHANNELS

GROUPS = {"acc": CHANNELS[0:3], "gyro": CHANNELS[3:6], "mag": CHANNELS[6:9]}


@dataclass(frozen=True)
class RawRecording:
    """Raw counts of one sensor from one CSV file."""

    path: str
    t_s: np.ndarray
    """(n,) float64 seconds, strictly increasing."""
    columns: dict[str, np.ndarray]
    """channel name -> (n,) float64 raw counts, for the channels present."""
    header: list[str]
    rows: list[list[str]]
    """The file's rows as text (kept so that ``apply`` can copy the input's columns)."""
    sensor_id: int | None = None
    """The WISP, when the file has a sensor column."""
    counts: CountFormat = WISP_COUNTS
    """How wide the counts are, and whether signed (``--bits``, ``--signed``)."""

    @classmethod
    def from_counts(cls, name: str, t_s: np.ndarray, counts: np.ndarray,
                    fmt: CountFormat = WISP_COUNTS) -> "RawRecording":
        """A recording held in memory: (n, 9) or (n, 6) counts in CHANNELS order (a rig run, a
        log; a 6-axis sensor has no magnetometer columns)."""
        counts = np.asarray(counts)
        return cls(name, np.asarray(t_s, dtype=float),
                   {c: counts[:, i].astype(float) for i, c in enumerate(CHANNELS[:counts.shape[1]])},
                   [], [], counts=fmt)

    @property
    def rate_hz(self) -> float:
        return float(1.0 / np.median(np.diff(self.t_s)))

    def group(self, name: str) -> np.ndarray:
        """(n, 3) counts of 'acc', 'gyro' or 'mag'; an error if any column is missing."""
        missing = [c for c in GROUPS[name] if c not in self.columns]
        if missing:
            raise CalibrationError(
                f"{self.path} has no column {', '.join(missing)}: a recording for this step "
                f"needs {', '.join(GROUPS[name])} (raw counts) after t_s")
        return np.column_stack([self.columns[c] for c in GROUPS[name]])

    def has(self, name: str) -> bool:
        return all(c in self.columns for c in GROUPS[name])

    def clipped(self, name: str) -> np.ndarray:
        """(n,) bool samples where any axis of the group sits at a limit of its counts (0 or
        4095 for a WISP)."""
        x = self.group(name)
        return np.any((x <= self.counts.min) | (x >= self.counts.max), axis=1)


def read_table(path: str) -> tuple[list[str], list[list[str]]]:
    """A CSV file as its header and rows of strings; errors name the file and line."""
    try:
        with open(path, newline="") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            rows = [row for row in reader if row]
    except FileNotFoundError:
        raise CalibrationError(f"no file at {path}: check the path") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise CalibrationError(f"cannot read {path} as CSV ({exc}): give a CSV recording with "
                               "a header line") from None
    if not header:
        raise CalibrationError(f"{path} is empty: give a CSV recording with a header line")
    return [h.strip() for h in header], rows


def numeric_columns(path, header, rows, names):
    """The named columns as float arrays; a clear error for non-numbers and NaN."""
    index = {h: i for i, h in enumerate(header)}
    out = {}
    for name in names:
        col = index[name]
        try:
            values = np.array([float(r[col]) for r in rows])
        except (ValueError, IndexError):
            bad = next(i for i, r in enumerate(rows) if not _is_float(r, col))
            raise CalibrationError(f"{path} line {bad + 2}: column {name} is not a number: "
                                   "fix or remove that line") from None
        if not np.all(np.isfinite(values)):
            line = int(np.flatnonzero(~np.isfinite(values))[0]) + 2
            raise CalibrationError(f"{path} line {line}: {name} is NaN or infinite: remove "
                                   "the bad rows (or record again)")
        out[name] = values
    return out


def _is_float(row, col):
    try:
        float(row[col])
        return True
    except (ValueError, IndexError):
        return False


def check_time(path: str, t_s: np.ndarray) -> None:
    """Refuse a time column that is not finite and strictly increasing, naming the first bad row."""
    if len(t_s) < 2:
        raise CalibrationError(f"{path} has {len(t_s)} samples: record for longer")
    steps = np.diff(t_s)
    if np.any(steps <= 0):
        line = int(np.flatnonzero(steps <= 0)[0]) + 3
        raise CalibrationError(f"{path} line {line}: t_s does not increase: sort the rows by "
                               "time and remove repeated samples")


def rows_of_sensor(path: str, header: list[str], rows: list, sensor: int | None) -> tuple[list, int | None]:
    """The rows of one sensor, the same way for every command that reads a recording: a file
    with a ``sensor`` column of several ids (as ``hmi export`` writes) needs ``--sensor``; with
    one id, that is the sensor. A file without the column is one sensor's (``sensor``, if given,
    names it). Returns the rows and the sensor's id (None when nothing says)."""
    if "sensor" not in header:
        return rows, sensor
    col = header.index("sensor")
    ids = sorted({r[col].strip() for r in rows if len(r) > col}, key=lambda v: (len(v), v))
    if sensor is None:
        if len(ids) > 1:
            raise CalibrationError(f"{path} holds sensors {', '.join(ids)}: choose one with "
                                   "--sensor ID")
        return rows, int(ids[0]) if len(ids) == 1 and ids[0].isdigit() else None
    picked = [r for r in rows if len(r) > col and r[col].strip() == str(sensor)]
    if not picked:
        raise CalibrationError(f"{path} has no rows of sensor {sensor}: it holds {', '.join(ids)}")
    return picked, sensor


def read_recording(path: str, sensor: int | None = None,
                   counts: CountFormat | None = None) -> RawRecording:
    """Read a raw-count recording; ``sensor`` picks one WISP from a multi-sensor file;
    ``counts`` says how wide and whether signed its counts are (default: a WISP's 12-bit
    unsigned); counts outside that range are refused with what to give instead."""
    header, rows = read_table(path)
    if not header or header[0] != "t_s":
        raise CalibrationError(f"{path}: the first column must be t_s (seconds), not "
                               f"{header[0] if header else 'nothing'!r}")
    rows, sensor_id = rows_of_sensor(path, header, rows, sensor)
    present = [c for c in CHANNELS if c in header]
    if not present:
        raise CalibrationError(f"{path} has none of the raw columns {', '.join(CHANNELS)}: "
                               "export raw counts (hmi export) and try again")
    values = numeric_columns(path, header, rows, ["t_s", *present])
    t_s = values.pop("t_s")
    check_time(path, t_s)
    fmt = counts or WISP_COUNTS
    low = min(float(v.min()) for v in values.values())
    high = max(float(v.max()) for v in values.values())
    if low < fmt.min or high > fmt.max:
        hint = "--signed (with --bits N)" if low < 0 and not fmt.signed else "--bits N"
        raise CalibrationError(f"{path}: its counts run from {low:g} to {high:g}, outside "
                               f"{fmt.describe()} counts ({fmt.min} to {fmt.max}): give {hint} for "
                               "its sensor (e.g. --bits 16 --signed for most MEMS chips)")
    return RawRecording(path=path, t_s=t_s, columns=values, header=header, rows=rows,
                        sensor_id=sensor_id, counts=fmt)


@dataclass(frozen=True)
class EncoderRecording:
    """A pendulum encoder's recording: time (s) and angle (deg)."""

    path: str
    t_s: np.ndarray
    """(m,) float64 encoder clock, seconds."""
    angle_deg: np.ndarray
    """(m,) float64."""


def read_encoder(path: str) -> EncoderRecording:
    """Read an encoder file (``t_s,angle_deg``)."""
    header, rows = read_table(path)
    if header[:2] != ["t_s", "angle_deg"]:
        raise CalibrationError(f"{path}: an encoder file has the columns t_s,angle_deg, not "
                               f"{','.join(header[:2])}")
    values = numeric_columns(path, header, rows, ["t_s", "angle_deg"])
    check_time(path, values["t_s"])
    return EncoderRecording(path, values["t_s"], values["angle_deg"])


def write_recording_csv(path: str, t_s: np.ndarray, counts: np.ndarray) -> None:
    """Write a raw recording (t_s + the 9 count columns), atomically."""
    from hmi.files import atomic_write

    lines = [",".join(("t_s", *CHANNELS)) + "\n"]
    lines += [f"{t:.4f}," + ",".join(str(int(v)) for v in row) + "\n"
              for t, row in zip(t_s, counts)]
    atomic_write(path, lines)


def write_encoder_csv(path: str, t_s: np.ndarray, angle_deg: np.ndarray) -> None:
    """Write an encoder file (``t_s,angle_deg``), atomically."""
    from hmi.files import atomic_write

    atomic_write(path, ["t_s,angle_deg\n", *(f"{t:.6f},{a:.5f}\n" for t, a in zip(t_s, angle_deg))])
