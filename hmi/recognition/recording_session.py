"""Guided recording of gesture takes: the schedule, the prompts, and the quality checks.

A session is a fixed schedule (so that prompts and a simulated user agree): for each
gesture, N takes of ``get ready`` (2 s), ``<gesture> now`` (``perform_s``), ``rest``
(1.5 s); then rest and daily activity recordings. Each take is cut from the stream,
trimmed to the movement and checked:

- too short: the movement lasted less than 0.25 s;
- too little movement: peak angular rate under 15 deg/s;
- clipped: the gyroscope saturated (or samples were flagged as clipped);
- inconsistent: its features are further from the gesture's other takes than the takes
  are from each other (more than 2.5 times their median distance);
- too similar to another gesture: a take of another gesture is clearly nearer than any
  of its own (closer than 0.8 times its nearest own).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hmi.calibration.apply import CALIBRATED_COLUMNS
from hmi.io.parts import GYRO_RANGE_DPS
from hmi.recognition.features import FeatureSpec, resample, window_features

READY_S = 2.0
REST_S = 1.5
MIN_MOVE_S = 0.25
MIN_PEAK_DPS = 15.0
SATURATED_DPS = 0.97 * GYRO_RANGE_DPS
INCONSISTENT_FACTOR = 2.5
SIMILAR_MARGIN = 0.8


@dataclass(frozen=True)
class Slot:
    """One slot of the guided session's schedule: a take, the rest or the activity recording."""

    kind: str
    """'take', 'rest' or 'activity'."""
    label: str
    index: int
    start_s: float
    """When the prompt to perform starts, seconds from the session's start."""
    duration_s: float

    @property
    def prompt(self) -> str:
        if self.kind == "take":
            return f"{self.label} now (take {self.index + 1})"
        if self.kind == "rest":
            return "rest quietly, as you would between gestures"
        return "go about ordinary activity: look around, talk, shift in the chair"


def schedule(gestures: list[str], takes: int, perform_s: float = 3.0, rest_s: float = 20.0,
             activity_s: float = 30.0, background: bool = True) -> list[Slot]:
    """The guided session's schedule: for each gesture ``takes`` takes, then rest and activity
    recordings (not with ``background=False``: a take recorded again)."""
    slots, t = [], 0.0
    for label in gestures:
        for k in range(takes):
            t += READY_S
            slots.append(Slot("take", label, k, t, perform_s))
            t += perform_s + REST_S
    if not background:
        return slots
    t += READY_S
    slots.append(Slot("rest", "rest", 0, t, rest_s))
    t += rest_s + READY_S
    slots.append(Slot("activity", "rest", 1, t, activity_s))
    return slots


def prompt_at(slots: list[Slot], t_s: float) -> str:
    """What the session asks of the user at time ``t_s``."""
    for slot in slots:
        if t_s < slot.start_s:
            left = slot.start_s - t_s
            return f"get ready: {slot.prompt} in {left:3.1f} s"
        if t_s < slot.start_s + slot.duration_s:
            return f"{slot.prompt} ({slot.start_s + slot.duration_s - t_s:3.1f} s)"
    return "done"


def movement_checks(t_s: np.ndarray, gyro_dps: np.ndarray,
                    saturated_dps: float = SATURATED_DPS) -> list[str]:
    """A take's own problems: too short, too little movement, clipped (the gyroscope past
    ``saturated_dps``: a WISP's 97 % of 500 deg/s unless the sensor's own range is given)."""
    rate = np.linalg.norm(gyro_dps, axis=1)
    problems = []
    if rate.max() < MIN_PEAK_DPS:
        problems.append(f"too little movement (peak {rate.max():.0f} deg/s, at least "
                        f"{MIN_PEAK_DPS:.0f} needed)")
    else:
        moving = t_s[rate > 0.25 * rate.max()]
        if moving[-1] - moving[0] < MIN_MOVE_S:
            problems.append(f"too short ({moving[-1] - moving[0]:.2f} s of movement)")
    if np.abs(gyro_dps).max() > saturated_dps:
        problems.append("clipped: the gyroscope saturated; move less fast")
    return problems


def take_features(t_s: np.ndarray, x: np.ndarray, spec: FeatureSpec) -> np.ndarray:
    """A take's feature vector for the consistency checks."""
    _, u = resample(t_s, x, spec.rate_hz)
    f = window_features(u, spec)
    # one scale for the whole take: a channel that barely moves must stay small
    return (f - f.mean(axis=1, keepdims=True)) / (f.std() + 1e-9)


