"""The streaming decoder on simulated streams with exact ground truth."""

import numpy as np
import pytest

from hmi.io import protocol as P
from hmi.io.decoder import StreamDecoder
from hmi.simulator.system import SimulationSettings, WispSystem


def simulate(n_frames=400, **settings):
    system = WispSystem(SimulationSettings(**settings))
    steps = [system.step(min(20, n_frames - k)) for k in range(0, n_frames, 20)]
    sent = {k: np.concatenate([getattr(s.sent, k) for s in steps])
            for k in ("sensor_id", "frame", "dropped", "header_damaged", "body_damaged", "counts")}
    return system, b"".join(s.data for s in steps), sent, steps


def decode_in_chunks(data, rng, max_chunk=3000, decoder=None):
    decoder = decoder or StreamDecoder()
    blocks, gaps = [], []
    i = 0
    t = 100.0
    while i < len(data):
        n = int(rng.integers(1, max_chunk))
        batch = decoder.feed(data[i:i + n], t)
        blocks.extend(batch.blocks)
        gaps.extend(batch.gaps)
        i += n
        t += n / 12600.0
    return decoder, blocks, gaps


def per_sensor(blocks, sid):
    mine = [b for b in blocks if b.sensor_id == sid]
    return (np.concatenate([b.sample_index for b in mine]),
            np.concatenate([b.counts for b in mine]),
            np.concatenate([b.t_s for b in mine]))


