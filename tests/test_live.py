"""The live pipeline end to end: replay equals the pseudo-terminal run, and the faults -
dropout during a drag, SIGTERM, an exception in a stage, a malformed profile on reload."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from rich.console import Console

from hmi import bundled
from hmi.app import live_session
from hmi.feedback.events import EventStream
from hmi.output.dry_run import DryRunOutput
from hmi.profiles import schema
from hmi.simulator.head_user import demo_system
from hmi.simulator.source import SimulatedSource

HEAD = open(os.path.join(bundled.profiles_folder(), "head-mouse.toml"), encoding="utf-8").read()
DRAG = HEAD.replace('gesture = "nod"\naction = "click"', 'gesture = "nod"\naction = "drag_toggle"')


def _discrete(lines):
    ops = [json.loads(line) for line in lines if line.strip()]
    return [o for o in ops if o["op"] != "move"], ops


def _env(tmp_path):
    return {**os.environ, "WISP_HMI_HOME": str(tmp_path / "home")}


def test_replay_of_a_recorded_session_gives_the_same_actions_as_the_pty_run(tmp_path):
    log, actions = tmp_path / "demo.wlog", tmp_path / "actions.jsonl"
    demo = subprocess.run([sys.executable, "-m", "hmi", "demo", "--seconds", "14", "--output", "dry-run", "--record",
                           str(log), "--actions", str(actions)], capture_output=True, text=True,
                          timeout=120, env=_env(tmp_path))
    assert demo.returncode == 0, demo.stderr
    live_ops, live_all = _discrete(actions.read_text().splitlines())
    assert [(o["op"], o.get("button"), o["down"]) for o in live_ops] == [
        ("button", "left", True), ("button", "left", False),     # nod: click
        ("button", "right", True), ("button", "right", False)]   # tilt: right click
    run = subprocess.run([sys.executable, "-m", "hmi", "run", "--profile", "head-mouse", "--user",
                          "demo", "--source", f"replay:{log}", "--output", "dry-run", "--fast",
                          "--no-hotkeys"], capture_output=True, text=True, timeout=120,
                         env=_env(tmp_path))
    assert run.returncode == 0, run.stderr
    replay_ops, replay_all = _discrete(run.stdout.splitlines())
    assert replay_ops == live_ops  # same ops, same stream times, same pointer positions
    assert (replay_all[-1]["x_px"], replay_all[-1]["y_px"]) == (live_all[-1]["x_px"], live_all[-1]["y_px"])
    assert "2 actions" in run.stderr


class HostClock:
    """The host clock of the dropout watchdog, moved by the test."""

    def __init__(self):
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class ClockedBackend(DryRunOutput):
    """The dry-run backend, noting the (test's) host time of each button op."""

    def __init__(self, clock):
        super().__init__(io.StringIO())
        self.clock = clock
        self.times: list[tuple[float, str, bool]] = []

    def button(self, button, down, t_s):
        super().button(button, down, t_s)
        self.times.append((self.clock(), button, down))


def test_a_dropout_during_a_drag_releases_the_button_within_250_ms(tmp_path, monkeypatch):
    """The watchdog on host time, driven by the test's clock: batches arrive every 0.1 s
    until the drag is held, then nothing more; the button comes up within 250 ms of the last
    data (the profile's 200 ms), and not before 200 ms."""
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    profile = tmp_path / "drag.toml"
    profile.write_text(DRAG)
    clock = HostClock()
    backend = ClockedBackend(clock)
    events = EventStream()
    built = live_session.build(schema.load(str(profile)), user="d", backend=backend,
                               events=events, simulated_seed=1, clock=clock)
    source = SimulatedSource(demo_system(seed=1, n_wisps=1), seconds=20.0, realtime=False)
    source.open()
    pipeline = built.pipeline
    while not (backend.times and backend.times[-1][2]):
        assert not source.finished, "the drag never started"
        pipeline.process(source.poll(0.0))
        pipeline.tick()
        clock.t += 0.1  # 4 frames (0.1 s of data) per batch
    last_data = clock.t - 0.1
    while len(backend.times) < 2:
        assert clock.t - last_data < 1.0, "the button was never released"
        clock.t += 0.01
        pipeline.tick()
    (_, b, down), (t_up, b2, up) = backend.times[:2]
    assert (b, down, b2, up) == ("left", True, "left", False)
    assert 0.2 <= t_up - last_data <= 0.25, t_up - last_data
    assert any(e.kind == "safety" and "dropout" in e.why for e in events.recent)
    assert not built.output.held


def test_an_unplugged_base_station_releases_the_drag(tmp_path, monkeypatch):
    """End to end through a pseudo-terminal and the real reader: the base station vanishes
    while the drag is held; the dropout watchdog releases it (timing: the test above)."""
    from hmi.io.sources import source_for_url
    from hmi.simulator.pty_port import PseudoTerminalPort
    from hmi.simulator.streamer import RealTimeStreamer

    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    profile = tmp_path / "drag.toml"
    profile.write_text(DRAG)
    port = PseudoTerminalPort(str(tmp_path / "base-station"))
    port.open()
    streamer = RealTimeStreamer(demo_system(seed=1, n_wisps=1), port)
    stop = threading.Event()
    hardware = threading.Thread(target=streamer.run, args=(stop,), daemon=True)
    hardware.start()
    backend = ClockedBackend(time.monotonic)
    held = threading.Event()
    source = source_for_url(port.path)

    class UnplugWhenHeld:  # the source; unplugs the base station once the drag is held
        def __getattr__(self, name):
            return getattr(source, name)

        def poll(self, timeout_s):
            if backend.times and backend.times[-1][2] and not held.is_set():
                held.set()
                streamer.unplug(2.0)
            return source.poll(timeout_s)

    events = EventStream()
    try:
        live_session.run_live(profile_path=str(profile), source=UnplugWhenHeld(), backend=backend,
                              user="d", console=Console(file=io.StringIO()), events=events,
                              seconds=9.0, simulated_seed=1, hotkeys=False, view=False)
    finally:
        stop.set()
        hardware.join(timeout=3)
        port.close()
    assert held.is_set()
    assert [(b, d) for _, b, d in backend.times[:2]] == [("left", True), ("left", False)]
    assert any(e.kind == "safety" and "dropout" in e.why for e in events.recent)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_sigterm_and_sighup_release_everything(tmp_path, signum):
    profile, actions = tmp_path / "drag.toml", tmp_path / "actions.jsonl"
    profile.write_text(DRAG)
    proc = subprocess.Popen([sys.executable, "-m", "hmi", "demo", "--output", "dry-run", "--profile", str(profile),
                             "--actions", str(actions)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=_env(tmp_path))
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if actions.exists() and '"down": true' in actions.read_text():
            break
        time.sleep(0.1)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    ops, _ = _discrete(actions.read_text().splitlines())
    assert [(o["button"], o["down"]) for o in ops] == [("left", True), ("left", False)]
    assert "exit" in out  # the release is reported with its reason


@pytest.mark.parametrize("faults", [1, 1000])
def test_an_exception_in_a_stage_releases_everything(tmp_path, monkeypatch, faults):
    """A stage that raises once: everything released and said, the session goes on. One that
    keeps raising: the session stops after the fourth fault in 10 s, released."""
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    profile = tmp_path / "drag.toml"
    profile.write_text(DRAG)
    out = io.StringIO()
    backend = DryRunOutput(out)
    source = SimulatedSource(demo_system(seed=1, n_wisps=1), seconds=40.0, realtime=False)
    from hmi.errors import HmiError
    from hmi.fusion.orientation import FusionStage

    real = FusionStage.process
    left = [faults]

    def failing(self, block):
        if '"down": true' in out.getvalue() and block.t_s[0] > 8.0 and left[0] > 0:
            left[0] -= 1
            raise RuntimeError("fusion broke")
        return real(self, block)

    monkeypatch.setattr(FusionStage, "process", failing)
    events = EventStream()

    def run():
        live_session.run_live(profile_path=str(profile), source=source, backend=backend, user="e",
                              console=Console(file=io.StringIO()), events=events, simulated_seed=1,
                              hotkeys=False, view=False)

    if faults == 1:
        run()
        assert source.finished  # it went on to the end of the source
    else:
        with pytest.raises(HmiError, match="failed 4 times in 10 s"):
            run()
    ops, _ = _discrete(out.getvalue().splitlines())
    assert [(o["button"], o["down"]) for o in ops if o["op"] == "button"][:2] == [("left", True), ("left", False)]
    said = [e for e in events.recent if e.kind == "safety" and e.what == "stage fault"]
    assert len(said) == min(faults, 4) and "RuntimeError: fusion broke" in said[0].why
    held = {}
    for o in ops:
        held[o.get("button", o.get("key"))] = o["down"]
    assert not any(held.values())  # nothing held at the end, either way


def test_a_malformed_profile_on_reload_leaves_the_running_one_in_force(tmp_path, monkeypatch):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    profile = tmp_path / "p.toml"
    profile.write_text(HEAD)
    out = io.StringIO()
    source = SimulatedSource(demo_system(seed=1, n_wisps=1), seconds=24.0, realtime=False)
    edits = {8.0: HEAD.replace("gain_px_per_deg = 14.0", 'gain_px_per_deg = "fast"'),
             15.0: HEAD.replace('key = "enter"', 'key = "a"').replace("confirm = true", "")}

    class Editing:  # the caregiver edits the file while it runs
        def __getattr__(self, name):
            return getattr(source, name)

        def poll(self, timeout_s):
            batch = source.poll(timeout_s)
            for t in [t for t in edits if batch.blocks and batch.blocks[-1].t_s[-1] >= t]:
                profile.write_text(edits.pop(t))
                os.utime(profile, (time.time() + t, time.time() + t))
            return batch

    events = EventStream()
    live_session.run_live(profile_path=str(profile), source=Editing(), backend=DryRunOutput(out),
                  user="r", console=Console(file=io.StringIO()), events=events,
                  simulated_seed=1, hotkeys=False, view=False)
    refused = [e for e in events.recent if e.kind == "rejected" and e.what == "profile reload"]
    assert len(refused) == 1
    assert "line" in refused[0].why and "gain_px_per_deg" in refused[0].why
    assert "stays in force" in refused[0].why
    ops, _ = _discrete(out.getvalue().splitlines())
    # nod and tilt click under the first profile (the malformed edit changed nothing), then the
    # valid edit is in force: the circle types 'a' at once, without asking for confirmation
    assert [(o.get("button") or o.get("key"), o["down"]) for o in ops] == [
        ("left", True), ("left", False), ("right", True), ("right", False), ("a", True),
        ("a", False), ("left", True), ("left", False)]
    assert any(e.what == "profile reloaded" for e in events.recent)


@pytest.mark.parametrize("name", sorted(p.stem for p in bundled.profiles_folder().glob("*.toml")))
def test_every_bundled_profile_builds_or_says_what_is_missing(name, tmp_path, monkeypatch):
    from hmi.errors import HmiError
    from hmi.profiles import schema

    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path))
    profile = schema.load(live_session.resolve_profile(name, "t"))
    if profile["model"]["path"] == "default":
        built = live_session.build(profile, user="t", backend=DryRunOutput(io.StringIO()),
                           events=EventStream(), simulated_seed=1)
        paused = profile["safety"]["start_paused"]  # then: until the neutral pose is captured
        assert built.pipeline.engine.mode == ("paused" if paused else "pointer")
    else:  # a model trained for that user: the message says how to get it
        with pytest.raises(HmiError, match="hmi train"):
            live_session.build(profile, user="t", backend=DryRunOutput(io.StringIO()),
                       events=EventStream(), simulated_seed=1)


