"""Recordings as CSV for spreadsheets: one row per sample, written atomically."""

from __future__ import annotations

import numpy as np

from hmi.files import atomic_write
from hmi.io.protocol import CHANNELS
from hmi.io.samples import SampleBlock

EXPORT_COLUMNS = ("t_s", "sensor", *CHANNELS)


def sample_rows(blocks: list[SampleBlock], extra: list[np.ndarray] | None = None):
    """t_s (n,), sensor (n,), counts (n, 9) and the extra (n, k) values of all blocks,
    ordered by time, then sensor."""
    if not blocks:
        k = extra[0].shape[1] if extra else 0
        return (np.empty(0), np.empty(0, dtype=int), np.empty((0, len(CHANNELS)), dtype=np.uint16),
                np.empty((0, k)))
    index = np.concatenate([b.sample_index for b in blocks])
    t_s = np.concatenate([b.t_s for b in blocks])
    sensor = np.concatenate([np.full(len(b), b.sensor_id) for b in blocks])
    counts = np.concatenate([b.counts for b in blocks])
    values = np.concatenate(extra) if extra else np.empty((len(t_s), 0))
    order = np.lexsort((sensor, index))
    return t_s[order], sensor[order], counts[order], values[order]


def write_samples_csv(path: str, blocks: list[SampleBlock], chunk_rows: int = 20000,
                      extra_columns: tuple[str, ...] = (),
                      extra: list[np.ndarray] | None = None) -> int:
    """Write the export CSV (columns EXPORT_COLUMNS, then ``extra_columns`` with one
    (n, k) array per block, NaN written as an empty cell); returns the number of rows."""
    t_s, sensor, counts, values = sample_rows(blocks, extra)
    fmt = "%.4f,%d" + ",%d" * len(CHANNELS)

    def chunks():
        yield ",".join((*EXPORT_COLUMNS, *extra_columns)) + "\n"
        for a in range(0, len(t_s), chunk_rows):
            b = a + chunk_rows
            table = np.column_stack([t_s[a:b], sensor[a:b], counts[a:b]]).astype(object)
            if extra_columns:
                yield "".join(fmt % tuple(row) + "," + ",".join(
                    "" if v != v else f"{v:.5f}" for v in more) + "\n"
                    for row, more in zip(table, values[a:b]))
            else:
                yield "".join(fmt % tuple(row) + "\n" for row in table)

    atomic_write(path, chunks())
    return len(t_s)