def consistency_checks(features: dict[str, list[np.ndarray]]) -> dict[tuple[str, int], list[str]]:
    """Per (label, take index): inconsistent with its own gesture, or too close to another."""
    out: dict[tuple[str, int], list[str]] = {}
    labels = list(features)
    for label in labels:
        own = features[label]
        for i, f in enumerate(own):
            problems = []
            others_own = [np.linalg.norm(f - g) for j, g in enumerate(own) if j != i]
            if len(own) >= 3:
                pairwise = [np.linalg.norm(a - b) for j, a in enumerate(own)
                            for k, b in enumerate(own) if j < k and i not in (j, k)]
                if pairwise and np.median(others_own) > INCONSISTENT_FACTOR * np.median(pairwise):
                    problems.append("inconsistent with the other takes of this gesture")
            for other in labels:
                if other == label or not others_own:
                    continue
                nearest_other = min(np.linalg.norm(f - g) for g in features[other])
                if nearest_other < SIMILAR_MARGIN * min(others_own):
                    problems.append(f"too similar to {other}")
            out[(label, i)] = problems
    return out


TAKE_CHANNELS = (*CALIBRATED_COLUMNS["accelerometer"], *CALIBRATED_COLUMNS["gyroscope"])
"""The columns of a recorded take, after ``t_s`` (the dataset layout, docs/recognition.md)."""
_MARGIN_S = 0.5


@dataclass(frozen=True)
class Cut:
    """One slot of a session cut from the recorded stream, with its checks."""

    slot: Slot
    t_s: np.ndarray
    """(n,) float64, seconds from the session's first sample."""
    x: np.ndarray
    """(n, 6) float64: :data:`TAKE_CHANNELS`."""
    faults: list[str]
    """The take cannot be used as recorded (too short, too little movement, clipped)."""
    warnings: list[str]
    """It may not be what was meant (inconsistent, too similar to another gesture)."""


def cut_session(slots: list[Slot], t_s: np.ndarray, acc_mps2: np.ndarray,
                gyro_dps: np.ndarray, saturated_dps: float = SATURATED_DPS) -> list[Cut]:
    """Every slot's stretch of the session (0.5 s either side), each take checked alone and
    against the other takes. ``t_s`` counts from the session's first sample."""
    from hmi.recognition.features import default_spec

    x = np.hstack([acc_mps2, gyro_dps])
    spec = default_spec(list(TAKE_CHANNELS))
    order = [TAKE_CHANNELS.index(c) for c in spec.channels]
    parts, feats = [], {}
    for slot in slots:
        sel = (t_s >= slot.start_s - _MARGIN_S) & (t_s <= slot.start_s + slot.duration_s + _MARGIN_S)
        parts.append((slot, t_s[sel], x[sel]))
        if slot.kind == "take" and sel.sum() > 10:
            feats.setdefault(slot.label, []).append(take_features(t_s[sel], x[sel][:, order], spec))
    similar = consistency_checks(feats)
    return [Cut(slot, ts, xs,
                movement_checks(ts, xs[:, 3:6], saturated_dps) if slot.kind == "take" else [],
                similar.get((slot.label, slot.index), []) if slot.kind == "take" else [])
            for slot, ts, xs in parts]


def complete_slots(slots: list[Slot], elapsed_s: float) -> list[Slot]:
    """The slots a session that ran ``elapsed_s`` seconds (from its first sample) recorded
    whole, margins included: what an interrupted session can keep."""
    return [s for s in slots if s.start_s + s.duration_s + _MARGIN_S <= elapsed_s]


def describe_slots(slots: list[Slot]) -> str:
    """``nod takes 1-3, shake take 1, rest, activity``: slots named as a therapist would."""
    parts: dict[tuple[str, str], list[int]] = {}
    for s in slots:
        parts.setdefault((s.kind, s.label), []).append(s.index + 1)
    out = []
    for (kind, label), numbers in parts.items():
        if kind != "take":
            out.append(kind)
        elif len(numbers) == 1:
            out.append(f"{label} take {numbers[0]}")
        else:
            out.append(f"{label} takes {', '.join(map(str, numbers))}")
    return ", ".join(out)


def take_csv(t_s: np.ndarray, x: np.ndarray) -> list[str]:
    """A take as the dataset's CSV lines (header first)."""
    return ["t_s," + ",".join(TAKE_CHANNELS) + "\n",
            *(f"{a:.3f}," + ",".join(f"{v:.4f}" for v in row) + "\n" for a, row in zip(t_s, x))]
