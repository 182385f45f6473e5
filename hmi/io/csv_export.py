"""Recordings as CSV for spreadsheets: one row per sample, written atomically."""

from __future__ import annotations

import numpy as np

from hmi.io.atomic_file import atomic_write
from hmi.io.protocol import CHANNELS
from hmi.io.samples import SampleBlock

EXPORT_COLUMNS = ("t_s", "sensor", *CHANNELS)


def sample_rows(blocks: list[SampleBlock]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """t_s (n,), sensor (n,), counts (n, 9) of all blocks, ordered by time, then sensor."""
    if not blocks:
        return np.empty(0), np.empty(0, dtype=int), np.empty((0, len(CHANNELS)), dtype=np.uint16)
    index = np.concatenate([b.sample_index for b in blocks])
    t_s = np.concatenate([b.t_s for b in blocks])
    sensor = np.concatenate([np.full(len(b), b.sensor_id) for b in blocks])
    counts = np.concatenate([b.counts for b in blocks])
    order = np.lexsort((sensor, index))
    return t_s[order], sensor[order], counts[order]


def write_samples_csv(path: str, blocks: list[SampleBlock], chunk_rows: int = 20000) -> int:
    """Write the export CSV (columns EXPORT_COLUMNS); returns the number of rows."""
    t_s, sensor, counts = sample_rows(blocks)
    fmt = "%.4f,%d" + ",%d" * len(CHANNELS)

    def chunks():
        yield ",".join(EXPORT_COLUMNS) + "\n"
        for a in range(0, len(t_s), chunk_rows):
            table = np.column_stack([t_s[a:a + chunk_rows], sensor[a:a + chunk_rows],
                                     counts[a:a + chunk_rows]]).astype(object)
            yield "".join(fmt % tuple(row) + "\n" for row in table)

    atomic_write(path, chunks())
    return len(t_s)
