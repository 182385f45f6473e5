"""The WISP radio packet and the base station's USB framing (specified in docs/protocol.md).

Pure code: constants, and functions from values to bytes and back. No I/O.

Radio packet (the nRF905 payload, exactly 32 bytes; the radio adds its own CRC-16 on air)::

    0      sensor id            uint8, 0-254 (255 reserved)
    1      channel/slot/version bits 7-6 channel index 0-2, bits 5-3 slot 0-4, bits 2-0 version
    2-3    sequence             uint16 little-endian, the network's TDMA frame number
    4      status               bits 7-3 battery level n (3.00 V + 0.04 V * n),
                                bit 2 low battery, bit 1 reserved, bit 0 reset (just powered up)
    5-31   samples              2 sample sets x 9 channels x 12 bits, packed two values in 3 bytes

USB frame (base station -> PC)::

    0-1    sync        0xA5 0x5A
    2      type        0x01 = sensor packet
    3      length      of the data field (28 for a sensor packet)
    4-7    address     radio payload bytes 0-3 (sensor id, channel/slot/version, sequence)
    8-9    header check CRC-16/CCITT-FALSE of bytes 2-7, little-endian
    10-    data        radio payload bytes 4-31 (status, samples)
    end-4  frame check CRC-32 (zlib) of bytes 2 .. end-5, little-endian
"""

from __future__ import annotations

import binascii
import zlib
from dataclasses import dataclass

import numpy as np

SAMPLE_RATE_HZ = 40.0
SAMPLES_PER_PACKET = 2
FRAME_PERIOD_S = SAMPLES_PER_PACKET / SAMPLE_RATE_HZ  # one TDMA frame = one packet per WISP
N_RADIO_CHANNELS = 3
SLOTS_PER_CHANNEL = 5
SLOT_PERIOD_S = FRAME_PERIOD_S / SLOTS_PER_CHANNEL
MAX_WISPS = N_RADIO_CHANNELS * SLOTS_PER_CHANNEL
RAW_MAX = 4095
SEQ_MODULO = 1 << 16
PROTOCOL_VERSION = 1

CHANNELS = (
    "acc_x", "acc_y", "acc_z",
    "gyro_x", "gyro_y", "gyro_z",
    "mag_x", "mag_y", "mag_z",
)
N_CHANNELS = len(CHANNELS)

RADIO_PAYLOAD_LEN = 32
SYNC = b"\xa5\x5a"
TYPE_SENSOR_PACKET = 0x01
ADDRESS_LEN = 4
HEADER_LEN = 10  # sync, type, length, address, header check
SENSOR_DATA_LEN = RADIO_PAYLOAD_LEN - ADDRESS_LEN
CRC32_LEN = 4
SENSOR_FRAME_LEN = HEADER_LEN + SENSOR_DATA_LEN + CRC32_LEN
MAX_DATA_LEN = 64  # frame types yet to come stay within this

BATTERY_BASE_V = 3.0
BATTERY_STEP_V = 0.04
FLAG_RESET = 0x01
FLAG_LOW_BATTERY = 0x04
USB_BAUD = 460800  # 300 packets/s x 42 bytes needs > 126 kbit/s; 115200 is too slow


@dataclass(frozen=True)
class RadioPacket:
    """One WISP radio packet: two consecutive 40 Hz sample sets of one sensor."""

    sensor_id: int
    channel: int
    slot: int
    seq: int
    """TDMA frame number modulo 2**16; sample sets are 2*seq and 2*seq + 1."""
    battery_level: int
    """0-31; the battery voltage is 3.00 V + 0.04 V * level."""
    flags: int
    counts: np.ndarray
    """(2, 9) uint16 raw 12-bit counts in CHANNELS order, first sample set first."""

    def __post_init__(self) -> None:
        counts = np.asarray(self.counts)
        if counts.shape != (SAMPLES_PER_PACKET, N_CHANNELS):
            raise ValueError(f"counts must have shape (2, 9), not {counts.shape}")
        if counts.min() < 0 or counts.max() > RAW_MAX:
            raise ValueError("counts are 12-bit values, 0-4095")
        if not 0 <= self.sensor_id <= 254:
            raise ValueError("sensor id must be 0-254")
        if not 0 <= self.channel < N_RADIO_CHANNELS or not 0 <= self.slot < SLOTS_PER_CHANNEL:
            raise ValueError("channel must be 0-2 and slot 0-4")
        if not 0 <= self.seq < SEQ_MODULO or not 0 <= self.battery_level <= 31:
            raise ValueError("seq must be 0-65535 and battery level 0-31")
        object.__setattr__(self, "counts", counts.astype(np.uint16))

    @property
    def battery_v(self) -> float:
        return battery_level_to_v(self.battery_level)


def battery_level_to_v(level):
    """Battery voltage in volts from the 5-bit level (scalar or array)."""
    return BATTERY_BASE_V + BATTERY_STEP_V * level


