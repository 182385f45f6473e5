"""From named channels to the model's input: one tensor layout from window to ONNX,
``(n_windows, n_channels, n_timepoints)`` float32, with the channel names beside it.

A window (a take, or a slice of a stream) is resampled to ``rate_hz``, trimmed to the
movement (where the motion energy exceeds ``trim_fraction`` of its peak, plus a margin),
and stretched to ``length`` points, so that a slow and a quick performance look alike.
Derived channels: ``centre`` channels lose their window mean (gravity, for the
accelerometer), ``integrate`` channels gain their running integral (rate -> angle).
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass, replace

import numpy as np

from hmi.errors import HmiError

TEMPLATE_POINTS = 32
"""Points a whole window is matched at by the templates: as good as 48 or 64 on the digits'
validation parts (1 and 2 takes), and half the warping steps of 64."""


class RecognitionError(HmiError):
    """A gesture dataset, model or stream cannot be used; the message says what to do."""


@dataclass(frozen=True)
class FeatureSpec:
    """How a window becomes the model's input: channels, rate, window length and normalisation."""

    channels: tuple[str, ...]
    """Input channel names, matched by name in recordings and streams."""
    rate_hz: float = 50.0
    length: int = 64
    trim_fraction: float = 0.25
    margin_s: float = 0.2
    integrate: tuple[str, ...] = ()
    centre: tuple[str, ...] = ()
    fixed_s: float = 0.0
    """When > 0, no trimming or stretching: every window is this many seconds (a shorter
    take is padded with its resting ends, centred on its movement; a longer one is cut
    around it), so a stream window and a take have one time scale."""
    whole: bool = False
    """When set, the channels again, untrimmed and unstretched: the whole window resampled to
    ``length`` points, for the nearest-template matching of isolated takes (training/templates.py)."""
    padded_s: float = 0.0
    """With ``whole`` and > 0: the window as recorded once more, its first ``padded_s`` seconds with
    zeros after a shorter one, resampled to ``length`` points: how long a take lasts kept in the
    series (the archive's form of takes of unequal length), for the whole window's member fitted as
    MiniRocket is (training.templates.whole_rockets)."""

    def __post_init__(self) -> None:
        for name in (*self.integrate, *self.centre):
            if name not in self.channels:
                raise RecognitionError(f"feature channel {name} is not among the inputs")

    @property
    def feature_names(self) -> tuple[str, ...]:
        return (*self.channels, *(f"integral({c})" for c in self.integrate),
                *(f"whole({c})" for c in (self.channels if self.whole else ())),
                *(f"padded({c})" for c in (self.channels if self.whole and self.padded_s > 0 else ())))

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict) -> "FeatureSpec":
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


PLAIN_RATE = re.compile(r"(gyro|gyroscope)_[xyz]", re.IGNORECASE)
PLAIN_FORCE = re.compile(r"(acc|accel|accelerometer)_[xyz]", re.IGNORECASE)
"""A gyroscope's and an accelerometer's axes named as loggers write them, without a unit
(``gyro_x``, ``gyroscope_x``, ``acc_x``, ``accelerometer_x``: a phone's or an earable's export,
a WISP's raw counts)."""


def default_spec(available: list[str], recordings=None) -> FeatureSpec:
    """Angular rate and specific force when present (the default channels), else all, each
    window's mean removed: channels of unknown kind and unit (raw ADC counts, say) have
    offsets that drift, and a gesture is their change, as the random-convolution peers see
    it (their kernels sum to zero). Chosen on the validation parts of ActRecTut's streams:
    event F1 0.945 against 0.912 uncentred, seed 0 (benchmarks/README.md, bench_actrectut.py).

    Without calibrated channels (``gyro_*_dps``, ``acc_*_mps2``), axes named plainly
    (:data:`PLAIN_RATE`, :data:`PLAIN_FORCE`) are taken for what they are, in whatever unit (once
    normalised the unit does not matter): the rates are integrated too. Their zero is checked
    in ``recordings`` (the dataset's: :func:`zero_at_rest`); where it is not shown there (raw counts
    sit at mid-scale) or no recordings are given, each window's mean comes off the rates before
    they are integrated. On the earable streams with the columns as recorded (``acc_x`` …
    ``gyro_z``) the report parts gave 0.690 as channels of unknown kind (2 takes, seed 0) and give
    the calibrated names' 0.843 so (seeds 0-2); on the digits (``gyroscope_x`` …) the rates' window
    mean taken off lost 0.02-0.05 against the calibrated names, the zero checked none
    (benchmarks/README.md, ``--as-recorded``)."""
    rate = [c for c in available if c.startswith("gyro_") and c.endswith(("_dps", "_rps"))]
    acc = [c for c in available if c.startswith("acc_") and c.endswith("_mps2")]
    if rate:
        return FeatureSpec(tuple(rate + acc), integrate=tuple(rate), centre=tuple(acc))
    rate = [c for c in available if PLAIN_RATE.fullmatch(c)]
    if rate:
        acc = [c for c in available if PLAIN_FORCE.fullmatch(c)]
        at_zero = recordings is not None and zero_at_rest(recordings, rate)
        return FeatureSpec(tuple(rate + acc), integrate=tuple(rate), centre=tuple(acc if at_zero else rate + acc))
    return FeatureSpec(tuple(available), centre=tuple(available))


