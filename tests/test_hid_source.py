"""Live game controllers through ``hid:``: the real source, protocol and decoders, with hidapi's
module replaced at its own interface (``enumerate()``, ``device()``) by the simulator's
controllers (hmi/simulator/hid_device.py), which speak each family's start-up protocol. The
simulated controllers run on a fake clock that advances when they wait, so the tests are fast
and deterministic."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hmi.cli import main
from hmi.errors import SourceError
from hmi.io.recording import LogWriter, read_log
from hmi.io.sources.scheme_hid import HidSource
from hmi.simulator.hid_device import SimulatedController, SimulatedHidApi
from hmi.simulator.motion import Rest, Sequence, hold, spin

KINDS = ["dualshock4-usb", "dualshock4-bt", "dualsense-usb", "dualsense-bt", "joycon-l",
         "joycon-r", "procontroller-usb", "procontroller-bt"]


class FakeClock:
    """Host time that moves only when somebody sleeps (or reads it a little)."""

    def __init__(self):
        self.t = 1000.0

    def __call__(self) -> float:
        self.t += 1e-6
        return self.t

    def sleep(self, s: float) -> None:
        self.t += max(s, 0.0)


def steady_turn(rate_dps=120.0):
    return Sequence(Rotation.identity(), [(0.5, hold()), (60.0, spin([0.3, -0.5, 0.8], rate_dps))])


def controller(kind, motion=None, clock=None, **kw):
    clock = clock or FakeClock()
    return SimulatedController(kind, motion or Rest(), seed=5, clock=clock, sleep=clock.sleep, **kw), clock


def read_for(source, clock, seconds):
    blocks, links, gaps, reports = [], [], [], 0
    end = clock.t + seconds
    while clock.t < end:
        batch = source.poll(0.1)
        blocks += batch.blocks
        links += batch.links
        gaps += batch.gaps
        reports += len(batch.reports)
    return blocks, links, gaps, reports


def calibrated(source, blocks):
    cal = source.info.calibration
    counts = np.concatenate([b.counts for b in blocks]).astype(float)
    return (np.concatenate([b.t_s for b in blocks]), (counts[:, :3] - cal.acc_bias) * cal.acc_scale,
            (counts[:, 3:] - cal.gyro_bias) * cal.gyro_scale)


@pytest.mark.parametrize("kind", KINDS)
def test_every_kind_starts_and_gives_its_steady_turn(kind):
    """Each family's start-up (the calibration read, the Bluetooth switch, the Switch's handshake
    and subcommands), then the turn within 2 % on the device's own clock."""
    c, clock = controller(kind, steady_turn())
    source = HidSource(f"hid:{kind}", api=SimulatedHidApi([c]), clock=clock)
    source.open()
    assert source.info.kind == kind and "nominal" not in source.info.calibration.source
    blocks, links, gaps, reports = read_for(source, clock, 3.0)
    t, acc, gyro = calibrated(source, blocks)
    turning = t > 1.5
    rate = np.linalg.norm(gyro[turning], axis=1)
    assert abs(np.median(rate) - 120.0) < 0.02 * 120.0
    assert abs(np.median(np.linalg.norm(acc, axis=1)) - 9.81) < 0.02 * 9.81
    step = np.median(np.diff(t))
    assert step == pytest.approx(0.004 if kind.startswith(("dual")) else 0.005, rel=0.02)
    assert [link.kind for link in links] == ["connected"] and not gaps
    assert reports == source.counters.sensors[1].packets_ok + source.counters.frames_unknown
    assert blocks[0].clock == kind and blocks[0].channels == ("acc_x", "acc_y", "acc_z", "gyro_x",
                                                                "gyro_y", "gyro_z")


