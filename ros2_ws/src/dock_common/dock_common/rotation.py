"""Rotation of vectors by unit quaternions q = (w, x, y, z) (the one place it is written).

q maps body axes to the inertial frame (A, e.g. A_1 of the base, eq. 2): ``to_world``
is A·v and ``to_body`` is Aᵀ·v, with v' = v + 2w(u×v) + 2u×(u×v), u = (x, y, z). The
scalar forms take plain floats (cheaper than numpy for one 3-vector, as a node
publishing every tick needs); :func:`rotate` is the vectorised A·v for arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray


def to_body(q: Sequence[float], v: Sequence[float]) -> tuple[float, float, float]:
    """Aᵀ·v: an inertial vector in body axes (q is normalised first)."""
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    vx, vy, vz = v
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx  # u × v
    dx, dy, dz = y * cz - z * cy, z * cx - x * cz, x * cy - y * cx  # u × (u × v)
    return (vx - 2.0 * (w * cx - dx), vy - 2.0 * (w * cy - dy), vz - 2.0 * (w * cz - dz))


def to_body_rows(q: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
    """:func:`to_body` of every row, q (N, 4) and v (N, 3) → (N, 3): the same
    arithmetic in the same order, column-wise (the same values to the last bit)."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    n = np.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    vx, vy, vz = v[:, 0], v[:, 1], v[:, 2]
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
    dx, dy, dz = y * cz - z * cy, z * cx - x * cz, x * cy - y * cx
    out = np.empty((q.shape[0], 3))
    out[:, 0] = vx - 2.0 * (w * cx - dx)
    out[:, 1] = vy - 2.0 * (w * cy - dy)
    out[:, 2] = vz - 2.0 * (w * cz - dz)
    return out


def to_world(q: Sequence[float], v: Sequence[float]) -> tuple[float, float, float]:
    """A·v: a body-axes vector in the inertial frame."""
    w, x, y, z = q
    return to_body((w, -x, -y, -z), v)


def rotate(q: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
    """A·v for quaternions q (..., 4) and vectors v (..., 3), broadcast; q normalised."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    q = q / np.where(norm > 0, norm, 1.0)
    w, u = q[..., :1], q[..., 1:]
    c = np.cross(u, v)
    return v + 2.0 * w * c + 2.0 * np.cross(u, c)
