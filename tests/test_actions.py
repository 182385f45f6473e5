"""The action engine, the safety layer, the pointer and fatigue, on the dry-run backend."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

from hmi.actions.bindings import Binding, bindings_from_profile
from hmi.actions.engine import ActionEngine, EngineSettings
from hmi.actions.fatigue import FatigueTracker
from hmi.actions.keys import parse_combo, strokes_for_text
from hmi.actions.pointer import PointerControl, PointerSettings, gains_from_rom
from hmi.actions.safety import SafeOutput, SafetySettings
from hmi.errors import ActionError
from hmi.output.dry_run import DryRunOutput
from hmi.profiles import schema
from hmi.recognition.postprocess import GestureEvent


class Rig:
    def __init__(self, bindings, **settings):
        self.out = io.StringIO()
        self.events: list = []
        safety = {k: settings.pop(k) for k in ("max_hold_s", "max_events_per_s") if k in settings}
        self.safe = SafeOutput(DryRunOutput(self.out), SafetySettings(**safety), self.events.append)
        fatigue = settings.pop("fatigue", None)
        self.engine = ActionEngine(bindings, EngineSettings(start_paused=False, **settings),
                                   self.safe, self.events.append, fatigue)

    def gesture(self, t, label, confidence=0.9, peak=100.0):
        self.engine.handle(GestureEvent(t, label, confidence, peak))

    def ops(self):
        return [json.loads(line) for line in self.out.getvalue().splitlines()]

    def keys(self):
        return [(o["t_s"], o.get("key", o.get("button")), o["down"]) for o in self.ops()
                if o["op"] in ("key", "button")]

    def why(self):
        return [e.why for e in self.events if e.kind == "rejected"]


def test_a_tap_is_pressed_for_min_press_and_released():
    rig = Rig([Binding(0, "nod", "key", keys=("enter",))], min_press_s=0.08)
    rig.gesture(1.0, "nod")
    assert rig.keys() == [(1.0, "enter", True)]
    rig.engine.advance(1.05)
    assert len(rig.keys()) == 1  # still held: a tap lasts min_press_s
    rig.engine.advance(1.1)
    assert rig.keys() == [(1.0, "enter", True), (1.08, "enter", False)]
    assert not rig.safe.held


def test_chord_text_double_click_hold_and_scroll():
    rig = Rig([Binding(0, "a", "key", keys=("alt", "f4")), Binding(1, "b", "text", text="Hi!"),
               Binding(2, "c", "double_click", button="left"), Binding(3, "d", "hold", keys=("space",), hold_s=1.0),
               Binding(4, "e", "scroll", scroll_steps=-3)], min_gap_s=0.0)
    rig.gesture(1.0, "a")
    rig.gesture(2.0, "b")
    rig.gesture(3.0, "c")
    rig.gesture(4.0, "d")
    rig.gesture(5.0, "e")
    rig.engine.advance(10.0)
    k = rig.keys()
    assert k[:4] == [(1.0, "alt", True), (1.0, "f4", True), (1.05, "f4", False), (1.05, "alt", False)]
    typed = [(key, down) for t, key, down in k if 2.0 <= t < 3.0]
    assert typed == [("shift", True), ("h", True), ("h", False), ("shift", False), ("i", True),
                     ("i", False), ("shift", True), ("1", True), ("1", False), ("shift", False)]
    clicks = [(t, down) for t, key, down in k if key == "left"]
    assert clicks == [(3.0, True), (3.05, False), (3.1, True), (3.15, False)]
    assert (4.0, "space", True) in k and (5.0, "space", False) in k
    assert [o["steps"] for o in rig.ops() if o["op"] == "scroll"] == [-3]
    assert not rig.safe.held


def test_thresholds_cooldown_and_min_gap_reject_with_reasons():
    rig = Rig([Binding(0, "nod", "click", min_confidence=0.8, cooldown_s=2.0, min_peak_dps=50),
               Binding(1, "tilt", "click", button="right")], min_gap_s=0.5)
    rig.gesture(1.0, "nod", confidence=0.7)
    rig.gesture(1.5, "nod", peak=20.0)
    rig.gesture(2.0, "nod")
    rig.gesture(2.3, "tilt")
    rig.gesture(3.0, "nod")
    rig.gesture(4.5, "nod")
    rig.gesture(4.6, "flick")
    why = rig.why()
    assert "confidence 0.70 below 0.80" in why[0]
    assert "too small" in why[1]
    assert "min_gap_s" in why[2]
    assert "cooldown" in why[3]
    assert "no binding for flick" in why[4]
    downs = [t for t, _, down in rig.keys() if down]
    assert downs == [2.0, 4.5]


def test_risky_action_waits_for_the_confirming_gesture():
    rig = Rig([Binding(0, "circle", "key", keys=("enter",), confirm=True),
               Binding(1, "nod", "click")], confirm_gesture="nod", confirm_window_s=3.0, min_gap_s=0)
    rig.gesture(1.0, "circle")
    assert rig.keys() == []
    rig.gesture(2.0, "nod")  # confirms; does not click
    assert rig.keys()[0] == (2.0, "enter", True)
    rig.gesture(5.0, "circle")
    rig.engine.advance(8.5)  # no confirmation within the window
    rig.gesture(9.0, "nod")  # a plain click now
    assert [k for _, k, d in rig.keys() if d] == ["enter", "left"]
    assert any("not confirmed within" in w for w in rig.why())


def test_risky_keys_from_the_profile_need_confirmation(tmp_path):
    text = ('schema = 1\nname = "t"\n[[sensors]]\nid = 1\nsite = "head"\n[[bindings]]\n'
            'gesture = "nod"\naction = "key"\nkey = "alt+f4"\n')
    path = tmp_path / "p.toml"
    path.write_text(text)
    with pytest.raises(ActionError, match="confirm_gesture"):
        bindings_from_profile(schema.load(str(path)))
    path.write_text(text + '[safety]\nconfirm_gesture = "tilt"\n')
    assert bindings_from_profile(schema.load(str(path)))[0].confirm


def test_pause_gesture_mode_switch_and_release_on_pause():
    rig = Rig([Binding(0, "nod", "drag_toggle"), Binding(1, "tilt", "mode", mode="keys"),
               Binding(2, "flick", "key", keys=("space",), in_mode="keys")],
              pause_gesture="shake", min_gap_s=0)
    rig.gesture(1.0, "nod")
    assert rig.safe.is_held("button", "left")
    rig.gesture(2.0, "shake")  # pause: the drag is let go
    assert rig.engine.mode == "paused" and not rig.safe.held
    rig.gesture(3.0, "nod")
    assert "paused" in rig.why()[-1]
    rig.gesture(4.0, "shake")
    rig.gesture(5.0, "flick")
    assert "no binding for flick in pointer mode" in rig.why()[-1]
    rig.gesture(6.0, "nod")
    rig.gesture(7.0, "tilt")  # mode change releases the drag too
    assert rig.engine.mode == "keys" and not rig.safe.held
    rig.gesture(8.0, "flick")
    assert (8.0, "space", True) in rig.keys()
    releases = [e for e in rig.events if e.kind == "safety"]
    assert [e.why for e in releases] == ["mode pointer -> paused", "mode pointer -> keys"]


def test_max_hold_and_rate_limit():
    rig = Rig([Binding(0, "nod", "drag_toggle"), Binding(1, "tilt", "click", button="right", cooldown_s=0)],
              max_hold_s=2.0, max_events_per_s=3, min_gap_s=0)
    rig.gesture(1.0, "nod")
    rig.engine.advance(3.5)
    assert not rig.safe.held
    assert any("max_hold_s" in e.why for e in rig.events if e.kind == "safety")
    for i in range(6):
        rig.gesture(10.0 + 0.1 * i, "tilt")
    rig.engine.advance(12.0)
    assert sum(1 for _, k, d in rig.keys() if k == "right" and d) == 3
    assert sum("rate limit" in w for w in rig.why()) == 3


def test_fatigue_lowers_thresholds_down_to_the_floor():
    fatigue = FatigueTracker(floor=0.6, baseline_n=3, smoothing=0.5)
    rig = Rig([Binding(0, "nod", "click", min_confidence=0.8, cooldown_s=0, min_peak_dps=60)],
              fatigue=fatigue, min_gap_s=0)
    for t in (1, 2, 3):
        rig.gesture(t, "nod", peak=100.0)
    for t in (4, 5, 6, 7):
        rig.gesture(t, "nod", peak=62.0)  # smaller and smaller: tiring
    assert 0.6 <= fatigue.factor("nod") < 0.75
    rig.gesture(8, "nod", confidence=0.58, peak=40.0)  # fresh thresholds (0.8, 60) refuse it
    assert rig.keys()[-1][0] == 8 and not rig.why()
    rig.gesture(9, "nod", confidence=0.45, peak=40.0)  # below even the floor: 0.8 x 0.6
    assert "below" in rig.why()[-1]


def test_key_names_and_text():
    assert parse_combo("Ctrl+Alt+P") == ("ctrl", "alt", "p")
    with pytest.raises(ActionError, match="unknown key 'entr'"):
        parse_combo("entr")
    with pytest.raises(ActionError, match="cannot type"):
        strokes_for_text("é")


def _still(pointer, t0, n, rate=(0, 0, 0)):
    out = []
    for i in range(n):
        out.append(pointer.update(t0 + i / 40, np.array(rate, float), np.zeros(3)))
    return out


def test_pointer_dead_zone_direction_and_speed_cap():
    p = PointerControl(PointerSettings(dead_zone_dps=3.0, max_speed_px_per_s=400,
                                       gain_x_px_per_deg=20, gain_y_px_per_deg=20), (1920, 1080))
    moves = _still(p, 0.0, 80, rate=(0, 0, 2.0))  # tremor-sized turning: nothing
    assert sum(abs(dx) + abs(dy) for dx, dy, _ in moves) == 0
    moves = _still(p, 2.0, 40, rate=(0, 0, -30.0))  # turning right at 30 deg/s, 1 s
    dx = sum(m[0] for m in moves)
    assert 300 < dx <= 400  # capped at 400 px/s
    _still(p, 3.0, 40)  # the smoothing lets go of the turn
    moves = _still(p, 4.0, 40, rate=(0, 15.0, 0))  # chin down: pointer down
    dy, dx = sum(m[1] for m in moves), sum(m[0] for m in moves)
    assert dy > 100 and dx == 0


def test_precision_mode_and_joystick():
    s = PointerSettings(dead_zone_dps=0.0, gain_x_px_per_deg=10, gain_y_px_per_deg=10,
                        acceleration=1.0)
    plain, fine = PointerControl(s, (1920, 1080)), PointerControl(s, (1920, 1080))
    fine.toggle_precision(0.0)
    a = sum(m[0] for m in _still(plain, 0, 40, rate=(0, 0, -10)))
    b = sum(m[0] for m in _still(fine, 0, 40, rate=(0, 0, -10)))
    assert b == pytest.approx(a * s.precision_factor, rel=0.05)
    js = PointerControl(PointerSettings(mode="joystick", joystick_dead_zone_deg=3.0,
                                        joystick_px_per_s_per_deg=50), (1920, 1080))
    tilted = np.array([0.0, 0.0, 8.0])  # right ear down 8 deg: 5 beyond the dead zone
    moves = [js.update(i / 40, np.zeros(3), tilted) for i in range(41)]
    assert sum(m[0] for m in moves) == pytest.approx(250, abs=10)
    turner = PointerControl(PointerSettings(mode="joystick", joystick_x_from="turn",
                                            joystick_px_per_s_per_deg=50), (1920, 1080))
    turned = np.array([-8.0, 0.0, 0.0])  # turned right 8 deg
    moves = [turner.update(i / 40, np.zeros(3), turned) for i in range(41)]
    assert sum(m[0] for m in moves) == pytest.approx(250, abs=10)


def test_dwell_clicks_once_then_waits():
    p = PointerControl(PointerSettings(dwell_s=1.0, dwell_radius_px=10, dwell_pause_s=1.5,
                                       dead_zone_dps=0.0), (1920, 1080))
    _still(p, 0.0, 20, rate=(0, 0, -20))  # move
    clicks = [i for i, m in enumerate(_still(p, 0.5, 200)) if m[2]]
    assert len(clicks) == 1 and 38 <= clicks[0] <= 50  # about 1 s after stopping


def test_gains_from_rom_span_the_screen():
    rom = {"axes": [{"comfortable_min_deg": -20, "comfortable_max_deg": 22},
                    {"comfortable_min_deg": -15, "comfortable_max_deg": 15}]}
    gx, gy = gains_from_rom(rom, (1920, 1080), 0.8)
    assert gx * 0.8 * 42 == pytest.approx(1920) and gy * 0.8 * 30 == pytest.approx(1080)
