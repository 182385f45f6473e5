"""Augmentation for few-shot body gestures of low-strength users (on raw features
(n, C, L); measured on the real digits set, docs/recognition.md):

- rotation of the sensor frame (each x/y/z triplet turned by one random rotation; the
  biggest single gain on the digits: 0.80 -> 0.85);
- amplitude scaled down (and a little up): a weak day's gesture is a smaller one;
- time warping (a smooth random speed profile);
- tremor (a small 4-8 Hz oscillation on the rate channels) and noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation


@dataclass(frozen=True)
class AugmentSettings:
    rotation_rad: float = 0.5
    amplitude: tuple[float, float] = (0.5, 1.5)
    warp: float = 0.35
    noise: float = 0.03
    """Relative to each channel's standard deviation."""
    tremor: float = 0.02
    copies: int = 3


def triplets(names: tuple[str, ...]) -> list[list[int]]:
    """Indices of x/y/z channel triplets (e.g. gyro_x_dps, gyro_y_dps, gyro_z_dps)."""
    out = []
    for name in names:
        if "_x" in name or name.endswith(("x", "x)")):
            trio = [name.replace("_x", f"_{a}", 1) for a in "xyz"]
            if all(t in names for t in trio):
                out.append([names.index(t) for t in trio])
    return out


def augment(x: np.ndarray, names: tuple[str, ...], std: np.ndarray, rng: np.random.Generator,
            s: AugmentSettings, rate_channels: list[int]) -> np.ndarray:
    n, _, length = x.shape
    out = x.astype(np.float32).copy()
    if s.rotation_rad > 0:
        m = Rotation.from_rotvec(rng.normal(0, s.rotation_rad, (n, 3))).as_matrix().astype(np.float32)
        for trio in triplets(names):
            out[:, trio] = np.einsum("nij,njl->nil", m, out[:, trio])
    out *= rng.uniform(*s.amplitude, (n, 1, 1)).astype(np.float32)
    if s.warp > 0:  # each example's speed profile: 6 knots, its points where the profile puts them
        steps = np.clip(1 + rng.normal(0, s.warp, (n, 6)), 0.3, None)
        knots = np.concatenate([np.zeros((n, 1)), np.cumsum(steps, axis=1)[:, :-1]], axis=1)
        warp = _at(knots, np.broadcast_to(np.linspace(0, 5, length), (n, length)))
        warp = (warp - warp[:, :1]) / (warp[:, -1:] - warp[:, :1]) * (length - 1)
        out[:] = _at(out.astype(np.float64), np.broadcast_to(warp[:, None, :], out.shape))
    if s.tremor > 0 and rate_channels:
        phase = rng.uniform(0, 2 * np.pi, (n, 1, 1))
        cycles = rng.uniform(4, 8, (n, 1, 1)) * 2.0  # over a ~2 s gesture
        wave = np.sin(2 * np.pi * cycles * np.linspace(0, 1, length) + phase).astype(np.float32)
        out[:, rate_channels] += s.tremor * std[rate_channels][None, :, None] * wave * 10
    out += (rng.normal(0, s.noise, out.shape) * std[None, :, None]).astype(np.float32)
    return out


def _at(values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """``values`` (..., m) read at the fractional indices ``at`` (..., k, each in 0 … m - 1) along
    the last axis, linearly: ``np.interp(at, np.arange(m), values)`` row by row, to the bit (the
    same slope x offset + value, the last point itself), in one step for every row (the loop of
    interp calls was a fifth of the budget case's training)."""
    last = values.shape[-1] - 1
    left = np.minimum(np.floor(at).astype(np.intp), last - 1)
    below = np.take_along_axis(values, left, -1)
    read = (np.take_along_axis(values, left + 1, -1) - below) * (at - left) + below
    return np.where(at >= last, values[..., last:], read)