def _fast_run(tmp_path, monkeypatch, text, seconds=14.0, transform=None, loss=0.0):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path / "home"))
    tmp_path.mkdir(parents=True, exist_ok=True)
    profile = tmp_path / "p.toml"
    profile.write_text(text)
    out = io.StringIO()
    source = SimulatedSource(demo_system(seed=1, n_wisps=1, packet_loss=loss),
                             seconds=seconds, realtime=False)

    class Changed:
        def __getattr__(self, name):
            return getattr(source, name)

        def poll(self, timeout_s):
            batch = source.poll(timeout_s)
            return transform(batch) if transform else batch

    events = EventStream()
    live_session.run_live(profile_path=str(profile), source=Changed(), backend=DryRunOutput(out),
                  user="f", console=Console(file=io.StringIO()), events=events,
                  simulated_seed=1, hotkeys=False, view=False)
    return _discrete(out.getvalue().splitlines()), events


def test_a_nod_clicks_where_the_user_was_pointing(tmp_path, monkeypatch):
    (ops, all_ops), _ = _fast_run(tmp_path, monkeypatch, HEAD)
    (_, unfrozen), _ = _fast_run(tmp_path / "b", monkeypatch,
                                 HEAD.replace("freeze_during_gestures = true",
                                              "freeze_during_gestures = false"))
    click, release = ops[0], ops[1]
    assert 5.5 < click["t_s"] <= 7.5 and click["button"] == "left"  # the nod: 5.5 s to about 7 s
    assert (release["x_px"], release["y_px"]) == (click["x_px"], click["y_px"])  # no drag
    before = [o for o in all_ops if o["op"] == "move" and o["t_s"] <= 5.5][-1]  # nod starts 5.5 s
    assert abs(click["x_px"] - before["x_px"]) <= 5 and abs(click["y_px"] - before["y_px"]) <= 5
    loose = [o for o in unfrozen if o["op"] == "button"][0]
    assert loose["y_px"] - before["y_px"] > 100  # without the freeze the nod drags it down