def pack_12bit(values: np.ndarray) -> np.ndarray:
    """Pack (n, 18) 12-bit values into (n, 27) bytes: value pairs a, b become
    ``a & 0xFF, (a >> 8) | (b & 0x0F) << 4, b >> 4``."""
    v = np.asarray(values, dtype=np.uint16).reshape(len(values), -1, 2)
    a, b = v[..., 0], v[..., 1]
    out = np.empty(v.shape[:2] + (3,), dtype=np.uint8)
    out[..., 0] = a & 0xFF
    out[..., 1] = (a >> 8) | ((b & 0x0F) << 4)
    out[..., 2] = b >> 4
    return out.reshape(len(values), -1)


def unpack_12bit(packed: np.ndarray) -> np.ndarray:
    """Inverse of pack_12bit: (n, 3k) uint8 -> (n, 2k) uint16.

    Each 3-byte group is the little-endian 24-bit number ``a | b << 12``, so the groups are
    widened to 4 bytes and read as uint32 in one go."""
    p = np.asarray(packed, dtype=np.uint8)
    n = len(p)
    groups = p.reshape(-1, 3)
    wide = np.zeros((len(groups), 4), dtype=np.uint8)
    wide[:, :3] = groups
    v = wide.view("<u4").ravel()
    out = np.empty((len(groups), 2), dtype=np.uint16)
    out[:, 0] = v & 0xFFF
    out[:, 1] = v >> 12
    return out.reshape(n, -1)


def channel_slot_byte(channel: int, slot: int) -> int:
    """The packet's channel/slot byte for a radio channel and time slot."""
    return (channel << 6) | (slot << 3) | PROTOCOL_VERSION


def encode_radio_payloads(
    sensor_id: np.ndarray,
    channel: np.ndarray,
    slot: np.ndarray,
    seq: np.ndarray,
    status: np.ndarray,
    counts: np.ndarray,
) -> np.ndarray:
    """Vectorised encoder: per-packet fields (n,) and counts (n, 2, 9) -> (n, 32) uint8."""
    n = len(seq)
    out = np.empty((n, RADIO_PAYLOAD_LEN), dtype=np.uint8)
    out[:, 0] = sensor_id
    out[:, 1] = (np.asarray(channel) << 6) | (np.asarray(slot) << 3) | PROTOCOL_VERSION
    seq = np.asarray(seq, dtype=np.uint32) % SEQ_MODULO
    out[:, 2] = seq & 0xFF
    out[:, 3] = seq >> 8
    out[:, 4] = status
    out[:, 5:] = pack_12bit(np.asarray(counts).reshape(n, -1))
    return out


def status_byte(battery_level: int, flags: int) -> int:
    """The packet's status byte from a battery level and flag bits."""
    return (battery_level << 3) | (flags & 0x07)


def encode_radio_payload(packet: RadioPacket) -> bytes:
    """The 32-byte nRF905 payload of one packet."""
    return encode_radio_payloads(
        np.array([packet.sensor_id]), np.array([packet.channel]), np.array([packet.slot]),
        np.array([packet.seq]), np.array([status_byte(packet.battery_level, packet.flags)]),
        packet.counts[None],
    )[0].tobytes()


def header_check(type_len_address: bytes | memoryview) -> int:
    """CRC-16/CCITT-FALSE of frame bytes 2-7 (type, length, address)."""
    return binascii.crc_hqx(type_len_address, 0xFFFF)


def frame_radio_payload(payload: bytes) -> bytes:
    """The base station's USB frame around one 32-byte radio payload."""
    if len(payload) != RADIO_PAYLOAD_LEN:
        raise ValueError("a radio payload is 32 bytes")
    head = bytes((TYPE_SENSOR_PACKET, SENSOR_DATA_LEN)) + payload[:ADDRESS_LEN]
    body = head + header_check(head).to_bytes(2, "little") + payload[ADDRESS_LEN:]
    return SYNC + body + zlib.crc32(body).to_bytes(4, "little")


def frame_radio_payloads(payloads: np.ndarray) -> bytes:
    """Frame (n, 32) payloads back to back, in order."""
    return b"".join(frame_radio_payload(p.tobytes()) for p in np.asarray(payloads, np.uint8))


def decode_radio_payload(payload: bytes) -> RadioPacket:
    """The fields of one 32-byte radio payload."""
    if len(payload) != RADIO_PAYLOAD_LEN:
        raise ValueError("a radio payload is 32 bytes")
    b = np.frombuffer(payload, dtype=np.uint8)
    counts = unpack_12bit(b[None, 5:])[0].reshape(SAMPLES_PER_PACKET, N_CHANNELS)
    return RadioPacket(
        sensor_id=int(b[0]), channel=int(b[1] >> 6), slot=int((b[1] >> 3) & 0x07),
        seq=int(b[2]) | int(b[3]) << 8, battery_level=int(b[4] >> 3), flags=int(b[4] & 0x07),
        counts=counts,
    )
