"""Base attitude: quaternions, rotation matrices and the paper's Euler angles x1..x3.

The paper's base attitude is A_1 = Rot(X,x1)·Rot(Y,x2)·Rot(Z,x3) (eq. 2), whose rate
equation (5) divides by cos x2. The model integrates a quaternion instead and
derives x1..x3 here; near x2 = ±90° the split between x1 and x3 is ill-defined, so
:func:`euler_xyz` flags those samples rather than return values that look valid.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

# A_1ᵀ·v and A·v for one vector (used by the closed loop): dock_common.rotation's.
from dock_common.rotation import to_body as to_body
from dock_common.rotation import to_world as to_world

#: |x2| beyond which x1 and x3 are reported as near-singular [rad] (85°).
EULER_SINGULAR_MARGIN: float = float(np.deg2rad(85.0))


def rot_x(a: float) -> NDArray[np.float64]:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> NDArray[np.float64]:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> NDArray[np.float64]:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def quat_to_matrix(q: ArrayLike) -> NDArray[np.float64]:
    """(..., 4) quaternions (w, x, y, z) → (..., 3, 3) rotation matrices."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - w * z)
    out[..., 0, 2] = 2 * (x * z + w * y)
    out[..., 1, 0] = 2 * (x * y + w * z)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - w * x)
    out[..., 2, 0] = 2 * (x * z - w * y)
    out[..., 2, 1] = 2 * (y * z + w * x)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def euler_xyz_to_quat(x1: float, x2: float, x3: float) -> NDArray[np.float64]:
    """Quaternion (w, x, y, z) of Rot(X,x1)·Rot(Y,x2)·Rot(Z,x3)."""

    def axis_quat(axis: int, a: float) -> NDArray[np.float64]:
        q = np.zeros(4)
        q[0] = np.cos(a / 2)
        q[1 + axis] = np.sin(a / 2)
        return q

    return quat_multiply(quat_multiply(axis_quat(0, x1), axis_quat(1, x2)), axis_quat(2, x3))


def quat_multiply(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Hamilton product a ⊗ b of (..., 4) quaternions."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def euler_xyz(q: ArrayLike, unwrap: bool = True) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """The paper's x1, x2, x3 from (S, 4) quaternions, with a near-singularity flag.

    Returns:
        angles: (S, 3) [rad]; with ``unwrap`` x1 and x3 are made continuous in time.
        singular: (S,) True where |x2| > 85°, where x1 and x3 are ill-conditioned
            (their sum or difference alone is meaningful) and eq. (5) diverges.
    """
    R = quat_to_matrix(np.atleast_2d(q))
    s2 = np.clip(R[..., 0, 2], -1.0, 1.0)
    x2 = np.arcsin(s2)
    x1 = np.arctan2(-R[..., 1, 2], R[..., 2, 2])
    x3 = np.arctan2(-R[..., 0, 1], R[..., 0, 0])
    if unwrap and x1.shape[0] > 1:
        x1 = np.unwrap(x1)
        x3 = np.unwrap(x3)
    singular = np.abs(x2) > EULER_SINGULAR_MARGIN
    return np.stack([x1, x2, x3], axis=-1), singular


def euler_rates_to_omega(x: ArrayLike, xdot: ArrayLike) -> NDArray[np.float64]:
    """Inertial base angular velocity from Euler angles and rates (eq. 4, corrected).

    ω = ẋ1·e_X + Rot(X,x1)·ẋ2·e_Y + Rot(X,x1)·Rot(Y,x2)·ẋ3·e_Z (docs/design.md: the third
    term needs Rot(X,x1)·Rot(Y,x2)); eq. (5) is its inverse.
    """
    x1, x2, _ = np.asarray(x, dtype=float)
    d1, d2, d3 = np.asarray(xdot, dtype=float)
    rx = rot_x(x1)
    return (
        np.array([d1, 0.0, 0.0])
        + rx @ np.array([0.0, d2, 0.0])
        + rx @ rot_y(x2) @ np.array([0.0, 0.0, d3])
    )


def omega_to_euler_rates(x: ArrayLike, omega: ArrayLike) -> NDArray[np.float64]:
    """Eq. (5): Euler rates ẋ1..ẋ3 from the inertial base angular velocity y1..y3."""
    x1, x2, _ = np.asarray(x, dtype=float)
    c1, s1, c2, s2 = np.cos(x1), np.sin(x1), np.cos(x2), np.sin(x2)
    if abs(c2) < 1e-12:
        raise ValueError("eq. (5) is singular at x2 = ±90°")
    H = np.array([[c2, s1 * s2, -c1 * s2], [0.0, c1 * c2, s1 * c2], [0.0, -s1, c1]]) / c2
    return H @ np.asarray(omega, dtype=float)
