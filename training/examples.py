"""Training examples from a gesture dataset, as a live window sees them: each take and
stream gesture as a window (and, for a gesture longer than a fixed window, the windows
sliding over it), rest windows, takes performed anew over the user's own activity, and the
null class's partial gestures (training.train.fit draws them every epoch)."""

from __future__ import annotations

from collections import Counter

import numpy as np

from hmi.recognition.dataset import REST, GestureDataset
from hmi.recognition.features import FeatureSpec, resample, select_channels, window_features


def label_durations(data: GestureDataset, spec: FeatureSpec, takes: bool = True) -> dict[str, float]:
    """Each gesture's median duration (s): its stream labels, and (``takes``) the movement in
    its takes (:func:`_active`)."""
    found: dict[str, list[float]] = {}
    for stream in data.streams:
        for start, end, label in stream.events:
            found.setdefault(label, []).append(end - start)
    for take in data.takes if takes else []:
        if take.label == REST:
            continue
        rec = take.recording
        _, x = resample(rec.t_s, rec.x[:, select_channels(list(rec.channels), spec, rec.path)], spec.rate_hz)
        lo, hi = _active(x, spec)
        if hi > lo:
            found.setdefault(take.label, []).append((hi - lo) / spec.rate_hz)
    return {lab: float(np.median(v)) for lab, v in found.items() if lab != REST}


def _movement(x: np.ndarray, spec: FeatureSpec) -> tuple[int, int]:
    """Where a take's movement is (first and last sample): where its angle (the integral of
    its rates) is over a fifth of its largest excursion from rest; tremor barely moves the
    angle. The whole take when the spec has no rate channels."""
    if not spec.integrate:
        return 0, len(x) - 1
    rates = x[:, [spec.channels.index(c) for c in spec.integrate]]
    angle = np.cumsum(rates - np.median(rates, axis=0), axis=0) / spec.rate_hz
    edge = max(2, int(0.3 * spec.rate_hz))
    rest = 0.5 * (angle[:edge].mean(0) + angle[-edge:].mean(0))
    excursion = np.linalg.norm(angle - rest, axis=1)
    active = np.flatnonzero(excursion > 0.2 * excursion.max())
    return (int(active[0]), int(active[-1])) if len(active) else (0, len(x) - 1)


def _active(x: np.ndarray, spec: FeatureSpec) -> tuple[int, int]:
    """Where a take's gesture is (first and last sample): :func:`_movement` with rate channels,
    else where its motion energy (channels standardised, their median removed, 0.2-s mean) is
    over a quarter of its peak; (0, 0) for a take without any change."""
    if spec.integrate:
        return _movement(x, spec)
    k = max(1, int(round(0.2 * spec.rate_hz)))
    energy = np.convolve(np.linalg.norm((x - np.median(x, 0)) / (x.std(0) + 1e-9), axis=1),
                         np.ones(k) / k, mode="same")
    active = np.flatnonzero(energy > 0.25 * energy.max()) if energy.max() > 0 else []
    return (int(active[0]), int(active[-1])) if len(active) else (0, 0)


CROP_MARGIN_S = 0.25
"""Around a gesture's span, for the windows sliding over it."""
ROOM_S = 0.8
"""A window holds a gesture whole when it is this much longer than the gesture's median duration."""


def longer_than_window(durations_s: dict[str, float], window_s: float) -> list[str]:
    """The gestures a fixed window of ``window_s`` does not hold whole (median duration + ROOM_S
    over it), longest first; none without fixed windows."""
    long = [lab for lab, d in durations_s.items() if window_s > 0 and d + ROOM_S > window_s]
    return sorted(long, key=lambda lab: -durations_s[lab])


