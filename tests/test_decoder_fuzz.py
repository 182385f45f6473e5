"""Fuzzing the decoder with random and mutated streams: no exception, no false packet."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hmi.io.decoder import StreamDecoder
from hmi.io.protocol import SENSOR_FRAME_LEN, SYNC
from hmi.simulator.system import SimulationSettings, WispSystem

_SYSTEM = WispSystem(SimulationSettings(n_wisps=5, seed=11, start_frame=65520))
_STEP = _SYSTEM.step(12)
CLEAN = _STEP.data
N_FRAMES = len(CLEAN) // SENSOR_FRAME_LEN
TRUE_PACKETS = {
    (int(sid), int(frame) % 65536): counts.tobytes()
    for sid, frame, counts in zip(_STEP.sent.sensor_id, _STEP.sent.frame, _STEP.sent.counts)
}
FUZZ = settings(max_examples=300, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])


def decode(stream: bytes, cuts: list[int]) -> tuple[StreamDecoder, list]:
    decoder = StreamDecoder()
    out = []
    pos = 0
    for cut in sorted(set(c % (len(stream) + 1) for c in cuts)) + [len(stream)]:
        batch = decoder.feed(stream[pos:cut], float(pos))
        out.extend(batch.blocks)
        pos = cut
    return decoder, out


def packets_of(blocks):
    """(sensor, seq16) -> counts bytes for every decoded packet."""
    found = {}
    for b in blocks:
        for i in range(0, len(b), 2):
            key = (b.sensor_id, int(b.sample_index[i] // 2) % 65536)
            found[key] = b.counts[i:i + 2].tobytes()
    return found


@FUZZ
@given(st.binary(max_size=4000), st.lists(st.integers(0, 4000), max_size=20))
def test_random_bytes_give_no_packet(stream, cuts):
    decoder, blocks = decode(stream, cuts)
    assert blocks == []
    assert decoder.counters.bytes_discarded + decoder.buffered_bytes == len(stream)


@FUZZ
@given(st.binary(max_size=600), st.lists(st.integers(0, 4000), max_size=10))
def test_random_bytes_between_sync_markers_give_no_packet(noise, cuts):
    stream = SYNC + noise.replace(b"", SYNC[:1])[:1500] + SYNC + noise
    _, blocks = decode(stream, cuts)
    assert blocks == []


mutation = st.one_of(
    st.tuples(st.just("flip"), st.integers(0, len(CLEAN) - 1), st.integers(1, 255)),
    st.tuples(st.just("insert"), st.integers(0, len(CLEAN)), st.binary(min_size=1, max_size=60)),
    st.tuples(st.just("delete"), st.integers(0, len(CLEAN) - 1), st.integers(1, 60)),
)


def mutate(ops):
    """Apply mutations in order (offsets into the current bytes); returns the stream and
    which original frames survive whole: all 42 bytes present, in a row, unchanged."""
    data = bytearray(CLEAN)
    origin = list(range(len(CLEAN)))  # original offset of each byte, -1 when inserted
    for kind, at, arg in ops:
        at = min(at, len(data))
        if kind == "flip" and at < len(data):
            data[at] ^= arg
            origin[at] = -1
        elif kind == "insert":
            data[at:at] = arg
            origin[at:at] = [-1] * len(arg)
        elif kind == "delete":
            del data[at:at + arg]
            del origin[at:at + arg]
    where = {o: i for i, o in enumerate(origin) if o >= 0}
    intact = np.zeros(N_FRAMES, dtype=bool)
    for f in range(N_FRAMES):
        start = f * SENSOR_FRAME_LEN
        if start in where:
            i = where[start]
            intact[f] = origin[i:i + SENSOR_FRAME_LEN] == list(range(start, start + SENSOR_FRAME_LEN))
    return bytes(data), ~intact


@FUZZ
@given(st.lists(mutation, max_size=8),
       st.lists(st.integers(0, 6000), max_size=12))
def test_mutated_streams_give_only_true_packets_and_every_untouched_one(ops, cuts):
    stream, touched = mutate(ops)
    _, blocks = decode(stream, cuts)
    found = packets_of(blocks)
    for key, counts in found.items():
        assert TRUE_PACKETS[key] == counts  # nothing invented, nothing altered
    for i in np.flatnonzero(~touched):
        sid = int(_STEP.sent.sensor_id[i])
        key = (sid, int(_STEP.sent.frame[i]) % 65536)
        assert key in found  # every untouched frame is recovered


@FUZZ
@given(st.lists(st.tuples(st.integers(0, N_FRAMES - 1), st.integers(0, N_FRAMES - 1)),
                max_size=6))
def test_spliced_and_repeated_frames_never_go_backwards(swaps):
    frames = [CLEAN[i * SENSOR_FRAME_LEN:(i + 1) * SENSOR_FRAME_LEN] for i in range(N_FRAMES)]
    for a, b in swaps:
        frames.insert(a, frames[b])
    _, blocks = decode(b"".join(frames), [])
    for b in blocks:
        assert np.all(np.diff(b.sample_index) > 0)
    found = packets_of(blocks)
    assert all(TRUE_PACKETS[k] == v for k, v in found.items())
