"""The uinput backend with the kernel's uinput device replaced at the OS boundary: these
machines have no /dev/uinput, so evdev's syscall layer (evdev._uinput: open, the
UI_SET_* ioctls, UI_DEV_SETUP/CREATE, write) talks to a fake kernel that behaves as
the real one does (events of types or codes not enabled are dropped; writes before
UI_DEV_CREATE fail). Everything above it - evdev's UInput, our backend, the pipeline - is real."""

from __future__ import annotations

import errno
import io
import os

import pytest
from evdev import ecodes
from rich.console import Console

from hmi.app import live_session
from hmi.errors import OutputError


class FakeUinputKernel:
    maxnamelen = 80

    def __init__(self, real):
        self.__file__ = real.__file__  # evdev loads the same library with ctypes
        self.enabled: set[tuple[int, int]] = set()
        self.created = False
        self.name = None
        self.events: list[tuple[int, int, int]] = []
        self.closed = False

    def open(self, devnode):
        return os.open(devnode, os.O_RDWR | os.O_NONBLOCK)  # as evdev's own open does

    def set_phys(self, fd, phys):
        pass

    def set_prop(self, fd, prop):
        pass

    def enable_type(self, fd, etype):
        self.enabled.add((etype, -1))

    def enable(self, fd, etype, code):
        self.enabled.add((etype, code))

    def setup(self, fd, name, vendor, product, version, bustype, absinfo, max_effects):
        self.name = name

    def create(self, fd):
        self.created = True

    def get_sysname(self, fd):
        raise OSError(errno.EINVAL, "UI_GET_SYSNAME not supported")  # as an old kernel

    def write(self, fd, etype, code, value):
        if not self.created:
            raise OSError(errno.EINVAL, "device not created")
        if etype == ecodes.EV_SYN or (etype, code) in self.enabled:
            self.events.append((etype, code, value))

    def close(self, fd):
        self.closed = True
        os.close(fd)


@pytest.fixture
def kernel(monkeypatch):
    import evdev.eventio
    import evdev.uinput

    fake = FakeUinputKernel(evdev.uinput._uinput)
    monkeypatch.setattr(evdev.uinput, "_uinput", fake)
    monkeypatch.setattr(evdev.eventio, "_uinput", fake)  # write() goes through this one
    monkeypatch.setattr(evdev.uinput.UInput, "_find_device_fallback", lambda self: None)
    return fake


def _reports(events):
    """Group events by SYN_REPORT, as the kernel delivers them."""
    out, current = [], []
    for e in events:
        if e[0] == ecodes.EV_SYN:
            out.append(tuple(current))
            current = []
        else:
            current.append(e)
    assert not current, "every op ends with a SYN_REPORT"
    return out


def test_pipeline_drives_a_uinput_device(kernel, tmp_path, monkeypatch):
    from hmi.feedback.events import EventStream
    from hmi.output.uinput import UinputOutput
    from hmi.simulator.head_user import demo_system
    from hmi.simulator.source import SimulatedSource

    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path))
    backend = UinputOutput(devnode="/dev/null")
    assert kernel.created and kernel.name == "wisp-hmi virtual input"
    assert (ecodes.EV_KEY, ecodes.KEY_ENTER) in kernel.enabled
    assert (ecodes.EV_REL, ecodes.REL_WHEEL) in kernel.enabled
    source = SimulatedSource(demo_system(seed=1, n_wisps=1), seconds=24.0, realtime=False)
    live_session.run_live(profile_path=live_session.resolve_profile("head-mouse", "u"), source=source,
                  backend=backend, user="u", console=Console(file=io.StringIO()),
                  events=EventStream(), simulated_seed=1, hotkeys=False, view=False)
    assert kernel.closed
    reports = _reports(kernel.events)
    keys = [r[0] for r in reports if r[0][0] == ecodes.EV_KEY]
    assert keys == [(ecodes.EV_KEY, ecodes.BTN_LEFT, 1), (ecodes.EV_KEY, ecodes.BTN_LEFT, 0),
                    (ecodes.EV_KEY, ecodes.BTN_RIGHT, 1), (ecodes.EV_KEY, ecodes.BTN_RIGHT, 0),
                    (ecodes.EV_KEY, ecodes.KEY_ENTER, 1), (ecodes.EV_KEY, ecodes.KEY_ENTER, 0)]
    moves = [r for r in reports if r[0][0] == ecodes.EV_REL]
    assert len(moves) > 50
    assert sum(r[0][2] for r in moves if r[0][1] == ecodes.REL_X) > 100  # looked right


def test_missing_or_forbidden_device_says_what_to_do(tmp_path, monkeypatch):
    import hmi.output.uinput as uinput

    with pytest.raises(OutputError, match="modprobe uinput"):
        uinput.UinputOutput(devnode=str(tmp_path / "uinput"))
    monkeypatch.setattr(uinput.os, "access", lambda path, mode: False)  # as a non-member would see
    with pytest.raises(OutputError, match="add your user to the input group"):
        uinput.UinputOutput(devnode="/dev/null")


def test_automatic_choice_and_override(tmp_path):
    from hmi.output.choose import choose_name

    writable = "/dev/null"
    missing = str(tmp_path / "none")
    assert choose_name(None, platform="linux", environ={}, uinput_path=writable) == "uinput"
    assert choose_name(None, platform="linux", environ={"DISPLAY": ":0"}, uinput_path=missing) == "x11"
    assert choose_name(None, platform="win32", environ={}) == "pynput"
    assert choose_name(None, platform="linux", environ={"WISP_HMI_OUTPUT": "dry-run"}) == "dry-run"
    assert choose_name("x11", platform="linux", environ={"WISP_HMI_OUTPUT": "dry-run"}) == "x11"
    with pytest.raises(OutputError, match="modprobe uinput.*dry-run"):
        choose_name(None, platform="linux", environ={}, uinput_path=missing)
    with pytest.raises(OutputError, match="choose one of"):
        choose_name(None, environ={"WISP_HMI_OUTPUT": "wayland"})