def sliding_crops(x: np.ndarray, spec: FeatureSpec, hop_s: float) -> list[np.ndarray]:
    """A gesture longer than the fixed window (``x``: its span and CROP_MARGIN_S either side)
    as the live windows see it while it goes on: every window of the fixed length inside it,
    ``hop_s`` apart. Nothing for a gesture the window holds whole, or without fixed windows: its
    centred window is already its example."""
    n, hop = int(round(spec.fixed_s * spec.rate_hz)), int(round(hop_s * spec.rate_hz))
    if spec.fixed_s <= 0 or hop < 1 or len(x) < n + hop:
        return []
    return [x[a:a + n] for a in range(0, len(x) - n + 1, hop)]


def take_features(data: GestureDataset, spec: FeatureSpec, crop_hop_s: float = 0.0,
                  durations_s: dict[str, float] | None = None):
    """Features of every take and of stream events; rest from rest takes and stream gaps. With
    ``crop_hop_s``, each performance of a gesture too long for the fixed window
    (:func:`longer_than_window`, by ``durations_s``: :func:`label_durations` when not given) also
    gives the windows sliding over it (:func:`sliding_crops`)."""
    xs, ys, raw, backgrounds = [], [], [], []
    margin = int(round(CROP_MARGIN_S * spec.rate_hz))
    long = set()
    if crop_hop_s > 0 and spec.fixed_s > 0:
        long = set(longer_than_window(label_durations(data, spec) if durations_s is None else durations_s,
                                      spec.fixed_s))

    def crops(label: str, span: np.ndarray) -> None:
        for piece in sliding_crops(span, spec, crop_hop_s):
            xs.append(window_features(piece, spec))
            ys.append(label)

    for take in data.takes:
        rec = take.recording
        cols = select_channels(list(rec.channels), spec, rec.path)
        t, x = resample(rec.t_s, rec.x[:, cols], spec.rate_hz)
        xs.append(window_features(x, spec))
        ys.append(take.label)
        raw.append((take.label, x))
        if take.label == REST:
            backgrounds.append(x)
        elif take.label in long:
            lo, hi = _active(x, spec)
            crops(take.label, x[max(lo - margin, 0):hi + margin + 1])
    for stream in data.streams:
        rec = stream.recording
        cols = select_channels(list(rec.channels), spec, rec.path)
        t, x = resample(rec.t_s, rec.x[:, cols], spec.rate_hz)
        busy = np.zeros(len(t), dtype=bool)
        for start, end, label in stream.events:
            sel = (t >= start - 0.3) & (t <= end + 0.3)
            busy |= sel
            if label in long:
                crops(label, x[(t >= start - CROP_MARGIN_S) & (t <= end + CROP_MARGIN_S)])
            if spec.fixed_s > 0:  # the gesture in its own context, as a live window sees it
                mid = 0.5 * (start + end)
                sel = (t >= mid - spec.fixed_s / 2) & (t < mid + spec.fixed_s / 2)
            if sel.sum() >= 8:
                xs.append(window_features(x[sel], spec))
                ys.append(label)
                raw.append((label, x[sel]))
        step = int(1.5 * spec.rate_hz)
        win = int((spec.fixed_s or 3.0) * spec.rate_hz)
        for a in range(0, max(len(t) - win, 0), step):
            if not busy[a:a + win].any():
                xs.append(window_features(x[a:a + win], spec))
                ys.append(REST)
                backgrounds.append(x[a:a + win])
    return xs, ys, raw, backgrounds