def test_bluetooth_reports_failing_the_crc_are_counted_and_never_passed_on():
    c, clock = controller("dualsense-bt", steady_turn(), corrupt=0.2)
    source = HidSource("hid:dualsense-bt", api=SimulatedHidApi([c]), clock=clock)
    source.open()
    blocks, _, _, reports = read_for(source, clock, 2.0)
    counters = source.counters
    assert counters.frames_corrupt > 0.1 * reports
    assert sum(len(b) for b in blocks) == counters.sensors[1].packets_ok
    assert counters.sensors[1].packets_ok + counters.frames_corrupt == reports
    t, _, gyro = calibrated(source, blocks)  # no sample was made up from a damaged report
    assert np.abs(np.linalg.norm(gyro[t > 1.5], axis=1) - 120).max() < 10


def test_a_controller_that_goes_away_comes_back():
    c, clock = controller("dualshock4-usb")
    source = HidSource("hid:dualshock4-usb", api=SimulatedHidApi([c]), clock=clock, sleep=clock.sleep,
                       retry_every_s=0.2)
    source.open()
    read_for(source, clock, 0.5)
    c.unplug()
    blocks, links, _, _ = read_for(source, clock, 1.0)
    assert [link.kind for link in links] == ["disconnected"] and not blocks
    c.plug_in()
    blocks, links, gaps, _ = read_for(source, clock, 1.0)
    assert [link.kind for link in links] == ["connected"] and len(blocks) > 0


def test_who_to_read_and_what_to_do_when_it_cannot_be():
    c, clock = controller("dualsense-usb")
    api = SimulatedHidApi([c])
    with pytest.raises(SourceError, match="no joycon-r found .*connected: dualsense-usb"):
        HidSource("hid:joycon-r", api=api, clock=clock).open()
    with pytest.raises(SourceError, match="name a controller by kind"):
        HidSource("hid:toaster", api=api, clock=clock)
    HidSource("hid:054c:0ce6", api=api, clock=clock).open()  # by vendor:product
    with pytest.raises(SourceError, match="with serial nope"):
        HidSource("hid:?serial=nope", api=api, clock=clock).open()
    c.permission_denied = True
    with pytest.raises(SourceError, match='ATTRS{idVendor}=="054c".*70-wisp-hmi.rules.*udevadm'):
        HidSource("hid:", api=api, clock=clock).open()


def test_a_switch_controller_that_never_answers_is_a_clear_error():
    c, clock = controller("joycon-l")
    api = SimulatedHidApi([c])
    device_class = type(api.device())
    api.device = lambda: type("Mute", (device_class,), {"_subcommand": lambda *a: None})(api)
    with pytest.raises(SourceError, match="did not answer subcommand 0x10 3 times"):
        HidSource("hid:joycon-l", api=api, clock=clock).open()


def test_raw_reports_are_logged_and_replay_exactly(tmp_path):
    c, clock = controller("joycon-r", steady_turn())
    source = HidSource("hid:joycon-r", api=SimulatedHidApi([c]), clock=clock)
    source.open()
    from hmi.app.streaming import device_meta

    log = tmp_path / "s.wlog"
    writer = LogWriter(str(log), source="hid:joycon-r", extra=device_meta(source))
    live = []
    end = clock.t + 2.0
    while clock.t < end:
        batch = source.poll(0.1)
        live += batch.blocks
        writer.write(batch, clock.t, source.counters)
    writer.close(source.counters)
    back = read_log(str(log))
    assert back.meta["devices"]["1"]["kind"] == "joycon-r" and "spi" in back.meta["devices"]["1"]["replies"]
    assert len(back.reports) > 100
    for name in ("counts", "t_s", "sample_index"):
        np.testing.assert_array_equal(np.concatenate([getattr(b, name) for b in back.blocks]),
                                      np.concatenate([getattr(b, name) for b in live]))
    out = tmp_path / "s.csv"
    assert main(["export", str(log), "--csv", str(out)]) == 0
    header = out.read_text().splitlines()[0].split(",")
    assert header[:8] == ["t_s", "sensor", "acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z"]
    table = np.genfromtxt(out, delimiter=",", skip_header=1)
    gyro = table[:, header.index("gyro_x_dps"):header.index("gyro_z_dps") + 1]
    assert abs(np.median(np.linalg.norm(gyro[table[:, 0] > 1.5], axis=1)) - 120) < 2.4


