"""The recording log: everything received, append-only, readable after a crash.

Format (docs/recording-log.md): the 8-byte magic ``WISPLOG1``, then records, each

    b"WR" | type u8 | 0 u8 | length u32 | crc32 u32 of the payload | payload

little-endian. Types: 1 metadata (JSON), 2 samples of one sensor, 3 gap, 4 link event
(JSON), 5 counters (JSON), 6 one raw input report of a device (a game controller's HID
report, decoded again on replay). The writer hands the kernel a batch of records at least every
``flush_every_s`` and fsyncs it, so a crash (or a power cut) loses at most that much; a
reader takes every intact record and skips a torn or damaged one.
"""

from __future__ import annotations

import json
import os
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from hmi import __version__
from hmi.errors import RecordingError
from hmi.io.protocol import CHANNELS, N_CHANNELS, SAMPLE_RATE_HZ
from hmi.io.samples import Gap, LinkEvent, RawReport, SampleBlock, StreamBatch, StreamCounters

MAGIC = b"WISPLOG1"
MARKER = b"WR"
_HEAD = struct.Struct("<2sBBII")
_SAMPLES_HEAD = struct.Struct("<BxxxI")
_GAP = struct.Struct("<BxxxIqqd")
_REPORT_HEAD = struct.Struct("<Bxxxd")
META, SAMPLES, GAP, LINK, COUNTERS, REPORT = 1, 2, 3, 4, 5, 6
MAX_RECORD_BYTES = 64 << 20


def _record(kind: int, payload: bytes) -> bytes:
    return _HEAD.pack(MARKER, kind, 0, len(payload), zlib.crc32(payload)) + payload


def _json(obj) -> bytes:
    return json.dumps(obj, separators=(",", ":")).encode()


def encode_samples(block: SampleBlock) -> bytes:
    """A sample block as the log's samples record payload."""
    n = len(block)
    return b"".join((
        _SAMPLES_HEAD.pack(block.sensor_id, n),
        np.ascontiguousarray(block.sample_index, "<i8").tobytes(),
        np.ascontiguousarray(block.t_s, "<f8").tobytes(),
        np.ascontiguousarray(block.host_t_s, "<f8").tobytes(),
        np.ascontiguousarray(block.counts, "<u2").tobytes(),
        np.ascontiguousarray(block.battery_v, "<f4").tobytes(),
        np.ascontiguousarray(block.flags, "u1").tobytes(),
    ))


def decode_samples(payload: bytes) -> SampleBlock:
    """A samples record payload back to its sample block."""
    sensor_id, n = _SAMPLES_HEAD.unpack_from(payload)
    need = _SAMPLES_HEAD.size + n * (8 + 8 + 8 + 2 * N_CHANNELS + 4 + 1)
    if len(payload) != need:
        raise ValueError("sample record has the wrong length")
    off = _SAMPLES_HEAD.size

    def take(dtype, count):
        nonlocal off
        arr = np.frombuffer(payload, dtype=dtype, count=count, offset=off)
        off += arr.nbytes
        return arr

    return SampleBlock(
        sensor_id=sensor_id, sample_index=take("<i8", n).astype(np.int64),
        t_s=take("<f8", n).astype(np.float64), host_t_s=take("<f8", n).astype(np.float64),
        counts=take("<u2", n * N_CHANNELS).reshape(n, N_CHANNELS).astype(np.uint16),
        battery_v=take("<f4", n).astype(np.float32), flags=take("u1", n).copy(),
    )


