"""Phones over the network, against the apps' own protocols spoken by real local servers and a
real UDP sender (hmi/simulator/phone.py): SensorServer's WebSocket, phyphox's remote interface,
UDP lines. The readings come separately per sensor; the source joins them into samples."""

from __future__ import annotations

import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hmi.errors import SourceError
from hmi.io.phone import PhoneDecoder
from hmi.io.recording import LogWriter, read_log
from hmi.io.sources import source_for_url
from hmi.simulator.motion import Sequence, hold, spin
from hmi.simulator.phone import PhyphoxPhone, SensorServerPhone, UdpPhone, free_udp_port

TURN_DPS = 90.0


def steady_turn():
    return Sequence(Rotation.identity(), [(0.3, hold()), (60.0, spin([0.0, 0.6, 0.8], TURN_DPS, 0.3))])


def read(source, seconds):
    blocks, links, reports = [], [], 0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        batch = source.poll(0.1)
        blocks += batch.blocks
        links += batch.links
        reports += len(batch.reports)
    return blocks, links, reports


def check_turn(blocks, rate_hz, channels=6):
    counts = np.concatenate([b.counts for b in blocks]).astype(float)
    t = np.concatenate([b.t_s for b in blocks])
    assert counts.shape[1] == channels and blocks[-1].rate_hz == pytest.approx(rate_hz, rel=0.05)
    gyro_dps = counts[:, 3:6] * 1e-3
    acc = counts[:, 0:3] * 1e-4
    turning = t > 1.0
    assert turning.sum() > 0.5 * rate_hz
    assert np.median(np.linalg.norm(gyro_dps[turning], axis=1)) == pytest.approx(TURN_DPS, rel=0.02)
    assert np.median(np.linalg.norm(acc, axis=1)) == pytest.approx(9.81, rel=0.02)
    assert np.all(np.diff(t) > 0)


def read_phone(phone, url, seconds=2.5):
    """Open the source on a running phone, read it for ``seconds``, close both."""
    source = source_for_url(url)
    try:
        source.open()
        return (source, *read(source, seconds))
    finally:
        source.close()
        phone.close()


def test_sensorserver_joins_its_separate_connections_into_samples():
    phone = SensorServerPhone(steady_turn(), {"acc": 100.0, "gyro": 100.0})
    source, blocks, links, reports = read_phone(phone, f"sensorserver://127.0.0.1:{phone.port}")
    assert [link.kind for link in links] == ["connected"] and phone.connections >= 2
    check_turn(blocks, 100.0)
    assert source.counters.frames_corrupt == 0 and reports > 300


def test_a_phone_below_25_hz_is_refused_with_what_to_change():
    phone = SensorServerPhone(steady_turn(), {"acc": 5.0, "gyro": 5.0})
    with pytest.raises(SourceError, match="5 times a second.*SensorServer's settings"):
        read_phone(phone, f"sensorserver://127.0.0.1:{phone.port}", 4.0)


@pytest.mark.parametrize("fmt, mag", [("ids", True), ("columns", False)])
def test_udp_lines_from_the_phone(fmt, mag):
    port = free_udp_port()
    source = source_for_url(f"udp://127.0.0.1:{port}?format={fmt}" + ("&mag=1" if mag else ""))
    source.open()
    rates = {"acc": 100.0, "gyro": 100.0} | ({"mag": 100.0} if mag else {})
    phone = UdpPhone(steady_turn(), rates, port, fmt)
    try:
        blocks, _, _ = read(source, 2.5)
    finally:
        phone.close()
        source.close()
    check_turn(blocks, 100.0, channels=9 if mag else 6)


def test_phyphox_is_polled_and_its_buffers_joined():
    phone = PhyphoxPhone(steady_turn(), {"acc": 100.0, "gyro": 100.0})
    _, blocks, _, _ = read_phone(phone, f"phyphox://127.0.0.1:{phone.port}?every=0.05")
    check_turn(blocks, 100.0)


def test_a_phone_that_is_not_there_is_one_line_saying_what_to_do():
    with pytest.raises(SourceError, match="cannot reach SensorServer.*same network"):
        source_for_url(f"sensorserver://127.0.0.1:{free_udp_port()}").open()
    with pytest.raises(SourceError, match="give the port"):
        source_for_url("udp://:")
    with pytest.raises(SourceError, match="format is ids"):
        source_for_url("udp://:5555?format=csv")


def test_messages_it_cannot_read_are_counted_and_never_made_into_samples():
    d = PhoneDecoder("phone-udp-ids")
    for i in range(300):
        t = i / 100
        d.feed(f"{t}, 3, 0, 0, 9.81, 4, 0, 0, 0.5\n".encode(), t)
        d.feed(b"garbage", t)
        d.feed(f"{t}, 3, 0, 0, nan, 4, 0, 0, 0.5".encode(), t)
    rows = sum(len(b) for b in d.take().blocks)
    assert d.counters.frames_corrupt == 600 and 290 <= rows <= 300


def test_a_phone_session_is_logged_as_its_messages_and_replays_the_same(tmp_path):
    from hmi.app.streaming import device_meta

    port = free_udp_port()
    source = source_for_url(f"udp://127.0.0.1:{port}?format=ids")
    source.open()
    phone = UdpPhone(steady_turn(), {"acc": 100.0, "gyro": 100.0}, port, "ids")
    log = tmp_path / "phone.wlog"
    writer = LogWriter(str(log), source="udp", extra=device_meta(source))
    live = []
    try:
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            batch = source.poll(0.1)
            live += batch.blocks
            writer.write(batch, time.monotonic(), source.counters)
    finally:
        writer.close(source.counters)
        phone.close()
        source.close()
    back = read_log(str(log))
    assert back.meta["devices"]["1"]["kind"] == "phone-udp-ids"
    np.testing.assert_array_equal(np.concatenate([b.counts for b in back.blocks]),
                                  np.concatenate([b.counts for b in live]))


def test_run_on_a_phone_moves_the_pointer(tmp_path, monkeypatch, capsys):
    """``hmi run --source udp://...``: the demo user's head on a phone in a headband."""
    import json

    from hmi.cli import main
    from hmi.simulator.head_user import demo_session

    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    port = free_udp_port()
    motion, _ = demo_session(1)
    phone = UdpPhone(motion, {"acc": 100.0, "gyro": 100.0}, port, "ids")
    try:
        code = main(["run", "--profile", "head-mouse", "--source", f"udp://127.0.0.1:{port}?format=ids",
                     "--output", "dry-run", "--seconds", "4.5", "--no-hotkeys", "--user", "cy"])
    finally:
        phone.close()
    out = capsys.readouterr()
    assert code == 0, out.err
    moves = [json.loads(line) for line in out.out.splitlines() if line.startswith('{"t_s"')]
    assert moves and max(m["x_px"] for m in moves) > 1100  # looked right
    assert "the phone-udp-ids's own calibration" in out.err
