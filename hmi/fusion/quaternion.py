"""Unit quaternions as numpy arrays, scalar first: ``(n, 4)`` float64 ``(w, x, y, z)``.

The one place where the order changes: scipy's :class:`~scipy.spatial.transform.Rotation`
and VQF's output use other conventions (scipy ``(x, y, z, w)``), and :func:`from_rotation` /
:func:`to_rotation` convert at that edge. The live path composes and reads quaternions with
the plain formulas below (a few microseconds a block, where scipy's Rotation costs tens).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def from_rotation(rotation: Rotation) -> np.ndarray:
    """A scipy rotation (one or many) as ``(n, 4)`` (w, x, y, z)."""
    q = np.atleast_2d(rotation.as_quat())
    return np.column_stack([q[:, 3], q[:, :3]])


def to_rotation(q_wxyz: np.ndarray) -> Rotation:
    """``(n, 4)`` (w, x, y, z) as a scipy rotation."""
    return Rotation.from_quat(np.asarray(q_wxyz)[:, [1, 2, 3, 0]])


def left_matrix(a: np.ndarray) -> np.ndarray:
    """(4, 4) ``M`` with ``multiply(a, q) == q @ M.T`` for a fixed (4,) ``a``."""
    w, x, y, z = np.asarray(a, dtype=float)
    return np.array([[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]])


def right_matrix(b: np.ndarray) -> np.ndarray:
    """(4, 4) ``M`` with ``multiply(q, b) == q @ M.T`` for a fixed (4,) ``b``."""
    w, x, y, z = np.asarray(b, dtype=float)
    return np.array([[w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]])


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The Hamilton product ``a b`` (rotation b, then a), row by row; either may be (4,)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.ndim == 1:
        return b @ left_matrix(a).T
    if b.ndim == 1:
        return a @ right_matrix(b).T
    return np.einsum("nij,nj->ni", _left_matrices(a), b)


def _left_matrices(a: np.ndarray) -> np.ndarray:
    w, x, y, z = a[:, 0], a[:, 1], a[:, 2], a[:, 3]
    return np.stack([np.stack([w, -x, -y, -z], -1), np.stack([x, w, -z, y], -1),
                     np.stack([y, z, w, -x], -1), np.stack([z, -y, x, w], -1)], 1)


def conjugate(q: np.ndarray) -> np.ndarray:
    """The inverse of a unit quaternion."""
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def euler_zyx_deg(q: np.ndarray) -> np.ndarray:
    """``(n, 3)`` intrinsic Z-Y'-X'' angles (about Z, then the new Y, then the new X), degrees,
    as scipy's ``as_euler("ZYX", degrees=True)`` gives them (away from +-90 degrees about Y)."""
    w, x, y, z = np.asarray(q, dtype=float).reshape(-1, 4).T
    yy = y * y
    n = w * w + x * x + yy + z * z  # tolerate a slightly non-unit input, as scipy does
    out = np.empty((len(w), 3))
    out[:, 0] = np.arctan2(2.0 * (w * z + x * y), n - 2.0 * (yy + z * z))
    out[:, 1] = np.arcsin(np.clip(2.0 * (w * y - x * z) / n, -1.0, 1.0))
    out[:, 2] = np.arctan2(2.0 * (w * x + y * z), n - 2.0 * (x * x + yy))
    return np.degrees(out, out=out)
