"""Streaming decoder: base-station bytes in (any chunking), per-sensor sample blocks out.

Pure code: no I/O, no threads, no clock of its own (the caller passes the host time at
which each chunk was read). It never emits a frame whose two checks fail, resynchronises
after garbage by scanning for the next valid header, counts lost packets from sequence
jumps and places every sample on the network's common 40 Hz clock.
"""

from __future__ import annotations

import zlib
from binascii import crc_hqx

import numpy as np

from hmi.io.protocol import (
    CRC32_LEN,
    FRAME_PERIOD_S,
    HEADER_LEN,
    MAX_DATA_LEN,
    N_CHANNELS,
    SAMPLE_RATE_HZ,
    SAMPLES_PER_PACKET,
    SENSOR_DATA_LEN,
    SEQ_MODULO,
    SYNC,
    TYPE_SENSOR_PACKET,
    battery_level_to_v,
    unpack_12bit,
)
from hmi.io.samples import Gap, SampleBlock, SensorCounters, StreamBatch, StreamCounters

_SYNC0 = SYNC[0]
_HALF = SEQ_MODULO // 2
_PACKET_RATE_HZ = 1.0 / FRAME_PERIOD_S
# After a reconnect, a sequence more than this far from where the host clock says it should
# be means the base station restarted its frame counter (it is powered by the USB port).
_RESTART_TOLERANCE_FRAMES = 20
_MAX_PACKETS_PER_CHUNK = 1 << 16
_SAMPLE_PHASE = np.tile(np.arange(SAMPLES_PER_PACKET, dtype=np.int64), _MAX_PACKETS_PER_CHUNK)
_BATTERY_V = battery_level_to_v(np.arange(32)).astype(np.float32)
_FEW_PACKETS = 4
_SHIFTS = tuple(range(0, 12 * SAMPLES_PER_PACKET * N_CHANNELS, 12))