def test_a_controller_reads_its_motion_from_a_table_that_agrees_with_the_script():
    """The simulated controller looks its motion up in a table made a block at a time (one call of
    a long script costs more than a report's period); what it sends is the script's motion."""
    from hmi.simulator.head_user import demo_session

    motion, _ = demo_session(1, repeats=3)
    controller = SimulatedController("joycon-r", motion, seed=1)
    t = np.arange(0, 2.0, 0.015)
    got = [controller._truth(t_k - np.array([0.010, 0.005, 0.0])) for t_k in t]  # a Switch report's frames
    want = motion.truth((t[:, None] - np.array([0.010, 0.005, 0.0])).ravel())
    np.testing.assert_allclose(np.vstack([g for g, _ in got]), want.gyro_dps, atol=1e-6)
    np.testing.assert_allclose(np.vstack([a for _, a in got]), want.acc_mps2, atol=1e-6)
    assert np.abs(want.gyro_dps).max() > 10  # the demo user moves in these 2 s


def test_run_on_a_controller_drives_the_pointer_and_clicks(tmp_path, monkeypatch, capsys):
    """``hmi run --source sim:?device=...`` is the hid: source on a simulated controller behind
    hidapi's interface; the demo user looks right and nods (a click) in the first 8 s."""
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    events = tmp_path / "events.jsonl"
    code = main(["run", "--profile", "head-mouse", "--source", "sim:?device=dualsense-usb",
                 "--output", "dry-run", "--seconds", "8", "--no-hotkeys", "--user", "ana",
                 "--events", str(events)])
    assert code == 0
    out = capsys.readouterr()
    ops = [json.loads(line) for line in out.out.splitlines() if line.startswith("{")]
    moves = [op for op in ops if op["op"] == "move"]
    clicks = [op for op in ops if op["op"] == "button" and op["down"]]
    assert moves and max(op["x_px"] for op in moves) > 1100  # looked right: the pointer went right
    assert [c["button"] for c in clicks] == ["left"]  # the nod
    assert "the dualsense-usb's own calibration" in out.err
    saved = json.loads((tmp_path / "home" / "users" / "ana" / "calibrations" / "wisp-1.json").read_text())
    assert saved["device"] == {"kind": "dualsense-usb", "serial": "sim-dualsense-usb-1"}
    # that file is this controller's: another kind is refused with what to do
    code = main(["run", "--profile", "head-mouse", "--source", "sim:?device=joycon-r",
                 "--output", "dry-run", "--seconds", "1", "--no-hotkeys", "--user", "ana"])
    err = capsys.readouterr().err
    assert code == 2 and "is the calibration of the dualsense-usb" in err and len(err.strip().splitlines()) == 1