def spec_for_channels(channels: list[str], recordings=None) -> FeatureSpec:
    """Every one of ``channels`` as an input (``hmi train --channels``): those :func:`default_spec`
    reads as rates and specific force are read so, the others (which it would leave out, the
    magnetometer say) as channels of unknown kind, each window's mean removed."""
    spec = default_spec(channels, recordings)
    others = tuple(c for c in channels if c not in spec.channels)
    return replace(spec, channels=spec.channels + others, centre=spec.centre + others)


def zero_at_rest(recordings, names: list[str]) -> bool:
    """Whether each channel of ``names`` reads about zero when still, as a rate in a unit does:
    over all the recordings its median is within its standard deviation of zero (a phone's or an
    earable's gyroscope: 0.015-0.24 against 0.47-5.8; 12-bit counts: 430 against 70)."""
    for name in names:
        values = np.concatenate([r.x[:, list(r.channels).index(name)] for r in recordings if name in r.channels])
        if not len(values) or abs(np.median(values)) > values.std():
            return False
    return True


def resample(t_s: np.ndarray, x: np.ndarray, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear resampling onto a uniform grid (recordings may be irregular)."""
    grid = np.arange(t_s[0], t_s[-1] + 1e-9, 1.0 / rate_hz)
    return grid, np.column_stack([np.interp(grid, t_s, x[:, i]) for i in range(x.shape[1])])


def window_features(x: np.ndarray, spec: FeatureSpec, trim: bool = True) -> np.ndarray:
    """(n, c) uniformly sampled channels in spec order -> (n_features, length) float32."""
    x = np.asarray(x, dtype=np.float64)
    names = list(spec.channels)
    if len(x) < 4:
        raise RecognitionError("a window needs at least 4 samples")
    moving = [names.index(c) for c in spec.integrate] or list(range(len(names)))
    zero_unknown = not spec.integrate or all(names[i] in spec.centre for i in moving)  # raw counts: no zero
    energy = np.linalg.norm(x[:, moving] - (x[:, moving].mean(0) if zero_unknown else 0), axis=1)
    if spec.fixed_s > 0:
        x, trim = _fixed_length(x, energy, int(round(spec.fixed_s * spec.rate_hz))), False
    lo, hi = 0, len(x)
    if trim:
        k = max(1, int(round(0.2 * spec.rate_hz)))
        smooth = np.convolve(energy, np.ones(k) / k, mode="same")
        active = np.flatnonzero(smooth > spec.trim_fraction * smooth.max()) if smooth.max() > 0 else []
        if len(active):
            margin = int(round(spec.margin_s * spec.rate_hz))
            lo, hi = max(active[0] - margin, 0), min(active[-1] + margin + 1, len(x))
            if hi - lo < 4:
                lo, hi = 0, len(x)
    seg = x[lo:hi].copy()
    if spec.centre:
        centred = [names.index(c) for c in spec.centre]
        seg[:, centred] -= seg[:, centred].mean(axis=0)
    parts = [seg] + ([np.cumsum(seg[:, [names.index(c) for c in spec.integrate]], axis=0)
                      / spec.rate_hz] if spec.integrate else [])
    full = np.hstack(parts)
    out = _points(full, spec.length)
    if spec.whole:  # the window as recorded, untrimmed, for the template matching
        out = np.vstack([out, _points(x, spec.length)])
        if spec.padded_s > 0:
            out = np.vstack([out, _points(zero_padded(x, max(4, int(round(spec.padded_s * spec.rate_hz)))),
                                          spec.length)])
    return out.astype(np.float32)


def zero_padded(x: np.ndarray, n: int) -> np.ndarray:
    """(samples, c) -> (n, c): the first ``n`` samples as recorded, zeros after a shorter ``x`` — the
    form the archive gives takes of unequal length in, where how long a take lasts is in the series."""
    out = np.zeros((n, x.shape[1]))
    out[:min(n, len(x))] = x[:n]
    return out


def _points(x: np.ndarray, n: int) -> np.ndarray:
    """(samples, c) -> (c, n): each channel resampled linearly to ``n`` points (np.interp's
    arithmetic, every channel at once: a live window's features are most of its time)."""
    if len(x) == n:
        return np.ascontiguousarray(x.T)
    at = np.linspace(0, len(x) - 1, n)
    left = np.minimum(at.astype(np.intp), len(x) - 2)
    share = (at - left)[:, None]
    return (x[left] + (x[left + 1] - x[left]) * share).T


def _fixed_length(x: np.ndarray, energy: np.ndarray, n: int) -> np.ndarray:
    """``n`` samples of ``x`` centred on its movement: cut, or padded with its ends."""
    if abs(len(x) - n) <= 1:
        return x
    weight = energy - energy.min()
    centre = int(np.average(np.arange(len(x)), weights=weight)) if weight.sum() > 0 else len(x) // 2
    if len(x) > n:
        a = int(np.clip(centre - n // 2, 0, len(x) - n))
        return x[a:a + n]
    before = int(np.clip(n // 2 - centre, 0, n - len(x)))
    return np.pad(x, ((before, n - len(x) - before), (0, 0)), mode="edge")


def select_channels(available: list[str], spec: FeatureSpec, where: str) -> list[int]:
    """Column indices of the spec's channels in ``available``; a clear error if any is missing."""
    missing = [c for c in spec.channels if c not in available]
    if missing:
        raise RecognitionError(f"{where} lacks the channel(s) {', '.join(missing)} that the model "
                               f"was trained on ({', '.join(spec.channels)}): record them, or "
                               "train a model on the channels you have")
    return [available.index(c) for c in spec.channels]