class StreamDecoder:
    """Turns the base station's byte stream into per-sensor sample blocks.

    Call :meth:`feed` with each chunk as it is read; the returned batch holds the samples
    of every frame the chunk completed. Counters are in :attr:`counters`.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.counters = StreamCounters()
        self._last_frame: dict[int, int] = {}
        self._last_host_s: dict[int, float] = {}
        self._ref_frame: int | None = None
        self._ref_host_s = 0.0
        self._origin_frame: int | None = None
        self._frame_offset = 0
        self._check_restart = False
        self._pending_corrupt: dict[int, list[int]] = {}

    @property
    def buffered_bytes(self) -> int:
        return len(self._buf)

    def mark_reconnected(self) -> None:
        """The link was re-opened: the next packet may come from a restarted base station."""
        self._check_restart = True
        # a partial frame from before the break can never complete
        self.counters.bytes_discarded += len(self._buf)
        self._buf.clear()

    def feed(self, data: bytes, host_t_s: float) -> StreamBatch:
        """Decode one chunk read at host monotonic time ``host_t_s`` (seconds)."""
        self._buf += data
        self.counters.bytes_in += len(data)
        heads, samples, corrupt = self._scan()
        for sensor_id, seq in corrupt:
            self._pending_corrupt.setdefault(sensor_id, []).append(seq)
        if not heads:
            return StreamBatch()
        return self._decode_packets(heads, samples, host_t_s)

    # -- framing ---------------------------------------------------------------------

    def _scan(self):
        """Find complete, valid frames and drop what precedes them.

        Returns per sensor frame (sensor id, seq, channel/slot byte, status byte), its 27
        sample bytes, and (sensor id, seq) of frames whose body was damaged."""
        buf = self._buf
        n = len(buf)
        find = buf.find
        heads: list[tuple[int, int, int, int]] = []
        samples: list[bytes] = []
        corrupt: list[tuple[int, int]] = []
        discarded = 0
        pos = 0
        mv = memoryview(buf)
        try:
            while True:
                p = find(SYNC, pos)
                if p < 0:
                    keep = n - 1 if n and buf[n - 1] == _SYNC0 else n
                    discarded += max(keep - pos, 0)
                    pos = max(keep, pos)
                    break
                discarded += p - pos
                pos = p
                if n - p < HEADER_LEN:
                    break
                length = buf[p + 3]
                if length > MAX_DATA_LEN or crc_hqx(mv[p + 2:p + 8], 0xFFFF) != (
                    buf[p + 8] | buf[p + 9] << 8
                ):
                    discarded += 1
                    pos = p + 1
                    continue
                end = p + HEADER_LEN + length + CRC32_LEN
                if end > n:
                    break
                if zlib.crc32(mv[p + 2:end - CRC32_LEN]) != int.from_bytes(
                    mv[end - CRC32_LEN:end], "little"
                ):
                    if buf[p + 2] == TYPE_SENSOR_PACKET:
                        corrupt.append((buf[p + 4], buf[p + 6] | buf[p + 7] << 8))
                    self.counters.frames_corrupt += 1
                    discarded += 1
                    pos = p + 1
                    continue
                if buf[p + 2] == TYPE_SENSOR_PACKET and length == SENSOR_DATA_LEN:
                    heads.append((buf[p + 4], buf[p + 6] | buf[p + 7] << 8, buf[p + 5],
                                  buf[p + HEADER_LEN]))
                    samples.append(bytes(mv[p + HEADER_LEN + 1:end - CRC32_LEN]))
                else:
                    self.counters.frames_unknown += 1
                pos = end
        finally:
            mv.release()
        del buf[:pos]
        self.counters.bytes_discarded += discarded
        return heads, samples, corrupt

    # -- packets to samples ----------------------------------------------------------

    def _decode_packets(self, heads, samples, host_t_s: float) -> StreamBatch:
        if self._check_restart:
            self._detect_restart(heads[0][1], host_t_s)
        offset = self._frame_offset
        groups: dict[int, list[int]] = {}
        for i, head in enumerate(heads):
            groups.setdefault(head[0], []).append(i)
        kept_rows: list[int] = []
        kept_frames: list[int] = []
        spans = []
        gaps: list[tuple] = []
        for sid, rows in groups.items():
            first = len(kept_rows)
            self._sequence(sid, rows, [heads[r][1] + offset for r in rows], host_t_s,
                           kept_rows, kept_frames, gaps)
            if len(kept_rows) > first:
                spans.append((sid, first, len(kept_rows)))
        if not kept_rows:
            return StreamBatch(gaps=self._gaps(gaps))
        latest = max(kept_frames)
        if self._ref_frame is None or latest > self._ref_frame:
            self._ref_frame, self._ref_host_s = latest, host_t_s
        if self._origin_frame is None:
            self._origin_frame = min(kept_frames)

        arrays = (_arrays_few if len(kept_rows) <= _FEW_PACKETS else _arrays_many)(
            heads, samples, kept_rows, kept_frames, self._origin_frame, host_t_s)
        sample_index, t_s, host, counts, battery, flags = arrays
        blocks = []
        for sid, a, b in spans:
            lo, hi = a * SAMPLES_PER_PACKET, b * SAMPLES_PER_PACKET
            blocks.append(SampleBlock(
                sensor_id=sid, sample_index=sample_index[lo:hi], t_s=t_s[lo:hi],
                host_t_s=host[lo:hi], counts=counts[lo:hi], battery_v=battery[lo:hi],
                flags=flags[lo:hi],
            ))
            c = self.counters.sensors[sid]
            _, _, chan_slot, last_status = heads[kept_rows[b - 1]]
            c.channel, c.slot = chan_slot >> 6, (chan_slot >> 3) & 7
            c.battery_v = float(_BATTERY_V[last_status >> 3])
            c.last_host_t_s = host_t_s
        return StreamBatch(blocks=tuple(blocks), gaps=self._gaps(gaps))

    def _gaps(self, found: list[tuple]) -> tuple[Gap, ...]:
        """Gaps in seconds on the blocks' time base (from the session origin)."""
        origin = (self._origin_frame or 0) * SAMPLES_PER_PACKET
        return tuple(Gap(sid, first, n, corrupt, host, t_s=(first - origin) / SAMPLE_RATE_HZ,
                         duration_s=n / SAMPLE_RATE_HZ) for sid, first, n, corrupt, host in found)

    def _detect_restart(self, seq16: int, host_t_s: float) -> None:
        self._check_restart = False
        if self._ref_frame is None:
            return
        expected = self._ref_frame + round((host_t_s - self._ref_host_s) * _PACKET_RATE_HZ)
        frame = _unwrap(seq16 + self._frame_offset, expected)
        if abs(frame - expected) > _RESTART_TOLERANCE_FRAMES:
            self._frame_offset += expected - frame

    def _sequence(self, sid, rows, seqs, host_t_s, kept_rows, kept_frames, gaps) -> None:
        """Unwrap one sensor's sequence numbers, drop repeats, count gaps; appends the
        kept rows and their full frame numbers."""
        counters = self.counters.sensors.get(sid)
        if counters is None:
            counters = self.counters.sensors[sid] = SensorCounters()
        last = self._last_frame.get(sid)
        if last is not None:
            anchor, anchor_host = last, self._last_host_s[sid]
        elif self._ref_frame is not None:
            anchor, anchor_host = self._ref_frame, self._ref_host_s
        else:
            anchor, anchor_host = seqs[0], host_t_s
        expected = anchor + round((host_t_s - anchor_host) * _PACKET_RATE_HZ)
        prev = last if last is not None else _unwrap(seqs[0], expected) - 1
        pending = self._pending_corrupt.get(sid)
        n_kept = 0
        for row, s in zip(rows, seqs):
            frame = _unwrap(s, expected)
            if frame <= prev:
                counters.packets_duplicate += 1
                continue
            n_missing = frame - prev - 1
            if n_missing:
                n_corrupt = 0
                if pending:
                    off = self._frame_offset
                    matched = [p for p in pending if 0 < (p + off - prev) % SEQ_MODULO <= n_missing]
                    for p in matched:
                        pending.remove(p)
                    n_corrupt = len(matched)
                counters.packets_corrupt += n_corrupt
                counters.packets_lost += n_missing - n_corrupt
                gaps.append((sid, (prev + 1) * SAMPLES_PER_PACKET, n_missing * SAMPLES_PER_PACKET,
                             n_corrupt, host_t_s))
            kept_rows.append(row)
            kept_frames.append(frame)
            prev = frame
            n_kept += 1
        if not n_kept:
            return
        if pending:
            # a damaged frame that belongs to no gap up to the newest packet was not this
            # sensor's (its header check passed by chance) or repeated a packet we have
            off = self._frame_offset
            self._pending_corrupt[sid] = [
                p for p in pending if 0 < (p + off - prev) % SEQ_MODULO < _HALF
            ]
        counters.packets_ok += n_kept
        self._last_frame[sid] = prev
        self._last_host_s[sid] = host_t_s


