"""Post-processing of per-window predictions: a chain of small filters over decisions,
each with its own state (after GRT's post-processing modules).

A decision is ``(t_s, label, confidence)``; ``rest`` means no gesture. Filters:

- ``ConfidenceThreshold``: the best label, if its probability reaches its threshold, else rest;
- ``Consensus(k, n)``: a label only once k of the last n windows agreed on it;
- ``Hysteresis(release, rearm_dip, pause=…)``: a running gesture stays 'on' until its confidence
  falls below ``release``; only the onset is an event (and, re-arming, each new peak after a dip,
  or each new movement after a pause in the motion: one gesture done again and again);
- ``Refractory(seconds)``: no new event for a while after one;
- ``SameGestureGap(durations_s, fraction)``: no event of a gesture within ``fraction`` of its
  duration after the last one of it.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from hmi.errors import HmiError

REST = "rest"
PEAK_S = 2.0
"""How far back a gesture's peak angular rate is looked for."""
REARM_DIP_UNITS = ("probability", "log-odds")
"""What a model contract's ``rearm_dip`` may be measured in (``rearm_dip_units``)."""
SAME_GESTURE_FRACTION = 0.8
"""Of a gesture's duration: how long after one of its events another can be a new performance
(re-arming waits this long; new models' ``same_gesture_gap_durations``)."""
LOG_ODDS_FLOOR = 1e-6
"""Probabilities are kept this far from 0 and 1 before their log-odds are taken."""
MOTION_S = 0.2
"""A window's motion (what re-arming on a pause reads): the mean |angular rate| over its last
this-many seconds (hmi.recognition.recognizer.StreamRecognizer)."""


@dataclass(frozen=True)
class PauseRearm:
    """Re-arming on a pause in the motion (a model contract's ``rearm_pause``): after an event,
    once the motion has fallen below ``pause`` x its peak since the event and then risen over
    ``move`` x that peak, the same label still winning ``after_s`` after that rise is a new
    event. The window still holds the last performance then, so the probability need not dip."""

    pause: float
    move: float
    after_s: float

    @classmethod
    def from_contract(cls, settings: dict) -> "PauseRearm | None":
        given = settings.get("rearm_pause")
        if not given:
            return None
        try:
            out = cls(float(given["pause"]), float(given["move"]), float(given["after_s"]))
        except (KeyError, TypeError, ValueError):
            raise HmiError(f"the model's rearm_pause is {given!r}, not {{pause, move, after_s}}: "
                           "train the model again") from None
        if not 0 < out.pause < out.move or out.after_s < 0:
            raise HmiError(f"the model's rearm_pause {given!r} needs 0 < pause < move and after_s >= 0: "
                           "train the model again")
        return out


@dataclass(frozen=True)
class Decision:
    """The model's verdict for one window: the best label and its confidence."""

    t_s: float
    label: str
    confidence: float


@dataclass(frozen=True)
class GestureEvent:
    """A recognised gesture: its label, confidence, stream time, and the peak angular rate
    of the movement (what the action engine's amplitude thresholds and fatigue read)."""

    t_s: float
    label: str
    confidence: float
    peak_dps: float = 0.0
    """Peak |angular rate| over the ``PEAK_S`` before ``t_s``, deg/s (0 when the model
    has no gyroscope channel)."""


class ConfidenceThreshold:
    """Keeps a decision only when its confidence reaches its label's threshold."""

    def __init__(self, labels: list[str], thresholds: dict[str, float], default: float = 0.5):
        self.labels = labels
        self.thresholds = np.array([thresholds.get(lab, default) for lab in labels])

    def __call__(self, t_s: float, probs: np.ndarray) -> Decision:
        k = int(np.argmax(probs))
        label = self.labels[k]
        if label == REST or probs[k] < self.thresholds[k]:
            return Decision(t_s, REST, float(probs[k]))
        return Decision(t_s, label, float(probs[k]))


class Consensus:
    """Keeps a label only when it won ``k`` of the last ``n`` windows."""

    def __init__(self, k: int = 2, n: int = 3):
        self.k, self._recent = k, deque(maxlen=n)

    def __call__(self, d: Decision) -> Decision:
        self._recent.append(d)
        if d.label == REST:
            return d
        agree = [x for x in self._recent if x.label == d.label]
        if len(agree) >= self.k:
            return Decision(d.t_s, d.label, float(np.mean([x.confidence for x in agree])))
        return Decision(d.t_s, REST, d.confidence)


