"""The integrated 10-DOF Kane model of the docking mechanism on its free-floating base.

Implements the paper's Section 3 (eq. 1 to 17) with the corrections listed in
docs/design.md ("Known misprints"):

* generalised coordinates x1..x10 and speeds y1..y10 exactly as eq. (1): y1..y3 the
  base angular velocity in the inertial frame, y4..y6 the Gyro-X/Y/Z joint rates,
  y7..y9 the velocity of the base frame origin, y10 the Slide-Z rate;
* rotations eq. (2), (3): A_1 = Rot(X,x1)·Rot(Y,x2)·Rot(Z,x3), A_2 = A_1·Rot(X,x4),
  A_3 = A_2·Rot(Y,x5), A_4 = A_3·Rot(Z,x6), A_5 = A_4;
* partial angular velocities W_k (eq. 6 to 8) and partial linear velocities V_k of
  every centroid (eq. 9 to 12, with the identity for the base's linear speeds for
  every segment, including k = 5);
* joint springs and dampers (eq. 13) enter as generalised forces -K·x - B·y of
  their own coordinate (the action/reaction pair on adjacent segments, eq. 14,
  contributes exactly that through the partial velocities);
* external force at the tip of segment 5 and torque on segment 5, both in the
  inertial frame, projected with the tip's partial velocity and W_5 (eq. 14, one
  frame for force and lever arm);
* inertia tensors in the inertial frame A_k·I_k·A_kᵀ (eq. 15, 17), so that
  J(x)·ẏ = f(x, y, t) with J = Σ m_k V_kᵀV_k + W_kᵀ I_k⁰ W_k (eq. 17).

The base attitude is carried as a unit quaternion instead of the Euler angles of
eq. (5), which are singular at x2 = ±90° (docs/design.md); x1..x3 are derived from it
for output (see :mod:`dock_sim.attitude`).

State layout: :mod:`dock_sim.layout` (``N_STATE`` = 23 floats per system); the
kernel takes the packed model of :mod:`dock_sim.packed`.

Everything here is compiled with numba; no rclpy, no Python objects.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from dock_sim.layout import (  # noqa: E402 - re-exported for callers
    D_C0,
    D_CTARGET,
    D_LOCK,
    D_SLIP,
    D_STICK_RATE,
    D_T0,
    D_TAU,
    DEVICE_BLOCK,
    I_BASE_POS,
    I_DISSIPATED,
    I_GYRO,
    I_QUAT,
    I_SLIDE,
    I_WORK,
    I_Y,
    JOINT_DOF,
    JOINT_X,
    JOINT_Y,
    N_DOF,
    N_STATE,
)
from dock_sim.packed import Body, Workspace  # noqa: E402

#: Number of generalised speeds left once the base translation y7..y9 is eliminated
#: (y1..y6, y10; see :func:`solve_accelerations`).
N_REDUCED = 7

__all__ = ["DEVICE_BLOCK", "JOINT_DOF", "JOINT_X", "JOINT_Y", "N_DOF", "N_STATE"]


@njit(cache=True)
def quat_to_rot(q: np.ndarray, out: np.ndarray) -> None:
    """Rotation matrix (3, 3) of the unit quaternion q = (w, x, y, z)."""
    c0, c1, c2 = _quat_columns(q[0], q[1], q[2], q[3])
    for i in range(3):
        out[i, 0] = c0[i]
        out[i, 1] = c1[i]
        out[i, 2] = c2[i]


@njit(cache=True, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


# ---- 3-vectors as tuples (registers, no arrays on the hot path) ---------------------


@njit(cache=True, inline="always")
def _cr(a, b):
    """a × b of two 3-tuples."""
    return a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


@njit(cache=True, inline="always")
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, inline="always")
def _add(a, b):
    return a[0] + b[0], a[1] + b[1], a[2] + b[2]


@njit(cache=True, inline="always")
def _axpy(s, a, b):
    """s·a + b."""
    return s * a[0] + b[0], s * a[1] + b[1], s * a[2] + b[2]


@njit(cache=True, inline="always")
def _scale(s, a):
    return s * a[0], s * a[1], s * a[2]


@njit(cache=True, inline="always")
def _mv(A, v0, v1, v2):
    """A·v for A given by its columns (c0, c1, c2)."""
    c0, c1, c2 = A
    return (
        c0[0] * v0 + c1[0] * v1 + c2[0] * v2,
        c0[1] * v0 + c1[1] * v1 + c2[1] * v2,
        c0[2] * v0 + c1[2] * v1 + c2[2] * v2,
    )


# Symmetric 3x3 matrices as 6-tuples (xx, yy, zz, xy, xz, yz).


@njit(cache=True, inline="always")
def _rot_inertia(A, i0, i1, i2):
    """A·diag(i0, i1, i2)·Aᵀ (eq. 15) for A given by its columns."""
    c0, c1, c2 = A
    p0, p1, p2 = _scale(i0, c0), _scale(i1, c1), _scale(i2, c2)
    return (
        p0[0] * c0[0] + p1[0] * c1[0] + p2[0] * c2[0],
        p0[1] * c0[1] + p1[1] * c1[1] + p2[1] * c2[1],
        p0[2] * c0[2] + p1[2] * c1[2] + p2[2] * c2[2],
        p0[0] * c0[1] + p1[0] * c1[1] + p2[0] * c2[1],
        p0[0] * c0[2] + p1[0] * c1[2] + p2[0] * c2[2],
        p0[1] * c0[2] + p1[1] * c1[2] + p2[1] * c2[2],
    )


@njit(cache=True, inline="always")
def _point_inertia(m, p):
    """m·(|p|²·1 − p·pᵀ): inertia of a point mass m at p about the origin."""
    xx, yy, zz = p[0] * p[0], p[1] * p[1], p[2] * p[2]
    return (
        m * (yy + zz),
        m * (xx + zz),
        m * (xx + yy),
        -m * p[0] * p[1],
        -m * p[0] * p[2],
        -m * p[1] * p[2],
    )


@njit(cache=True, inline="always")
def _sadd(a, b):
    return a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5]


@njit(cache=True, inline="always")
def _smv(S, v):
    """S·v for a symmetric S (6-tuple)."""
    return (
        S[0] * v[0] + S[3] * v[1] + S[4] * v[2],
        S[3] * v[0] + S[1] * v[1] + S[5] * v[2],
        S[4] * v[0] + S[5] * v[1] + S[2] * v[2],
    )


@njit(cache=True, inline="always")
def _quat_columns(qw, qx, qy, qz):
    """Columns of the rotation matrix of the quaternion (w, x, y, z), normalised."""
    n = np.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    w, x, y, z = qw / n, qx / n, qy / n, qz / n
    return (
        (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)),
        (2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x)),
        (2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)),
    )


@njit(cache=True, inline="always", error_model="numpy")
def _kinematics(state, body):
    """Rotations, angular velocities and positions of eq. (2) to (9), as tuples.

    Returns (A1, A2, A3, A4, w0, w1, w2, w3, g, c1, rho1, rho2, rho3, rho4, rho5):
    A_k by columns (A5 = A4); w_k the angular velocity of segment k+1 (ω5 = ω4);
    g = A1 d1 the gyro point and c1 = A1 r1 the base centroid relative to the base
    frame origin s1; rho_k the centroid of segment k+1 (rho5: the tip) relative to
    the gyro point.
    """
    d, r = body.d, body.r
    A1 = _quat_columns(state[I_QUAT], state[I_QUAT + 1], state[I_QUAT + 2], state[I_QUAT + 3])
    # eq. (2), (3): A2 = A1 Rot(X, x4), A3 = A2 Rot(Y, x5), A4 = A3 Rot(Z, x6), A5 = A4.
    c, s = np.cos(state[I_GYRO]), np.sin(state[I_GYRO])
    A2 = (
        A1[0],
        _add(_scale(c, A1[1]), _scale(s, A1[2])),
        _add(_scale(-s, A1[1]), _scale(c, A1[2])),
    )
    c, s = np.cos(state[I_GYRO + 1]), np.sin(state[I_GYRO + 1])
    A3 = (
        _add(_scale(c, A2[0]), _scale(-s, A2[2])),
        A2[1],
        _add(_scale(s, A2[0]), _scale(c, A2[2])),
    )
    c, s = np.cos(state[I_GYRO + 2]), np.sin(state[I_GYRO + 2])
    A4 = (
        _add(_scale(c, A3[0]), _scale(s, A3[1])),
        _add(_scale(-s, A3[0]), _scale(c, A3[1])),
        A3[2],
    )
    # eq. (6), (7): Gyro-X = X of frame 1, Gyro-Y = Y of frame 2, Gyro-Z = Z of frame 3.
    w0 = (state[I_Y], state[I_Y + 1], state[I_Y + 2])
    w1 = _axpy(state[I_Y + 3], A1[0], w0)
    w2 = _axpy(state[I_Y + 4], A2[1], w1)
    w3 = _axpy(state[I_Y + 5], A3[2], w2)
    # eq. (9)
    g = _mv(A1, d[0, 0], d[0, 1], d[0, 2])
    c1 = _mv(A1, r[0, 0], r[0, 1], r[0, 2])
    rho1 = _mv(A2, r[1, 0], r[1, 1], r[1, 2])
    rho2 = _mv(A3, r[2, 0], r[2, 1], r[2, 2])
    rho3 = _mv(A4, r[3, 0], r[3, 1], r[3, 2])
    x10 = state[I_SLIDE]
    rho4 = _mv(A4, d[3, 0] + r[4, 0], d[3, 1] + r[4, 1], d[3, 2] + x10 + r[4, 2])
    rho5 = _mv(A4, d[3, 0] + d[4, 0], d[3, 1] + d[4, 1], d[3, 2] + d[4, 2] + x10)
    return A1, A2, A3, A4, w0, w1, w2, w3, g, c1, rho1, rho2, rho3, rho4, rho5


@njit(cache=True, inline="always", error_model="numpy")
def _store_kinematics(kin, ws: Workspace) -> None:
    """ws.rot, ws.omega, ws.pos and ws.gyro from the tuples of :func:`_kinematics`."""
    A1, A2, A3, A4, w0, w1, w2, w3, g, c1, rho1, rho2, rho3, rho4, rho5 = kin
    rot, omega, pos, gyro = ws.rot, ws.omega, ws.pos, ws.gyro
    for i in range(3):
        for j in range(3):
            rot[0, i, j] = A1[j][i]
            rot[1, i, j] = A2[j][i]
            rot[2, i, j] = A3[j][i]
            rot[3, i, j] = A4[j][i]
            rot[4, i, j] = A4[j][i]
        omega[0, i] = w0[i]
        omega[1, i] = w1[i]
        omega[2, i] = w2[i]
        omega[3, i] = w3[i]
        omega[4, i] = w3[i]
        gyro[i] = g[i]
        pos[0, i] = c1[i]
        pos[1, i] = g[i] + rho1[i]
        pos[2, i] = g[i] + rho2[i]
        pos[3, i] = g[i] + rho3[i]
        pos[4, i] = g[i] + rho4[i]
        pos[5, i] = g[i] + rho5[i]


@njit(cache=True)
def segment_kinematics(state: np.ndarray, body: Body, ws: Workspace) -> None:
    """Rotations, positions and partial velocities of every segment (eq. 2 to 12).

    For analysis (momenta, geometry, markers); the right-hand side does not need the
    partial velocities and uses :func:`mass_matrix_and_bias` directly.

    Args:
        state: (23,) state vector (:mod:`dock_sim.layout`).
        body: Table 2 parameters (d, r: joint and centroid vectors in each frame).
        ws: receives ws.rot (A_k⁰), ws.omega (segment angular velocities), ws.pos
            (centroids and tip relative to the base frame origin, inertial axes),
            ws.gyro (the gyro point A_1 d_1), ws.W and ws.V (partial angular
            velocities of each segment, eq. 8, and partial linear velocities of each
            centroid, eq. 12) and ws.Vtip (of the tip of segment 5).
    """
    kin = _kinematics(state, body)
    _store_kinematics(kin, ws)
    A1, A2, A3, A4 = kin[0], kin[1], kin[2], kin[3]
    g = kin[8]
    W, V, Vtip, pos = ws.W, ws.V, ws.Vtip, ws.pos
    W[:] = 0.0
    V[:] = 0.0
    Vtip[:] = 0.0
    axes = (A1[0], A2[1], A3[2])  # Gyro-X, Gyro-Y, Gyro-Z (eq. 6, 7)
    u = A4[2]  # Slide-Z
    for k in range(6):  # 0..4 centroids, 5 the tip (on segment 5)
        seg = min(k, 4)
        for i in range(3):
            # base rotation e_i × p and translation (identity), eq. (10) to (12)
            e = (1.0 if i == 0 else 0.0, 1.0 if i == 1 else 0.0, 1.0 if i == 2 else 0.0)
            p = (pos[k, 0], pos[k, 1], pos[k, 2])
            v = _cr(e, p)
            for m in range(3):
                if k < 5:
                    V[k, m, i] = v[m]
                    W[k, m, i] = e[m]
                else:
                    Vtip[m, i] = v[m]
            if k < 5:
                V[k, i, 6 + i] = 1.0
            else:
                Vtip[i, 6 + i] = 1.0
        rel = (pos[k, 0] - g[0], pos[k, 1] - g[1], pos[k, 2] - g[2])
        for j in range(min(seg, 3)):
            v = _cr(axes[j], rel)
            for m in range(3):
                if k < 5:
                    V[k, m, 3 + j] = v[m]
                    W[k, m, 3 + j] = axes[j][m]
                else:
                    Vtip[m, 3 + j] = v[m]
        if seg == 4:
            for m in range(3):
                if k < 5:
                    V[k, m, 9] = u[m]
                else:
                    Vtip[m, 9] = u[m]


@njit(cache=True)
def make_workspace() -> Workspace:
    """Scratch arrays for one derivative evaluation (allocated once per integration)."""
    return Workspace(
        np.zeros((N_DOF, N_DOF)),  # J
        np.zeros(N_DOF),  # f
        np.zeros((N_REDUCED, N_REDUCED)),  # Jr
        np.zeros(N_REDUCED),  # fr
        np.zeros((5, 3, 3)),  # rot
        np.zeros((5, 3)),  # omega
        np.zeros((6, 3)),  # pos
        np.zeros(3),  # gyro
        np.zeros((5, 3, N_DOF)),  # W
        np.zeros((5, 3, N_DOF)),  # V
        np.zeros((3, N_DOF)),  # Vtip
        np.zeros(4),  # lam: lock reactions (see solve_accelerations)
    )


@njit(cache=True, inline="always", error_model="numpy")
def _cholesky_solve(A: np.ndarray, b: np.ndarray) -> bool:
    """Solve A x = b in place (b ← x) for symmetric positive definite A (7, 7).

    Reads only the lower triangle of A and overwrites it with the Cholesky factor.
    The size is the constant N_REDUCED so that the compiler unrolls the loops.
    """
    n = N_REDUCED
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        if not s > 0.0:
            return False
        ljj = np.sqrt(s)
        A[j, j] = ljj
        inv = 1.0 / ljj
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s * inv
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= A[i, k] * b[k]
        b[i] = s / A[i, i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= A[k, i] * b[k]
        b[i] = s / A[i, i]
    return True


@njit(cache=True, inline="always", error_model="numpy")
def _set_sym(J, a, b, value):
    J[a, b] = value
    J[b, a] = value


@njit(cache=True, inline="always", error_model="numpy")
def _assemble(state: np.ndarray, body: Body, ws: Workspace) -> None:
    """Body of :func:`mass_matrix_and_bias` (inlined into the right-hand side)."""
    kin = _kinematics(state, body)
    _store_kinematics(kin, ws)
    A1, A2, A3, A4, w0, w1, w2, w3, g, c1, rho1, rho2, rho3, rho4, rho5 = kin
    aX, aY, aZ, u = A1[0], A2[1], A3[2], A4[2]
    mass, inertia = body.mass, body.inertia
    m0, m1, m2, m3, m4 = mass[0], mass[1], mass[2], mass[3], mass[4]
    # inertia tensors in the inertial frame (eq. 15); segments 4 and 5 share A4
    S0 = _rot_inertia(A1, inertia[0, 0], inertia[0, 1], inertia[0, 2])
    S1 = _rot_inertia(A2, inertia[1, 0], inertia[1, 1], inertia[1, 2])
    S2 = _rot_inertia(A3, inertia[2, 0], inertia[2, 1], inertia[2, 2])
    S34 = _rot_inertia(
        A4,
        inertia[3, 0] + inertia[4, 0],
        inertia[3, 1] + inertia[4, 1],
        inertia[3, 2] + inertia[4, 2],
    )
    # segments moved by Gyro-Z, Gyro-Y, Gyro-X: mass, first moment and inertia about G
    mZ = m3 + m4
    hZ = _add(_scale(m3, rho3), _scale(m4, rho4))
    CZ = _sadd(S34, _sadd(_point_inertia(m3, rho3), _point_inertia(m4, rho4)))
    mY = mZ + m2
    hY = _axpy(m2, rho2, hZ)
    CY = _sadd(CZ, _sadd(S2, _point_inertia(m2, rho2)))
    mX = mY + m1
    hX = _axpy(m1, rho1, hY)
    CX = _sadd(CY, _sadd(S1, _point_inertia(m1, rho1)))
    total = m0 + mX
    J = ws.J
    # gyro joints among themselves
    bX, bY, bZ = _smv(CX, aX), _smv(CY, aY), _smv(CZ, aZ)
    J[3, 3] = _dot(aX, bX)
    _set_sym(J, 3, 4, _dot(aX, bY))
    _set_sym(J, 3, 5, _dot(aX, bZ))
    J[4, 4] = _dot(aY, bY)
    _set_sym(J, 4, 5, _dot(aY, bZ))
    J[5, 5] = _dot(aZ, bZ)
    # Slide-Z (segment 5 only)
    mu = _scale(m4, u)
    n4 = _cr(rho4, mu)
    _set_sym(J, 3, 9, _dot(aX, n4))
    _set_sym(J, 4, 9, _dot(aY, n4))
    _set_sym(J, 5, 9, _dot(aZ, n4))
    J[9, 9] = m4
    jS = _add(_cr(g, mu), n4)
    # base rotation and translation with the joints
    tX, tY, tZ = _cr(aX, hX), _cr(aY, hY), _cr(aZ, hZ)
    jX = _add(bX, _cr(g, tX))
    jY = _add(bY, _cr(g, tY))
    jZ = _add(bZ, _cr(g, tZ))
    for i in range(3):
        _set_sym(J, i, 3, jX[i])
        _set_sym(J, i, 4, jY[i])
        _set_sym(J, i, 5, jZ[i])
        _set_sym(J, i, 9, jS[i])
        _set_sym(J, 6 + i, 3, tX[i])
        _set_sym(J, 6 + i, 4, tY[i])
        _set_sym(J, 6 + i, 5, tZ[i])
        _set_sym(J, 6 + i, 9, mu[i])
    # base rotation block: inertia of every segment about s1
    gh = 2.0 * _dot(g, hX)
    shift = (
        gh - 2.0 * g[0] * hX[0],
        gh - 2.0 * g[1] * hX[1],
        gh - 2.0 * g[2] * hX[2],
        -(g[0] * hX[1] + hX[0] * g[1]),
        -(g[0] * hX[2] + hX[0] * g[2]),
        -(g[1] * hX[2] + hX[1] * g[2]),
    )
    R = _sadd(_sadd(S0, _point_inertia(m0, c1)), _sadd(CX, _sadd(_point_inertia(mX, g), shift)))
    J[0, 0], J[1, 1], J[2, 2] = R[0], R[1], R[2]
    _set_sym(J, 0, 1, R[3])
    _set_sym(J, 0, 2, R[4])
    _set_sym(J, 1, 2, R[5])
    # translation block and its coupling with the base rotation: −[H]×, H = Σ m_k p_k
    H = _add(_add(_scale(m0, c1), _scale(mX, g)), hX)
    for i in range(3):
        for j in range(3):
            J[6 + i, 6 + j] = total if i == j else 0.0
        _set_sym(J, 6 + i, i, 0.0)
    _set_sym(J, 6, 1, H[2])
    _set_sym(J, 6, 2, -H[1])
    _set_sym(J, 7, 0, -H[2])
    _set_sym(J, 7, 2, H[0])
    _set_sym(J, 8, 0, H[1])
    _set_sym(J, 8, 1, -H[0])

    # velocity-product accelerations (ẏ = 0): α_k^b (eq. 6 to 8) and a_k^b (eq. 10 to 12)
    al1 = _scale(state[I_Y + 3], _cr(w0, aX))
    al2 = _axpy(state[I_Y + 4], _cr(w1, aY), al1)
    al3 = _axpy(state[I_Y + 5], _cr(w2, aZ), al2)
    aG = _cr(w0, _cr(w0, g))
    a0 = _cr(w0, _cr(w0, c1))
    a1 = _add(aG, _add(_cr(al1, rho1), _cr(w1, _cr(w1, rho1))))
    a2 = _add(aG, _add(_cr(al2, rho2), _cr(w2, _cr(w2, rho2))))
    a3 = _add(aG, _add(_cr(al3, rho3), _cr(w3, _cr(w3, rho3))))
    a4 = _add(aG, _add(_cr(al3, rho4), _cr(w3, _cr(w3, rho4))))
    a4 = _axpy(2.0 * state[I_Y + 9], _cr(w3, u), a4)
    F0, F1, F2 = _scale(m0, a0), _scale(m1, a1), _scale(m2, a2)
    F3, F4 = _scale(m3, a3), _scale(m4, a4)
    # τ_k = I_k⁰ α_k^b + ω_k × I_k⁰ ω_k
    tau0 = _cr(w0, _smv(S0, w0))
    tau1 = _add(_smv(S1, al1), _cr(w1, _smv(S1, w1)))
    tau2 = _add(_smv(S2, al2), _cr(w2, _smv(S2, w2)))
    tau34 = _add(_smv(S34, al3), _cr(w3, _smv(S34, w3)))
    NZ = _add(_add(_cr(rho3, F3), _cr(rho4, F4)), tau34)
    NY = _add(NZ, _add(_cr(rho2, F2), tau2))
    NX = _add(NY, _add(_cr(rho1, F1), tau1))
    Fd = _add(_add(F1, F2), _add(F3, F4))
    NR = _add(_add(_cr(c1, F0), tau0), _add(_cr(g, Fd), NX))
    FT = _add(F0, Fd)
    bias = ws.f
    for i in range(3):
        bias[i] = NR[i]
        bias[6 + i] = FT[i]
    bias[3] = _dot(aX, NX)
    bias[4] = _dot(aY, NY)
    bias[5] = _dot(aZ, NZ)
    bias[9] = _dot(u, F4)


@njit(cache=True, error_model="numpy")
def mass_matrix_and_bias(state: np.ndarray, body: Body, ws: Workspace) -> None:
    """J(x) and the velocity-product part of f (eq. 15 to 17).

    Fills ws.J (10, 10) with Σ m_k V_kᵀV_k + W_kᵀ I_k⁰ W_k and ws.f (10,) with the
    bias Σ m_k V_kᵀ a_k^b + W_kᵀ (I_k⁰ α_k^b + ω_k × I_k⁰ ω_k), so that the equations
    of motion read J ẏ = Q − bias; also the kinematics of :func:`segment_kinematics`
    except the partial velocities (ws.rot, ws.omega, ws.pos, ws.gyro).

    The sums of eq. (17) are formed with the structure of eq. (8) and (12) written
    out (the composite-body form of the same sums): segments 2 to 5 rotate about the
    gyro point G = s1 + g, joint j moves the segments distal to it, V_k's base
    rotation columns are e_i × p_k and its translation columns the identity. With
    C_j, h_j and m_j the inertia about G, first moment about G and mass of the
    segments joint j moves, and a_j the joint axes:

    * J_ij = a_iᵀ C_max(i,j) a_j between gyro joints;
    * base rotation × joint j: C_j a_j + g × (a_j × h_j); translation × joint j:
      a_j × h_j; Slide-Z: m_5 u with its lever arms;
    * base rotation block: the inertia of all segments about s1; translation block
      M·1; base rotation × translation: −[Σ m_k p_k]×.

    The bias is projected the same way: Σ_k p_k × m_k a_k^b + τ_k for the base
    rotation, a_j · Σ_{k distal to j} (ρ_k × m_k a_k^b + τ_k) for joint j.
    """
    _assemble(state, body, ws)


@njit(cache=True, inline="always", error_model="numpy")
def _segment5_load(point, force, torque, ws: Workspace):
    """Generalised forces (10-tuple) V_Pᵀ·F + W_5ᵀ·M of a force F at point P of segment 5
    (relative to s_1, inertial axes) and a torque M on segment 5 (eq. 12, 14).

    V_P has the structure of eq. (12): e_i × P for the base rotation, a_j × (P − G) for
    the gyro joints (G the gyro point), the identity for the base translation and the
    slide axis for Slide-Z; W_5 gives M on the base rotation and on every gyro axis.
    Requires the kinematics of ws (rot, gyro) to be current.
    """
    rot, g = ws.rot, ws.gyro
    base = _add(_cr(point, force), torque)
    joint = _add(_cr((point[0] - g[0], point[1] - g[1], point[2] - g[2]), force), torque)
    return (
        base[0],
        base[1],
        base[2],
        rot[0, 0, 0] * joint[0] + rot[0, 1, 0] * joint[1] + rot[0, 2, 0] * joint[2],
        rot[1, 0, 1] * joint[0] + rot[1, 1, 1] * joint[1] + rot[1, 2, 1] * joint[2],
        rot[2, 0, 2] * joint[0] + rot[2, 1, 2] * joint[1] + rot[2, 2, 2] * joint[2],
        force[0],
        force[1],
        force[2],
        rot[3, 0, 2] * force[0] + rot[3, 1, 2] * force[1] + rot[3, 2, 2] * force[2],
    )


@njit(cache=True, inline="always", error_model="numpy")
def _forces(
    state: np.ndarray,
    wrench: np.ndarray,
    body: Body,
    stiffness: np.ndarray,
    damping: np.ndarray,
    ws: Workspace,
) -> tuple[float, float]:
    """Body of :func:`generalised_forces` (inlined into the right-hand side)."""
    _assemble(state, body, ws)
    f = ws.f
    for col in range(10):
        f[col] = -f[col]
    dissipation = 0.0
    for j in range(4):
        dof = JOINT_DOF[j]
        rate = state[I_Y + dof]
        f[dof] += -stiffness[j] * state[JOINT_X[j]] - damping[j] * rate
        dissipation += damping[j] * rate * rate
    # external wrench: Vtipᵀ F + W5ᵀ M (eq. 14)
    pos = ws.pos
    q = _segment5_load(
        (pos[5, 0], pos[5, 1], pos[5, 2]),
        (wrench[0], wrench[1], wrench[2]),
        (wrench[3], wrench[4], wrench[5]),
        ws,
    )
    power = q[3] * state[I_Y + 3] + q[4] * state[I_Y + 4] + q[5] * state[I_Y + 5]
    power += q[9] * state[I_Y + 9]
    for i in range(3):
        power += q[i] * state[I_Y + i] + q[6 + i] * state[I_Y + 6 + i]
    for col in range(10):
        f[col] += q[col]
    return dissipation, power


@njit(cache=True, error_model="numpy")
def generalised_forces(
    state: np.ndarray,
    wrench: np.ndarray,
    body: Body,
    stiffness: np.ndarray,
    damping: np.ndarray,
    ws: Workspace,
) -> tuple[float, float]:
    """Assemble J (ws.J) and f = Q − bias (ws.f) of eq. (17).

    Q holds the joint springs and dampers (eq. 13) and the external wrench
    (eq. 14: tip force through the tip's partial velocity, torque through W_5).
    Further point forces can be added to ws.f with :func:`add_point_force`
    before :func:`solve_accelerations`.

    Returns:
        (power dissipated by the joint dampers [W], power of the wrench [W]).
    """
    return _forces(state, wrench, body, stiffness, damping, ws)


@njit(cache=True)
def point_velocity(state: np.ndarray, point: np.ndarray, ws: Workspace, out: np.ndarray) -> None:
    """Inertial velocity (3,) of the material point of segment 5 at ``point``.

    Requires the kinematics of ws to be current (after :func:`generalised_forces`).
    ``point`` is relative to the base frame origin s_1 (inertial axes).
    """
    omega, rot, g = ws.omega, ws.rot, ws.gyro
    w1 = (omega[0, 0], omega[0, 1], omega[0, 2])
    dw = (omega[4, 0] - w1[0], omega[4, 1] - w1[1], omega[4, 2] - w1[2])
    p = (point[0], point[1], point[2])
    a = _cr(w1, p)
    b = _cr(dw, (p[0] - g[0], p[1] - g[1], p[2] - g[2]))
    y10 = state[I_Y + 9]
    for i in range(3):
        out[i] = state[I_Y + 6 + i] + a[i] + b[i] + rot[3, i, 2] * y10


@njit(cache=True)
def add_point_force(point: np.ndarray, force: np.ndarray, ws: Workspace) -> None:
    """Add V_Pᵀ·F to f for a force F (3,) at a point of segment 5 (relative to s_1).

    V_P has the structure of eq. (12): e_i × P for the base rotation, a_j × (P − G)
    for the gyro joints, the identity for the base translation and the slide axis.
    """
    f = ws.f
    q = _segment5_load(
        (point[0], point[1], point[2]), (force[0], force[1], force[2]), (0.0, 0.0, 0.0), ws
    )
    for col in range(10):
        f[col] += q[col]


@njit(cache=True, inline="always")
def _reduced_index(a: int) -> int:
    """Position in y of the a-th speed of the reduced system (y1..y6, y10)."""
    return a if a < 6 else 9


@njit(cache=True, inline="always", error_model="numpy")
def _solve(
    state: np.ndarray,
    lock: np.ndarray,
    ws: Workspace,
    out: np.ndarray,
    dissipation: float,
    power: float,
) -> bool:
    """Body of :func:`solve_accelerations` (inlined into the right-hand side)."""
    J, f, lam, Jr, fr = ws.J, ws.f, ws.lam, ws.Jr, ws.fr
    inv_m = 1.0 / J[6, 6]
    fT0, fT1, fT2 = f[6], f[7], f[8]
    for a in range(N_REDUCED):
        ra = _reduced_index(a)
        t0, t1, t2 = J[6, ra], J[7, ra], J[8, ra]
        fr[a] = f[ra] - (t0 * fT0 + t1 * fT1 + t2 * fT2) * inv_m
        for b in range(a + 1):
            rb = _reduced_index(b)
            Jr[a, b] = J[ra, rb] - (t0 * J[6, rb] + t1 * J[7, rb] + t2 * J[8, rb]) * inv_m
    held = False
    for j in range(4):
        lam[j] = 0.0
        if lock[j]:
            held = True
            a = 3 + j if j < 3 else 6
            for b in range(N_REDUCED):
                if b < a:
                    Jr[a, b] = 0.0
                elif b > a:
                    Jr[b, a] = 0.0
            Jr[a, a] = 1.0
            fr[a] = 0.0
    ok = _cholesky_solve(Jr, fr)
    for a in range(N_REDUCED):
        out[I_Y + _reduced_index(a)] = fr[a]
    for i in range(3):
        acc = f[6 + i]
        for a in range(N_REDUCED):
            acc -= J[6 + i, _reduced_index(a)] * fr[a]
        out[I_Y + 6 + i] = acc * inv_m
    if held:
        for j in range(4):
            if lock[j]:
                dof = JOINT_DOF[j]
                acc = -f[dof]
                for c in range(10):
                    acc += J[dof, c] * out[I_Y + c]
                lam[j] = acc
    # kinematics: q̇ = ½ (0, ω) ⊗ q with ω = y1..y3 in the inertial frame
    qw, qx, qy, qz = state[I_QUAT], state[I_QUAT + 1], state[I_QUAT + 2], state[I_QUAT + 3]
    wx, wy, wz = state[I_Y], state[I_Y + 1], state[I_Y + 2]
    out[I_QUAT] = 0.5 * (-wx * qx - wy * qy - wz * qz)
    out[I_QUAT + 1] = 0.5 * (qw * wx + wy * qz - wz * qy)
    out[I_QUAT + 2] = 0.5 * (qw * wy + wz * qx - wx * qz)
    out[I_QUAT + 3] = 0.5 * (qw * wz + wx * qy - wy * qx)
    for i in range(3):
        out[I_GYRO + i] = state[I_Y + 3 + i]  # x4..x6
        out[I_BASE_POS + i] = state[I_Y + 6 + i]  # x7..x9
    out[I_SLIDE] = state[I_Y + 9]
    out[I_DISSIPATED] = dissipation
    out[I_WORK] = power
    return ok


NO_LOCK = np.zeros(4, dtype=np.bool_)


@njit(cache=True, error_model="numpy")
def solve_accelerations(
    state: np.ndarray,
    lock: np.ndarray,
    ws: Workspace,
    out: np.ndarray,
    dissipation: float,
    power: float,
) -> bool:
    """Solve J ẏ = f and fill the mechanism's part of the state derivative (out[0:23]).

    The base translation is eliminated first: its block of J is M·1 (M the total
    mass), so ẏ7..9 = (f_T − J_T,r ẏ_r)/M and the other seven speeds solve the Schur
    complement (J_rr − J_r,T J_T,r / M) ẏ_r = f_r − J_r,T f_T / M (a 7x7 Cholesky).

    A joint with lock[j] true is held: its row and column are removed from J (the
    constraint force of a lock does no work along the other coordinates), so its
    acceleration is zero; its rate must be zero too (it is, when it was locked at rest).
    ws.lam[j] receives the lock's reaction λ_j = (J ẏ)_j − f_j of the unconstrained
    row j. ws.J and ws.f are left as they are.
    """
    return _solve(state, lock, ws, out, dissipation, power)


@njit(cache=True)
def device_damping(block: np.ndarray, t: float, out: np.ndarray) -> None:
    """MR damper coefficients (4,) at time t from a device block (first-order lag)."""
    for j in range(4):
        tau = block[D_TAU + j]
        c0 = block[D_C0 + j]
        ct = block[D_CTARGET + j]
        out[j] = ct + (c0 - ct) * np.exp(-(t - block[D_T0]) / tau) if tau > 0.0 else ct


@njit(cache=True)
def apply_slip(state: np.ndarray, block: np.ndarray, ws: Workspace) -> float:
    """Add the slipping locks' torques/forces −T·sign(ẋ) to f; returns their power loss."""
    f = ws.f
    loss = 0.0
    for j in range(4):
        torque = block[D_SLIP + j]
        if torque > 0.0 and block[D_LOCK + j] < 0.5:
            dof = JOINT_DOF[j]
            v = state[I_Y + dof]
            sgn = min(1.0, max(-1.0, v / block[D_STICK_RATE + j]))
            f[dof] -= torque * sgn
            loss += torque * abs(sgn * v)
    return loss


@njit(cache=True)
def mass_matrix(state: np.ndarray, body: Body) -> np.ndarray:
    """J(x) (10, 10) of eq. (17).

    Through :func:`generalised_forces` (J does not depend on the forces), the function
    the right-hand side compiles anyway: the assembly is typed once per warm-up, not
    once more for :func:`mass_matrix_and_bias`.
    """
    ws = make_workspace()
    zero = np.zeros(4)
    generalised_forces(state, np.zeros(6), body, zero, zero, ws)
    return ws.J.copy()


@njit(cache=True, error_model="numpy")
def derivative(
    state: np.ndarray,
    wrench: np.ndarray,
    body: Body,
    stiffness: np.ndarray,
    damping: np.ndarray,
    out: np.ndarray,
    ws: Workspace,
) -> bool:
    """Time derivative of the state (eq. 17) under an external wrench.

    Args:
        state: (23,) state.
        wrench: (6,) force at the tip [N] and torque on segment 5 [N·m], inertial frame.
        body: Table 2 parameters.
        stiffness: (4,) K of Gyro-X, Gyro-Y, Gyro-Z [N·m/rad], Slide-Z [N/m].
        damping: (4,) B of the same joints [N·m·s/rad, N·s/m].
        out: (23,) receives the derivative.
        ws: scratch from :func:`make_workspace`.

    Returns:
        False when J(x) is not positive definite (non-finite state), else True.

    Calls :func:`generalised_forces` and :func:`solve_accelerations` as the
    integrator's right-hand side does (compiled once, linked here).
    """
    dissipation, power = generalised_forces(state, wrench, body, stiffness, damping, ws)
    return solve_accelerations(state, NO_LOCK, ws, out, dissipation, power)


@njit(cache=True)
def invariants(state: np.ndarray, body: Body, stiffness: np.ndarray, out: np.ndarray) -> None:
    """Conserved quantities of one state.

    out (8,): linear momentum (3) [N·s], angular momentum about the inertial origin
    (3) [N·m·s], kinetic energy and spring potential energy [J].
    """
    ws = make_workspace()
    segment_kinematics(state, body, ws)
    mass, inertia = body.mass, body.inertia
    rot, W, V, pos = ws.rot, ws.W, ws.V, ws.pos
    y = state[I_Y : I_Y + N_DOF]
    s = state[I_BASE_POS : I_BASE_POS + 3]
    out[:] = 0.0
    for k in range(5):
        v = np.zeros(3)
        w = np.zeros(3)
        for i in range(3):
            for col in range(10):
                v[i] += V[k, i, col] * y[col]
                w[i] += W[k, i, col] * y[col]
        p0, p1, p2 = s[0] + pos[k, 0], s[1] + pos[k, 1], s[2] + pos[k, 2]
        m = mass[k]
        for i in range(3):
            out[i] += m * v[i]
        h0, h1, h2 = _cross(p0, p1, p2, m * v[0], m * v[1], m * v[2])
        Rw = np.zeros(3)  # body-frame angular velocity
        for i in range(3):
            for j in range(3):
                Rw[i] += rot[k, j, i] * w[j]
        Lb = Rw * inertia[k]
        for i in range(3):
            li = 0.0
            for j in range(3):
                li += rot[k, i, j] * Lb[j]
            out[3 + i] += li
        out[3] += h0
        out[4] += h1
        out[5] += h2
        out[6] += 0.5 * m * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) + 0.5 * (
            Rw[0] * Lb[0] + Rw[1] * Lb[1] + Rw[2] * Lb[2]
        )
    out[7] = 0.0
    for j in range(4):
        out[7] += 0.5 * stiffness[j] * state[JOINT_X[j]] ** 2


@njit(cache=True)
def tip_position(state: np.ndarray, body: Body) -> np.ndarray:
    """(3,) inertial position of the tip of segment 5, where the load acts [m]."""
    ws = make_workspace()
    segment_kinematics(state, body, ws)
    out = np.empty(3)
    for i in range(3):
        out[i] = state[I_BASE_POS + i] + ws.pos[5, i]
    return out


@njit(cache=True)
def invariants_many(states: np.ndarray, body: Body, stiffness: np.ndarray) -> np.ndarray:
    """:func:`invariants` of every row of states (S, 23) → (S, 8)."""
    out = np.empty((states.shape[0], 8))
    for i in range(states.shape[0]):
        invariants(states[i], body, stiffness, out[i])
    return out


@njit(cache=True)
def tip_positions(states: np.ndarray, body: Body) -> np.ndarray:
    """:func:`tip_position` of every row of states (S, 23) → (S, 3)."""
    out = np.empty((states.shape[0], 3))
    for i in range(states.shape[0]):
        out[i] = tip_position(states[i], body)
    return out