def test_clean_stream_in_any_chunking_gives_every_sample(rng):
    system, data, sent, _ = simulate(n_frames=200, n_wisps=15, seed=2, start_frame=65500)
    for max_chunk in (2, 41, 43, 5000):
        decoder, blocks, gaps = decode_in_chunks(data, rng, max_chunk)
        assert not gaps
        assert decoder.counters.bytes_discarded == 0
        for w in system.wisps:
            index, counts, t_s = per_sensor(blocks, w.sensor_id)
            mine = sent["sensor_id"] == w.sensor_id
            # the sequence wraps at 65536 but sample numbers keep counting
            np.testing.assert_array_equal(index[::2] // 2, sent["frame"][mine])
            np.testing.assert_array_equal(counts, sent["counts"][mine].reshape(-1, 9))
            np.testing.assert_allclose(np.diff(t_s), 1 / P.SAMPLE_RATE_HZ)
            c = decoder.counters.sensors[w.sensor_id]
            assert (c.packets_ok, c.packets_lost, c.packets_corrupt) == (200, 0, 0)
            assert (c.channel, c.slot) == (w.channel, w.slot)


def test_common_time_base_across_sensors(rng):
    system, data, sent, _ = simulate(n_frames=100, n_wisps=15, seed=3)
    _, blocks, _ = decode_in_chunks(data, rng)
    first = {per_sensor(blocks, w.sensor_id)[2][0] for w in system.wisps}
    assert first == {0.0}  # every sensor's first sample is the same instant
    index, _, t_s = per_sensor(blocks, 7)
    np.testing.assert_allclose(t_s, (index - index[0]) / 40.0)


def test_loss_and_corruption_are_counted_exactly_and_never_invent_a_packet(rng):
    system, data, sent, _ = simulate(n_frames=1200, n_wisps=15, seed=4, packet_loss=0.02,
                                     byte_error_rate=0.01, start_frame=64000)
    decoder, blocks, gaps = decode_in_chunks(data, rng)
    intact = ~sent["dropped"] & ~sent["header_damaged"] & ~sent["body_damaged"]
    assert 0.5 < intact.mean() < 0.8  # 1 % of 42 bytes hits about a third of the frames
    for w in system.wisps:
        mine = sent["sensor_id"] == w.sensor_id
        index, counts, _ = per_sensor(blocks, w.sensor_id)
        # exactly the untouched packets, with their values, none invented
        np.testing.assert_array_equal(index[::2] // 2, sent["frame"][mine & intact])
        np.testing.assert_array_equal(counts, sent["counts"][mine & intact].reshape(-1, 9))
        frames = sent["frame"][mine & intact]
        between = mine & (sent["frame"] >= frames[0]) & (sent["frame"] <= frames[-1])
        lost = between & (sent["dropped"] | sent["header_damaged"])
        corrupt = between & ~sent["dropped"] & ~sent["header_damaged"] & sent["body_damaged"]
        c = decoder.counters.sensors[w.sensor_id]
        assert c.packets_ok == (between & intact).sum()
        assert c.packets_lost == lost.sum()
        assert c.packets_corrupt == corrupt.sum()
        assert c.packets_ok + c.packets_lost + c.packets_corrupt == between.sum()
        my_gaps = [g for g in gaps if g.sensor_id == w.sensor_id]
        assert sum(g.n_samples for g in my_gaps) == 2 * (lost.sum() + corrupt.sum())
        assert sum(g.n_corrupt_packets for g in my_gaps) == corrupt.sum()
    assert decoder.counters.frames_corrupt >= sum(
        c.packets_corrupt for c in decoder.counters.sensors.values())


def test_starting_mid_stream_and_after_garbage(rng):
    _, data, sent, _ = simulate(n_frames=40, n_wisps=3, seed=5)
    garbage = rng.integers(0, 256, 1000, dtype=np.uint8).tobytes() + P.SYNC + b"\x01\x1c"
    stream = garbage + data[17:]  # start inside the first frame
    decoder, blocks, _ = decode_in_chunks(stream, rng, 300)
    total = sum(len(b) for b in blocks)
    assert total == 2 * (len(sent["frame"]) - 1)  # all but the cut first frame
    assert decoder.counters.bytes_discarded == len(garbage) + 42 - 17


def test_repeated_packets_are_dropped_and_counted():
    _, data, _, _ = simulate(n_frames=20, n_wisps=1, seed=6)
    frames = [data[i:i + 42] for i in range(0, len(data), 42)]
    stream = b"".join(frames[:10] + frames[5:7] + frames[10:])
    decoder = StreamDecoder()
    batch = decoder.feed(stream, 0.0)
    index = np.concatenate([b.sample_index for b in batch.blocks])
    assert len(index) == 40 and np.all(np.diff(index) == 1)
    c = decoder.counters.sensors[1]
    assert (c.packets_ok, c.packets_duplicate, c.packets_lost) == (20, 2, 0)


def test_unwrap_uses_host_time_across_a_long_silence():
    """A sensor silent for 40 minutes (more than half the 16-bit sequence) comes back on the
    right frame because the host clock says how far the network clock went."""
    system = WispSystem(SimulationSettings(n_wisps=1, seed=7, start_frame=0))
    decoder = StreamDecoder()
    first = system.step(10)
    decoder.feed(first.data, 0.0)
    system.restart_frame_counter(10 + 48000)  # 40 minutes of frames later, no bytes between
    system.start_frame = 0  # keep the simulation clock consistent with the frame counter
    later = system.step(10)
    batch = decoder.feed(later.data, 2400.0)
    frames = batch.blocks[0].sample_index[::2] // 2
    assert frames[0] == 48010
    assert decoder.counters.sensors[1].packets_lost == 48000


def test_restarted_base_station_after_reconnect_keeps_time_going():
    system = WispSystem(SimulationSettings(n_wisps=2, seed=8, start_frame=30000))
    decoder = StreamDecoder()
    decoder.feed(system.step(20).data, 0.0)
    last = decoder._last_frame[1]
    system.restart_frame_counter(5)  # counter starts again after a power cycle
    decoder.mark_reconnected()
    batch = decoder.feed(system.step(20).data, 3.0)  # 3 s later on the host
    frames = batch.blocks[0].sample_index[::2] // 2
    assert frames[0] == pytest.approx(last + 60, abs=2)  # 3 s of frames later, not backwards
    assert np.all(np.diff(frames) == 1)
    assert decoder.counters.sensors[1].packets_duplicate == 0


def test_unknown_frame_types_are_skipped_whole():
    import zlib

    body = bytes((0x7F, 4)) + b"\x00\x00\x00\x00"
    head = body + P.header_check(body).to_bytes(2, "little")
    data = head + b"\x01\x02\x03\x04"
    unknown = P.SYNC + data + zlib.crc32(data).to_bytes(4, "little")
    _, stream, _, _ = simulate(n_frames=2, n_wisps=1, seed=9)
    decoder = StreamDecoder()
    batch = decoder.feed(unknown + stream, 0.0)
    assert batch.n_samples == 4
    assert decoder.counters.frames_unknown == 1 and decoder.counters.bytes_discarded == 0


def test_few_packet_and_many_packet_paths_agree(rng):
    """Reads of one packet take a pure-Python path; bulk reads a vectorised one."""
    from hmi.io import decoder as D

    _, data, _, _ = simulate(n_frames=3, n_wisps=3, seed=10)
    heads, samples, _ = _fed(data)._scan()
    rows, frames = list(range(len(heads))), [1000 + i for i in range(len(heads))]
    few = D._arrays_few(heads, samples, rows, frames, 990, 5.0)
    many = D._arrays_many(heads, samples, rows, frames, 990, 5.0)
    for a, b in zip(few, many):
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)


def _fed(data):
    decoder = StreamDecoder()
    decoder._buf += data
    return decoder
