"""Post-processing of per-window predictions: a chain of small filters over decisions,
each with its own state (after GRT's post-processing modules).

A decision is ``(t_s, label, confidence)``; ``rest`` means no gesture. Filters:

- ``ConfidenceThreshold``: the best label, if its probability reaches its threshold, else rest;
- ``Consensus(k, n)``: a label only once k of the last n windows agreed on it;
- ``Hysteresis(release)``: a running gesture stays 'on' until its confidence falls below
  ``release``; only the onset is an event;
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
    """Turns a run of decisions for one label into one onset event."""

    def __init__(self, release: float = 0.3):
        self.release = release
        self._active: str | None = None

    def __call__(self, d: Decision, probs_of: dict[str, float]) -> GestureEvent | None:
        if self._active is not None:
            if probs_of.get(self._active, 0.0) >= self.release and d.label in (REST, self._active):
                return None
            self._active = None
        if d.label != REST:
            self._active = d.label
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
                 release: float = 0.3, refractory_s: float = 0.6):
        self.labels = labels
        self.threshold = ConfidenceThreshold(labels, thresholds)
        self.consensus = Consensus(*consensus)
        self.hysteresis = Hysteresis(release)
        self.refractory = Refractory(refractory_s)

    @classmethod
    def for_model(cls, model) -> "PostProcessor":
        """The chain the model recommends (its contract's thresholds and ``postprocess``;
        models that name no post-processing get the defaults)."""
        settings = model.contract.get("postprocess", {})
        return cls(model.labels, model.thresholds,
                   consensus=tuple(settings.get("consensus", (2, 3))),
                   release=float(settings.get("release", 0.3)),
                   refractory_s=float(settings.get("refractory_s", 0.6)))

    def __call__(self, t_s: float, probs: np.ndarray) -> GestureEvent | None:
        d = self.consensus(self.threshold(t_s, probs))
        e = self.hysteresis(d, dict(zip(self.labels, map(float, probs))))
        return self.refractory(e)
