"""The reference peer for the decoder benchmark: the obvious reader most projects write.

One pyserial ``read(42)`` per frame, checks, ``struct`` and a Python loop per packet; on a
bad frame it slides one byte and tries again. Correct, but it pays a system call and a
Python-level decode for every packet.
"""

from __future__ import annotations

import struct
import zlib
from binascii import crc_hqx

from hmi.io.protocol import SENSOR_FRAME_LEN, SYNC

_HEAD = struct.Struct("<2sBB BBH H")


def decode_frame(frame: bytes):
    """(sensor id, seq, 18 counts) of one valid frame, or None."""
    sync, kind, length, sensor, _chan_slot, seq, hcrc = _HEAD.unpack_from(frame)
    if sync != SYNC or crc_hqx(frame[2:8], 0xFFFF) != hcrc or kind != 1 or length != 28:
        return None
    if zlib.crc32(frame[2:38]) != int.from_bytes(frame[38:42], "little"):
        return None
    packed = frame[11:38]
    counts = []
    for i in range(0, 27, 3):
        b0, b1, b2 = packed[i], packed[i + 1], packed[i + 2]
        counts.append(b0 | (b1 & 0x0F) << 8)
        counts.append(b1 >> 4 | b2 << 4)
    return sensor, seq, counts


def read_frames(port, n_frames: int, on_packet) -> int:
    """Read until n_frames valid frames were seen (or the port times out)."""
    seen = 0
    buf = b""
    while seen < n_frames:
        need = SENSOR_FRAME_LEN - len(buf)
        chunk = port.read(need)
        if not chunk:
            break
        buf += chunk
        if len(buf) < SENSOR_FRAME_LEN:
            continue
        packet = decode_frame(buf)
        if packet is None:
            buf = buf[1:]
            continue
        on_packet(packet)
        seen += 1
        buf = b""
    return seen


def decode_bytes(data: bytes) -> int:
    """The same per-frame decode over bytes in memory (no port); returns packets found."""
    pos, n, found = 0, len(data), 0
    while pos + SENSOR_FRAME_LEN <= n:
        if decode_frame(data[pos:pos + SENSOR_FRAME_LEN]) is None:
            pos += 1
            continue
        found += 1
        pos += SENSOR_FRAME_LEN
    return found