class Hysteresis:
    """Turns a run of decisions for one label into one onset event.

    With ``rearm_dip`` > 0 a run can hold several performances: the same gesture done again
    and again, closer together than a window is long, keeps its label on, but its probability
    dips between performances (it peaks while one passes the window's middle). Once the running
    label's probability has fallen ``rearm_dip`` below its peak since the last event, the next
    rise of ``rearm_dip`` above the low point that follows is a new event — but not before
    ``SAME_GESTURE_FRACTION`` (0.8) x ``durations_s[label]`` after the last one (nobody does a
    gesture again before it is done; a long gesture's own wobble is not a second one): a dip and
    rise sooner than that were inside one performance, and the cycle (a dip, then a rise) begins
    again from the rise, as on a pause below; a label with no duration is never re-armed. With
    ``dip_in_log_odds`` the dip and the rise are measured in log-odds, log(p / (1 - p)), instead
    of probability: between two performances a confident model's probability may only fall from
    0.99 to 0.95 — a dip of 0.04, but of 1.6 in log-odds.

    With ``pause`` (:class:`PauseRearm`) and a window's ``motion`` given, re-arming reads the
    motion instead of the dip: a pause after the event, then a new movement, and the label
    still winning ``pause.after_s`` into it; sooner than the same 0.8 of its duration after the
    last event, that was a pause inside one performance, and the cycle begins again from there
    (a pause, a movement) rather than waiting for the 0.8. Without motion (a model with no rate
    channel) the dip rule stays."""

    def __init__(self, release: float = 0.3, rearm_dip: float = 0.0,
                 durations_s: dict[str, float] | None = None, dip_in_log_odds: bool = False,
                 pause: PauseRearm | None = None):
        self.release, self.rearm_dip = release, rearm_dip
        self.durations_s = durations_s or {}
        self.dip_in_log_odds = dip_in_log_odds
        self.pause = pause
        self._active: str | None = None
        self._peak = self._low = self._since = 0.0
        self._dipped = False
        self._phase, self._motion_peak, self._moved_at = "", 0.0, 0.0

    def __call__(self, d: Decision, probs_of: dict[str, float], motion: float | None = None) -> GestureEvent | None:
        if self._active is not None:
            p = probs_of.get(self._active, 0.0)
            if p >= self.release and d.label in (REST, self._active):
                if self.pause is not None and motion is not None:
                    return self._after_pause(d, p, motion)
                return self._again(d, p)
            self._active = None
        if d.label != REST:
            self._start(d, self._level(probs_of.get(d.label, d.confidence)), motion)
            return GestureEvent(d.t_s, d.label, d.confidence)
        return None

    def _level(self, p: float) -> float:
        """What the dip is measured on: the probability, or its log-odds."""
        if not self.dip_in_log_odds:
            return p
        p = min(max(p, LOG_ODDS_FLOOR), 1.0 - LOG_ODDS_FLOOR)
        return float(np.log(p / (1.0 - p)))

    def _start(self, d: Decision, level: float, motion: float | None = None) -> None:
        """``level``: the label's probability as the dip is measured (``_level``)."""
        self._active, self._peak, self._low, self._dipped, self._since = d.label, level, level, False, d.t_s
        self._phase, self._motion_peak = "moving", motion or 0.0

    def _after_pause(self, d: Decision, p: float, motion: float) -> GestureEvent | None:
        """The same label still on, re-arming on a pause: moving (the event's own performance:
        its peak motion kept), paused, moving again (since when), then a new event."""
        duration = self.durations_s.get(self._active)
        if self.rearm_dip <= 0 or duration is None:
            return None
        if self._phase == "moving":
            self._motion_peak = max(self._motion_peak, motion)
            if motion < self.pause.pause * self._motion_peak:
                self._phase = "paused"
        elif self._phase == "paused":
            if motion > self.pause.move * self._motion_peak:
                self._phase, self._moved_at = "again", d.t_s
        elif d.label == self._active and d.t_s - self._moved_at >= self.pause.after_s:
            return self._rearmed(d, self._level(p), duration, motion)  # from this movement
        return None

    def _again(self, d: Decision, p: float) -> GestureEvent | None:
        """The same label still on: a new event after a dip and a rise, if re-arming."""
        duration = self.durations_s.get(self._active)
        if self.rearm_dip <= 0 or duration is None:
            return None
        level = self._level(p)
        if not self._dipped:
            self._peak = max(self._peak, level)
            if level <= self._peak - self.rearm_dip:
                self._dipped, self._low = True, level
            return None
        self._low = min(self._low, level)
        if d.label == self._active and level >= self._low + self.rearm_dip:
            return self._rearmed(d, level, duration)  # from this rise
        return None

    def _rearmed(self, d: Decision, level: float, duration: float, motion: float | None = None) -> GestureEvent | None:
        """A new performance by either rule (a pause and a movement, or a dip and a rise): the cycle
        begins again from here; an event if the last one is at least SAME_GESTURE_FRACTION of the
        gesture's duration ago. Sooner, it was a pause or a dip inside the same performance: no
        event (waiting out the 0.8 instead let the performance's second half re-arm), and the last
        event's time kept."""
        last_event = self._since
        self._start(d, level, motion)
        if d.t_s - last_event >= SAME_GESTURE_FRACTION * duration:
            return GestureEvent(d.t_s, d.label, d.confidence)
        self._since = last_event
        return None


