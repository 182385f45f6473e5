"""Gesture datasets (docs/recognition.md): a folder of takes and labelled streams.

    DATASET/<label>/<any>.csv               one performance of <label> per file
    DATASET/streams/<name>.csv              a continuous recording
    DATASET/streams/<name>.labels.csv       start_s,end_s,label (unlabelled time is rest)
    DATASET/unlabelled/<name>.csv           ordinary use, its gestures not labelled (self-training)

Every CSV: a header, ``t_s`` (seconds, increasing), then named numeric channels. ``rest``
(a label folder, or unlabelled stream time) is the null class.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from hmi.calibration.recording_csv import check_time, numeric_columns, read_table, rows_of_sensor
from hmi.errors import CalibrationError
from hmi.recognition.features import RecognitionError

REST = "rest"
UNLABELLED = "unlabelled"
"""The folder of recordings of ordinary use (not a gesture's takes)."""
MIN_TAKES = 3


@dataclass(frozen=True)
class Recording:
    """A CSV recording: its time (s), the samples and the channel names."""

    path: str
    t_s: np.ndarray
    """(n,) float64 seconds."""
    x: np.ndarray
    """(n, c) float64 in ``channels`` order."""
    channels: tuple[str, ...]

    def between(self, a_s: float, b_s: float, path: str) -> "Recording":
        """Its samples from ``a_s`` to ``b_s`` (both included; none, if none lies there), time
        from 0, named ``path``."""
        sel = (self.t_s >= a_s) & (self.t_s <= b_s)
        t = self.t_s[sel]
        return Recording(path, t - (t[0] if len(t) else 0.0), self.x[sel], self.channels)


@dataclass(frozen=True)
class Take:
    """One gesture take of a dataset: its label and recording."""

    label: str
    recording: Recording


@dataclass(frozen=True)
class Stream:
    """One continuous stream of a dataset with its labelled gestures (``.labels.csv``)."""

    name: str
    recording: Recording
    events: list[tuple[float, float, str]]
    """(start_s, end_s, label) of each gesture; everything else is rest."""


@dataclass
class GestureDataset:
    """A gesture dataset folder: takes per label, streams, and recordings of ordinary use whose
    gestures nobody labelled (``unlabelled``: training.selftrain adapts the model to them)."""

    folder: str
    takes: list[Take] = field(default_factory=list)
    streams: list[Stream] = field(default_factory=list)
    unlabelled: list[Recording] = field(default_factory=list)

    @property
    def gestures(self) -> list[str]:
        return sorted({t.label for t in self.takes if t.label != REST} |
                      {e[2] for s in self.streams for e in s.events if e[2] != REST})

    def performances(self) -> dict[str, int]:
        """How many performances of each gesture it holds: its takes and its streams' labelled ones."""
        counts: dict[str, int] = {}
        for label in [t.label for t in self.takes] + [e[2] for s in self.streams for e in s.events]:
            if label != REST:
                counts[label] = counts.get(label, 0) + 1
        return counts

    @property
    def recordings(self) -> list[Recording]:
        return [t.recording for t in self.takes] + [s.recording for s in self.streams]

    @property
    def channels(self) -> list[str]:
        """Channels present in every recording, in the first recording's order."""
        recs = self.recordings
        common = set(recs[0].channels).intersection(*(r.channels for r in recs[1:]))
        return [c for c in recs[0].channels if c in common]


def read_csv_recording(path: str, sensor: int | None = None) -> Recording:
    """Read a CSV recording (``t_s`` then channels; one sensor's rows, picked as every command
    picks them); errors name the file and line."""
    try:
        header, rows = read_table(path)
        if header[0] != "t_s":
            raise RecognitionError(f"{path}: the first column must be t_s (seconds)")
        rows, _ = rows_of_sensor(path, header, rows, sensor)
        names = [h for i, h in enumerate(header) if i and h and h not in ("label", "sensor")
                 and any(len(r) > i and r[i].strip() for r in rows)]  # empty columns left out
        if not names:
            raise RecognitionError(f"{path} has no data columns beside t_s: give a recording with "
                                   "acc_*_mps2 and gyro_*_dps columns (hmi calibrate apply writes them)")
        values = numeric_columns(path, header, rows, ["t_s", *names])
        check_time(path, values["t_s"])
    except CalibrationError as exc:  # the CSV readers' messages already say what to do
        raise RecognitionError(str(exc)) from None
    return Recording(path, values.pop("t_s"), np.column_stack([values[n] for n in names]),
                     tuple(names))


def load_dataset(folder: str, min_takes: int = MIN_TAKES) -> GestureDataset:
    """Read a dataset folder (``<label>/*.csv`` takes, ``streams/``), with at least ``min_takes``
    takes per gesture."""
    if not os.path.isdir(folder):
        raise RecognitionError(f"no dataset folder at {folder}: give a folder with one "
                               "sub-folder of takes per gesture (docs/recognition.md)")
    data = GestureDataset(folder)
    for entry in sorted(os.listdir(folder)):
        path = os.path.join(folder, entry)
        if not os.path.isdir(path) or entry.startswith("."):
            continue
        if entry == "streams":
            for name in sorted(os.listdir(path)):
                if name.endswith(".csv") and not name.endswith(".labels.csv"):
                    data.streams.append(_stream(os.path.join(path, name)))
            continue
        if entry == UNLABELLED:
            data.unlabelled += [read_csv_recording(os.path.join(path, name))
                                for name in sorted(os.listdir(path)) if name.endswith(".csv")]
            continue
        files = sorted(f for f in os.listdir(path) if f.endswith(".csv"))
        if not files:
            raise RecognitionError(f"the label {entry!r} has no takes ({path} holds no .csv "
                                   "files): record takes, or remove the folder")
        data.takes += [Take(entry, read_csv_recording(os.path.join(path, f))) for f in files]
    if not data.takes and not data.streams:
        raise RecognitionError(f"{folder} holds no takes: add DATASET/<gesture>/<take>.csv files")
    counts = {g: sum(t.label == g for t in data.takes) for g in data.gestures}
    few = [f"{g} ({n})" for g, n in counts.items() if 0 < n < min_takes]
    if few:
        raise RecognitionError(f"too few takes for {', '.join(few)}: record at least "
                               f"{min_takes} of each gesture")
    return data


def _stream(path: str) -> Stream:
    labels_path = path[:-4] + ".labels.csv"
    events = []
    if os.path.exists(labels_path):
        header, rows = read_table(labels_path)
        if header[:3] != ["start_s", "end_s", "label"]:
            raise RecognitionError(f"{labels_path}: the columns must be start_s,end_s,label")
        for k, row in enumerate(rows):
            try:
                start, end = float(row[0]), float(row[1])
            except (ValueError, IndexError):
                raise RecognitionError(f"{labels_path} line {k + 2}: start_s and end_s must be "
                                       "numbers") from None
            if not end > start:
                raise RecognitionError(f"{labels_path} line {k + 2}: end_s must be after start_s")
            events.append((start, end, row[2].strip()))
    return Stream(os.path.basename(path)[:-4], read_csv_recording(path), events)
