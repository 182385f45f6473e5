"""Real X11: Xvfb (-noreset), the pipeline with the X11 backend on a simulated session, and
an X client that checks the key, button and motion events arrived - as device events from
XTEST, not synthetic ones (send_event unset)."""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import time

import pytest
from rich.console import Console

pytestmark = [
    pytest.mark.skipif(shutil.which("Xvfb") is None and not os.environ.get("CI"),
                       reason="Xvfb is not installed (sudo apt-get install xvfb); CI installs it"),
    # pynput's listener thread flushes a closed X connection while it shuts down (after the
    # hotkey has fired and the listener was stopped); its own cleanup, not ours
    pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning"),
]


@pytest.fixture(scope="module")
def xvfb():
    for n in range(91, 120):
        if not os.path.exists(f"/tmp/.X11-unix/X{n}") and not os.path.exists(f"/tmp/.X{n}-lock"):
            break
    proc = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", "1920x1080x24", "-noreset",
                             "-nolisten", "tcp"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(100):
        if os.path.exists(f"/tmp/.X11-unix/X{n}"):
            break
        time.sleep(0.05)
    old = os.environ.get("DISPLAY")
    os.environ["DISPLAY"] = f":{n}"
    yield f":{n}"
    proc.terminate()
    proc.wait(timeout=5)
    if old is None:
        os.environ.pop("DISPLAY", None)
    else:
        os.environ["DISPLAY"] = old


class Watcher:
    """An X client with a full-screen focused window that collects input events."""

    def __init__(self, name):
        from Xlib import X, display

        self.X = X
        self.d = display.Display(name)
        s = self.d.screen()
        self.win = s.root.create_window(0, 0, s.width_in_pixels, s.height_in_pixels, 0,
                                        s.root_depth, event_mask=X.KeyPressMask | X.KeyReleaseMask
                                        | X.ButtonPressMask | X.ButtonReleaseMask
                                        | X.PointerMotionMask)
        self.win.map()
        self.d.sync()
        self.win.set_input_focus(X.RevertToParent, X.CurrentTime)
        self.d.sync()

    def events(self, quiet_s=0.5, limit_s=5.0):
        """Everything that arrives until nothing more has come for quiet_s."""
        out, start, last = [], time.monotonic(), time.monotonic()
        while time.monotonic() - last < quiet_s and time.monotonic() - start < limit_s:
            self.d.sync()
            if self.d.pending_events():
                while self.d.pending_events():
                    out.append(self.d.next_event())
                last = time.monotonic()
            else:
                time.sleep(0.02)
        return out

    def close(self):
        self.d.close()


def test_pipeline_drives_x11_through_xtest(xvfb, tmp_path, monkeypatch):
    from Xlib import XK

    from hmi.app import live_session
    from hmi.feedback.events import EventStream
    from hmi.output.x11 import X11Output
    from hmi.simulator.head_user import demo_system
    from hmi.simulator.source import SimulatedSource

    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path))
    watcher = Watcher(xvfb)
    backend = X11Output()
    assert backend.screen_px == (1920, 1080)
    source = SimulatedSource(demo_system(seed=1, n_wisps=1, repeats=1), seconds=24.0,
                             realtime=False)
    events = EventStream()
    live_session.run_live(profile_path=live_session.resolve_profile("head-mouse", "x"), source=source,
                  backend=backend, user="x", console=Console(file=io.StringIO()),
                  events=events, simulated_seed=1, hotkeys=False, view=False)
    got = watcher.events()
    watcher.close()
    X = watcher.X
    assert got and not any(e.send_event for e in got)  # device events, none synthetic
    presses = [e.detail for e in got if e.type == X.ButtonPress]
    # nod -> left click, tilt -> right click
    assert presses == [1, 3], (presses, [e for e in events.recent if e.kind != "recognised"])
    assert [e.detail for e in got if e.type == X.ButtonRelease] == [1, 3]
    d = __import__("Xlib.display").display.Display(xvfb)
    enter = d.keysym_to_keycode(XK.string_to_keysym("Return"))
    d.close()
    assert [e.detail for e in got if e.type == X.KeyPress] == [enter]  # circle, confirmed by nod
    assert [e.detail for e in got if e.type == X.KeyRelease] == [enter]
    motion = [(e.root_x, e.root_y) for e in got if e.type == X.MotionNotify]
    assert len(motion) > 50
    assert max(x for x, _ in motion) > 1100  # the user looked right: the pointer went right


def test_pynput_backend_and_global_hotkey_under_x11(xvfb):
    from Xlib import XK, X, display
    from Xlib.ext import xtest

    from hmi.errors import OutputError
    from hmi.feedback.hotkeys import start_hotkeys
    from hmi.output.pynput_out import PynputOutput

    with pytest.raises(OutputError, match="synthetic"):
        PynputOutput()  # on Linux it is refused, and here is why:
    watcher = Watcher(xvfb)
    out = PynputOutput(allow_linux=True)
    out.key("a", True, 0.0)
    out.key("a", False, 0.0)
    out.key("enter", True, 0.0)
    out.key("enter", False, 0.0)
    out.button("left", True, 0.0)
    out.button("left", False, 0.0)
    out.move(25, 10, 0.0)
    got = watcher.events()
    watcher.close()
    keys = [e for e in got if e.type == X.KeyPress]
    assert len(keys) == 2
    assert keys[0].send_event and not keys[1].send_event  # 'a' synthetic, Enter from XTEST
    assert [e.send_event for e in got if e.type in (X.ButtonPress, X.MotionNotify)][:2] == [0, 0]

    keys, line = start_hotkeys({"pause": "ctrl+alt+p"})
    assert keys is not None, line
    d = display.Display(xvfb)
    combo = [d.keysym_to_keycode(XK.string_to_keysym(n)) for n in ("Control_L", "Alt_L", "p")]
    for code in combo:
        xtest.fake_input(d, X.KeyPress, code)
    for code in reversed(combo):
        xtest.fake_input(d, X.KeyRelease, code)
    d.sync()
    deadline = time.monotonic() + 3.0
    taken = []
    while not taken and time.monotonic() < deadline:
        time.sleep(0.05)
        taken = keys.take()
    keys.stop()
    d.close()
    assert taken == ["pause"]


def test_x11_without_a_display_says_what_to_do(monkeypatch):
    from hmi.errors import OutputError
    from hmi.output.x11 import X11Output

    monkeypatch.setenv("DISPLAY", ":0.99")
    with pytest.raises(OutputError, match="cannot open the X display"):
        X11Output(":119")
