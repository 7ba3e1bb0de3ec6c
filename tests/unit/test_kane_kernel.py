"""The Kane model's right-hand side against MuJoCo's at the same configurations.

The kernel assembles J(x) and f(x, y) of eq. (17) in a composite-body form and
solves with the base translation eliminated (dock_sim.kane_model). Here every
piece is compared, at random states, with the independent MuJoCo formulation of
tests/reference/mujoco_dock.py (its own kinematic tree, inertias and solver):

* J(x) = Tᵀ·M_mj(q)·T, with T the map from the paper's speeds y to MuJoCo's qvel
  (free-joint linear velocity of O1 in the world frame, angular velocity body-local);
* ẏ: MuJoCo's qacc = T·ẏ (Ṫ·y vanishes: d/dt(A1ᵀ)·ω = −A1ᵀ·[ω]×·ω = 0), with the
  joint springs and dampers, the tip wrench and an extra point force on segment 5
  (the docking contact's path, add_point_force) applied on both sides;
* a held joint: MuJoCo's model with that joint's DOF removed from the solve.
"""

from __future__ import annotations

import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from dock_common import paper_tables as P
from dock_sim.kane_model import (
    add_point_force,
    derivative,
    generalised_forces,
    make_workspace,
    mass_matrix,
    point_velocity,
    solve_accelerations,
)
from dock_sim.packed import body_of

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from reference.mujoco_dock import apply_xfrc, build_model  # noqa: E402

BODY = body_of(P.TABLE2)
K = P.STIFFNESS_MIN_FITNESS.copy()
B = P.DAMPING_TABLE3.copy()
SEEDS = range(8)


def _random(model: mujoco.MjModel, data: mujoco.MjData, seed: int) -> np.ndarray:
    """A random MuJoCo state in data; returns the same state in the kernel's layout (23,)."""
    rng = np.random.default_rng(seed)
    q = rng.normal(size=4)
    data.qpos[0:3] = rng.normal(size=3)
    data.qpos[3:7] = q / np.linalg.norm(q)
    data.qpos[7:10] = rng.uniform(-1.5, 1.5, 3)
    data.qpos[10] = rng.uniform(-0.05, 0.05)
    data.qvel[:] = rng.normal(size=model.nv) * np.array([1, 1, 1, 2, 2, 2, 3, 3, 3, 0.5])
    mujoco.mj_forward(model, data)
    R1 = data.xmat[1].reshape(3, 3)
    s = np.zeros(23)
    s[0:4] = data.qpos[3:7]
    s[4:7] = data.qpos[7:10]
    s[7:10] = data.qpos[0:3]
    s[10] = data.qpos[10]
    s[11:14] = R1 @ data.qvel[3:6]
    s[14:17] = data.qvel[6:9]
    s[17:20] = data.qvel[0:3]
    s[20] = data.qvel[9]
    return s


def _speed_map(data: mujoco.MjData) -> np.ndarray:
    """T (10, 10): qvel = T·y."""
    T = np.zeros((10, 10))
    T[0:3, 6:9] = np.eye(3)
    T[3:6, 0:3] = data.xmat[1].reshape(3, 3).T
    T[6:9, 3:6] = np.eye(3)
    T[9, 9] = 1.0
    return T


