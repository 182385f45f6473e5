"""The safety layer with backends that fail: a key stays tracked until its release went
through, failed releases are tried again at close and reported, an interrupt during the
releases waits until every release was tried, and every backend lets go on close."""

from __future__ import annotations

import io
import json

import pytest

from hmi.actions.safety import SafeOutput, SafetySettings
from hmi.output.dry_run import DryRunOutput


class Flaky(DryRunOutput):
    """The dry-run backend whose releases fail ``fail_releases`` times (raising ``error``)."""

    def __init__(self, fail_releases=0, error=OSError("the device went away"), fail_close=False):
        super().__init__(io.StringIO())
        self.fail_releases, self.error, self.fail_close = fail_releases, error, fail_close
        self.closed = False

    def _maybe_fail(self, down):
        if not down and self.fail_releases:
            self.fail_releases -= 1
            raise self.error

    def key(self, key, down, t_s):
        self._maybe_fail(down)
        super().key(key, down, t_s)

    def button(self, button, down, t_s):
        self._maybe_fail(down)
        super().button(button, down, t_s)

    def close(self):
        self.closed = True
        if self.fail_close:
            raise OSError("close failed")
        super().close()

    def ops(self):
        return [(o.get("key", o.get("button")), o["down"])
                for o in map(json.loads, self._out.getvalue().splitlines()) if o["op"] != "move"]


def _safe(backend):
    events = []
    return SafeOutput(backend, SafetySettings(), events.append), events


def test_a_key_stays_tracked_until_its_release_went_through():
    backend = Flaky(fail_releases=1)
    safe, events = _safe(backend)
    safe.press("key", "shift", 1.0)
    with pytest.raises(OSError):
        safe.release("key", "shift", 1.1)
    assert safe.is_held("key", "shift")  # the status line still says so
    safe.release("key", "shift", 1.2)
    assert not safe.held and backend.ops() == [("shift", True), ("shift", False)]


def test_failed_releases_are_reported_and_retried_at_close():
    backend = Flaky(fail_releases=2)
    safe, events = _safe(backend)
    safe.press("key", "ctrl", 1.0)
    safe.press("button", "left", 1.0)
    with pytest.raises(OSError):
        safe.release_all("pause", 2.0)
    assert set(safe.held) == {("key", "ctrl"), ("button", "left")}
    assert any("could not release" in (e.what or "") for e in events)
    assert safe.close("exit", 3.0) == []
    assert not safe.held and backend.closed
    assert ("ctrl", False) in backend.ops() and ("left", False) in backend.ops()


def test_a_backend_that_never_releases_is_still_closed_and_reported():
    backend = Flaky(fail_releases=10**6)
    safe, events = _safe(backend)
    safe.press("key", "a", 1.0)
    assert safe.close("exit", 2.0) == ["key a"]
    assert backend.closed
    assert any("still held at exit: key a" in (e.what or "") for e in events)


def test_an_interrupt_during_the_releases_waits_until_every_release_was_tried():
    backend = Flaky(fail_releases=1, error=KeyboardInterrupt())
    safe, events = _safe(backend)
    for k in ("a", "b", "c"):
        safe.press("key", k, 1.0)
    with pytest.raises(KeyboardInterrupt):
        safe.release_all("exit", 2.0)
    assert not safe.held  # every key went up, the interrupted one on its second try
    assert sorted(k for k, down in backend.ops() if not down) == ["a", "b", "c"]


def test_close_holds_back_an_interrupt_until_the_backend_was_closed():
    backend = Flaky(fail_releases=1, error=KeyboardInterrupt())
    safe, _ = _safe(backend)
    safe.press("button", "left", 1.0)
    with pytest.raises(KeyboardInterrupt):
        safe.close("exit", 2.0)
    assert backend.closed and not safe.held


def test_a_failing_backend_close_does_not_hide_what_is_held():
    backend = Flaky(fail_releases=10**6, fail_close=True)
    safe, events = _safe(backend)
    safe.press("key", "x", 1.0)
    assert safe.close("exit", 2.0) == ["key x"]
    assert "close failed" in events[-1].why or "refused" in events[-1].why


def test_every_backend_lets_go_of_what_it_pressed_on_close():
    backend = DryRunOutput(io.StringIO())
    backend.key("shift", True, 1.0)
    backend.button("left", True, 1.5)
    backend.key("a", True, 2.0)
    backend.key("a", False, 2.1)
    backend.close()
    ops = [(o.get("key", o.get("button")), o["down"]) for o in
           map(json.loads, backend._out.getvalue().splitlines())]
    assert ops[-2:] == [("left", False), ("shift", False)]