def test_low_battery_releases_and_pauses(tmp_path, monkeypatch):
    import dataclasses

    import numpy as np

    def drain(batch):  # the head WISP's battery reads 3.40 V from 8 s on
        blocks = tuple(dataclasses.replace(b, battery_v=np.where(b.t_s >= 8.0, 3.40, b.battery_v)
                                           .astype(b.battery_v.dtype)) for b in batch.blocks)
        return dataclasses.replace(batch, blocks=blocks)

    (ops, _), events = _fast_run(tmp_path, monkeypatch, DRAG, transform=drain)
    assert [(o["button"], o["down"]) for o in ops] == [("left", True), ("left", False)]
    assert 5.5 < ops[0]["t_s"] <= 7.5 and ops[1]["t_s"] == 8.0  # the nod's drag, let go at 8 s
    released = [e for e in events.recent if e.kind == "safety"]
    assert released[-1].what == "released button left" and "low battery" in released[-1].why
    modes = [e for e in events.recent if e.kind == "mode"]
    assert modes[-1].mode == "paused" and "low battery" in modes[-1].why
    assert "charge it" in modes[-1].why


def test_radio_losses_do_not_change_what_is_done(tmp_path, monkeypatch):
    (ops, _), events = _fast_run(tmp_path, monkeypatch, HEAD, loss=0.05)
    assert [(o["button"], o["down"]) for o in ops] == [("left", True), ("left", False),
                                                       ("right", True), ("right", False)]
    assert not events.counts["safety"]  # 50-ms gaps are not a dropout