def _full_mass_matrix(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return M


@pytest.mark.parametrize("seed", SEEDS)
def test_mass_matrix_equals_mujoco(seed: int) -> None:
    model = build_model(K, B, 1e-3)
    data = mujoco.MjData(model)
    s = _random(model, data, seed)
    T = _speed_map(data)
    expected = T.T @ _full_mass_matrix(model, data) @ T
    J = mass_matrix(s, BODY)
    np.testing.assert_allclose(J, J.T, rtol=0, atol=0)
    np.testing.assert_allclose(J, expected, rtol=1e-11, atol=1e-11 * np.abs(expected).max())


def _mujoco_loads(model, data, wrench, point, force):
    """Tip wrench and a point force on segment 5 (world point) through xfrc_applied."""
    apply_xfrc(model, data, wrench[:3], wrench[3:])
    seg5 = model.body("seg5").id
    data.xfrc_applied[seg5, 0:3] += force
    data.xfrc_applied[seg5, 3:6] += np.cross(point - data.xipos[seg5], force)


@pytest.mark.parametrize("seed", SEEDS)
def test_accelerations_equal_mujoco(seed: int) -> None:
    """ẏ under springs, dampers, the tip wrench and a point force: MuJoCo's qacc."""
    rng = np.random.default_rng(100 + seed)
    k, b = K * rng.uniform(0.5, 2.0, 4), B * rng.uniform(0.5, 20.0, 4)
    model = build_model(k, b, 1e-3)
    data = mujoco.MjData(model)
    s = _random(model, data, seed)
    wrench = rng.normal(size=6) * 100.0
    seg5 = model.body("seg5").id
    point = data.xpos[seg5] + rng.normal(size=3) * 0.1  # world point, fixed to segment 5
    force = rng.normal(size=3) * 50.0
    _mujoco_loads(model, data, wrench, point, force)
    mujoco.mj_forward(model, data)
    T = _speed_map(data)

    ws = make_workspace()
    out = np.zeros(23)
    dissipation, power = generalised_forces(s, wrench, BODY, k, b, ws)
    rel = point - s[7:10]
    add_point_force(rel, force, ws)
    assert solve_accelerations(s, np.zeros(4, dtype=np.bool_), ws, out, dissipation, power)
    scale = np.abs(data.qacc).max()
    np.testing.assert_allclose(T @ out[11:21], data.qacc, rtol=0, atol=1e-10 * scale)
    # the material point's velocity, and the wrench's power F·v_tip + M·ω5
    v = np.zeros(3)
    point_velocity(s, rel, ws, v)
    expected_v = np.zeros(6)
    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, seg5, expected_v, 0)
    omega5 = expected_v[0:3]
    v_point = expected_v[3:6] + np.cross(omega5, point - data.xipos[seg5])
    np.testing.assert_allclose(v, v_point, atol=1e-12 * (1 + np.abs(v_point).max()))
    tip = data.site("tip").xpos
    v_tip = expected_v[3:6] + np.cross(omega5, tip - data.xipos[seg5])
    assert power == pytest.approx(wrench[:3] @ v_tip + wrench[3:] @ omega5, rel=1e-12, abs=1e-9)
    assert dissipation == pytest.approx(np.sum(b * s[[14, 15, 16, 20]] ** 2), rel=1e-12)
    # the plain right-hand side (no point force) agrees as well
    data.xfrc_applied[:] = 0.0
    apply_xfrc(model, data, wrench[:3], wrench[3:])
    mujoco.mj_forward(model, data)
    derivative(s, wrench, BODY, k, b, out, make_workspace())
    np.testing.assert_allclose(T @ out[11:21], data.qacc, rtol=0, atol=1e-10 * scale)


@pytest.mark.parametrize("held", [0, 1, 2, 3])
def test_held_joint_is_mujoco_without_that_dof(held: int) -> None:
    """A lock removes the joint's row and column: the other speeds solve MuJoCo's
    M_rr·q̈_r = qfrc_r with the joint's rate zero, and λ is the held row's residual."""
    model = build_model(K, B, 1e-3)
    data = mujoco.MjData(model)
    s = _random(model, data, 20 + held)
    dof_y = [3, 4, 5, 9][held]  # in y
    dof_mj = [6, 7, 8, 9][held]  # in qvel
    s[11 + dof_y] = 0.0
    data.qvel[dof_mj] = 0.0
    wrench = np.array([30.0, -70.0, 110.0, -20.0, 50.0, 90.0])
    apply_xfrc(model, data, wrench[:3], wrench[3:])
    mujoco.mj_forward(model, data)
    M = _full_mass_matrix(model, data)
    force = data.qfrc_smooth  # springs, dampers, the wrench, minus the bias
    free = [i for i in range(10) if i != dof_mj]
    qacc = np.zeros(10)
    qacc[free] = np.linalg.solve(M[np.ix_(free, free)], force[free])
    reaction = M[dof_mj] @ qacc - force[dof_mj]

    ws = make_workspace()
    out = np.zeros(23)
    lock = np.zeros(4, dtype=np.bool_)
    lock[held] = True
    dissipation, power = generalised_forces(s, wrench, BODY, K, B, ws)
    assert solve_accelerations(s, lock, ws, out, dissipation, power)
    T = _speed_map(data)
    scale = np.abs(qacc).max()
    assert out[11 + dof_y] == 0.0
    np.testing.assert_allclose(T @ out[11:21], qacc, rtol=0, atol=1e-10 * scale)
    assert ws.lam[held] == pytest.approx(reaction, rel=1e-9, abs=1e-9 * scale)
    assert np.all(ws.lam[np.arange(4) != held] == 0.0)
