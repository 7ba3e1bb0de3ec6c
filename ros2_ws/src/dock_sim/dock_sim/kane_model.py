"""The integrated 10-DOF Kane model of the docking mechanism on its free-floating base.

Implements the paper's Section 3 (eq. 1 to 17) with the corrections listed in
DESIGN.md ("Known misprints"):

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
eq. (5), which are singular at x2 = ±90° (DESIGN.md); x1..x3 are derived from it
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

__all__ = ["DEVICE_BLOCK", "JOINT_DOF", "JOINT_X", "JOINT_Y", "N_DOF", "N_STATE"]


@njit(cache=True)
def quat_to_rot(q: np.ndarray, out: np.ndarray) -> None:
    """Rotation matrix (3, 3) of the unit quaternion q = (w, x, y, z)."""
    n = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    w, x, y, z = q[0] / n, q[1] / n, q[2] / n, q[3] / n
    out[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    out[0, 1] = 2.0 * (x * y - w * z)
    out[0, 2] = 2.0 * (x * z + w * y)
    out[1, 0] = 2.0 * (x * y + w * z)
    out[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    out[1, 2] = 2.0 * (y * z - w * x)
    out[2, 0] = 2.0 * (x * z - w * y)
    out[2, 1] = 2.0 * (y * z + w * x)
    out[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@njit(cache=True, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def segment_kinematics(state: np.ndarray, body: Body, ws: Workspace) -> None:
    """Rotations, partial velocities and velocity-product accelerations (eq. 2 to 12).

    Args:
        state: (23,) state vector (:mod:`dock_sim.layout`).
        body: Table 2 parameters (d, r: joint and centroid vectors in each frame).
        ws: receives ws.rot (A_k⁰), ws.W and ws.V (partial angular velocities of each
            segment, eq. 8, and partial linear velocities of each centroid, eq. 12),
            ws.Vtip (of the tip of segment 5), ws.pos (centroids and tip relative to
            the base frame origin, inertial axes), ws.alpha_b and ws.acc_b
            (accelerations at ẏ = 0), ws.omega (segment angular velocities); ws.rho
            and ws.vec are scratch (ws.vec[0] keeps the gyro point A_1 d_1).
    """
    d, r = body.d, body.r
    rot, W, V, Vtip, pos = ws.rot, ws.W, ws.V, ws.Vtip, ws.pos
    alpha_b, acc_b, omega, rho, vec = ws.alpha_b, ws.acc_b, ws.omega, ws.rho, ws.vec
    quat_to_rot(state[I_QUAT : I_QUAT + 4], rot[0])
    # eq. (2), (3): A2 = A1 Rot(X, x4), A3 = A2 Rot(Y, x5), A4 = A3 Rot(Z, x6), A5 = A4.
    c, s = np.cos(state[I_GYRO]), np.sin(state[I_GYRO])
    for i in range(3):
        rot[1, i, 0] = rot[0, i, 0]
        rot[1, i, 1] = c * rot[0, i, 1] + s * rot[0, i, 2]
        rot[1, i, 2] = -s * rot[0, i, 1] + c * rot[0, i, 2]
    c, s = np.cos(state[I_GYRO + 1]), np.sin(state[I_GYRO + 1])
    for i in range(3):
        rot[2, i, 0] = c * rot[1, i, 0] - s * rot[1, i, 2]
        rot[2, i, 1] = rot[1, i, 1]
        rot[2, i, 2] = s * rot[1, i, 0] + c * rot[1, i, 2]
    c, s = np.cos(state[I_GYRO + 2]), np.sin(state[I_GYRO + 2])
    for i in range(3):
        rot[3, i, 0] = c * rot[2, i, 0] + s * rot[2, i, 1]
        rot[3, i, 1] = -s * rot[2, i, 0] + c * rot[2, i, 1]
        rot[3, i, 2] = rot[2, i, 2]
        for j in range(3):
            rot[4, i, j] = rot[3, i, j]

    # Joint axes in the inertial frame: Gyro-X = X of frame 1, Gyro-Y = Y of
    # frame 2, Gyro-Z = Z of frame 3; Slide-Z along Z of frame 4.
    a4 = rot[0, :, 0]
    a5 = rot[1, :, 1]
    a6 = rot[2, :, 2]
    u = rot[3, :, 2]
    y = state[I_Y : I_Y + N_DOF]

    # eq. (6) to (8): W_k, the angular velocities w_k and their ẏ = 0 accelerations.
    W[:] = 0.0
    for k in range(5):
        for i in range(3):
            W[k, i, i] = 1.0
            omega[k, i] = y[i]
        if k >= 1:
            for i in range(3):
                W[k, i, 3] = a4[i]
                omega[k, i] += a4[i] * y[3]
        if k >= 2:
            for i in range(3):
                W[k, i, 4] = a5[i]
                omega[k, i] += a5[i] * y[4]
        if k >= 3:
            for i in range(3):
                W[k, i, 5] = a6[i]
                omega[k, i] += a6[i] * y[5]
    alpha_b[0, :] = 0.0
    cx, cy, cz = _cross(omega[0, 0], omega[0, 1], omega[0, 2], a4[0], a4[1], a4[2])
    alpha_b[1, 0], alpha_b[1, 1], alpha_b[1, 2] = cx * y[3], cy * y[3], cz * y[3]
    cx, cy, cz = _cross(omega[1, 0], omega[1, 1], omega[1, 2], a5[0], a5[1], a5[2])
    for i, ci in enumerate((cx, cy, cz)):
        alpha_b[2, i] = alpha_b[1, i] + ci * y[4]
    cx, cy, cz = _cross(omega[2, 0], omega[2, 1], omega[2, 2], a6[0], a6[1], a6[2])
    for i, ci in enumerate((cx, cy, cz)):
        alpha_b[3, i] = alpha_b[2, i] + ci * y[5]
        alpha_b[4, i] = alpha_b[3, i]

    # eq. (9): centroid positions relative to the base frame origin s_1.
    # g = A1 d1 is the common gyro point; rho = p - (s1 + g) for k >= 2.
    g = vec[0]
    c1 = vec[1]
    slide = vec[2]
    tipv = vec[3]
    vec[:] = 0.0
    rho[:] = 0.0
    for i in range(3):
        for j in range(3):
            g[i] += rot[0, i, j] * d[0, j]
            c1[i] += rot[0, i, j] * r[0, j]
    for j in range(3):
        slide[j] = d[3, j]
        tipv[j] = d[3, j] + d[4, j]
    slide[2] += state[I_SLIDE]
    tipv[2] += state[I_SLIDE]
    for i in range(3):
        for j in range(3):
            rho[1, i] += rot[1, i, j] * r[1, j]
            rho[2, i] += rot[2, i, j] * r[2, j]
            rho[3, i] += rot[3, i, j] * r[3, j]
            rho[4, i] += rot[3, i, j] * (slide[j] + r[4, j])
            rho[5, i] += rot[3, i, j] * tipv[j]
    for i in range(3):
        pos[0, i] = c1[i]
        for k in range(1, 6):
            pos[k, i] = g[i] + rho[k, i]

    # eq. (10) to (12): partial linear velocities of the centroids and the tip.
    V[:] = 0.0
    Vtip[:] = 0.0
    w1 = omega[0]
    # velocity-product acceleration of the gyro point: w1 x (w1 x g)
    t0, t1, t2 = _cross(w1[0], w1[1], w1[2], g[0], g[1], g[2])
    aG0, aG1, aG2 = _cross(w1[0], w1[1], w1[2], t0, t1, t2)
    for k in range(6):  # 0..4 centroids, 5 the tip (on segment 5)
        seg = k if k < 5 else 4
        Vk = V[k] if k < 5 else Vtip
        p = pos[k]
        for col in range(3):
            e0, e1, e2 = (
                (1.0 if col == 0 else 0.0),
                (1.0 if col == 1 else 0.0),
                (1.0 if col == 2 else 0.0),
            )
            v0, v1, v2 = _cross(e0, e1, e2, p[0], p[1], p[2])
            Vk[0, col], Vk[1, col], Vk[2, col] = v0, v1, v2
            Vk[col, 6 + col] = 1.0
        wk = omega[seg]
        if k == 0:
            t0, t1, t2 = _cross(w1[0], w1[1], w1[2], c1[0], c1[1], c1[2])
            b0, b1, b2 = _cross(w1[0], w1[1], w1[2], t0, t1, t2)
            acc_b[0, 0], acc_b[0, 1], acc_b[0, 2] = b0, b1, b2
            continue
        rk = rho[k]
        if seg >= 1:
            v0, v1, v2 = _cross(a4[0], a4[1], a4[2], rk[0], rk[1], rk[2])
            Vk[0, 3], Vk[1, 3], Vk[2, 3] = v0, v1, v2
        if seg >= 2:
            v0, v1, v2 = _cross(a5[0], a5[1], a5[2], rk[0], rk[1], rk[2])
            Vk[0, 4], Vk[1, 4], Vk[2, 4] = v0, v1, v2
        if seg >= 3:
            v0, v1, v2 = _cross(a6[0], a6[1], a6[2], rk[0], rk[1], rk[2])
            Vk[0, 5], Vk[1, 5], Vk[2, 5] = v0, v1, v2
        # a_b = aG + alpha_b x rho + w x (w x rho) [+ 2 w x u y10 on segment 5]
        al = alpha_b[seg]
        q0, q1, q2 = _cross(al[0], al[1], al[2], rk[0], rk[1], rk[2])
        t0, t1, t2 = _cross(wk[0], wk[1], wk[2], rk[0], rk[1], rk[2])
        s0, s1, s2 = _cross(wk[0], wk[1], wk[2], t0, t1, t2)
        acc_b[k, 0] = aG0 + q0 + s0
        acc_b[k, 1] = aG1 + q1 + s1
        acc_b[k, 2] = aG2 + q2 + s2
        if seg == 4:
            for i in range(3):
                Vk[i, 9] = u[i]
            c0, c1_, c2 = _cross(wk[0], wk[1], wk[2], u[0], u[1], u[2])
            acc_b[k, 0] += 2.0 * c0 * y[9]
            acc_b[k, 1] += 2.0 * c1_ * y[9]
            acc_b[k, 2] += 2.0 * c2 * y[9]


@njit(cache=True)
def make_workspace() -> Workspace:
    """Scratch arrays for one derivative evaluation (allocated once per integration)."""
    return Workspace(
        np.empty((N_DOF, N_DOF)),  # J
        np.empty(N_DOF),  # f
        np.empty((5, 3, 3)),  # rot
        np.empty((5, 3, N_DOF)),  # W
        np.empty((5, 3, N_DOF)),  # V
        np.empty((3, N_DOF)),  # Vtip
        np.empty((6, 3)),  # pos
        np.empty((5, 3)),  # alpha_b
        np.empty((6, 3)),  # acc_b
        np.empty((5, 3)),  # omega
        np.empty((6, 3)),  # rho
        np.empty((4, 3)),  # vec
        np.empty((3, N_DOF)),  # Iw
        np.empty((3, 3)),  # I0
        np.zeros(4),  # lam: lock reactions (see solve_accelerations)
    )


@njit(cache=True)
def _cholesky_solve(A: np.ndarray, b: np.ndarray) -> bool:
    """Solve A x = b in place (b ← x) for symmetric positive definite A (n, n)."""
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        if not s > 0.0:
            return False
        A[j, j] = np.sqrt(s)
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / A[j, j]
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


#: Columns (generalised speeds) in which V_k and W_k of segment k can be non-zero, in
#: increasing order (eq. 8, 12): y1..y3 and y7..y9 for every segment, the gyro rates
#: y4..y6 of the joints proximal to it, y10 for segment 5.
_ACTIVE = np.array(
    [
        [0, 1, 2, 6, 7, 8, 0, 0, 0, 0],
        [0, 1, 2, 3, 6, 7, 8, 0, 0, 0],
        [0, 1, 2, 3, 4, 6, 7, 8, 0, 0],
        [0, 1, 2, 3, 4, 5, 6, 7, 8, 0],
        [0, 1, 2, 3, 4, 5, 6, 7, 8, 9],
    ]
)
_N_ACTIVE = np.array([6, 7, 8, 9, 10])


@njit(cache=True)
def mass_matrix_and_bias(state: np.ndarray, body: Body, ws: Workspace) -> None:
    """J(x) and the velocity-product part of f (eq. 15 to 17).

    Fills ws.J (10, 10) with Σ m_k V_kᵀV_k + W_kᵀ I_k⁰ W_k and bias (10,) with
    Σ m_k V_kᵀ a_k^b + W_kᵀ (I_k⁰ α_k^b + ω_k × I_k⁰ ω_k) (into ws.f), so that the
    equations of motion read J ẏ = Q − bias.
    """
    segment_kinematics(state, body, ws)
    mass, inertia = body.mass, body.inertia
    J, bias, rot, W, V = ws.J, ws.f, ws.rot, ws.W, ws.V
    alpha_b, acc_b, omega, Iw, I0 = ws.alpha_b, ws.acc_b, ws.omega, ws.Iw, ws.I0
    J[:] = 0.0
    bias[:] = 0.0
    for k in range(5):
        # inertia tensor in the inertial frame: A_k diag(I_k) A_kᵀ
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for m in range(3):
                    acc += rot[k, i, m] * inertia[k, m] * rot[k, j, m]
                I0[i, j] = acc
        Wk = W[k]
        Vk = V[k]
        nw = 3 + min(k, 3)  # W_k is zero beyond column nw (eq. 8)
        for i in range(3):
            for col in range(nw):
                acc = 0.0
                for m in range(3):
                    acc += I0[i, m] * Wk[m, col]
                Iw[i, col] = acc
        mk = mass[k]
        # only the columns where V_k can be non-zero (eq. 12): base rotation and
        # translation, the gyro joints proximal to segment k, the slide for k = 5
        nc = _N_ACTIVE[k]
        for ia in range(nc):
            a = _ACTIVE[k, ia]
            va0, va1, va2 = Vk[0, a], Vk[1, a], Vk[2, a]
            wa = a < nw
            for ib in range(ia, nc):
                b = _ACTIVE[k, ib]
                acc = mk * (va0 * Vk[0, b] + va1 * Vk[1, b] + va2 * Vk[2, b])
                if wa and b < nw:
                    acc += Wk[0, a] * Iw[0, b] + Wk[1, a] * Iw[1, b] + Wk[2, a] * Iw[2, b]
                J[a, b] += acc
        # I⁰ω_k and I⁰α_k^b
        w = omega[k]
        iw0 = I0[0, 0] * w[0] + I0[0, 1] * w[1] + I0[0, 2] * w[2]
        iw1 = I0[1, 0] * w[0] + I0[1, 1] * w[1] + I0[1, 2] * w[2]
        iw2 = I0[2, 0] * w[0] + I0[2, 1] * w[1] + I0[2, 2] * w[2]
        al = alpha_b[k]
        g0, g1, g2 = _cross(w[0], w[1], w[2], iw0, iw1, iw2)
        tq0 = I0[0, 0] * al[0] + I0[0, 1] * al[1] + I0[0, 2] * al[2] + g0
        tq1 = I0[1, 0] * al[0] + I0[1, 1] * al[1] + I0[1, 2] * al[2] + g1
        tq2 = I0[2, 0] * al[0] + I0[2, 1] * al[1] + I0[2, 2] * al[2] + g2
        for col in range(10):
            bias[col] += mk * (
                Vk[0, col] * acc_b[k, 0] + Vk[1, col] * acc_b[k, 1] + Vk[2, col] * acc_b[k, 2]
            ) + (Wk[0, col] * tq0 + Wk[1, col] * tq1 + Wk[2, col] * tq2)
    for a in range(10):
        for b in range(a):
            J[a, b] = J[b, a]


@njit(cache=True)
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
    mass_matrix_and_bias(state, body, ws)
    f, W, Vtip = ws.f, ws.W, ws.Vtip
    y = state[I_Y : I_Y + N_DOF]
    for col in range(10):
        f[col] = -f[col]
    dissipation = 0.0
    for j in range(4):
        dof = JOINT_DOF[j]
        xi = state[JOINT_X[j]]
        f[dof] += -stiffness[j] * xi - damping[j] * y[dof]
        dissipation += damping[j] * y[dof] * y[dof]
    # external wrench: Vtipᵀ F + W5ᵀ M
    power = 0.0
    for col in range(10):
        gen = 0.0
        for i in range(3):
            gen += Vtip[i, col] * wrench[i] + W[4, i, col] * wrench[3 + i]
        f[col] += gen
        power += gen * y[col]
    return dissipation, power


@njit(cache=True)
def point_velocity(state: np.ndarray, point: np.ndarray, ws: Workspace, out: np.ndarray) -> None:
    """Inertial velocity (3,) of the material point of segment 5 at ``point``.

    Requires the kinematics of ws to be current (after :func:`generalised_forces`).
    ``point`` is relative to the base frame origin s_1 (inertial axes).
    """
    omega = ws.omega
    rot = ws.rot
    g = ws.vec[0]
    y = state[I_Y : I_Y + N_DOF]
    w1 = omega[0]
    w5 = omega[4]
    rel = np.empty(3)
    for i in range(3):
        rel[i] = point[i] - g[i]
    a0, a1, a2 = _cross(w1[0], w1[1], w1[2], point[0], point[1], point[2])
    b0, b1, b2 = _cross(w5[0] - w1[0], w5[1] - w1[1], w5[2] - w1[2], rel[0], rel[1], rel[2])
    out[0] = y[6] + a0 + b0 + rot[3, 0, 2] * y[9]
    out[1] = y[7] + a1 + b1 + rot[3, 1, 2] * y[9]
    out[2] = y[8] + a2 + b2 + rot[3, 2, 2] * y[9]


@njit(cache=True)
def add_point_force(point: np.ndarray, force: np.ndarray, ws: Workspace) -> None:
    """Add V_Pᵀ·F to f for a force F (3,) at a point of segment 5 (relative to s_1).

    V_P has the structure of eq. (12): e_i × P for the base rotation, a_j × (P − G)
    for the gyro joints, the identity for the base translation and the slide axis.
    """
    f = ws.f
    rot = ws.rot
    g = ws.vec[0]
    c0, c1, c2 = _cross(point[0], point[1], point[2], force[0], force[1], force[2])
    f[0] += c0
    f[1] += c1
    f[2] += c2
    rel0, rel1, rel2 = point[0] - g[0], point[1] - g[1], point[2] - g[2]
    m0, m1, m2 = _cross(rel0, rel1, rel2, force[0], force[1], force[2])
    f[3] += rot[0, 0, 0] * m0 + rot[0, 1, 0] * m1 + rot[0, 2, 0] * m2
    f[4] += rot[1, 0, 1] * m0 + rot[1, 1, 1] * m1 + rot[1, 2, 1] * m2
    f[5] += rot[2, 0, 2] * m0 + rot[2, 1, 2] * m1 + rot[2, 2, 2] * m2
    for i in range(3):
        f[6 + i] += force[i]
    f[9] += rot[3, 0, 2] * force[0] + rot[3, 1, 2] * force[1] + rot[3, 2, 2] * force[2]


@njit(cache=True)
def solve_accelerations(
    state: np.ndarray,
    lock: np.ndarray,
    ws: Workspace,
    out: np.ndarray,
    dissipation: float,
    power: float,
) -> bool:
    """Solve J ẏ = f and fill the mechanism's part of the state derivative (out[0:23]).

    A joint with lock[j] true is held: its row and column are removed from J (the
    constraint force of a lock does no work along the other coordinates), so its
    acceleration is zero; its rate must be zero too (it is, when it was locked at rest).
    """
    J = ws.J
    f = ws.f
    lam = ws.lam
    lam[:] = 0.0
    held = False
    for j in range(4):
        held = held or lock[j]
    if held:
        # λ_j = (J ẏ)_j − f_j with the unconstrained row j: kept before J is reduced.
        rows = np.zeros((4, 11))
        for j in range(4):
            if lock[j]:
                dof = JOINT_DOF[j]
                for c in range(10):
                    rows[j, c] = J[dof, c]
                rows[j, 10] = f[dof]
        for j in range(4):
            if lock[j]:
                dof = JOINT_DOF[j]
                for c in range(10):
                    J[dof, c] = 0.0
                    J[c, dof] = 0.0
                J[dof, dof] = 1.0
                f[dof] = 0.0
    ok = _cholesky_solve(J, f)
    if held:
        for j in range(4):
            if lock[j]:
                acc = -rows[j, 10]
                for c in range(10):
                    acc += rows[j, c] * f[c]
                lam[j] = acc
    y = state[I_Y : I_Y + N_DOF]
    # kinematics: q̇ = ½ (0, ω) ⊗ q with ω = y1..y3 in the inertial frame
    qw, qx, qy, qz = state[I_QUAT], state[I_QUAT + 1], state[I_QUAT + 2], state[I_QUAT + 3]
    wx, wy, wz = y[0], y[1], y[2]
    out[I_QUAT] = 0.5 * (-wx * qx - wy * qy - wz * qz)
    out[I_QUAT + 1] = 0.5 * (qw * wx + wy * qz - wz * qy)
    out[I_QUAT + 2] = 0.5 * (qw * wy + wz * qx - wx * qz)
    out[I_QUAT + 3] = 0.5 * (qw * wz + wx * qy - wy * qx)
    for i in range(3):
        out[I_GYRO + i] = y[3 + i]  # x4..x6
        out[I_BASE_POS + i] = y[6 + i]  # x7..x9
    out[I_SLIDE] = y[9]
    for col in range(10):
        out[I_Y + col] = f[col]
    out[I_DISSIPATED] = dissipation
    out[I_WORK] = power
    return ok


NO_LOCK = np.zeros(4, dtype=np.bool_)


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
    y = state[I_Y : I_Y + N_DOF]
    loss = 0.0
    for j in range(4):
        torque = block[D_SLIP + j]
        if torque > 0.0 and block[D_LOCK + j] < 0.5:
            dof = JOINT_DOF[j]
            v = y[dof]
            sgn = min(1.0, max(-1.0, v / block[D_STICK_RATE + j]))
            f[dof] -= torque * sgn
            loss += torque * abs(sgn * v)
    return loss


@njit(cache=True)
def mass_matrix(state: np.ndarray, body: Body) -> np.ndarray:
    """J(x) (10, 10) of eq. (17)."""
    ws = make_workspace()
    zeros = np.zeros(4)
    generalised_forces(state, np.zeros(6), body, zeros, zeros, ws)
    return ws.J.copy()


@njit(cache=True)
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
    mass_matrix_and_bias(state, body, ws)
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
