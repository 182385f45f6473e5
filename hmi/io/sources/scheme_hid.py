"""Source: a game controller over HID, read live (``hid:[KIND | VID:PID][?serial=S&sensor=N]``).

Reads in the caller's thread: ``poll`` waits for the first report up to its timeout, then takes
whatever else is queued without waiting, so a report reaches the pipeline as soon as it
arrives. A controller that goes away (unplugged, out of range, switched off) is a
``disconnected`` link event; it is looked for again every ``retry_every_s`` and started again
when it is back (the dropout safety releases everything meanwhile). Every report read is also
handed on raw (``StreamBatch.reports``) so that ``hmi record`` logs exactly what came.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from hmi.errors import SourceError
from hmi.io.device_info import DeviceInfo
from hmi.io.hid_decoder import HidDecoder
from hmi.io.hid_link import Controller, Target, find, load_hidapi
from hmi.io.samples import LinkEvent, RawReport, StreamBatch, StreamCounters
from hmi.io.sources import parse_options

_OPTIONS = {"serial": str, "sensor": int}
_MAX_REPORTS_PER_POLL = 256


class HidSource:
    """One controller -> its decoder -> batches of 6-axis samples on the device's clock."""

    finished = False

    def __init__(self, url: str, *, api=None, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep, retry_every_s: float = 0.5):
        spec, _, query = url[len("hid:"):].partition("?")
        options = parse_options(query, _OPTIONS, url)
        self.description = url
        self.url = url
        self.sensor_id = options.get("sensor", 1)
        if not 0 <= self.sensor_id <= 254:
            raise SourceError(f"{url}: sensor must be 0-254")
        self.target = Target.parse(spec, options.get("serial", ""), url)
        self._api = api
        self._clock = clock
        self._sleep = sleep
        self._retry_every_s = retry_every_s
        self._controller: Controller | None = None
        self._decoder: HidDecoder | None = None
        self._links: list[LinkEvent] = []
        self._next_try_s = 0.0
        self._early: list[RawReport] = []
        self.info: DeviceInfo | None = None

    @property
    def counters(self) -> StreamCounters:
        return self._decoder.counters if self._decoder else StreamCounters()

    @property
    def devices(self) -> dict[int, DeviceInfo]:
        """The connected controller by sensor id (once open): kind, serial, factory calibration."""
        return {self.sensor_id: self.info} if self.info else {}

    def open(self) -> None:
        """Find and start the controller; a second call does nothing."""
        if self._controller is not None:
            return
        if self._api is None:
            self._api = load_hidapi()
        self._start()

    def _start(self) -> None:
        info, kind = find(self._api, self.target)
        controller = Controller(self._api, info, kind, self._clock)
        device = controller.open()
        if self.info is not None and (device.kind, device.serial) != (self.info.kind, self.info.serial):
            controller.close()
            raise SourceError(f"another controller ({device.kind} {device.serial}) answered in "
                              f"place of {self.info.kind} {self.info.serial}: name it with "
                              "?serial= to keep to one")
        self._controller, self.info = controller, device
        if self._decoder is None:
            self._decoder = HidDecoder(kind, self.sensor_id)
        switched = ("; switched to full reports, which it keeps until it disconnects"
                    if kind in ("dualshock4-bt", "dualsense-bt") else "")
        self._links.append(LinkEvent("connected", self._clock(), f"{kind} {device.serial or controller.path}: "
                                     f"{device.calibration.source}{switched}"))
        for host, report in controller.early:  # what came while it was answering start-up
            self._decoder.feed(report, host)
            self._early.append(RawReport(self.sensor_id, host, report))
        controller.early.clear()

    def poll(self, timeout_s: float) -> StreamBatch:
        reports, self._early = self._early, []
        if self._controller is None:
            self._reconnect(timeout_s)
        else:
            try:
                wait_ms = max(0, int(timeout_s * 1000))
                while len(reports) < _MAX_REPORTS_PER_POLL:
                    data = self._controller.read(wait_ms)
                    if not data:
                        break
                    host = self._clock()
                    reports.append(RawReport(self.sensor_id, host, data))
                    self._decoder.feed(data, host)
                    wait_ms = 0
            except (OSError, ValueError) as exc:  # hidapi: OSError / ValueError "read error"
                self._controller.close()
                self._controller = None
                self._next_try_s = self._clock() + self._retry_every_s
                self._links.append(LinkEvent("disconnected", self._clock(),
                                             f"{self.info.kind} stopped ({exc}); looking for it again"))
        batch = self._decoder.take() if self._decoder else StreamBatch()
        links, self._links = tuple(self._links), []
        return StreamBatch(batch.blocks, batch.gaps, links, tuple(reports))

    def _reconnect(self, timeout_s: float) -> None:
        now = self._clock()
        if now < self._next_try_s:
            self._sleep(min(timeout_s, self._next_try_s - now))
            return
        try:
            self._start()
        except SourceError:
            self._next_try_s = self._clock() + self._retry_every_s

    def close(self) -> None:
        if self._controller is not None:
            self._controller.close()
            self._controller = None
