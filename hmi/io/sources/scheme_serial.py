"""Source: the base station on a serial port (or any pyserial URL), read live."""

from __future__ import annotations

import time
from collections.abc import Callable

from hmi.io.decoder import StreamDecoder
from hmi.io.samples import StreamBatch, StreamCounters
from hmi.io.serial_port import SerialReader


class SerialSource:
    """Reader worker (reads and decodes) -> batches in the caller's thread."""

    finished = False

    def __init__(self, url: str, *, clock: Callable[[], float] = time.monotonic,
                 retry_every_s: float = 0.1):
        self.description = url
        self._decoder = StreamDecoder()
        # the worker decodes as it reads; the decoder is touched by that thread only
        self._reader = SerialReader(
            url, clock=clock, retry_every_s=retry_every_s,
            on_chunk=lambda chunk: self._decoder.feed(chunk.data, chunk.host_t_s),
            on_reconnect=self._decoder.mark_reconnected)

    @property
    def counters(self) -> StreamCounters:
        return self._decoder.counters

    def open(self) -> None:
        self._reader.open()

    def poll(self, timeout_s: float) -> StreamBatch:
        blocks, gaps, links = [], [], []
        for item in self._reader.get(timeout_s):
            if isinstance(item, StreamBatch):
                blocks.extend(item.blocks)
                gaps.extend(item.gaps)
            else:
                links.append(item)
        return StreamBatch(tuple(blocks), tuple(gaps), tuple(links))

    def close(self) -> None:
        self._reader.close()
