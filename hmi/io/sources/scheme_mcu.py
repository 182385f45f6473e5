"""Source: a microcontroller's IMU on a serial port (``mcu:PORT[?baud=115200&sensor=N]``), in the
wisp-hmi line protocol (:mod:`hmi.io.mcu_serial`), read by the same serial reader as the base
station (a worker thread that survives the port vanishing and coming back)."""

from __future__ import annotations

import time
from collections.abc import Callable

from hmi.errors import SourceError
from hmi.io.device_info import DeviceInfo
from hmi.io.mcu_serial import KIND, McuDecoder
from hmi.io.samples import LinkEvent, RawReport, StreamBatch, StreamCounters
from hmi.io.serial_port import SerialReader
from hmi.io.sources import parse_options

_OPTIONS = {"baud": int, "sensor": int}
_HEADER_WAIT_S = 3.0


class McuSource:
    """The board's lines -> decoder -> batches; every line is also handed on raw (the log)."""

    finished = False

    def __init__(self, url: str, *, clock: Callable[[], float] = time.monotonic):
        port, _, query = url[len("mcu:"):].partition("?")
        options = parse_options(query, _OPTIONS, url)
        if not port:
            raise SourceError(f"{url}: name the board's serial port, e.g. mcu:/dev/ttyACM0?baud=115200")
        self.url, self.description, self.port = url, url, port
        self.sensor_id = options.get("sensor", 1)
        self._clock = clock
        self._decoder = McuDecoder(self.sensor_id, keep_lines=True)
        self._reader = SerialReader(port, baudrate=options.get("baud", 115200), clock=clock,
                                    on_chunk=self._chunk, on_reconnect=self._decoder.mark_reconnected)
        self._waiting: list = []
        self._opened = False
        self.info: DeviceInfo | None = None

    def _chunk(self, chunk) -> StreamBatch:
        self._decoder.feed(chunk.data, chunk.host_t_s)
        batch = self._decoder.take()
        lines, self._decoder.lines = self._decoder.lines, []
        reports = tuple(RawReport(self.sensor_id, host, line) for line, host in lines)
        return StreamBatch(batch.blocks, batch.gaps, (), reports)

    @property
    def counters(self) -> StreamCounters:
        return self._decoder.counters

    @property
    def devices(self) -> dict[int, DeviceInfo]:
        return {self.sensor_id: self.info} if self.info else {}

    def open(self) -> None:
        """Open the port and wait for the board's header (it says the scale); a second call does
        nothing."""
        if self._opened:
            return
        self._reader.open()
        deadline = self._clock() + _HEADER_WAIT_S
        while self._decoder.header is None and self._clock() < deadline:
            self._waiting += self._reader.get(0.1)
        if self._decoder.header is None:
            self._reader.close()
            raise SourceError(f"no wisp-hmi header from {self.port} in {_HEADER_WAIT_S:g} s: flash "
                              "docs/mcu-imu/wisp-hmi-imu.ino on the board and give its baud rate "
                              "(?baud=, 115200 in the sketch)")
        header = self._decoder.header
        self.info = DeviceInfo(KIND, header.chip, f"{header.chip} on {self.port}",
                               header.calibration(), {"header": header.text})
        self._opened = True

    def poll(self, timeout_s: float) -> StreamBatch:
        items, self._waiting = self._waiting + self._reader.get(0.0 if self._waiting else timeout_s), []
        blocks, gaps, links, reports = [], [], [], []
        for item in items:
            if isinstance(item, LinkEvent):
                links.append(item)
            else:
                blocks += item.blocks
                gaps += item.gaps
                reports += item.reports
        return StreamBatch(tuple(blocks), tuple(gaps), tuple(links), tuple(reports))

    def close(self) -> None:
        self._reader.close()
