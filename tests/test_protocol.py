"""The documented byte layout: golden vectors (also printed in docs/protocol.md)."""

import numpy as np
import pytest

from hmi.io import protocol as P

GOLDEN_COUNTS = np.array([
    [2048, 2049, 2867, 2048, 2047, 2050, 1790, 2300, 2048],
    [0, 4095, 1, 4094, 291, 1110, 3000, 100, 2048],
], dtype=np.uint16)
GOLDEN_PACKET = P.RadioPacket(sensor_id=3, channel=1, slot=2, seq=0x1234, battery_level=25,
                              flags=P.FLAG_RESET, counts=GOLDEN_COUNTS)
# worked by hand in docs/protocol.md: id 03, channel 1 slot 2 version 1 -> 0x51,
# seq 0x1234 little-endian, battery 25 << 3 | reset -> 0xc9, then the 12-bit pairs
GOLDEN_PAYLOAD_HEX = (
    "03" "51" "3412" "c9"
    "001880" "330b80" "ff2780" "fec68f"
    "000800" "ff1f00" "fe3f12" "5684bb" "640080"
)
GOLDEN_FRAME_HEX = (
    "a55a" "01" "1c" "03513412" "c1cd"
    "c9001880330b80ff2780fec68f000800ff1f00fe3f125684bb640080"
    "dfe1a9fe"
)


def crc16_ccitt_false_bitwise(data: bytes) -> int:
    """Reference CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF), bit by bit."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def crc32_bitwise(data: bytes) -> int:
    """Reference CRC-32 (IEEE, reflected poly 0xEDB88320), bit by bit."""
    crc = 0xFFFFFFFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xEDB88320 if crc & 1 else crc >> 1
    return crc ^ 0xFFFFFFFF


def test_radio_payload_matches_golden_vector():
    payload = P.encode_radio_payload(GOLDEN_PACKET)
    assert len(payload) == P.RADIO_PAYLOAD_LEN == 32
    assert payload.hex() == GOLDEN_PAYLOAD_HEX


def test_usb_frame_matches_golden_vector():
    frame = P.frame_radio_payload(bytes.fromhex(GOLDEN_PAYLOAD_HEX))
    assert len(frame) == P.SENSOR_FRAME_LEN == 42
    assert frame.hex() == GOLDEN_FRAME_HEX


def test_golden_frame_checks_agree_with_reference_crcs():
    frame = bytes.fromhex(GOLDEN_FRAME_HEX)
    assert int.from_bytes(frame[8:10], "little") == crc16_ccitt_false_bitwise(frame[2:8])
    assert int.from_bytes(frame[-4:], "little") == crc32_bitwise(frame[2:-4])
    assert frame[10:-4] == bytes.fromhex(GOLDEN_PAYLOAD_HEX)[4:]


def test_golden_payload_decodes_to_its_fields():
    packet = P.decode_radio_payload(bytes.fromhex(GOLDEN_PAYLOAD_HEX))
    assert (packet.sensor_id, packet.channel, packet.slot, packet.seq) == (3, 1, 2, 0x1234)
    assert packet.battery_level == 25 and packet.battery_v == pytest.approx(4.0)
    assert packet.flags == P.FLAG_RESET
    np.testing.assert_array_equal(packet.counts, GOLDEN_COUNTS)


def test_12bit_packing_round_trips_every_value(rng):
    values = rng.integers(0, 4096, (500, 18)).astype(np.uint16)
    values[0] = 0
    values[1] = 4095
    packed = P.pack_12bit(values)
    assert packed.shape == (500, 27)
    np.testing.assert_array_equal(P.unpack_12bit(packed), values)


def test_packet_rejects_out_of_range_fields():
    with pytest.raises(ValueError):
        P.RadioPacket(1, 3, 0, 0, 0, 0, np.zeros((2, 9)))
    with pytest.raises(ValueError):
        P.RadioPacket(1, 0, 0, 0, 0, 0, np.full((2, 9), 4096))


def test_timing_constants_follow_the_paper():
    assert P.MAX_WISPS == 15
    assert P.FRAME_PERIOD_S == pytest.approx(0.05)  # two 40 Hz sample sets per packet
    # the full system's bytes fit the documented baud rate with 10 bits per byte
    assert 15 * 20 * P.SENSOR_FRAME_LEN * 10 < P.USB_BAUD
