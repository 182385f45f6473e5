"""A microcontroller's IMU on a serial port (the wisp-hmi line protocol), through a
pseudo-terminal with a simulated board writing the lines the sketch writes."""

from __future__ import annotations

import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hmi.errors import SourceError
from hmi.io.mcu_serial import McuDecoder
from hmi.io.sources import source_for_url
from hmi.simulator.mcu import HEADER, SimulatedBoard
from hmi.simulator.motion import Sequence, hold, spin
from hmi.simulator.pty_port import PseudoTerminalPort


def steady_turn():
    return Sequence(Rotation.identity(), [(0.3, hold()), (60.0, spin([1.0, 0.0, 0.0], 60.0, 0.3))])


def read(source, seconds, writer=None):
    blocks, links = [], []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        batch = source.poll(0.1)
        blocks += batch.blocks
        links += batch.links
        if writer is not None:
            writer.write(batch, time.monotonic(), source.counters)
    return blocks, links


def test_a_board_on_a_serial_port_streams_its_chip_on_its_clock(tmp_path):
    port = PseudoTerminalPort(str(tmp_path / "board"))
    port.open()
    board = SimulatedBoard(steady_turn(), port)
    source = source_for_url(f"mcu:{port.path}?baud=115200")
    from hmi.app.streaming import device_meta
    from hmi.io.recording import LogWriter, read_log

    log = tmp_path / "board.wlog"
    try:
        source.open()
        writer = LogWriter(str(log), source="mcu", extra=device_meta(source))
        blocks, links = read(source, 2.0, writer)
        writer.close(source.counters)
        assert source.devices[1].kind == "mcu-serial" and "16384 counts per g" in source.devices[1].calibration.source
        board.reset()
        more, _ = read(source, 1.0)
    finally:
        source.close()
        board.close()
        port.close()
    back = read_log(str(log))  # the board's lines, logged as they came, decode the same again
    assert back.meta["devices"]["1"]["kind"] == "mcu-serial"
    np.testing.assert_array_equal(np.concatenate([b.counts for b in back.blocks]),
                                  np.concatenate([b.counts for b in blocks]))
    t = np.concatenate([b.t_s for b in blocks + more])
    assert np.all(np.diff(t) > 0)  # across the 32-bit wrap of micros() and the board's reset
    assert np.median(np.diff(t)) == pytest.approx(0.01, rel=0.02)
    counts = np.concatenate([b.counts for b in blocks]).astype(float)
    gyro = counts[:, 3:6] / 131.0
    acc = counts[:, 0:3] / 16384 * 9.80665
    turning = np.concatenate([b.t_s for b in blocks]) > 1.0
    assert np.median(np.linalg.norm(gyro[turning], axis=1)) == pytest.approx(60.0, rel=0.02)
    assert np.median(np.linalg.norm(acc, axis=1)) == pytest.approx(9.81, rel=0.02)
    assert source.counters.frames_unknown >= 1  # the board's own "board reset" print, skipped


def test_a_port_with_no_header_is_refused_with_what_to_flash(tmp_path):
    port = PseudoTerminalPort(str(tmp_path / "silent"))
    port.open()
    try:
        with pytest.raises(SourceError, match="no wisp-hmi header.*wisp-hmi-imu.ino"):
            source_for_url(f"mcu:{port.path}").open()
    finally:
        port.close()
    with pytest.raises(SourceError, match="name the board's serial port"):
        source_for_url("mcu:")


def test_lines_it_cannot_read_are_counted_never_made_into_samples():
    d = McuDecoder()
    d.feed(b"1000,1,2,3,4,5,6\n", 0.0)  # before the header: its scale is unknown
    d.feed((HEADER + "\n").encode(), 0.0)
    for i in range(50):
        d.feed(f"{10000 * i},0,0,16384,0,0,131\n".encode(), i * 0.01)
    d.feed(b"20000,1,2\n" + b"x" * 300, 0.6)  # too few values; then no newline for 300 bytes
    d.feed(b"510000,0,0,16384,0,0,nan\n", 0.61)
    assert sum(len(b) for b in d.take().blocks) == 50  # only the 50 good lines made samples
    assert d.counters.frames_unknown == 1 and d.counters.frames_corrupt == 2, d.counters
    assert d.counters.bytes_discarded == 300 and d.counters.sensors[1].packets_ok == 50