class LogWriter:
    """Appends a session to a log file; call :meth:`write` with every batch."""

    def __init__(self, path: str, *, source: str, flush_every_s: float = 0.5,
                 counters_every_s: float = 1.0, overwrite: bool = False, extra: dict | None = None):
        self.path = path
        flags = os.O_WRONLY | os.O_CREAT | os.O_APPEND | (os.O_TRUNC if overwrite else os.O_EXCL)
        try:
            self._fd = os.open(path, flags, 0o644)
        except FileExistsError:
            raise RecordingError(f"{path} exists already: choose another name, or add "
                                 "--force to replace it") from None
        except OSError as exc:
            raise RecordingError(f"cannot write {path} ({exc.strerror}): choose a folder you "
                                 "can write to") from None
        self._pending: list[bytes] = []
        self._flush_every_s = flush_every_s
        self._counters_every_s = counters_every_s
        self._last_flush = float("-inf")
        self._last_counters = float("-inf")
        meta = {"format": "wisp-hmi log", "version": 1, "hmi_version": __version__,
                "source": source, "sample_rate_hz": SAMPLE_RATE_HZ, "channels": list(CHANNELS),
                **(extra or {})}
        self._write_now(MAGIC + _record(META, _json(meta)))

    def write(self, batch: StreamBatch, host_now_s: float, counters: StreamCounters | None = None):
        # a device's raw reports are what it sent: logged instead of the samples decoded from
        # them, so that a replay decodes them again exactly
        for report in batch.reports:
            self._pending.append(_record(REPORT, _REPORT_HEAD.pack(report.sensor_id, report.host_t_s)
                                         + report.data))
        for block in batch.blocks if not batch.reports else ():
            self._pending.append(_record(SAMPLES, encode_samples(block)))
        for gap in batch.gaps:
            self._pending.append(_record(GAP, _GAP.pack(
                gap.sensor_id, gap.n_corrupt_packets, gap.first_sample_index, gap.n_samples,
                gap.host_t_s)))
        for link in batch.links:
            self._pending.append(_record(LINK, _json(vars(link))))
        if counters is not None and host_now_s - self._last_counters >= self._counters_every_s:
            self._last_counters = host_now_s
            self._pending.append(_record(COUNTERS, _json(
                {"host_t_s": host_now_s, **counters.as_dict()})))
        if host_now_s - self._last_flush >= self._flush_every_s:
            self.flush(host_now_s)

    def flush(self, host_now_s: float | None = None) -> None:
        if self._pending:
            self._write_now(b"".join(self._pending))
            self._pending.clear()
        if host_now_s is not None:
            self._last_flush = host_now_s

    def _write_now(self, data: bytes) -> None:
        view = memoryview(data)
        try:
            while view:
                view = view[os.write(self._fd, view):]
            os.fsync(self._fd)
        except OSError as exc:
            raise RecordingError(f"writing {self.path} failed ({exc.strerror}): free some "
                                 "disk space or choose another folder; what was written so "
                                 "far is readable") from None

    def close(self, counters: StreamCounters | None = None, host_now_s: float = 0.0) -> None:
        if self._fd < 0:
            return
        if counters is not None:
            self._pending.append(_record(COUNTERS, _json(
                {"host_t_s": host_now_s, **counters.as_dict()})))
        self.flush()
        os.close(self._fd)
        self._fd = -1

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


@dataclass
class LogContents:
    """A log read back. ``damaged_bytes`` counts what could not be read (a torn tail
    after a crash, or damage in the middle)."""

    meta: dict
    blocks: list[SampleBlock] = field(default_factory=list)
    gaps: list[Gap] = field(default_factory=list)
    links: list[LinkEvent] = field(default_factory=list)
    counters: list[dict] = field(default_factory=list)
    reports: list[RawReport] = field(default_factory=list)
    """A device's raw input reports (the ``devices`` of the metadata say which device)."""
    damaged_bytes: int = 0

    def sensor_ids(self) -> list[int]:
        return sorted({b.sensor_id for b in self.blocks})

    def samples_of(self, sensor_id: int) -> SampleBlock:
        """All of one sensor's samples joined into one block."""
        parts = [b for b in self.blocks if b.sensor_id == sensor_id]
        return join_blocks(parts, sensor_id)


def join_blocks(parts: list[SampleBlock], sensor_id: int) -> SampleBlock:
    """One sensor's blocks joined into one block, in order."""
    if not parts:
        raise RecordingError(f"there are no samples of sensor {sensor_id} in this recording")
    return SampleBlock(
        sensor_id=sensor_id,
        sample_index=np.concatenate([b.sample_index for b in parts]),
        t_s=np.concatenate([b.t_s for b in parts]),
        host_t_s=np.concatenate([b.host_t_s for b in parts]),
        counts=np.concatenate([b.counts for b in parts]),
        battery_v=np.concatenate([b.battery_v for b in parts]),
        flags=np.concatenate([b.flags for b in parts]),
        channels=parts[0].channels, rate_hz=parts[0].rate_hz, clock=parts[0].clock,
    )


def is_log(path: str) -> bool:
    """True when the file starts with the recording log's magic."""
    try:
        with open(path, "rb") as f:
            return f.read(len(MAGIC)) == MAGIC
    except OSError:
        return False


_REPORTS_PER_BLOCK = 8
"""A replayed device's samples come in blocks of this many reports (32 ms of a PlayStation
controller), each at its first report's host time."""


