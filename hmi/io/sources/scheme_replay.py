"""Source: a recording log or a byte capture, played back in real time or as fast as possible."""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable

from hmi.errors import SourceError
from hmi.io import hid_capture
from hmi.io.decoder import StreamDecoder
from hmi.io.recording import is_log, read_log
from hmi.io.samples import SampleBlock, SensorCounters, StreamBatch, StreamCounters
from hmi.io.sources.pacing import Pacer

_CAPTURE_CHUNK_BYTES = 4096
_FAST_BATCH_ITEMS = 256
_PROBE_BYTES = 65536
"""A capture must show a WISP packet within its first 64 KiB (a real one does in its first
frames) to be taken for one."""


class ReplaySource:
    """Plays a file through the same pipeline as a live port.

    A log gives back its samples, gaps and link events with their recorded host times
    shifted to now; a byte capture goes through the decoder exactly as bytes from a port."""

    def __init__(self, path: str, *, realtime: bool = True,
                 clock: Callable[[], float] = time.monotonic):
        self.description = f"replay:{path}"
        self.path = path
        self._realtime = realtime
        self._clock = clock
        self._decoder = StreamDecoder()
        self._items: list = []
        self._next = 0
        self._capture: bytes | None = None
        self._capture_pos = 0
        self._pacer: Pacer | None = None
        self._log_counters: StreamCounters | None = None
        self.damaged_bytes = 0
        self._newest_t_s = 0.0
        self._opened = False
        self.devices: dict = {}
        """The devices the log names by sensor id (a game controller's kind, serial and
        calibration, as when it was live); empty for WISPs and byte captures."""

    @property
    def counters(self) -> StreamCounters:
        return self._log_counters or self._decoder.counters

    @property
    def is_capture(self) -> bool:
        return self._capture is not None

    @property
    def finished(self) -> bool:
        if self._capture is not None:
            return self._capture_pos >= len(self._capture)
        return self._next >= len(self._items)

    def open(self) -> None:
        """Read the file; a second call does nothing."""
        if self._opened:
            return
        if not os.path.isfile(self.path):
            raise SourceError(f"no file at {self.path}: give a log from `hmi record` or a "
                              "capture from `hmi simulate --out`")
        self._pacer = Pacer(self._clock, self._realtime)
        if is_log(self.path):
            self._open_log()
        elif hid_capture.is_capture(self.path):
            self._open_hid_capture()
        else:
            try:
                with open(self.path, "rb") as f:
                    capture = f.read()
            except OSError as exc:
                raise SourceError(f"cannot read {self.path} ({exc.strerror}): check its "
                                  "permissions") from None
            probe = StreamDecoder()
            probe.feed(capture[:_PROBE_BYTES], 0.0)
            if not probe.counters.sensors:
                what = "is empty" if not capture else "holds no WISP packets"
                raise SourceError(f"{self.path} {what}: it is neither a wisp-hmi log nor a byte "
                                  "capture of the base station; give a log from `hmi record` or "
                                  "a capture from `hmi simulate --out`")
            self._capture = capture
        self._opened = True

    def _open_log(self) -> None:
        log = read_log(self.path)
        self.damaged_bytes = log.damaged_bytes
        self._set_items(log.blocks, log.gaps, log.links)
        self._log_counters = _counters_from(log.counters)
        if log.reports:
            from hmi.io.device_info import logged_devices

            self.devices = logged_devices(log.meta)

    def _open_hid_capture(self) -> None:
        """A text HID capture of a game controller (docs/sensors.md), decoded as it was read."""
        from hmi.io.device_info import DeviceInfo

        cap = hid_capture.read_capture(self.path)
        self._set_items(cap.blocks, [], [])
        self.devices = {1: DeviceInfo(cap.kind, "", cap.kind, cap.calibration, {})}
        counters = StreamCounters(frames_corrupt=cap.crc_failures, frames_unknown=cap.other_reports)
        counters.sensors[1] = SensorCounters(packets_ok=len(cap.t_s), packets_corrupt=cap.crc_failures)
        self._log_counters = counters

    def _set_items(self, blocks, gaps, links) -> None:
        items = [(float(b.host_t_s[0]), "block", b) for b in blocks if len(b)]
        items += [(g.host_t_s, "gap", g) for g in gaps]
        items += [(link.host_t_s, "link", link) for link in links]
        items.sort(key=lambda item: item[0])
        self._items = items
        self._host0 = items[0][0] if items else 0.0

    def poll(self, timeout_s: float) -> StreamBatch:
        if self._capture is not None:
            return self._poll_capture(timeout_s)
        return self._poll_log(timeout_s)

    def _poll_log(self, timeout_s: float) -> StreamBatch:
        if self.finished:
            return StreamBatch()
        shift = self._pacer.start_s - self._host0
        out = {"block": [], "gap": [], "link": []}
        first = self._items[self._next][0] - self._host0
        if not self._pacer.wait_for(first, timeout_s):
            return StreamBatch()
        now_offset = (self._pacer.now() - self._pacer.start_s) if self._realtime else float("inf")
        while self._next < len(self._items):
            host, kind, obj = self._items[self._next]
            if host - self._host0 > now_offset or (
                    not self._realtime and sum(map(len, out.values())) >= _FAST_BATCH_ITEMS):
                break
            out[kind].append(_shift(obj, shift))
            self._next += 1
        return StreamBatch(tuple(out["block"]), tuple(out["gap"]), tuple(out["link"]))

    def _poll_capture(self, timeout_s: float) -> StreamBatch:
        if self.finished:
            return StreamBatch()
        if self._realtime and self._decoder.counters.sensors:
            # the newest sample so far sets the pace of the next chunk
            if not self._pacer.wait_for(self._newest_t_s, timeout_s):
                return StreamBatch()
        chunk = self._capture[self._capture_pos:self._capture_pos + _CAPTURE_CHUNK_BYTES]
        self._capture_pos += len(chunk)
        batch = self._decoder.feed(chunk, self._pacer.now())
        for block in batch.blocks:
            self._newest_t_s = max(self._newest_t_s, float(block.t_s[-1]))
        if self.finished and not self._decoder.counters.sensors:
            raise SourceError(f"{self.path} holds no WISP packets: it is neither a wisp-hmi "
                              "log nor a byte capture of the base station")
        return batch

    def close(self) -> None:
        pass


def _shift(obj, shift_s: float):
    return dataclasses.replace(obj, host_t_s=obj.host_t_s + shift_s)


def _counters_from(snapshots: list[dict]) -> StreamCounters | None:
    """The recorded counters as of the last snapshot in the log."""
    if not snapshots:
        return None
    last = snapshots[-1]
    return StreamCounters(
        bytes_in=last["bytes_in"], bytes_discarded=last["bytes_discarded"],
        frames_corrupt=last["frames_corrupt"], frames_unknown=last["frames_unknown"],
        sensors={int(k): SensorCounters(**v) for k, v in last["sensors"].items()},
    )


def decode_capture(path: str) -> tuple[list[SampleBlock], StreamCounters]:
    """Every sample in a byte capture, decoded as fast as possible."""
    source = ReplaySource(path, realtime=False)
    source.open()
    if not source.is_capture:
        raise SourceError(f"{path} is a log, not a byte capture")
    blocks = []
    while not source.finished:
        blocks.extend(source.poll(0.0).blocks)
    return blocks, source.counters