class Refractory:
    """Drops a gesture that follows the last one within ``seconds``."""

    def __init__(self, seconds: float = 0.6):
        self.seconds = seconds
        self._last = -np.inf

    def __call__(self, e: GestureEvent | None) -> GestureEvent | None:
        if e is None or e.t_s - self._last < self.seconds:
            return None
        self._last = e.t_s
        return e


class SameGestureGap:
    """Drops an event of the gesture of an earlier one within ``fraction`` x that gesture's
    duration (``durations_s``; none known, none dropped) of it: nobody starts a gesture again
    before it is done, so a long one whose probability falls below ``release`` in its middle
    and rises again is one event, not two (re-arming already waits as long: Hysteresis)."""

    def __init__(self, durations_s: dict[str, float] | None = None, fraction: float = 0.0):
        self.durations_s, self.fraction = durations_s or {}, fraction
        self._last: dict[str, float] = {}

    def __call__(self, e: GestureEvent | None) -> GestureEvent | None:
        if e is None:
            return None
        last = self._last.get(e.label)
        if last is not None and e.t_s - last < self.fraction * self.durations_s.get(e.label, 0.0):
            return None
        self._last[e.label] = e.t_s
        return e


class PostProcessor:
    """The chain, as the live recogniser and `hmi recognize` both run it."""

    def __init__(self, labels: list[str], thresholds: dict[str, float], *, consensus=(2, 3),
                 release: float = 0.3, refractory_s: float = 0.6, rearm_dip: float = 0.0,
                 durations_s: dict[str, float] | None = None, dip_in_log_odds: bool = False,
                 same_gesture_gap: float = 0.0, pause: PauseRearm | None = None):
        self.labels = labels
        self.threshold = ConfidenceThreshold(labels, thresholds)
        self.consensus = Consensus(*consensus)
        self.hysteresis = Hysteresis(release, rearm_dip, durations_s, dip_in_log_odds, pause)
        self.refractory = Refractory(refractory_s)
        self.gap = SameGestureGap(durations_s, same_gesture_gap)

    @classmethod
    def for_model(cls, model) -> "PostProcessor":
        """The chain the model recommends (its contract's thresholds and ``postprocess``;
        models that name no post-processing get the defaults; a ``rearm_dip`` is in probability
        unless ``rearm_dip_units`` says "log-odds"; ``same_gesture_gap_durations`` absent is 0;
        ``rearm_pause`` absent: re-arming on the dip alone)."""
        settings = model.contract.get("postprocess", {})
        units = settings.get("rearm_dip_units", "probability")
        if units not in REARM_DIP_UNITS:
            raise HmiError(f"the model's rearm_dip_units is {units!r}, which this wisp-hmi does not know "
                           f"({' or '.join(REARM_DIP_UNITS)}): update wisp-hmi or train the model again")
        return cls(model.labels, model.thresholds,
                   consensus=tuple(settings.get("consensus", (2, 3))),
                   release=float(settings.get("release", 0.3)),
                   refractory_s=float(settings.get("refractory_s", 0.6)),
                   rearm_dip=float(settings.get("rearm_dip", 0.0)), dip_in_log_odds=units == "log-odds",
                   same_gesture_gap=float(settings.get("same_gesture_gap_durations", 0.0)),
                   pause=PauseRearm.from_contract(settings),
                   durations_s={str(k): float(v) for k, v in dict(model.contract.get("durations_s", {})).items()})

    @property
    def reads_motion(self) -> bool:
        """Whether the chain uses each window's motion (re-arming on a pause)."""
        return self.hysteresis.pause is not None and self.hysteresis.rearm_dip > 0

    def __call__(self, t_s: float, probs: np.ndarray, motion: float | None = None) -> GestureEvent | None:
        """``motion``: the window's motion (:data:`MOTION_S`; None without rate channels)."""
        d = self.consensus(self.threshold(t_s, probs))
        e = self.hysteresis(d, dict(zip(self.labels, map(float, probs))), motion)
        return self.gap(self.refractory(e))