def _decode_reports(contents: LogContents, path: str) -> None:
    """A device's logged reports through its decoder, into the log's blocks and gaps."""
    from hmi.io.hid_decoder import HidDecoder
    from hmi.io.mcu_serial import KIND as MCU
    from hmi.io.mcu_serial import McuDecoder
    from hmi.io.phone import PhoneDecoder

    devices = contents.meta.get("devices") or {}
    decoders: dict = {}
    fed: dict[int, int] = {}
    for report in contents.reports:
        sid = report.sensor_id
        if sid not in decoders:
            device = devices.get(str(sid)) or {}
            kind = device.get("kind") or ""
            try:
                if kind == MCU:
                    decoders[sid] = McuDecoder(sid)
                elif kind.startswith("phone-"):
                    decoders[sid] = PhoneDecoder(kind, sid, bool((device.get("replies") or {}).get("mag")))
                else:
                    decoders[sid] = HidDecoder(kind, sid)
            except ValueError:
                raise RecordingError(f"{path} holds reports of sensor {sid} but does not say which "
                                     "device sent them: it was written by another program") from None
            fed[sid] = 0
        decoders[sid].feed(report.data, report.host_t_s)
        fed[sid] += 1
        if fed[sid] % _REPORTS_PER_BLOCK == 0:
            batch = decoders[sid].take()
            contents.blocks.extend(batch.blocks)
            contents.gaps.extend(batch.gaps)
    for decoder in decoders.values():
        batch = decoder.take()
        contents.blocks.extend(batch.blocks)
        contents.gaps.extend(batch.gaps)


def iter_records(data: bytes) -> Iterator[tuple[int, bytes] | int]:
    """Yield (type, payload) for every intact record, and an int (bytes skipped) for every
    stretch that could not be read."""
    pos = len(MAGIC)
    n = len(data)
    while pos < n:
        ok = n - pos >= _HEAD.size
        if ok:
            marker, kind, _, length, crc = _HEAD.unpack_from(data, pos)
            end = pos + _HEAD.size + length
            ok = marker == MARKER and length <= MAX_RECORD_BYTES and end <= n
            if ok:
                payload = data[pos + _HEAD.size:end]
                ok = zlib.crc32(payload) == crc
        if ok:
            yield kind, payload
            pos = end
            continue
        nxt = data.find(MARKER, pos + 1)
        nxt = n if nxt < 0 else nxt
        yield nxt - pos
        pos = nxt


def read_log(path: str) -> LogContents:
    """Read every intact record of a log."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as exc:
        raise RecordingError(f"cannot read {path} ({exc.strerror}): check the path") from None
    if not data.startswith(MAGIC):
        raise RecordingError(f"{path} is not a wisp-hmi log (it lacks the WISPLOG1 header): "
                             "give a log written by `hmi record`, or a byte capture")
    contents = LogContents(meta={})
    raw_gaps = []
    for item in iter_records(data):
        if isinstance(item, int):
            contents.damaged_bytes += item
            continue
        kind, payload = item
        try:
            if kind == META:
                contents.meta = json.loads(payload)
            elif kind == SAMPLES:
                contents.blocks.append(decode_samples(payload))
            elif kind == GAP:
                sid, n_corrupt, first, n_samples, host = _GAP.unpack(payload)
                raw_gaps.append((sid, first, n_samples, n_corrupt, host))
            elif kind == LINK:
                contents.links.append(LinkEvent(**json.loads(payload)))
            elif kind == COUNTERS:
                contents.counters.append(json.loads(payload))
            elif kind == REPORT:
                sid, host = _REPORT_HEAD.unpack_from(payload)
                contents.reports.append(RawReport(sid, host, bytes(payload[_REPORT_HEAD.size:])))
        except (ValueError, TypeError, struct.error):
            contents.damaged_bytes += len(payload) + _HEAD.size
    if contents.reports:
        _decode_reports(contents, path)
    # gaps are stored by sample index; in seconds they are on the blocks' time base
    first = next((b for b in contents.blocks if len(b) and b.clock == "wisp-network"), None)
    origin = int(first.sample_index[0]) - round(float(first.t_s[0]) * SAMPLE_RATE_HZ) if first else 0
    contents.gaps = [Gap(sid, index, n, corrupt, host, t_s=(index - origin) / SAMPLE_RATE_HZ,
                         duration_s=n / SAMPLE_RATE_HZ) for sid, index, n, corrupt, host in raw_gaps
                     ] + contents.gaps
    return contents
