"""End to end through a pseudo-terminal: simulator -> pty -> pyserial reader -> decoder."""

import threading
import time

import numpy as np
import pytest
from conftest import streaming

from hmi.io.recording import LogWriter, read_log
from hmi.io.sources.scheme_serial import SerialSource
from hmi.simulator.system import SimulationSettings, WispSystem


def read_until_done(source, done, idle_s=0.4, on_batch=None):
    """Poll a source until the streamer is done and nothing more arrives."""
    blocks, gaps, links = [], [], []
    quiet_since = None
    while True:
        batch = source.poll(0.05)
        if on_batch:
            on_batch(batch)
        blocks += batch.blocks
        gaps += batch.gaps
        links += batch.links
        if done.is_set() and not batch:
            quiet_since = quiet_since or time.monotonic()
            if time.monotonic() - quiet_since > idle_s:
                return blocks, gaps, links
        else:
            quiet_since = None


def check_accounting(system, sent, blocks, counters):
    p = sent.packets()
    intact = p["on_wire"] & ~p["dropped"] & ~p["header"] & ~p["body"]
    for w in system.wisps:
        mine = p["sensor"] == w.sensor_id
        got = [b for b in blocks if b.sensor_id == w.sensor_id]
        index = np.concatenate([b.sample_index for b in got])
        counts = np.concatenate([b.counts for b in got])
        t_s = np.concatenate([b.t_s for b in got])
        np.testing.assert_array_equal(index[::2] // 2, p["frame"][mine & intact])
        np.testing.assert_array_equal(counts, p["counts"][mine & intact].reshape(-1, 9))
        np.testing.assert_allclose(t_s, (index - index[0]) / 40.0 + t_s[0])
        frames = p["frame"][mine & intact]
        between = mine & (p["frame"] >= frames[0]) & (p["frame"] <= frames[-1])
        c = counters.sensors[w.sensor_id]
        on_wire = between & p["on_wire"] & ~p["dropped"]
        assert c.packets_ok == (between & intact).sum()
        assert c.packets_corrupt == (on_wire & ~p["header"] & p["body"]).sum()
        assert c.packets_lost == (between & ~(on_wire & ~p["header"])).sum()
        assert c.packets_ok + c.packets_lost + c.packets_corrupt == between.sum()


def test_fifteen_wisps_for_a_minute_clean_and_faulty_side_by_side(tmp_path):
    """Two base stations at once, a minute of packets each (streamed at four times real
    time): one clean, one with 1 % of bytes corrupted and 2 % of packets lost. Every packet
    is accounted for in both."""
    clean = WispSystem(SimulationSettings(n_wisps=15, seed=21))
    faulty = WispSystem(SimulationSettings(n_wisps=15, seed=22, packet_loss=0.02,
                                           byte_error_rate=0.01))
    results = {}

    def run(name, system):
        with streaming(system, tmp_path, name=name, seconds=60.0, speed=4.0) as (port, _, sent, done):
            source = SerialSource(port.path)
            source.open()
            try:
                results[name] = (system, sent, *read_until_done(source, done), source.counters)
            finally:
                source.close()

    threads = [threading.Thread(target=run, args=("clean", clean)),
               threading.Thread(target=run, args=("faulty", faulty))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert set(results) == {"clean", "faulty"}

    system, sent, blocks, gaps, _, counters = results["clean"]
    p = sent.packets()
    assert len(p["frame"]) == 15 * 1200 and p["on_wire"].all()
    assert counters.frames_corrupt == 0 and counters.bytes_discarded == 0 and not gaps
    assert sum(c.packets_ok for c in counters.sensors.values()) == 15 * 1200
    check_accounting(system, sent, blocks, counters)

    system, sent, blocks, gaps, _, counters = results["faulty"]
    check_accounting(system, sent, blocks, counters)
    lost = sum(c.packets_lost for c in counters.sensors.values())
    corrupt = sum(c.packets_corrupt for c in counters.sensors.values())
    assert lost > 300 and corrupt > 4000  # the faults really happened


@pytest.mark.parametrize("power_cycle", [False, True], ids=["cable", "power-cycle"])
def test_port_vanishes_and_comes_back(tmp_path, power_cycle):
    system = WispSystem(SimulationSettings(n_wisps=4, seed=23))
    log_path = tmp_path / "session.wlog"
    with streaming(system, tmp_path, seconds=7.0) as (port, streamer, sent, done):
        source = SerialSource(port.path)
        writer = LogWriter(str(log_path), source=port.path)
        source.open()
        t_start = time.monotonic()
        unplugged = []

        def on_batch(batch):
            writer.write(batch, time.monotonic(), source.counters)
            if not unplugged and time.monotonic() - t_start > 3.0:
                streamer.unplug(0.5, power_cycle=power_cycle)
                unplugged.append(True)

        try:
            blocks, gaps, links = read_until_done(source, done, on_batch=on_batch)
        finally:
            source.close()
            writer.close(source.counters, time.monotonic())

    kinds = [link.kind for link in links]
    assert kinds == ["connected", "disconnected", "connected"]
    reconnect_s = links[2].host_t_s - streamer.replugged_at_s
    assert 0 <= reconnect_s < 1.0, f"reconnected {reconnect_s:.2f} s after the port came back"

    log = read_log(str(log_path))
    assert [link.kind for link in log.links] == kinds
    for w in system.wisps:
        t_s = log.samples_of(w.sensor_id).t_s
        assert np.all(np.diff(t_s) > 0)
        jump = np.diff(t_s).max()
        assert 0.5 < jump < 2.5  # the outage, on the sensor clock
        if not power_cycle:
            mine = [g for g in log.gaps if g.sensor_id == w.sensor_id]
            assert len(mine) == 1 and mine[0].duration_s == pytest.approx(jump - 0.025)
            p = sent.packets()
            off_wire = (p["sensor"] == w.sensor_id) & ~p["on_wire"]
            off_wire &= p["frame"] < p["frame"][(p["sensor"] == w.sensor_id) & p["on_wire"]].max()
            assert mine[0].n_samples == 2 * off_wire.sum()