def _arrays_many(heads, samples, rows, frames, origin_frame, host_t_s):
    """Sample arrays of the kept packets, vectorised over all of them (large reads)."""
    m = len(rows)
    n = m * SAMPLES_PER_PACKET
    raw = np.frombuffer(b"".join([samples[r] for r in rows]), dtype=np.uint8)
    counts = unpack_12bit(raw.reshape(m, -1)).reshape(n, N_CHANNELS)
    frame2 = np.repeat(np.array(frames, dtype=np.int64) * SAMPLES_PER_PACKET, SAMPLES_PER_PACKET)
    sample_index = frame2 + _SAMPLE_PHASE[:n]
    t_s = (sample_index - origin_frame * SAMPLES_PER_PACKET) * (1.0 / SAMPLE_RATE_HZ)
    status = np.repeat(np.array([heads[r][3] for r in rows], dtype=np.uint8), SAMPLES_PER_PACKET)
    return (sample_index, t_s, np.full(n, host_t_s), counts, _BATTERY_V[status >> 3],
            status & 0x07)


def _arrays_few(heads, samples, rows, frames, origin_frame, host_t_s):
    """The same arrays as _arrays_many, built in Python: a read of a packet or two (the
    live case) costs a handful of numpy calls instead of two dozen."""
    index, counts, status = [], [], []
    for r, frame in zip(rows, frames):
        # the 27 sample bytes are one little-endian bit string of 18 12-bit values
        v = int.from_bytes(samples[r], "little")
        values = [(v >> shift) & 0xFFF for shift in _SHIFTS]
        counts.append(values[:N_CHANNELS])
        counts.append(values[N_CHANNELS:])
        index.append(frame * SAMPLES_PER_PACKET)
        index.append(frame * SAMPLES_PER_PACKET + 1)
        status.append(heads[r][3])
        status.append(heads[r][3])
    sample_index = np.array(index, dtype=np.int64)
    t_s = (sample_index - origin_frame * SAMPLES_PER_PACKET) * (1.0 / SAMPLE_RATE_HZ)
    status = np.array(status, dtype=np.uint8)
    return (sample_index, t_s, np.full(len(index), host_t_s), np.array(counts, dtype=np.uint16),
            _BATTERY_V[status >> 3], status & 0x07)


def _unwrap(seq: int, expected: int) -> int:
    """The full frame number of a 16-bit sequence number: the value nearest ``expected``."""
    return expected + ((seq - expected + _HALF) % SEQ_MODULO) - _HALF