def mixed_examples(raw, backgrounds, spec: FeatureSpec, rng: np.random.Generator,
                   per_take: float, window_s: float, prefix_share: float = 0.0, speed: float = 1.0):
    """Gesture takes performed over recorded activity, cut as live windows cut them.

    A take's movement (its samples minus its resting level) is added to a stretch of the
    user's rest or activity, somewhere inside a live-sized window: for small rotations
    the rates add, and the specific force changes by the gesture's own change."""
    out, labels = [], []
    takes = [(lab, x) for lab, x in raw if lab != REST]
    backs = [b for b in backgrounds if len(b) >= 8]
    if not takes or not backs:
        return out, labels
    win = int(round(window_s * spec.rate_hz))
    edge = max(2, int(0.2 * spec.rate_hz))
    for _ in range(int(per_take * len(takes))):
        lab, g = takes[rng.integers(len(takes))]
        g = g - 0.5 * (g[:edge].mean(0) + g[-edge:].mean(0))
        if speed > 1:
            g = _stretched(g, float(np.exp(rng.uniform(-np.log(speed), np.log(speed)))), spec)
        n = max(win, len(g))
        pieces = []
        while sum(map(len, pieces)) < n:
            pieces.append(backs[rng.integers(len(backs))])
        back = np.vstack(pieces)
        a = rng.integers(0, len(back) - n + 1)
        window = back[a:a + n].copy()
        cut = _mid_swing_cut(g, spec, rng) if rng.random() < prefix_share else None
        if cut is not None:  # under way at the window's end: not yet the gesture
            g, at = g[:cut], n - cut
        else:
            at = rng.integers(0, n - len(g) + 1)
        window[at:at + len(g)] += g
        out.append(window_features(window, spec))
        labels.append(REST if cut is not None else lab)
    return out, labels


def _stretched(g: np.ndarray, factor: float, spec: FeatureSpec) -> np.ndarray:
    """A take's movement done over ``factor`` times as long: the same path, so its rates are
    ``factor`` times smaller (the channels of ``spec.integrate``); other channels keep their
    values (a specific force's change with the pose does; the amplitude is augmented anyway)."""
    n = max(2, int(round(len(g) * factor)))
    at = np.linspace(0, len(g) - 1, n)
    out = np.stack([np.interp(at, np.arange(len(g)), g[:, k]) for k in range(g.shape[1])], axis=1)
    rates = [spec.channels.index(c) for c in spec.integrate]
    out[:, rates] *= (len(g) - 1) / (n - 1)
    return out


def _mid_swing_cut(g: np.ndarray, spec: FeatureSpec, rng: np.random.Generator) -> int | None:
    """A sample 30-70 % into the movement where it is moving fast (over 40 % of its peak
    rate), or None: a shake cut there has begun its second swing, a flick is half done."""
    if not spec.integrate:
        return None
    lo, hi = _movement(g, spec)
    speed = np.linalg.norm(g[:, [spec.channels.index(c) for c in spec.integrate]], axis=1)
    span = np.arange(lo + int(0.3 * (hi - lo)), lo + int(0.7 * (hi - lo)) + 1)
    fast = span[speed[span] > 0.4 * speed[lo:hi + 1].max()] if len(span) and hi > lo else []
    return int(rng.choice(fast)) if len(fast) else None


def null_examples(raw, spec: FeatureSpec, rng: np.random.Generator, per_gesture: float, judge=None):
    """Partial gestures (the first or last 20-50 %) and near-stillness: the null class. With
    ``judge`` ((pieces' features, their takes' gestures) -> which are the gesture itself:
    training.templates.own_pieces), a piece it takes for its own take's gesture is left out, as
    a piece of a steady movement (walking, a tremor) is that movement. Returns the examples and
    how many pieces of each gesture were left out."""
    pieces, of = [], []
    gestures = [(lab, x) for lab, x in raw if lab != REST]
    for _ in range(int(per_gesture * len(gestures))):
        lab, x = gestures[rng.integers(len(gestures))]
        n = len(x)
        part = int(n * rng.uniform(0.2, 0.5))
        piece = x[:part] if rng.random() < 0.5 else x[n - part:]
        if len(piece) >= 8:
            pieces.append(window_features(piece, spec))
            of.append(lab)
    itself = judge(np.stack(pieces), of) if judge is not None and pieces else np.zeros(len(pieces), dtype=bool)
    out = [piece for piece, own in zip(pieces, itself) if not own]
    still = rng.normal(0, 1, (int(3 * spec.rate_hz), len(spec.channels))) * 0.02
    out.append(window_features(still, spec, trim=False))
    return out, dict(sorted(Counter(lab for lab, own in zip(of, itself) if own).items()))
