"""Live recognition: a sliding window over a stream, the model, the post-processing chain.

``hmi recognize`` runs exactly this class over a recording; the live pipeline feeds it
sample blocks as they arrive. Window ends step by the model's hop; each window is
resampled, trimmed and stretched as in training, and the post-processor turns the
per-window probabilities into gesture events.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hmi.recognition.features import RecognitionError, resample, select_channels, window_features
from hmi.recognition.onnx_model import GestureModel
from hmi.recognition.postprocess import PEAK_S, REST, GestureEvent, PostProcessor


class StreamRecognizer:
    """Live recognition: feeds a sensor's calibrated samples into windows every hop, runs the ONNX
    model and its post-processing, and returns the gestures it finds."""

    def __init__(self, model: GestureModel, channels: list[str], where: str = "the stream",
                 post: PostProcessor | None = None, keep_history: bool = True):
        """``keep_history``: keep every window's time and probabilities (for evaluation);
        a live run only needs ``recent``, the windows of the last :meth:`process` call."""
        self.model = model
        self._columns = select_channels(channels, model.spec, where)
        self.post = post or PostProcessor.for_model(model)
        self._t = np.empty(0)
        self._x = np.empty((0, len(self._columns)))
        self._next_end: float | None = None
        self.window_times: list[float] = []
        self.probabilities: list[np.ndarray] = []
        self.recent: list[tuple[float, np.ndarray]] = []
        self._keep = keep_history
        names = [model.spec.channels[i] for i in range(len(self._columns))]
        self._gyro = [i for i, name in enumerate(names) if name.startswith("gyro_") and name.endswith("_dps")]
        self._rest = model.labels.index(REST) if REST in model.labels else None

    @property
    def rest_probabilities(self) -> list[tuple[float, float]]:
        """``(t_s, p_rest)`` of each window of the last :meth:`process` call (1.0 when the
        model has no rest class): what the pointer's gesture freeze reads."""
        if self._rest is None:
            return [(t, 1.0) for t, _ in self.recent]
        return [(t, float(p[self._rest])) for t, p in self.recent]

    def _peak_dps(self, t_s: float) -> float:
        if not self._gyro:
            return 0.0
        sel = (self._t >= t_s - PEAK_S - 1e-9) & (self._t <= t_s + 1e-9)
        if not sel.any():
            return 0.0
        return float(np.linalg.norm(self._x[sel][:, self._gyro], axis=1).max())

    def process(self, t_s: np.ndarray, x: np.ndarray) -> list[GestureEvent]:
        """Feed samples (t_s increasing; x with the stream's channels); returns new events."""
        self.recent = []
        x = np.asarray(x, dtype=float)[:, self._columns]
        keep = np.all(np.isfinite(x), axis=1)
        if not keep.all():
            t_s, x = np.asarray(t_s)[keep], x[keep]
        if not len(t_s):
            return []
        self._t = np.concatenate([self._t, t_s])
        self._x = np.vstack([self._x, x])
        if self._next_end is None:
            self._next_end = self._t[0] + self.model.window_s
        ends = []
        while self._next_end <= self._t[-1] + 1e-9:
            ends.append(self._next_end)
            self._next_end += self.model.hop_s
        events = self._windows(ends)
        cut = np.searchsorted(self._t, self._t[-1] - self.model.window_s - 1.0)
        self._t, self._x = self._t[cut:], self._x[cut:]
        return events

    def _windows(self, ends: list[float]) -> list[GestureEvent]:
        if not ends:
            return []
        spec = self.model.spec
        feats, used = [], []
        for end in ends:
            sel = (self._t > end - self.model.window_s - 1e-9) & (self._t <= end + 1e-9)
            if sel.sum() < 8:
                continue  # a gap in the stream: no window
            t, x = resample(self._t[sel], self._x[sel], spec.rate_hz)
            feats.append(window_features(x, spec))
            used.append(end)
        if not feats:
            return []
        probs = self.model.predict(np.stack(feats))
        events = []
        for end, p in zip(used, probs):
            self.recent.append((end, p))
            if self._keep:
                self.window_times.append(end)
                self.probabilities.append(p)
            event = self.post(end, p)
            if event is not None:
                events.append(dataclasses.replace(event, peak_dps=self._peak_dps(event.t_s)))
        return events


def recognize_recording(model: GestureModel, t_s: np.ndarray, x: np.ndarray,
                        channels: list[str], where: str, block_s: float = 5.0
                        ) -> tuple[list[GestureEvent], StreamRecognizer]:
    """Run the live recogniser over a whole recording, in blocks as a stream would come."""
    if len(t_s) < 2:
        raise RecognitionError(f"{where} is too short to recognise anything")
    rec = StreamRecognizer(model, channels, where)
    events = []
    edges = np.arange(t_s[0], t_s[-1] + block_s, block_s)
    for a, b in zip(edges[:-1], edges[1:]):
        sel = (t_s >= a) & (t_s < b)
        if sel.any():
            events += rec.process(t_s[sel], x[sel])
    return events, rec
