"""The mechanism and a free-flying target coupled through the docking contact (Section 6).

The target is a free rigid body (Table 7) carrying a spherical probe; the tip of
segment 5 carries a circular docking plate whose normal is segment 5's +Z axis.
The contact force (:mod:`dock_sim.contact`, Table 8) acts at the same point on
both bodies with opposite signs, so it is internal: total linear and angular
momentum of base, mechanism and target are conserved through the collision.

State and parameter layouts (``N_STATE_DOCKING`` = 37 values, ``extra`` of
``N_EXTRA`` = 21, optionally followed by the device block): :mod:`dock_sim.layout`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from dock_sim.contact import sphere_plate_contact
from dock_sim.kane_model import (
    _cross,
    add_point_force,
    apply_slip,
    generalised_forces,
    point_velocity,
    quat_to_rot,
    solve_accelerations,
)
from dock_sim.layout import (
    DEVICE_BLOCK,
    E_CONTACT,
    E_DEVICE_DOCKING,
    E_LOCKS,
    E_PLATE_RADIUS,
    E_PROBE_CENTRE,
    E_PROBE_RADIUS,
    E_TARGET_INERTIA,
    E_TARGET_MASS,
    I_BASE_POS,
    I_CONTACT_WORK,
    I_TARGET_OMEGA,
    I_TARGET_POS,
    I_TARGET_QUAT,
    I_TARGET_VEL,
    N_CONTACT,
    N_EXTRA,
    N_STATE_DOCKING,
)
from dock_sim.packed import Body, Workspace

__all__ = [
    "N_EXTRA",
    "N_STATE_DOCKING",
    "contact_forces",
    "contact_state",
    "docking_derivative",
    "target_derivative",
]


@njit(cache=True)
def contact_state(
    state: np.ndarray,
    extra: np.ndarray,
    ws: Workspace,
    force_on_target: np.ndarray,
    point: np.ndarray,
) -> float:
    """Contact force on the target (3,) and contact point (3,, inertial); returns depth.

    ws must hold the mechanism's current kinematics (after generalised_forces).
    """
    s = state[I_BASE_POS : I_BASE_POS + 3]
    pos = ws.pos
    rot = ws.rot
    Rt = np.empty((3, 3))
    quat_to_rot(state[I_TARGET_QUAT : I_TARGET_QUAT + 4], Rt)
    centre = np.empty(3)
    for i in range(3):
        centre[i] = state[I_TARGET_POS + i]
        for j in range(3):
            centre[i] += Rt[i, j] * extra[E_PROBE_CENTRE + j]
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
    w = state[I_TARGET_OMEGA : I_TARGET_OMEGA + 3]
    p = I_TARGET_POS
    arm0, arm1, arm2 = point[0] - state[p], point[1] - state[p + 1], point[2] - state[p + 2]
    c0, c1, c2 = _cross(w[0], w[1], w[2], arm0, arm1, arm2)
    v_target = np.empty(3)
    v_target[0] = state[I_TARGET_VEL] + c0
    v_target[1] = state[I_TARGET_VEL + 1] + c1
    v_target[2] = state[I_TARGET_VEL + 2] + c2
    return sphere_plate_contact(
        centre,
        extra[E_PROBE_RADIUS],
        plate,
        normal,
        extra[E_PLATE_RADIUS],
        v_target,
        v_plate,
        extra[E_CONTACT : E_CONTACT + N_CONTACT],
        force_on_target,
        point,
    )


@njit(cache=True, error_model="numpy")
def contact_forces(
    state: np.ndarray,
    extra: np.ndarray,
    ws: Workspace,
    force: np.ndarray,
    point: np.ndarray,
) -> tuple[float, float]:
    """The contact's share of the coupled derivative: (depth, power of the pair).

    After :func:`dock_sim.kane_model.generalised_forces`: fills force (3,, on the
    target) and point (3,, inertial) as :func:`contact_state` does and, in contact,
    adds the reaction on the plate to ws.f. The power is F_target · (v_t − v_p) at
    the contact point (zero out of contact).
    """
    depth = contact_state(state, extra, ws, force, point)
    s = state[I_BASE_POS : I_BASE_POS + 3]
    tp, tv, tw = I_TARGET_POS, I_TARGET_VEL, I_TARGET_OMEGA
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
        w = state[tw : tw + 3]
        arm0, arm1, arm2 = point[0] - state[tp], point[1] - state[tp + 1], point[2] - state[tp + 2]
        c0, c1, c2 = _cross(w[0], w[1], w[2], arm0, arm1, arm2)
        contact_power = (
            force[0] * (state[tv] + c0 - v_plate[0])
            + force[1] * (state[tv + 1] + c1 - v_plate[1])
            + force[2] * (state[tv + 2] + c2 - v_plate[2])
        )
    return depth, contact_power


@njit(cache=True, error_model="numpy")
def target_derivative(
    state: np.ndarray,
    extra: np.ndarray,
    force: np.ndarray,
    point: np.ndarray,
    depth: float,
    out: np.ndarray,
) -> None:
    """The target's part of the derivative (out[23:37] but the contact work): Newton
    and Euler of a free body (inertia principal in the target frame) under the contact
    force ``force`` at ``point`` (no force when depth ≤ 0)."""
    tp, tv, tw = I_TARGET_POS, I_TARGET_VEL, I_TARGET_OMEGA
    m_t = extra[E_TARGET_MASS]
    for i in range(3):
        out[tp + i] = state[tv + i]
        out[tv + i] = force[i] / m_t
    q = I_TARGET_QUAT
    qw, qx, qy, qz = state[q], state[q + 1], state[q + 2], state[q + 3]
    wx, wy, wz = state[tw], state[tw + 1], state[tw + 2]
    out[q] = 0.5 * (-wx * qx - wy * qy - wz * qz)
    out[q + 1] = 0.5 * (qw * wx + wy * qz - wz * qy)
    out[q + 2] = 0.5 * (qw * wy + wz * qx - wx * qz)
    out[q + 3] = 0.5 * (qw * wz + wx * qy - wy * qx)
    Rt = np.empty((3, 3))
    quat_to_rot(state[q : q + 4], Rt)
    torque = np.zeros(3)
    if depth > 0.0:
        arm0, arm1, arm2 = point[0] - state[tp], point[1] - state[tp + 1], point[2] - state[tp + 2]
        t0, t1, t2 = _cross(arm0, arm1, arm2, force[0], force[1], force[2])
        torque[0], torque[1], torque[2] = t0, t1, t2
    wb = np.zeros(3)  # body-frame angular velocity and torque
    tb = np.zeros(3)
    for i in range(3):
        for j in range(3):
            wb[i] += Rt[j, i] * state[tw + j]
            tb[i] += Rt[j, i] * torque[j]
    ti = E_TARGET_INERTIA
    I1, I2, I3 = extra[ti], extra[ti + 1], extra[ti + 2]
    db = np.empty(3)
    db[0] = (tb[0] - (I3 - I2) * wb[1] * wb[2]) / I1
    db[1] = (tb[1] - (I1 - I3) * wb[2] * wb[0]) / I2
    db[2] = (tb[2] - (I2 - I1) * wb[0] * wb[1]) / I3
    for i in range(3):
        acc = 0.0
        for j in range(3):
            acc += Rt[i, j] * db[j]
        out[tw + i] = acc


@njit(cache=True, error_model="numpy")
def docking_derivative(
    state: np.ndarray,
    wrench: np.ndarray,
    body: Body,
    stiffness: np.ndarray,
    damping: np.ndarray,
    extra: np.ndarray,
    out: np.ndarray,
    ws: Workspace,
) -> bool:
    """Time derivative of the coupled mechanism + target state (37,).

    The mechanism's J and f (:func:`dock_sim.kane_model.generalised_forces`), the
    contact (:func:`contact_forces`), the slipping locks of a device block, the solve
    with the locks of ``extra`` (:func:`dock_sim.kane_model.solve_accelerations`) and
    the target (:func:`target_derivative`); the integrator's right-hand side calls
    the same functions in the same order.
    """
    dissipation, power = generalised_forces(state, wrench, body, stiffness, damping, ws)
    force = np.empty(3)
    point = np.empty(3)
    depth, contact_power = contact_forces(state, extra, ws, force, point)
    lock = np.empty(4, dtype=np.bool_)
    for j in range(4):
        lock[j] = extra[E_LOCKS + j] > 0.5
    if extra.shape[0] >= E_DEVICE_DOCKING + DEVICE_BLOCK:  # device block: slipping locks
        dissipation += apply_slip(state, extra[E_DEVICE_DOCKING:], ws)
    ok = solve_accelerations(state, lock, ws, out, dissipation, power)
    target_derivative(state, extra, force, point, depth, out)
    out[I_CONTACT_WORK] = contact_power
    return ok
