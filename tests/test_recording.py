"""The recording log: round trip, torn tails, damage in the middle, kill -9 mid-recording."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import streaming

from hmi.errors import RecordingError
from hmi.io.decoder import StreamDecoder
from hmi.io.recording import LogWriter, read_log
from hmi.io.samples import LinkEvent, StreamBatch
from hmi.simulator.system import SimulationSettings, WispSystem


def write_session(path, n_steps=30, **settings):
    system = WispSystem(SimulationSettings(n_wisps=3, seed=31, **settings))
    decoder = StreamDecoder()
    batches = []
    writer = LogWriter(str(path), source="test")
    writer.write(StreamBatch(links=(LinkEvent("connected", 0.0, "test"),)), 0.0)
    for i in range(n_steps):
        batch = decoder.feed(system.step(4).data, 0.2 * i)
        writer.write(batch, 0.2 * i, decoder.counters)
        batches.append(batch)
    writer.close(decoder.counters, 0.2 * n_steps)
    return batches, decoder


def flatten(blocks, sid):
    mine = [b for b in blocks if b.sensor_id == sid]
    return {k: np.concatenate([getattr(b, k) for b in mine])
            for k in ("sample_index", "t_s", "host_t_s", "counts", "battery_v", "flags")}


def test_round_trip_keeps_everything(tmp_path):
    path = tmp_path / "a.wlog"
    batches, decoder = write_session(path, packet_loss=0.05)
    log = read_log(str(path))
    assert log.damaged_bytes == 0
    assert log.meta["format"] == "wisp-hmi log" and log.meta["sample_rate_hz"] == 40.0
    written = [b for batch in batches for b in batch.blocks]
    for sid in (1, 2, 3):
        a, b = flatten(written, sid), flatten(log.blocks, sid)
        for k in a:
            np.testing.assert_array_equal(a[k], b[k])
    assert log.gaps == [g for batch in batches for g in batch.gaps] and log.gaps
    assert log.links[0].kind == "connected"
    assert log.counters[-1]["sensors"]["1"]["packets_lost"] == \
        decoder.counters.sensors[1].packets_lost


def test_a_log_cut_anywhere_reads_back_every_whole_record(tmp_path):
    path = tmp_path / "a.wlog"
    write_session(path, n_steps=6)
    data = path.read_bytes()
    full = read_log(str(path))
    n_full = sum(len(b) for b in full.blocks)
    previous = 0
    for cut in range(8, len(data), 7):
        (tmp_path / "cut.wlog").write_bytes(data[:cut])
        log = read_log(str(tmp_path / "cut.wlog"))
        n = sum(len(b) for b in log.blocks)
        assert previous <= n <= n_full  # a longer prefix never gives fewer samples
        assert log.damaged_bytes < 2000  # only the torn last record is lost
        previous = n
    assert previous >= n_full - max(len(b) for b in full.blocks)


def test_damage_in_the_middle_skips_only_that_record(tmp_path):
    path = tmp_path / "a.wlog"
    write_session(path, n_steps=10)
    data = bytearray(path.read_bytes())
    full = read_log(str(path))
    data[len(data) // 2] ^= 0xFF
    (tmp_path / "bad.wlog").write_bytes(bytes(data))
    log = read_log(str(tmp_path / "bad.wlog"))
    assert log.damaged_bytes > 0
    assert len(full.blocks) - 1 <= len(log.blocks) < len(full.blocks)


def test_existing_log_is_never_replaced_without_force(tmp_path):
    path = tmp_path / "a.wlog"
    path.write_bytes(b"precious")
    with pytest.raises(RecordingError, match="exists already.*--force"):
        LogWriter(str(path), source="x")
    assert path.read_bytes() == b"precious"


def test_not_a_log_is_refused_clearly(tmp_path):
    path = tmp_path / "notes.txt"
    path.write_text("hello")
    with pytest.raises(RecordingError, match="not a wisp-hmi log"):
        read_log(str(path))


def start_recorder(port_path, log_path):
    return subprocess.Popen([sys.executable, "-m", "hmi", "record", "--source", port_path,
                             "--out", str(log_path)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def wait_until(condition, timeout_s=30.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not condition():
        time.sleep(0.05)


def test_kill_9_during_record_loses_at_most_the_last_second(tmp_path):
    system = WispSystem(SimulationSettings(n_wisps=5, seed=32))
    log_path = tmp_path / "crash.wlog"
    with streaming(system, tmp_path) as (port, _, sent, _):
        proc = start_recorder(port.path, log_path)

        def four_seconds_sent():
            with sent.lock:
                return sent.written_at_s and sent.written_at_s[-1] - sent.written_at_s[0] > 4.0

        try:
            wait_until(four_seconds_sent)
            killed_at = time.monotonic()
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=10)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == -signal.SIGKILL
    log = read_log(str(log_path))
    with sent.lock:
        steps = list(zip(sent.steps, sent.written_at_s))
    must_have = [(step, written) for (step, written), at in steps if at < killed_at - 1.0]
    assert len(must_have) >= 10
    logged = {(b.sensor_id, int(i)) for b in log.blocks for i in b.sample_index[::2] // 2}
    for step, written in must_have:
        n_w = len(step.sent.sensor_id) // len(written)
        on_wire = np.repeat(written, n_w)
        for sid, frame, ok in zip(step.sent.sensor_id, step.sent.frame, on_wire):
            if ok:
                assert (int(sid), int(frame)) in logged


def test_sigterm_closes_the_log_cleanly(tmp_path):
    system = WispSystem(SimulationSettings(n_wisps=2, seed=33))
    log_path = tmp_path / "term.wlog"
    with streaming(system, tmp_path) as (port, _, sent, _):
        proc = start_recorder(port.path, log_path)
        wait_until(lambda: log_path.exists() and os.path.getsize(log_path) > 5000)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=10) == 0
    log = read_log(str(log_path))
    assert log.damaged_bytes == 0 and log.blocks
    assert log.counters  # the closing counters record was written


def test_a_record_that_cannot_open_its_source_leaves_no_file(tmp_path, capsys):
    from hmi.cli import main

    log = tmp_path / "session.wlog"
    code = main(["record", "--source", str(tmp_path / "no-such-port"), "--out", str(log), "--seconds", "1"])
    assert code == 2 and "no serial port" in capsys.readouterr().err and not log.exists()
    # and one there already is left alone, even with --force
    log.write_bytes(b"earlier recording")
    code = main(["record", "--source", str(tmp_path / "no-such-port"), "--out", str(log),
                 "--seconds", "1", "--force"])
    assert code == 2 and log.read_bytes() == b"earlier recording"
    log.unlink()
    # the retry is not blocked: it records
    assert main(["record", "--source", "sim:?wisps=2", "--out", str(log), "--seconds", "1.5"]) == 0
    progress = [line for line in capsys.readouterr().out.splitlines() if " link " in line]
    assert progress[-1].endswith("link receiving")  # once data flows, not "waiting"


def test_replay_ends_with_the_totals_the_export_agrees_with(tmp_path, capsys):
    from hmi.cli import main

    capture = tmp_path / "c.cap"
    assert main(["simulate", "--wisps", "2", "--seconds", "10", "--out", str(capture)]) == 0
    assert main(["export", str(capture), "--csv", str(tmp_path / "c.csv")]) == 0
    capsys.readouterr()
    assert main(["replay", str(capture), "--fast"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    rows = len((tmp_path / "c.csv").read_text().splitlines()) - 1
    assert last.startswith(f"replayed {capture}: {rows} samples from 2 WISPs; packets ok {rows // 2},")
