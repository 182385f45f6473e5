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
from hmi.recognition.postprocess import MOTION_S, PEAK_S, REST, GestureEvent, PostProcessor

_MAX_GAP_S = 0.5
"""A longer silence in the stream starts the resampling grid afresh (nothing is invented
across it; the windows after it wait for a full window of new data)."""


class UniformGrid:
    """A stream resampled once, as it arrives, onto one uniform grid ``t0 + j / rate_hz``
    (linear interpolation between the samples either side, across blocks): a fixed-length
    window is then a slice, not a resampling of every window again."""

    def __init__(self, rate_hz: float, n_columns: int):
        self.rate_hz = rate_hz
        self._t0: float | None = None
        self._next = 0
        self._first = 0
        """Grid index of the first point kept."""
        self._last: tuple[float, np.ndarray] | None = None
        self.x = np.empty((0, n_columns))

    def add(self, t_s: np.ndarray, x: np.ndarray) -> None:
        """Samples in time order (finite)."""
        if self._last is not None and t_s[0] - self._last[0] > _MAX_GAP_S:
            self._t0, self._last = None, None
        if self._t0 is None:
            self._t0, self._next, self._first = float(t_s[0]), 0, 0
            self.x = np.empty((0, x.shape[1]))
        if self._last is not None:
            t_s = np.concatenate([[self._last[0]], t_s])
            x = np.vstack([self._last[1], x])
        end = int(np.floor((t_s[-1] - self._t0) * self.rate_hz + 1e-6))
        if end >= self._next:
            times = self._t0 + np.arange(self._next, end + 1) / self.rate_hz
            new = np.column_stack([np.interp(times, t_s, x[:, i]) for i in range(x.shape[1])])
            self.x = np.vstack([self.x, new])
            self._next = end + 1
        self._last = (float(t_s[-1]), x[-1].copy())

    def forget_before(self, t_s: float) -> None:
        """Drop the grid points older than ``t_s`` (no window will reach back that far)."""
        if self._t0 is None:
            return
        drop = int(np.floor((t_s - self._t0) * self.rate_hz)) - self._first
        if drop > 0:
            self.x = self.x[drop:]
            self._first += drop

    def window(self, end_s: float, n: int) -> np.ndarray | None:
        """The ``n`` grid points at or before ``end_s`` (None where the grid lacks them)."""
        if self._t0 is None:
            return None
        last = int(np.floor((end_s - self._t0) * self.rate_hz + 1e-6))
        a, b = last - n + 1 - self._first, last + 1 - self._first
        if a < 0 or b > len(self.x):
            return None
        return self.x[a:b]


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
        self.motions: list[float | None] = []
        """Each window's motion (:meth:`_motion`; None when the chain does not read it), kept with
        ``keep_history``."""
        self.recent: list[tuple[float, np.ndarray]] = []
        self._keep = keep_history
        names = [model.spec.channels[i] for i in range(len(self._columns))]
        self._gyro = [i for i, name in enumerate(names) if name.startswith("gyro_") and name.endswith("_dps")]
        self._rest = model.labels.index(REST) if REST in model.labels else None
        spec = model.spec
        # the motion, only for a chain that reads it (re-arming on a pause)
        self._rates = [spec.channels.index(c) for c in spec.integrate] if self.post.reads_motion else []
        self._centred = [k for k, i in enumerate(self._rates) if spec.channels[i] in spec.centre]
        self._motion_n = max(1, int(round(MOTION_S * spec.rate_hz)))
        # fixed-length windows (every stream model): each sample resampled once, on one grid
        self._grid = UniformGrid(spec.rate_hz, len(self._columns)) if spec.fixed_s > 0 else None
        self._n_fixed = int(round(spec.fixed_s * spec.rate_hz))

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

    def _motion(self, x: np.ndarray) -> float | None:
        """A window's motion: the mean |angular rate| (its rate channels, in their unit) over its
        last MOTION_S; a rate whose zero is unknown (centred) measured from the window's median.
        None for a model without rate channels, or a chain that does not read it."""
        if not self._rates:
            return None
        rates = x[:, self._rates]  # a copy: fancy indexing
        if self._centred:
            rates[:, self._centred] -= np.median(rates[:, self._centred], axis=0)
        return float(np.linalg.norm(rates[-self._motion_n:], axis=1).mean())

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
        if self._grid is not None:
            self._grid.add(np.asarray(t_s, dtype=float), x)
        if self._next_end is None:
            self._next_end = self._t[0] + self.model.window_s
        ends = []
        while self._next_end <= self._t[-1] + 1e-9:
            ends.append(self._next_end)
            self._next_end += self.model.hop_s
        events = self._windows(ends)
        cut = np.searchsorted(self._t, self._t[-1] - self.model.window_s - 1.0)
        self._t, self._x = self._t[cut:], self._x[cut:]
        if self._grid is not None:
            self._grid.forget_before(self._t[-1] - self.model.window_s - 1.0)
        return events

    def _windows(self, ends: list[float]) -> list[GestureEvent]:
        if not ends:
            return []
        spec = self.model.spec
        feats, used, motions = [], [], []
        for end in ends:
            if self._grid is not None:
                x = self._grid.window(end, self._n_fixed)
                if x is None:
                    continue  # the stream's start, or just after a long gap: no full window
            else:  # trimmed windows (a takes-only model): each window resampled on its own
                sel = (self._t > end - self.model.window_s - 1e-9) & (self._t <= end + 1e-9)
                if sel.sum() < 8:
                    continue  # a gap in the stream: no window
                _, x = resample(self._t[sel], self._x[sel], spec.rate_hz)
            feats.append(window_features(x, spec))
            used.append(end)
            motions.append(self._motion(x))
        if not feats:
            return []
        probs = self.model.predict(np.stack(feats))
        events = []
        for end, p, motion in zip(used, probs, motions):
            self.recent.append((end, p))
            if self._keep:
                self.window_times.append(end)
                self.probabilities.append(p)
                self.motions.append(motion)
            event = self.post(end, p, motion)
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