def test_a_controller_low_on_battery_releases_and_pauses(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    events = tmp_path / "events.jsonl"
    assert main(["run", "--profile", "head-mouse", "--source", "sim:?device=dualshock4-bt&battery=4",
                 "--output", "dry-run", "--seconds", "2", "--no-hotkeys", "--user", "bo",
                 "--events", str(events)]) == 0
    text = events.read_text()
    assert "low battery on sensor 1 (5 %): charge it" in text


def test_an_unplugged_controller_releases_a_held_drag_within_250_ms(tmp_path, monkeypatch):
    """The demo user nods (a drag starts); then the controller is unplugged: on the host clock the
    button comes up 200-250 ms after the last report (the profile's dropout_release_ms)."""
    import io
    import os

    from hmi import bundled
    from hmi.app import live_session
    from hmi.feedback.events import EventStream
    from hmi.output.dry_run import DryRunOutput
    from hmi.profiles import schema
    from hmi.simulator.head_user import demo_session

    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    head = open(os.path.join(bundled.profiles_folder(), "head-mouse.toml"), encoding="utf-8").read()
    profile = tmp_path / "drag.toml"
    profile.write_text(head.replace('gesture = "nod"\naction = "click"', 'gesture = "nod"\naction = "drag_toggle"'))
    motion, _ = demo_session(1)
    c, clock = controller("dualsense-usb", motion)
    source = HidSource("hid:dualsense-usb", api=SimulatedHidApi([c]), clock=clock, sleep=clock.sleep)
    source.open()
    presses = []

    class Backend(DryRunOutput):
        def button(self, button, down, t_s):
            super().button(button, down, t_s)
            presses.append((clock.t, button, down))

    built = live_session.build(schema.load(str(profile)), user="d", backend=Backend(io.StringIO()),
                               events=EventStream(), clock=clock, devices=source.devices)
    pipeline = built.pipeline
    last_data = None
    while not (presses and presses[-1][2]):
        assert clock.t < 1020, "the drag never started"
        batch = source.poll(0.02)
        if batch.blocks:
            last_data = clock.t
        pipeline.process(batch)
        pipeline.tick()
    c.unplug()
    while len(presses) < 2:
        assert clock.t - last_data < 1.0, "the button was never released"
        pipeline.process(source.poll(0.01))
        pipeline.tick()
    (_, b, down), (t_up, b2, up) = presses[:2]
    assert (b, down, b2, up) == ("left", True, "left", False)
    assert 0.2 <= t_up - last_data <= 0.25, t_up - last_data
    assert not built.output.held


def test_the_gyroscope_saturates_at_each_sensor_s_own_range():
    """The fusion flags saturation at 97 % of the range: a WISP's 500 deg/s, a controller's
    counts (16-bit about its bias at its factory scale: about 2000 deg/s), a phone's 2000."""
    from hmi.calibration.device_calibration import from_device
    from hmi.fusion.noise_settings import for_sensor
    from hmi.io.phone import phone_calibration
    from hmi.simulator.calibrated_wisp import calibrate_simulated_wisp

    c, clock = controller("dualsense-usb")
    source = HidSource("hid:dualsense-usb", api=SimulatedHidApi([c]), clock=clock)
    source.open()
    pad = from_device("dualsense-usb", "x", source.info.calibration, 1)
    assert for_sensor(pad).fusion.saturation_dps == pytest.approx(0.97 * 2000, rel=0.05)
    phone = from_device("phone-udp-ids", "", phone_calibration("phone"), 1)
    assert for_sensor(phone).fusion.saturation_dps == pytest.approx(0.97 * 2000)
    assert for_sensor(calibrate_simulated_wisp(1, 1)).fusion.saturation_dps == pytest.approx(0.97 * 500)


def test_record_replay_and_export_a_controller_from_the_command_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    log, table = tmp_path / "pad.wlog", tmp_path / "pad.csv"
    assert main(["record", "--source", "sim:?device=dualshock4-bt", "--seconds", "1.5",
                 "--out", str(log)]) == 0
    assert main(["replay", str(log), "--fast"]) == 0
    out = capsys.readouterr().out
    assert "from 1 sensors" in out and "corrupt 0" in out
    assert main(["export", str(log), "--csv", str(table)]) == 0
    rows = table.read_text().splitlines()
    assert len(rows) > 300 and rows[0].startswith("t_s,sensor,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z,acc_x_mps2")


def test_demo_on_a_simulated_controller(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    assert main(["demo", "--device", "joycon-r", "--seconds", "7", "--output", "dry-run"]) == 0
    out = capsys.readouterr().out
    assert "a simulated joycon-r on the demo user's head" in out
    assert "nod -> click left" in out and "1 gestures recognised, 1 actions" in out
