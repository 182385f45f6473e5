"""The action engine: gesture events in, key, button, scroll and mode actions out.

For each recognised gesture it checks, in this order, and reports a rejection with the
reason when one fails: the pause gesture (toggles pause, always heard), a pending
confirmation, pause, a binding for the gesture in the current mode, the binding's
confidence and amplitude thresholds (scaled by fatigue), its cooldown, and the minimum gap
after the last action (FABI's anti-tremor timing). Risky bindings wait for the confirming
gesture. Taps are held ``min_press_s`` and spaced ``min_release_s``; those timed steps are
queued and run as stream time passes (:meth:`advance`), so nothing here sleeps.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable
from dataclasses import dataclass

from hmi.actions.bindings import Binding
from hmi.actions.events import Event, EventKind
from hmi.actions.fatigue import FatigueTracker
from hmi.actions.keys import strokes_for_text
from hmi.actions.safety import SafeOutput
from hmi.profiles.sections import SAFETY, SENSITIVITY
from hmi.recognition.postprocess import GestureEvent
from hmi.vocabulary import ActionKind, Button, Held, Mode


@dataclass(frozen=True)
class EngineSettings:
    """The action engine's settings from the profile's ``[safety]`` and ``[sensitivity]``: pause
    and confirm gestures, the confirmation window, press/release/gap timing, starting paused."""

    pause_gesture: str = SAFETY.pause_gesture
    confirm_gesture: str = SAFETY.confirm_gesture
    confirm_window_s: float = SAFETY.confirm_window_s
    min_press_s: float = SENSITIVITY.min_press_s
    min_release_s: float = SENSITIVITY.min_release_s
    min_gap_s: float = SENSITIVITY.min_gap_s
    start_paused: bool = SAFETY.start_paused


class ActionEngine:
    """Gestures to actions: finds the binding of each recognised gesture, applies its thresholds,
    cooldown, mode and confirmation, fires it through the :class:`SafeOutput`, and reports every
    action and refusal (with its reason) as an event. Runs on stream time (``now_s``), so a
    replay acts exactly as the live run did."""

    def __init__(self, bindings: list[Binding], settings: EngineSettings, output: SafeOutput,
                 report: Callable[[Event], None], fatigue: FatigueTracker | None = None,
                 toggles: dict[str, Callable[[float], None]] | None = None):
        self.bindings = bindings
        self.settings = settings
        self.output = output
        self._report = report
        self.fatigue = fatigue or FatigueTracker(enabled=False)
        self._toggles = toggles or {}
        """'precision' and 'recenter' actions call these with the stream time."""
        self.mode = Mode.PAUSED if settings.start_paused else Mode.POINTER
        self.waiting_for_neutral = settings.start_paused
        self._resume_mode = Mode.POINTER
        self._stay_paused = ""
        """Why a pause asked for while waiting for the neutral pose outlasts its capture."""
        self._pending: tuple[Binding, float, float] | None = None
        self._last_fired: dict[int, float] = {}
        self._last_action_s = float("-inf")
        self._queue: list[tuple[float, int, str, str, str]] = []
        self._seq = 0
        self.now_s = float("-inf")
        self.stopped = False

    # time -------------------------------------------------------------------------------
    def advance(self, t_s: float) -> None:
        """Stream time has reached t_s: run due steps, expire confirmations, check holds."""
        self.now_s = max(self.now_s, t_s)
        while self._queue and self._queue[0][0] <= self.now_s + 1e-9:
            due, _, op, kind, name = heapq.heappop(self._queue)
            if op == "press":
                self.output.press(kind, name, due, counted=False)
            else:
                self.output.release(kind, name, due)
        if self._pending and self.now_s > self._pending[1]:
            b = self._pending[0]
            self._pending = None
            self._reject(self.now_s, b.gesture, f"{b.label} was not confirmed within "
                         f"{self.settings.confirm_window_s:g} s")
        self.output.tick(self.now_s)

    def _at(self, t_s: float, op: str, kind: str, name: str) -> None:
        self._seq += 1
        heapq.heappush(self._queue, (t_s, self._seq, op, kind, name))

    # modes and safety -------------------------------------------------------------------
    @property
    def pointer_active(self) -> bool:
        return self.mode is Mode.POINTER and not self.stopped

    def set_mode(self, mode: Mode, t_s: float, why: str) -> None:
        mode = Mode(mode)
        if mode == self.mode:
            return
        self.release_all(f"mode {self.mode} -> {mode}", t_s)
        if mode == Mode.PAUSED:
            self._resume_mode = self.mode
        self.mode = mode
        self._pending = None
        self._report(Event(EventKind.MODE, t_s, mode=mode, why=why))

    def pause(self, t_s: float, why: str) -> None:
        if self.mode is Mode.PAUSED and self.waiting_for_neutral and not self._stay_paused:
            # paused for the neutral pose already: this pause (a low battery, the user's) must
            # outlast the capture, and say why
            self._stay_paused = why
            self._report(Event(EventKind.MODE, t_s, mode=Mode.PAUSED, why=why))
            return
        self.set_mode(Mode.PAUSED, t_s, why)

    def resume(self, t_s: float, why: str) -> None:
        if self.waiting_for_neutral:
            self._reject(t_s, "resume", "the neutral pose is not captured yet: hold still")
            return
        self._stay_paused = ""
        self.set_mode(self._resume_mode if self.mode is Mode.PAUSED else self.mode, t_s, why)

    def toggle_pause(self, t_s: float, why: str) -> None:
        (self.resume if self.mode is Mode.PAUSED else self.pause)(t_s, why)

    def neutral_captured(self, t_s: float) -> None:
        if self.waiting_for_neutral:
            self.waiting_for_neutral = False
            if self._stay_paused:
                self._report(Event(EventKind.MODE, t_s, mode=Mode.PAUSED,
                                   why=f"neutral pose captured; still paused: {self._stay_paused}"))
                return
            self.set_mode(self._resume_mode, t_s, "neutral pose captured")

    def release_all(self, why: str, t_s: float) -> None:
        self._queue.clear()  # a queued press must not come after the release
        self.output.release_all(why, t_s)

    def emergency_stop(self, t_s: float, why: str) -> None:
        self.release_all(why, t_s)
        self.mode, self.stopped = Mode.PAUSED, True
        self._report(Event(EventKind.MODE, t_s, mode=Mode.STOPPED, why=why))

    # gestures ---------------------------------------------------------------------------
    def _reject(self, t_s: float, gesture: str, why: str) -> None:
        self._report(Event(EventKind.REJECTED, t_s, gesture=gesture, why=why))

    def handle(self, event: GestureEvent) -> None:
        """Act on a recognised gesture (or say why not), at its stream time."""
        t, peak_dps = event.t_s, event.peak_dps
        self.advance(t)
        self._report(Event(EventKind.RECOGNISED, t, gesture=event.label,
                           confidence=round(event.confidence, 3), peak_dps=round(peak_dps, 1)))
        if self.stopped:
            return self._reject(t, event.label, "stopped")
        s = self.settings
        if event.label == s.pause_gesture:
            return self.toggle_pause(t, f"{event.label} (pause gesture)")
        if self._pending:
            b, _, _ = self._pending
            self._pending = None
            if event.label == s.confirm_gesture:
                return self._fire(b, t, confirmed=True)
            self._reject(t, b.gesture, f"{b.label} not confirmed: {event.label} came instead")
        if self.mode is Mode.PAUSED:
            return self._reject(t, event.label, "paused" if not self.waiting_for_neutral
                                else "waiting for the neutral pose")
        b = next((b for b in self.bindings if b.gesture == event.label
                  and b.in_mode in ("any", self.mode)), None)
        if b is None:
            return self._reject(t, event.label, f"no binding for {event.label} in {self.mode} mode")
        f = self.fatigue.factor(event.label)
        if event.confidence < b.min_confidence * f:
            return self._reject(t, event.label, f"confidence {event.confidence:.2f} below "
                                f"{b.min_confidence * f:.2f}")
        if peak_dps < b.min_peak_dps * f:
            return self._reject(t, event.label, f"too small ({peak_dps:.0f} deg/s, needs "
                                f"{b.min_peak_dps * f:.0f})")
        if t - self._last_fired.get(b.index, float("-inf")) < b.cooldown_s:
            return self._reject(t, event.label, f"cooldown ({b.cooldown_s:g} s)")
        if t - self._last_action_s < s.min_gap_s:
            return self._reject(t, event.label, f"within min_gap_s ({s.min_gap_s:g} s) of the "
                                "last action")
        self.fatigue.observe(event.label, peak_dps)
        if b.confirm:
            self._pending = (b, t + s.confirm_window_s, event.confidence)
            self._last_action_s = t
            self._report(Event(EventKind.CONFIRM, t, gesture=b.gesture, action=b.label,
                               why=f"{s.confirm_gesture} within {s.confirm_window_s:g} s confirms"))
            return None
        return self._fire(b, t)

    def dwell_click(self, t_s: float) -> None:
        if self.mode is not Mode.POINTER or self.stopped:
            return
        if self.output.press(Held.BUTTON, Button.LEFT, t_s):
            self._at(t_s + self.settings.min_press_s, "release", Held.BUTTON, Button.LEFT)
            self._last_action_s = t_s
            self._report(Event(EventKind.ACTION, t_s, gesture="dwell", action="click left"))

    def _fire(self, b: Binding, t: float, confirmed: bool = False) -> None:
        self._last_fired[b.index] = t
        self._last_action_s = t
        p, r = self.settings.min_press_s, self.settings.min_release_s
        ok = True
        if b.action in (ActionKind.KEY, ActionKind.CHORD, ActionKind.HOLD):
            ok = self._chord(b.keys, t, b.hold_s if b.action is ActionKind.HOLD else p)
        elif b.action is ActionKind.TEXT:
            ok = self._text(b.text, t, p, r)
        elif b.action in (ActionKind.CLICK, ActionKind.DOUBLE_CLICK):
            ok = self.output.press(Held.BUTTON, b.button, t)
            if ok:
                self._at(t + p, "release", Held.BUTTON, b.button)
                if b.action is ActionKind.DOUBLE_CLICK:
                    self._at(t + p + r, "press", Held.BUTTON, b.button)
                    self._at(t + 2 * p + r, "release", Held.BUTTON, b.button)
        elif b.action is ActionKind.DRAG_TOGGLE:
            if self.output.is_held(Held.BUTTON, b.button):
                self.output.release(Held.BUTTON, b.button, t)
            else:
                ok = self.output.press(Held.BUTTON, b.button, t)
        elif b.action is ActionKind.SCROLL:
            ok = self.output.scroll(b.scroll_steps, t)
        elif b.action is ActionKind.MODE:
            self.set_mode(b.mode, t, f"{b.gesture} (binding)")
        elif b.action is ActionKind.PAUSE:
            self.toggle_pause(t, f"{b.gesture} (binding)")
        elif b.action in self._toggles:
            self._toggles[b.action](t)
        if ok:
            self._report(Event(EventKind.ACTION, t, gesture=b.gesture, action=b.label,
                               confirmed=True if confirmed else None))

    def _chord(self, keys: tuple[str, ...], t: float, held_s: float) -> bool:
        if not self.output.press(Held.KEY, keys[0], t):
            return False
        for k in keys[1:]:
            self.output.press(Held.KEY, k, t, counted=False)
        for k in reversed(keys):
            self._at(t + held_s, "release", Held.KEY, k)
        return True

    def _text(self, text: str, t: float, p: float, r: float) -> bool:
        first = True
        for key, shift in strokes_for_text(text):
            keys = ("shift", key) if shift else (key,)
            if first:
                if not self._chord(keys, t, p):
                    return False
                first = False
            else:
                for k in keys:
                    self._at(t, "press", Held.KEY, k)
                for k in reversed(keys):
                    self._at(t + p, "release", Held.KEY, k)
            t += p + r
        return True
