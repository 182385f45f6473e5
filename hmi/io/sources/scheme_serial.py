"""Source: the base station on a serial port (or any pyserial URL), read live."""

from __future__ import annotations

import time
from collections.abc import Callable

from hmi.io.decoder import StreamDecoder
from hmi.io.serial_port import RawChunk, SerialReader
from hmi.io.samples import StreamBatch, StreamCounters


class SerialSource:
    """Reader worker -> decoder (in the caller's thread) -> batches."""

    finished = False

    def __init__(self, url: str, *, clock: Callable[[], float] = time.monotonic,
                 retry_every_s: float = 0.1):
        self.description = url
        self._reader = SerialReader(url, clock=clock, retry_every_s=retry_every_s)
        self._decoder = StreamDecoder()
        self._connected_before = False

    @property
    def counters(self) -> StreamCounters:
        return self._decoder.counters

    def open(self) -> None:
        self._reader.open()

    def poll(self, timeout_s: float) -> StreamBatch:
        blocks, gaps, links = [], [], []
        for item in self._reader.get(timeout_s):
            if isinstance(item, RawChunk):
                batch = self._decoder.feed(item.data, item.host_t_s)
                blocks.extend(batch.blocks)
                gaps.extend(batch.gaps)
                continue
            links.append(item)
            if item.kind == "connected":
                if self._connected_before:
                    self._decoder.mark_reconnected()
                self._connected_before = True
        return StreamBatch(tuple(blocks), tuple(gaps), tuple(links))

    def close(self) -> None:
        self._reader.close()
