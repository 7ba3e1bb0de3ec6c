"""Tests of the independent MuJoCo reference model itself (tests/reference/mujoco_dock.py).

The reference is only useful for cross-checking the Kane model if it can be
trusted on its own, so these tests check it against the paper's kinematics
(eq. (2), (5), (9)), against MuJoCo's own frame conventions, and against the
invariants of docs/design.md ("Quality bar for the physics"): momentum and angular
momentum after the collision pulse, energy without damping, the Fig. 16
decoupling of Section 5.2, and convergence in the time step.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from reference.mujoco_dock import (  # noqa: E402
    DAMPING_TABLE3,
    JOINT_NAMES,
    STIFFNESS_MAX_FITNESS,
    STIFFNESS_MIN_FITNESS,
    STIFFNESS_TABLE6,
    TABLE2,
    build_mjcf,
    build_model,
    euler_xyz_from_matrix,
    momentum_and_energy,
    paper_coordinates,
    rollout_peaks,
    rot_x,
    rot_y,
    rot_z,
    simulate,
)

SECTION_5_1_FORCE = np.array([100.0, 100.0, 100.0])
SECTION_5_1_TORQUE = np.array([100.0, 100.0, 100.0])
PULSE = 0.01
#: Lever arm from the gyro point to the tip at x10 = 0 (d4 + d5, Table 2) [m].
GYRO_TO_TIP = TABLE2["d"][3] + TABLE2["d"][4]


def _random_state(model: mujoco.MjModel, data: mujoco.MjData, seed: int) -> np.ndarray:
    """Put a random (x, y) of eq. (1) into data; return x (principal Euler branch)."""
    rng = np.random.default_rng(seed)
    x = np.concatenate(
        [
            rng.uniform(-1.2, 1.2, 3),
            rng.uniform(-1.0, 1.0, 3),
            rng.normal(size=3),
            rng.uniform(-0.05, 0.05, 1),
        ]
    )
    A1 = rot_x(x[0]) @ rot_y(x[1]) @ rot_z(x[2])
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, A1.ravel())
    data.qpos[0:3] = x[6:9]
    data.qpos[3:7] = quat
    data.qpos[7:10] = x[3:6]
    data.qpos[10] = x[9]
    data.qvel[:] = rng.normal(size=model.nv)
    mujoco.mj_forward(model, data)
    return x


# ------------------------------------------------------------------------------------------
# Model construction and MuJoCo conventions
# ------------------------------------------------------------------------------------------


def test_mjcf_has_table2_parameters_and_no_extras() -> None:
    k = STIFFNESS_MIN_FITNESS
    b = DAMPING_TABLE3
    model = build_model(k, b, 1e-3)
    assert model.nq == 11 and model.nv == 10 and model.nu == 0
    assert model.ngeom == 0
    assert np.all(model.opt.gravity == 0.0)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert model.opt.timestep == 1e-3
    assert np.all(model.dof_armature == 0.0)
    for i, name in enumerate(("seg1", "seg2", "seg3", "seg4", "seg5")):
        body = model.body(name)
        assert body.mass[0] == pytest.approx(TABLE2["mass"][i], rel=1e-12)
        np.testing.assert_allclose(body.inertia, TABLE2["inertia"][i], rtol=1e-12)
        np.testing.assert_allclose(body.ipos, [0, 0, TABLE2["r"][i]], atol=1e-15)
        np.testing.assert_allclose(body.iquat, [1, 0, 0, 0], atol=1e-15)
    for i, name in enumerate(JOINT_NAMES):
        joint = model.joint(name)
        assert joint.stiffness[0] == pytest.approx(k[i], rel=1e-15)
        assert model.dof_damping[joint.dofadr[0]] == pytest.approx(b[i], rel=1e-15)
    # unit conversions of Tables 3 and 4
    assert k[0] == pytest.approx(29.4 * 0.0572958, rel=1e-6)
    assert k[3] == pytest.approx(850.0)
    assert b[0] == pytest.approx(0.2 * 0.0572958, rel=1e-6)
    assert b[3] == pytest.approx(0.01)
    loaded = build_model(k, b, 1e-3, load=[1, 2, 3, 4, 5, 6])
    assert loaded.nu == 1
    with pytest.raises(ValueError):
        build_mjcf(np.ones(3), b, 1e-3)
    with pytest.raises(ValueError):
        build_mjcf(-k, b, 1e-3)


def test_free_joint_velocity_frames() -> None:
    """qvel[0:3] is the world velocity of O1, qvel[3:6] the body-local angular velocity."""
    model = build_model(STIFFNESS_MIN_FITNESS, DAMPING_TABLE3, 1e-3)
    data = mujoco.MjData(model)
    _random_state(model, data, seed=1)
    res = np.empty(6)
    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, 1, res, 0)
    R1 = data.xmat[1].reshape(3, 3)
    np.testing.assert_allclose(res[0:3], R1 @ data.qvel[3:6], atol=1e-12)
    np.testing.assert_allclose(res[3:6], data.qvel[0:3], atol=1e-12)
    # and numerically: O1 moves with qvel[0:3], the paper's y7..y9
    h = 1e-7
    q1 = data.qpos.copy()
    mujoco.mj_integratePos(model, q1, data.qvel, h)
    np.testing.assert_allclose((q1[0:3] - data.qpos[0:3]) / h, data.qvel[0:3], atol=1e-7)
    # paper_coordinates applies exactly this
    _, y = paper_coordinates(data.qpos.copy(), data.qvel.copy())
    np.testing.assert_allclose(y[0, 0:3], res[0:3], atol=1e-12)
    np.testing.assert_allclose(y[0, 6:9], res[3:6], atol=1e-12)


def test_load_actuator_is_world_force_at_tip_and_torque() -> None:
    """The site actuator (gear = [F, M], ctrl = 1) equals mj_applyFT at the tip; so does xfrc."""
    wrench = np.array([30.0, -70.0, 110.0, -20.0, 50.0, 90.0])
    model = build_model(STIFFNESS_MIN_FITNESS, DAMPING_TABLE3, 1e-3, load=wrench)
    data = mujoco.MjData(model)
    _random_state(model, data, seed=2)
    data.ctrl[:] = 1.0
    mujoco.mj_forward(model, data)
    expected = np.zeros(model.nv)
    seg5 = model.body("seg5").id
    tip = data.site("tip").xpos.copy()
    mujoco.mj_applyFT(model, data, wrench[:3], wrench[3:], tip, seg5, expected)
    np.testing.assert_allclose(data.qfrc_actuator, expected, atol=1e-10)
    # xfrc_applied acts at the centroid of segment 5: with the (tip - centroid) x F torque
    via_xfrc = np.zeros(model.nv)
    torque = wrench[3:] + np.cross(tip - data.xipos[seg5], wrench[:3])
    mujoco.mj_applyFT(model, data, wrench[:3], torque, data.xipos[seg5].copy(), seg5, via_xfrc)
    np.testing.assert_allclose(via_xfrc, expected, atol=1e-10)


def test_geometry_matches_paper_eq9_and_euler_roundtrip() -> None:
    """Segment frames (eq. (2)-(3)), centroids (eq. (9)) and the tip from MuJoCo vs the paper."""
    model = build_model(STIFFNESS_MIN_FITNESS, DAMPING_TABLE3, 1e-3)
    data = mujoco.MjData(model)
    d, r = TABLE2["d"], TABLE2["r"]
    ez = np.array([0.0, 0.0, 1.0])
    for seed in range(5):
        x = _random_state(model, data, seed=10 + seed)
        A = [rot_x(x[0]) @ rot_y(x[1]) @ rot_z(x[2])]
        A.append(A[0] @ rot_x(x[3]))
        A.append(A[1] @ rot_y(x[4]))
        A.append(A[2] @ rot_z(x[5]))
        A.append(A[3])  # A_5^4 = I
        s1 = x[6:9]
        gyro = s1 + A[0] @ (d[0] * ez)
        slide = gyro + A[3] @ ((d[3] + x[9]) * ez)
        centroids = [
            s1 + A[0] @ (r[0] * ez),
            gyro + A[1] @ (r[1] * ez),
            gyro + A[2] @ (r[2] * ez),
            gyro + A[3] @ (r[3] * ez),
            slide + A[4] @ (r[4] * ez),
        ]
        for k in range(5):
            np.testing.assert_allclose(data.xmat[k + 1].reshape(3, 3), A[k], atol=1e-12)
            np.testing.assert_allclose(data.xipos[k + 1], centroids[k], atol=1e-12)
        np.testing.assert_allclose(data.site("tip").xpos, slide + A[4] @ (d[4] * ez), atol=1e-12)
        xs, _ = paper_coordinates(data.qpos.copy(), data.qvel.copy())
        np.testing.assert_allclose(xs[0], x, atol=1e-12)


def test_euler_branch_is_continuous_through_the_singularity() -> None:
    """x2 sweeping 0 -> 170 deg comes out unchanged (principal branch would jump at 90 deg)."""
    x1, x3 = 0.3, -2.9
    prev = None
    for x2 in np.radians(np.linspace(0.0, 170.0, 341)):
        prev = euler_xyz_from_matrix(rot_x(x1) @ rot_y(x2) @ rot_z(x3), prev)
        if abs(x2 - math.pi / 2) > 1e-6:
            np.testing.assert_allclose(prev, [x1, x2, x3], atol=1e-9)
    # and a full turn of x3 unwraps
    prev = None
    for a in np.linspace(0.0, 4 * math.pi, 200):
        prev = euler_xyz_from_matrix(rot_x(0.1) @ rot_y(0.2) @ rot_z(a), prev)
        assert prev[2] == pytest.approx(a, abs=1e-9)


def test_velocities_match_paper_eq5_and_finite_differences() -> None:
    """y1..y3 are inertial: eq. (5) maps them to the Euler rates seen in the samples."""
    out = simulate(STIFFNESS_MIN_FITNESS, DAMPING_TABLE3, duration=2.0, timestep=1e-3, sample=1e-3)
    x, y, t = out["x"], out["y"], out["t"]
    h = t[1] - t[0]
    i = slice(100, -100)
    dx = (x[2:] - x[:-2]) / (2 * h)
    c1, s1 = np.cos(x[1:-1, 0]), np.sin(x[1:-1, 0])
    c2, s2 = np.cos(x[1:-1, 1]), np.sin(x[1:-1, 1])
    w = y[1:-1, 0:3]
    rates = np.stack(
        [
            w[:, 0] + (s1 * s2 * w[:, 1] - c1 * s2 * w[:, 2]) / c2,
            c1 * w[:, 1] + s1 * w[:, 2],
            (-s1 * w[:, 1] + c1 * w[:, 2]) / c2,
        ],
        axis=1,
    )
    scale = np.abs(rates[i]).max()
    np.testing.assert_allclose(dx[i, 0:3], rates[i], atol=1e-5 * scale)
    np.testing.assert_allclose(dx[i, 3:10], y[1:-1][i, 3:10], atol=1e-5 * np.abs(y).max())


def test_momentum_and_energy_agree_with_per_body_sums() -> None:
    """MuJoCo's subtree momentum and energy equal the sums over the five rigid bodies."""
    k = STIFFNESS_MAX_FITNESS
    model = build_model(k, DAMPING_TABLE3, 1e-3)
    data = mujoco.MjData(model)
    _random_state(model, data, seed=3)
    p, L, e = momentum_and_energy(model, data)
    P_sum, L_sum, T_sum = np.zeros(3), np.zeros(3), 0.0
    res = np.empty(6)
    for b in range(1, 6):
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, b, res, 0)
        w, v = res[0:3], res[3:6]
        R = data.ximat[b].reshape(3, 3)
        inertia_world = R @ np.diag(model.body_inertia[b]) @ R.T
        m = model.body_mass[b]
        P_sum += m * v
        L_sum += inertia_world @ w + m * np.cross(data.xipos[b], v)
        T_sum += 0.5 * m * v @ v + 0.5 * w @ inertia_world @ w
    V = 0.5 * sum(
        model.jnt_stiffness[j] * data.qpos[model.jnt_qposadr[j]] ** 2
        for j in (model.joint(n).id for n in JOINT_NAMES)
    )
    np.testing.assert_allclose(p, P_sum, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(L, L_sum, rtol=1e-12, atol=1e-12)
    assert e == pytest.approx(T_sum + V, rel=1e-12)


# ------------------------------------------------------------------------------------------
# Invariants after the Section 5.1 pulse
# ------------------------------------------------------------------------------------------


def _angular_impulse(force: np.ndarray, torque: np.ndarray) -> np.ndarray:
    """∫ (r_tip × F + M) dt over the pulse, from a fine tip trajectory (Simpson's rule)."""
    h = 1e-5
    fine = simulate(STIFFNESS_MIN_FITNESS, DAMPING_TABLE3, force, torque, PULSE, PULSE, h, h)
    w = np.ones(len(fine["t"]))
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    tip_integral = h / 3.0 * (w[:, None] * fine["tip"]).sum(axis=0)
    return np.cross(tip_integral, force) + torque * PULSE


def test_momentum_after_pulse_equals_impulse_and_stays_constant() -> None:
    out = simulate(STIFFNESS_MIN_FITNESS, DAMPING_TABLE3, duration=5.0)
    after = out["t"] >= PULSE - 1e-12
    P, L = out["linear_momentum"][after], out["angular_momentum"][after]
    impulse = SECTION_5_1_FORCE * PULSE
    angular_impulse = _angular_impulse(SECTION_5_1_FORCE, SECTION_5_1_TORQUE)
    # the tip moves during the pulse: the exact angular impulse differs from the
    # t = 0 lever arm by ~1e-8 relative, which the check below resolves
    np.testing.assert_allclose(P, np.broadcast_to(impulse, P.shape), rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(L[0], angular_impulse, rtol=1e-6)
    scale = np.linalg.norm(angular_impulse)
    assert np.abs(L - L[0]).max() < 1e-9 * scale
    assert np.abs(P - P[0]).max() < 1e-9 * np.linalg.norm(impulse)
    assert np.all(out["linear_momentum"][0] == 0.0)


def test_xfrc_load_path_agrees_with_site_load() -> None:
    """xfrc_applied (lever arm per step) agrees with the exact tip load to O(dt)."""
    site = simulate(STIFFNESS_MIN_FITNESS, DAMPING_TABLE3, duration=2.0)
    xfrc = simulate(STIFFNESS_MIN_FITNESS, DAMPING_TABLE3, duration=2.0, load="xfrc")
    np.testing.assert_allclose(xfrc["linear_momentum"][1:], site["linear_momentum"][1:], rtol=1e-8)
    L_site = site["angular_momentum"][-1]
    rel = np.abs(xfrc["angular_momentum"][-1] - L_site).max() / np.linalg.norm(L_site)
    assert 1e-8 < rel < 2e-5  # a visible, first-order lever-arm error: why "site" is default
    assert np.abs(xfrc["x"] - site["x"]).max() < 1e-4


def test_energy_constant_without_damping() -> None:
    out = simulate(STIFFNESS_MIN_FITNESS, np.zeros(4), duration=50.0)
    energy = out["energy"][out["t"] >= PULSE - 1e-12]
    assert energy[0] > 1.0  # J, the collision put energy in
    assert np.abs(energy - energy[0]).max() < 1e-8 * energy[0]


def test_energy_decays_with_table3_damping() -> None:
    out = simulate(STIFFNESS_MIN_FITNESS, DAMPING_TABLE3, duration=20.0)
    energy = out["energy"][out["t"] >= PULSE - 1e-12]
    assert np.all(np.diff(energy) <= 1e-12 * energy[0])
    assert energy[-1] < energy[0]


# ------------------------------------------------------------------------------------------
# Section 5.2 / Fig. 16: unidirectional pulses
# ------------------------------------------------------------------------------------------

# (load component, the joint the paper says moves: 0 Gyro-X, 1 Gyro-Y, 2 Gyro-Z, 3 Slide-Z)
FIG16_CASES = [("Fx", 1), ("Fy", 0), ("Fz", 3), ("Mx", 0), ("My", 1), ("Mz", 2)]
#: Slide-Z peak / tip arc (d4 + d5)·peak|x_main| at 100 N or 100 N·m, Table 6 stiffness, 10 s.
FIG16_COUPLING_100 = {"Fx": 0.0211, "Fy": 0.0051, "Mx": 0.0227, "My": 0.0807}


def _unidirectional_peaks(component: str, magnitude: float) -> np.ndarray:
    wrench = np.zeros(6)
    wrench["Fx Fy Fz Mx My Mz".split().index(component)] = magnitude
    out = simulate(
        STIFFNESS_TABLE6, DAMPING_TABLE3, wrench[:3], wrench[3:], PULSE, 10.0, 1e-3, 0.005
    )
    return np.abs(out["x"][:, [3, 4, 5, 9]]).max(axis=0)


@pytest.mark.parametrize("component,main", FIG16_CASES)
def test_fig16_unidirectional_pulse_moves_only_the_named_joint(component: str, main: int) -> None:
    """Gyro joints other than the named one stay at zero; Slide-Z couples only at 2nd order.

    Observed (Table 6 stiffness, 10 s): the other gyro joints are exactly 0 at any
    load (planar or axial symmetry).  Slide-Z, as a fraction of the tip arc
    (d4 + d5)·peak|x_main| at 100 N / 100 N·m, is 2.11 % (Fx), 0.51 % (Fy),
    2.27 % (Mx), 8.07 % (My), 0 (Fz is the slide itself; Mz: every mass on the
    Z axis) -- in raw SI units (m per rad) 0.91 %, 0.22 %, 0.97 %, 3.47 %.  This
    is the centrifugal coupling docs/design.md calls real physics: it grows with the
    square of the load (100x from 1 to 10 N), so at 1 N it is 0.005-0.1 % of the arc.
    """
    peaks = {a: _unidirectional_peaks(component, a) for a in (100.0, 10.0, 1.0)}
    full = peaks[100.0]
    others = [j for j in range(3) if j != main]
    assert full[main] > (1e-3 if main == 3 else np.radians(1.0))
    for p in peaks.values():
        assert np.all(p[others] < 1e-9 * p[main] + 1e-15)
    if main == 3:
        return
    if component == "Mz":  # every mass on the Z axis: no centrifugal coupling at all
        assert max(p[3] for p in peaks.values()) < 1e-12
        return
    # first order: the named joint is linear in the load, Slide-Z quadratic
    assert peaks[10.0][main] / peaks[1.0][main] == pytest.approx(10.0, rel=0.01)
    assert peaks[10.0][3] / peaks[1.0][3] == pytest.approx(100.0, rel=0.02)
    coupling = {a: p[3] / (GYRO_TO_TIP * p[main]) for a, p in peaks.items()}
    assert coupling[1.0] < 0.002
    # the measured ratio at 100 N / 100 N·m (the Kane model prints the same figures:
    # benchmarks/bench_reference.py), not merely a band
    assert coupling[100.0] == pytest.approx(FIG16_COUPLING_100[component], rel=0.02)


# ------------------------------------------------------------------------------------------
# Time step convergence and the batched path
# ------------------------------------------------------------------------------------------


def test_timestep_convergence() -> None:
    coarse = simulate(STIFFNESS_MIN_FITNESS, DAMPING_TABLE3, duration=10.0, timestep=1e-3)
    fine = simulate(STIFFNESS_MIN_FITNESS, DAMPING_TABLE3, duration=10.0, timestep=5e-4)
    np.testing.assert_array_equal(coarse["t"], fine["t"])
    assert np.abs(coarse["x"] - fine["x"]).max() < 1e-7
    assert np.abs(coarse["y"] - fine["y"]).max() < 1e-6
    k = np.stack([STIFFNESS_MIN_FITNESS, STIFFNESS_MAX_FITNESS])
    p_coarse = rollout_peaks(k, DAMPING_TABLE3, duration=10.0, timestep=1e-3)
    p_fine = rollout_peaks(k, DAMPING_TABLE3, duration=10.0, timestep=5e-4)
    # per-step maxima: the discrete sampling of the peak dominates, O(dt^2)
    np.testing.assert_allclose(p_coarse, p_fine, rtol=1e-4)


def test_rollout_peaks_match_single_simulations_and_backends() -> None:
    rng = np.random.default_rng(7)
    k = STIFFNESS_TABLE6 * rng.uniform(0.6, 1.6, (3, 4))
    duration, dt = 3.0, 1e-3
    batch = rollout_peaks(k, DAMPING_TABLE3, duration=duration, timestep=dt)
    roll = rollout_peaks(k, DAMPING_TABLE3, duration=duration, timestep=dt, backend="rollout")
    np.testing.assert_allclose(batch, roll, rtol=1e-12, atol=0)
    single_thread = rollout_peaks(
        k,
        np.tile(DAMPING_TABLE3, (3, 1)),
        duration=duration,
        timestep=dt,
        nthread=1,
        chunk_steps=7,
    )
    np.testing.assert_allclose(batch, single_thread, rtol=1e-12, atol=0)
    for i in range(3):
        out = simulate(k[i], DAMPING_TABLE3, duration=duration, timestep=dt, sample=dt)
        expected = np.abs(out["x"][:, [3, 4, 5, 9]]).max(axis=0)
        np.testing.assert_allclose(batch[i], expected, rtol=1e-10, atol=0)
    assert len({tuple(row) for row in batch}) == 3  # each set ran with its own stiffness


def test_pulse_boundary_must_be_exact() -> None:
    with pytest.raises(AssertionError):
        simulate(STIFFNESS_MIN_FITNESS, DAMPING_TABLE3, duration=0.3, timestep=3e-3, sample=3e-3)
    with pytest.raises(AssertionError):
        rollout_peaks(STIFFNESS_MIN_FITNESS[None], DAMPING_TABLE3, duration=0.3, timestep=3e-3)
    with pytest.raises(ValueError):
        rollout_peaks(STIFFNESS_MIN_FITNESS, DAMPING_TABLE3, duration=1.0)
