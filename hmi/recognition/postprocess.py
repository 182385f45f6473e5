"""Post-processing of per-window predictions: a chain of small filters over decisions,
each with its own state (after GRT's post-processing modules).

A decision is ``(t_s, label, confidence)``; ``rest`` means no gesture. Filters:

- ``ConfidenceThreshold``: the best label, if its probability reaches its threshold, else rest;
- ``Consensus(k, n)``: a label only once k of the last n windows agreed on it;
- ``Hysteresis(release, rearm_dip)``: a running gesture stays 'on' until its confidence falls
  below ``release``; only the onset is an event (and, re-arming, each new peak after a dip:
  one gesture done again and again);
- ``Refractory(seconds)``: no new event for a while after one.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

REST = "rest"
PEAK_S = 2.0
"""How far back a gesture's peak angular rate is looked for."""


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
    ``0.8 x durations_s[label]`` after the last one (nobody does a gesture again before it is
    done; a long gesture's own wobble is not a second one); a label with no duration is never
    re-armed."""

    def __init__(self, release: float = 0.3, rearm_dip: float = 0.0,
                 durations_s: dict[str, float] | None = None):
        self.release, self.rearm_dip = release, rearm_dip
        self.durations_s = durations_s or {}
        self._active: str | None = None
        self._peak = self._low = self._since = 0.0
        self._dipped = False

    def __call__(self, d: Decision, probs_of: dict[str, float]) -> GestureEvent | None:
        if self._active is not None:
            p = probs_of.get(self._active, 0.0)
            if p >= self.release and d.label in (REST, self._active):
                return self._again(d, p)
            self._active = None
        if d.label != REST:
            self._start(d, probs_of.get(d.label, d.confidence))
            return GestureEvent(d.t_s, d.label, d.confidence)
        return None

    def _start(self, d: Decision, p: float) -> None:
        self._active, self._peak, self._low, self._dipped, self._since = d.label, p, p, False, d.t_s

    def _again(self, d: Decision, p: float) -> GestureEvent | None:
        """The same label still on: a new event after a dip and a rise, if re-arming."""
        duration = self.durations_s.get(self._active)
        if self.rearm_dip <= 0 or duration is None:
            return None
        if not self._dipped:
            self._peak = max(self._peak, p)
            if p <= self._peak - self.rearm_dip:
                self._dipped, self._low = True, p
            return None
        self._low = min(self._low, p)
        if (d.label == self._active and p >= self._low + self.rearm_dip
                and d.t_s - self._since >= 0.8 * duration):
            self._start(d, p)
            return GestureEvent(d.t_s, d.label, d.confidence)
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


class PostProcessor:
    """The chain, as the live recogniser and `hmi recognize` both run it."""

    def __init__(self, labels: list[str], thresholds: dict[str, float], *, consensus=(2, 3),
                 release: float = 0.3, refractory_s: float = 0.6, rearm_dip: float = 0.0,
                 durations_s: dict[str, float] | None = None):
        self.labels = labels
        self.threshold = ConfidenceThreshold(labels, thresholds)
        self.consensus = Consensus(*consensus)
        self.hysteresis = Hysteresis(release, rearm_dip, durations_s)
        self.refractory = Refractory(refractory_s)

    @classmethod
    def for_model(cls, model) -> "PostProcessor":
        """The chain the model recommends (its contract's thresholds and ``postprocess``;
        models that name no post-processing get the defaults)."""
        settings = model.contract.get("postprocess", {})
        return cls(model.labels, model.thresholds,
                   consensus=tuple(settings.get("consensus", (2, 3))),
                   release=float(settings.get("release", 0.3)),
                   refractory_s=float(settings.get("refractory_s", 0.6)),
                   rearm_dip=float(settings.get("rearm_dip", 0.0)),
                   durations_s={str(k): float(v) for k, v in dict(model.contract.get("durations_s", {})).items()})

    def __call__(self, t_s: float, probs: np.ndarray) -> GestureEvent | None:
        d = self.consensus(self.threshold(t_s, probs))
        e = self.hysteresis(d, dict(zip(self.labels, map(float, probs))))
        return self.refractory(e)
