"""The mechanism and a free-flying target coupled through the docking contact (Section 6).

The target is a free rigid body (Table 7) carrying a spherical probe; the tip of
segment 5 carries a circular docking plate whose normal is segment 5's +Z axis.
The contact force (:mod:`dock_sim.contact`, Table 8) acts at the same point on
both bodies with opposite signs, so it is internal: total linear and angular
momentum of base, mechanism and target are conserved through the collision.

State layout (``N_STATE_DOCKING`` = 37): the mechanism's 23 values
(:mod:`dock_sim.kane_model`), then the target::

    23..25  target centroid position, inertial [m]
    26..29  target attitude quaternion (w, x, y, z), body → inertial
    30..32  target centroid velocity, inertial [m/s]
    33..35  target angular velocity, inertial [rad/s]
    36      work of the contact forces on the two bodies together [J] (≤ 0: dissipated)

Parameter vector ``extra`` (``N_EXTRA``)::

    0       target mass [kg]
    1..3    target principal inertias [kg·m²]
    4       probe radius [m]
    5       plate radius [m]
    6..8    probe centre in the target frame [m]
    9..16   ContactParameters.as_array()
    17..20  lock flags of Gyro-X, Gyro-Y, Gyro-Z, Slide-Z (1 = held)
    (17..37 optionally the whole device block of kane_model.DEVICE_BLOCK)
"""

from __future__ import annotations

import numpy as np
from numba import njit

from dock_sim.contact import sphere_plate_contact
from dock_sim.kane_model import (
    DEVICE_BLOCK,
    _cross,
    add_point_force,
    apply_slip,
    generalised_forces,
    point_velocity,
    quat_to_rot,
    solve_accelerations,
)

N_STATE_DOCKING = 37
N_EXTRA = 21
IDX_TARGET_POS = slice(23, 26)
IDX_TARGET_QUAT = slice(26, 30)
IDX_TARGET_VEL = slice(30, 33)
IDX_TARGET_OMEGA = slice(33, 36)
IDX_CONTACT_WORK = 36


@njit(cache=True)
def contact_state(
    state: np.ndarray,
    extra: np.ndarray,
    ws: tuple,
    force_on_target: np.ndarray,
    point: np.ndarray,
) -> float:
    """Contact force on the target (3,) and contact point (3,, inertial); returns depth.

    ws must hold the mechanism's current kinematics (after generalised_forces).
    """
    s = state[7:10]
    pos = ws[6]
    rot = ws[2]
    Rt = np.empty((3, 3))
    quat_to_rot(state[26:30], Rt)
    centre = np.empty(3)
    for i in range(3):
        centre[i] = state[23 + i]
        for j in range(3):
            centre[i] += Rt[i, j] * extra[6 + j]
    plate = np.empty(3)
    normal = np.empty(3)
    for i in range(3):
        plate[i] = s[i] + pos[5, i]  # tip of segment 5
        normal[i] = rot[4, i, 2]
    # First pass: the contact point from the geometry alone, then the velocities there.
    h = 0.0
    for i in range(3):
        h += (centre[i] - plate[i]) * normal[i]
    for i in range(3):
        point[i] = centre[i] - h * normal[i]
    rel = np.empty(3)
    for i in range(3):
        rel[i] = point[i] - s[i]
    v_plate = np.empty(3)
    point_velocity(state, rel, ws, v_plate)
    w = state[33:36]
    arm0, arm1, arm2 = point[0] - state[23], point[1] - state[24], point[2] - state[25]
    c0, c1, c2 = _cross(w[0], w[1], w[2], arm0, arm1, arm2)
    v_target = np.empty(3)
    v_target[0] = state[30] + c0
    v_target[1] = state[31] + c1
    v_target[2] = state[32] + c2
    return sphere_plate_contact(centre, extra[4], plate, normal, extra[5], v_target, v_plate,
                                extra[9:17], force_on_target, point)


@njit(cache=True)
def docking_derivative(
    state: np.ndarray,
    wrench: np.ndarray,
    mass: np.ndarray,
    inertia: np.ndarray,
    d: np.ndarray,
    r: np.ndarray,
    stiffness: np.ndarray,
    damping: np.ndarray,
    extra: np.ndarray,
    out: np.ndarray,
    ws: tuple,
) -> bool:
    """Time derivative of the coupled mechanism + target state (37,)."""
    dissipation, power = generalised_forces(
        state, wrench, mass, inertia, d, r, stiffness, damping, ws
    )
    force = np.empty(3)
    point = np.empty(3)
    depth = contact_state(state, extra, ws, force, point)
    s = state[7:10]
    contact_power = 0.0
    if depth > 0.0:
        rel = np.empty(3)
        for i in range(3):
            rel[i] = point[i] - s[i]
        on_plate = -force
        add_point_force(rel, on_plate, ws)
        # relative velocity at the point: power of the pair = F_target · (v_t − v_p)
        v_plate = np.empty(3)
        point_velocity(state, rel, ws, v_plate)
        w = state[33:36]
        arm0, arm1, arm2 = point[0] - state[23], point[1] - state[24], point[2] - state[25]
        c0, c1, c2 = _cross(w[0], w[1], w[2], arm0, arm1, arm2)
        contact_power = (
            force[0] * (state[30] + c0 - v_plate[0])
            + force[1] * (state[31] + c1 - v_plate[1])
            + force[2] * (state[32] + c2 - v_plate[2])
        )
    lock = np.empty(4, dtype=np.bool_)
    for j in range(4):
        lock[j] = extra[17 + j] > 0.5
    if extra.shape[0] >= 17 + DEVICE_BLOCK:  # device block: slipping locks
        dissipation += apply_slip(state, extra[17:], ws)
    ok = solve_accelerations(state, lock, ws, out, dissipation, power)
    # target: Newton and Euler (inertia principal in the target frame)
    m_t = extra[0]
    for i in range(3):
        out[23 + i] = state[30 + i]
        out[30 + i] = force[i] / m_t
    qw, qx, qy, qz = state[26], state[27], state[28], state[29]
    wx, wy, wz = state[33], state[34], state[35]
    out[26] = 0.5 * (-wx * qx - wy * qy - wz * qz)
    out[27] = 0.5 * (qw * wx + wy * qz - wz * qy)
    out[28] = 0.5 * (qw * wy + wz * qx - wx * qz)
    out[29] = 0.5 * (qw * wz + wx * qy - wy * qx)
    Rt = np.empty((3, 3))
    quat_to_rot(state[26:30], Rt)
    torque = np.zeros(3)
    if depth > 0.0:
        arm0, arm1, arm2 = point[0] - state[23], point[1] - state[24], point[2] - state[25]
        t0, t1, t2 = _cross(arm0, arm1, arm2, force[0], force[1], force[2])
        torque[0], torque[1], torque[2] = t0, t1, t2
    wb = np.zeros(3)  # body-frame angular velocity and torque
    tb = np.zeros(3)
    for i in range(3):
        for j in range(3):
            wb[i] += Rt[j, i] * state[33 + j]
            tb[i] += Rt[j, i] * torque[j]
    I1, I2, I3 = extra[1], extra[2], extra[3]
    db = np.empty(3)
    db[0] = (tb[0] - (I3 - I2) * wb[1] * wb[2]) / I1
    db[1] = (tb[1] - (I1 - I3) * wb[2] * wb[0]) / I2
    db[2] = (tb[2] - (I2 - I1) * wb[0] * wb[1]) / I3
    for i in range(3):
        acc = 0.0
        for j in range(3):
            acc += Rt[i, j] * db[j]
        out[33 + i] = acc
    out[36] = contact_power
    return ok
