"""Recordings as CSV for spreadsheets: one row per sample, written atomically."""

from __future__ import annotations

import numpy as np

from hmi.files import atomic_write
from hmi.io.protocol import CHANNELS
from hmi.io.samples import SIX_AXES, SampleBlock

EXPORT_COLUMNS = ("t_s", "sensor", *CHANNELS)
"""The columns of an export with a 9-axis sensor in it; with 6-axis sensors only (game
controllers), the magnetometer's three are left out."""


def channels_of(blocks: list[SampleBlock]) -> tuple[str, ...]:
    """The count columns an export of these blocks has."""
    return SIX_AXES if blocks and all(not b.has_magnetometer for b in blocks) else CHANNELS


def sample_rows(blocks: list[SampleBlock], extra: list[np.ndarray] | None = None):
    """t_s (n,), sensor (n,), counts (n, channels) and the extra (n, k) values of all blocks,
    ordered by time, then sensor (a 6-axis sensor's magnetometer counts are -1 in a 9-axis
    export: written empty)."""
    if not blocks:
        k = extra[0].shape[1] if extra else 0
        return (np.empty(0), np.empty(0, dtype=int), np.empty((0, len(CHANNELS)), dtype=np.uint16),
                np.empty((0, k)))
    width = len(channels_of(blocks))
    index = np.concatenate([b.sample_index for b in blocks])
    t_s = np.concatenate([b.t_s for b in blocks])
    sensor = np.concatenate([np.full(len(b), b.sensor_id) for b in blocks])
    counts = np.concatenate([b.counts.astype(np.int64) if b.counts.shape[1] == width else
                             np.hstack([b.counts, np.full((len(b), width - b.counts.shape[1]), -1)])
                             for b in blocks])
    values = np.concatenate(extra) if extra else np.empty((len(t_s), 0))
    order = np.lexsort((sensor, index))
    return t_s[order], sensor[order], counts[order], values[order]


def write_samples_csv(path: str, blocks: list[SampleBlock], chunk_rows: int = 20000,
                      extra_columns: tuple[str, ...] = (),
                      extra: list[np.ndarray] | None = None) -> int:
    """Write the export CSV (columns EXPORT_COLUMNS, then ``extra_columns`` with one
    (n, k) array per block, NaN written as an empty cell); returns the number of rows."""
    t_s, sensor, counts, values = sample_rows(blocks, extra)
    channels = channels_of(blocks)
    fmt = "%.6f,%d" + ",%d" * len(channels)

    def chunks():
        yield ",".join(("t_s", "sensor", *channels, *extra_columns)) + "\n"
        for a in range(0, len(t_s), chunk_rows):
            b = a + chunk_rows
            table = np.column_stack([t_s[a:b], sensor[a:b], counts[a:b]]).astype(object)
            lines = (fmt % tuple(row) for row in table)
            if (counts[a:b] < 0).any() and channels == CHANNELS:  # a 6-axis sensor among 9-axis ones
                lines = (line.replace(",-1,-1,-1", ",,,") if line.endswith(",-1,-1,-1") else line
                         for line in lines)
            if extra_columns:
                yield "".join(line + "," + ",".join(
                    "" if v != v else f"{v:.5f}" for v in more) + "\n"
                    for line, more in zip(lines, values[a:b]))
            else:
                yield "".join(line + "\n" for line in lines)

    atomic_write(path, chunks())
    return len(t_s)
