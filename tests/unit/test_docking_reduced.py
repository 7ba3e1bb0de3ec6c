"""The Section 6 first contact against independent reductions of it (issue 16).

With every joint locked the chaser (base + four segments, Table 2) is one free rigid
body, and the target (Table 7) another. Over the 0.9 ms of the first contact their
configuration hardly changes (the contact point slides 0.4 mm of its 5.3 m lever arm,
the chaser turns by about 1e-6 rad), so the relative velocity u of the two contact
points obeys u̇ = W·F with a constant 3×3 mobility (Delassus) matrix W written here
from the composite inertia of the locked chaser and the lever arms of the contact
point, and the penetration obeys δ̇ = −u·n. Without friction this is one normal
coordinate with the effective mass m_eff = 1 / (nᵀ W n).

Nothing of dock_sim's model is used to build the reference: the geometry comes from
Table 2 and the docking scenario of docs/simulate.md, and the contact law is MSC Adams'
IMPACT in its own distance form, F = max(0, k·(x1 − x)^e − STEP(x, x1 − d, c_max,
x1, 0)·ẋ) for x < x1 (x the distance of the probe centre from the plate, x1 the
probe radius), with the Adams contact friction law; the reference is integrated
with scipy's solve_ivp at tight tolerances with events for the end of the force.

With the joints free (``damping1``, ``damping2``) the chaser is the MuJoCo reference
model of tests/reference/mujoco_dock.py (its own Table 2, springs and dampers, no
code shared with dock_sim), integrated through the first contact with the same
contact law applied to its segment 5, the target a free body beside it.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from dock_sim.contact import ContactParameters
from dock_sim.docking_experiment import DockingScenario, simulate_docking

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from reference.mujoco_dock import (  # noqa: E402
    DAMPING_TABLE3,
    STIFFNESS_TABLE6,
    build_model,
    joint_coefficients_si,
)

# Table 9, Damping 2, the gyro unit read as N·mm·s/deg (docs/design.md, misprints)
DAMPING_2 = joint_coefficients_si([17.5, 17.5, 17.5], 0.01)

# Table 2: segment masses [kg], principal inertias [kg·m²] (frames aligned in the zero
# state), d_k and r_k along the common +Z axis [m]. Segment 1's frame is at the base
# origin, segments 2..4 start at the gyro point (d_1), segment 5 at the slide (d_4).
MASS = np.array([200.0, 1.9, 1.7, 1.7, 8.0])
INERTIA = np.array(
    [
        [55.0, 55.0, 50.0],
        [0.03, 0.005, 0.03],
        [0.015, 0.01, 0.005],
        [0.02, 0.02, 0.004],
        [0.5, 0.5, 0.25],
    ]
)
GYRO, SLIDE, TIP = 6.71, 6.71 + 0.21, 6.71 + 0.21 + 0.22
CENTROID_Z = np.array([1.51, GYRO, GYRO, GYRO + 0.21, SLIDE + 0.13])

# Table 7 and the scenario of docs/simulate.md: 2 kg target, 50,000 kg·mm² on each axis, probe of
# radius 50 mm at its centroid, starting at tip + 200 mm per axis with −500 mm/s and
# +30 deg/s per axis; the plate normal is +Z. Contact starts when the probe centre is
# 50 mm above the plate: after 0.3 s, 50 mm off the plate centre along X and Y.
TARGET_MASS, TARGET_INERTIA, PROBE = 2.0, 0.05, 0.05
SPEED, SPIN = 0.5, math.radians(30.0)
T_CONTACT = (0.2 - PROBE) / SPEED
OFFSET = 0.2 - SPEED * T_CONTACT

# Table 8 (N, mm, s → SI)
K, E, CMAX, DMAX = 1e5 * 1000.0**2.2, 2.2, 1e4, 1e-4
MU_S, MU_D, V_S, V_T = 0.3, 0.1, 0.1, 1.0


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def locked_chaser_mobility() -> np.ndarray:
    """Acceleration of the chaser's contact point per unit force on it, joints locked."""
    total = MASS.sum()
    zc = (MASS @ CENTROID_Z) / total
    arm2 = (CENTROID_Z - zc) ** 2
    i_chaser = np.diag(
        [INERTIA[:, 0].sum() + MASS @ arm2, INERTIA[:, 1].sum() + MASS @ arm2, INERTIA[:, 2].sum()]
    )
    r_chaser = np.array([OFFSET, OFFSET, TIP - zc])  # contact point from the chaser centroid
    s = _skew(r_chaser)
    return np.eye(3) / total - s @ np.linalg.inv(i_chaser) @ s


def mobility(chaser: np.ndarray) -> np.ndarray:
    """W: relative acceleration of the contact points per unit force on the target."""
    s = _skew(np.array([0.0, 0.0, -PROBE]))  # from the target centroid (probe centre)
    return np.eye(3) / TARGET_MASS - s @ s / TARGET_INERTIA + chaser


# The contact law is written again here on purpose, from MSC Adams' definitions, as an
# independent reference for dock_sim.contact (which must not be the code under test).
def adams_step(x: float, x0: float, h0: float, x1: float, h1: float) -> float:
    if x <= x0:
        return h0
    if x >= x1:
        return h1
    a = (x - x0) / (x1 - x0)
    return h0 + (h1 - h0) * a * a * (3.0 - 2.0 * a)


def adams_unclamped(x: float, xdot: float, x1: float) -> float:
    """IMPACT's normal force before it is clamped at 0 (its fall through 0 ends a contact)."""
    return K * max(x1 - x, 0.0) ** E - adams_step(x, x1 - DMAX, CMAX, x1, 0.0) * xdot


def adams_impact(x: float, xdot: float, x1: float) -> float:
    if x >= x1:
        return 0.0
    return max(0.0, adams_unclamped(x, xdot, x1))


def adams_mu(v: float) -> float:
    if v <= V_S:
        return adams_step(v, -V_S, -MU_S, V_S, MU_S)
    return adams_step(v, V_S, MU_S, V_T, MU_D)


def _peak(value: Callable[[float], float], end: float) -> float:
    """Largest value(t) on [0, end]: a grid, then a bounded search around its best point."""
    grid = np.linspace(0.0, end, 801)
    i = int(np.argmax([value(t) for t in grid]))
    best = minimize_scalar(
        lambda t: -value(t),
        bounds=(grid[max(i - 1, 0)], grid[i + 1]),
        method="bounded",
        options={"xatol": 1e-13},
    )
    return -float(best.fun)


def _through_contact(
    rhs: Callable[[float, np.ndarray], np.ndarray],
    y0: np.ndarray,
    released: Callable[[float, np.ndarray], float],
    max_step: float,
) -> tuple[Callable[[float], np.ndarray], float]:
    """Dense solution of rhs from y0 at tight tolerances and the time of the end of the
    contact (the one downward zero of ``released``)."""
    released.terminal, released.direction = True, -1  # type: ignore[attr-defined]
    sol = solve_ivp(
        rhs,
        (0.0, 5e-3),
        y0,
        method="DOP853",
        rtol=1e-12,
        atol=1e-15,
        max_step=max_step,
        events=released,
        dense_output=True,
    )
    assert sol.status == 1 and sol.t_events[0].size == 1
    return sol.sol, float(sol.t_events[0][0])


def reference(chaser: np.ndarray, friction: bool) -> dict[str, float]:
    """Peak normal force, peak |force| and time with normal force > 0 of the reduction."""
    w = mobility(chaser)
    if not friction:
        w = np.diag([0.0, 0.0, w[2, 2]])  # the normal coordinate alone: 1 / m_eff
    n = np.array([0.0, 0.0, 1.0])
    # target velocity at the contact point (spin about its centroid), the chaser at rest
    u0 = np.full(3, -SPEED) + np.cross(np.full(3, SPIN), np.array([0.0, 0.0, -PROBE]))

    def forces(y: np.ndarray) -> tuple[float, float, np.ndarray]:
        x, u = y[0], y[1:]
        fn = adams_impact(x, u @ n, PROBE)
        ut = u - (u @ n) * n
        speed = float(np.linalg.norm(ut))
        mu = adams_mu(speed) if friction and speed > 0 else 0.0
        f = fn * n - (mu * fn * ut / speed if mu else 0.0)
        return fn, mu, f

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        return np.concatenate([[y[3]], w @ forces(y)[2]])

    def released(_t: float, y: np.ndarray) -> float:  # the normal force reaches zero
        return adams_unclamped(y[0], y[3], PROBE)

    sol, end = _through_contact(rhs, np.concatenate([[PROBE], u0]), released, 2e-6)

    def total(t: float) -> float:
        fn, mu, _ = forces(sol(t))
        return fn * math.sqrt(1 + mu * mu)

    return {
        "normal": _peak(lambda t: forces(sol(t))[0], end),
        "total": _peak(total, end),
        "duration": end,
    }


FRICTIONLESS = DockingScenario(contact=ContactParameters(mu_static=0.0, mu_dynamic=0.0))


def _ours(scenario: DockingScenario, mode: str = "rigid") -> dict[str, float]:
    """Our first contact episode, re-integrated with 10 ns samples (duration and peak
    resolved far below 1e-4)."""
    run = simulate_docking(mode, T_CONTACT + 0.01, scenario=scenario, refine_dt=1e-8)
    start, end, total, _, normal = run.refined[0]
    return {
        "first": start,
        "duration": end - start,
        "total": total,
        "normal": normal,
        "episodes": len(run.refined),
    }


def test_effective_mass_of_the_locked_chaser():
    """The issue's value, and the chaser's share: mostly the 213.3 kg translation; the
    hand-written mobility equals the MuJoCo model's with only its free joint moving."""
    m_eff = 1.0 / mobility(locked_chaser_mobility())[2, 2]
    assert m_eff == pytest.approx(1.98137, abs=1e-5)
    model = build_model(STIFFNESS_TABLE6, DAMPING_TABLE3, 1e-3)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    jac = np.zeros((3, model.nv))
    point = data.site_xpos[model.site("tip").id] + np.array([OFFSET, OFFSET, 0.0])
    mujoco.mj_jac(model, data, jac, None, point, model.body("seg5").id)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    base = jac[:, :6] @ np.linalg.solve(mass[:6, :6], jac[:, :6].T)
    np.testing.assert_allclose(base, locked_chaser_mobility(), rtol=1e-12, atol=1e-15)
    assert 1.0 / (1.0 / TARGET_MASS + 1.0 / MASS.sum()) == pytest.approx(m_eff, rel=1e-4)


def test_frictionless_rigid_contact_is_the_one_coordinate_impact():
    ref = reference(locked_chaser_mobility(), friction=False)
    ours = _ours(FRICTIONLESS)
    assert ours["episodes"] == 1
    assert ours["first"] == pytest.approx(T_CONTACT, abs=2e-8)
    assert ours["normal"] == pytest.approx(ref["normal"], rel=1e-4)
    assert ours["total"] == ours["normal"]
    assert ours["duration"] == pytest.approx(ref["duration"], rel=1e-4)


def test_table8_rigid_contact_with_friction():
    """With friction: the normal peak moves by about 1e-4 (friction turns the chaser a
    little), and the contact force's magnitude is the normal force times √(1 + μ²),
    about 1.2 % more: the 3413 N docs/simulate.md quotes was that magnitude."""
    ref = reference(locked_chaser_mobility(), friction=True)
    ours = _ours(DockingScenario())
    assert ours["normal"] == pytest.approx(ref["normal"], rel=1e-4)
    assert ours["total"] == pytest.approx(ref["total"], rel=1e-4)
    assert ours["duration"] == pytest.approx(ref["duration"], rel=1e-4)
    assert ref["total"] / ref["normal"] > 1.01


def mujoco_reference(damping: np.ndarray) -> dict[str, float]:
    """The first contact with free joints: MuJoCo chaser (nonlinear) + free target."""
    model = build_model(STIFFNESS_TABLE6, damping, 1e-3)
    data = mujoco.MjData(model)
    nq, nv = model.nq, model.nv
    seg5, tip = model.body("seg5").id, model.site("tip").id
    mujoco.mj_forward(model, data)
    centre0 = data.site_xpos[tip] + np.array([OFFSET, OFFSET, PROBE])
    jac = np.zeros((3, nv))

    def contact(y: np.ndarray) -> tuple[float, float, float, np.ndarray, np.ndarray]:
        """(x, ẋ, normal force, force on the target, contact point); sets data's state."""
        data.qpos[:], data.qvel[:] = y[:nq], y[nq : nq + nv]
        centre, v, w = y[nq + nv : nq + nv + 3], y[nq + nv + 3 : nq + nv + 6], y[nq + nv + 6 :]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        n = data.site_xmat[tip].reshape(3, 3)[:, 2]
        x = float((centre - data.site_xpos[tip]) @ n)
        point = centre - x * n
        mujoco.mj_jac(model, data, jac, None, point, seg5)
        u = v + np.cross(w, point - centre) - jac @ data.qvel
        xdot = float(u @ n)
        fn = adams_impact(x, xdot, PROBE)
        ut = u - xdot * n
        speed = float(np.linalg.norm(ut))
        return x, xdot, fn, fn * n - adams_mu(speed) * fn * ut / speed, point

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        _, _, _, f, point = contact(y)
        data.xfrc_applied[:] = 0.0  # the plate's share, at segment 5's centroid
        data.xfrc_applied[seg5, :3] = -f
        data.xfrc_applied[seg5, 3:] = np.cross(point - data.xipos[seg5], -f)
        mujoco.mj_forward(model, data)
        qdot = np.empty(nq)
        qdot[:3] = y[nq : nq + 3]
        mujoco.mju_derivQuat(qdot[3:7], y[3:7], y[nq + 3 : nq + 6])  # body-frame ω
        qdot[7:] = y[nq + 6 : nq + nv]
        centre = y[nq + nv : nq + nv + 3]
        torque = np.cross(point - centre, f)
        return np.concatenate(
            [
                qdot,
                data.qacc,
                y[nq + nv + 3 : nq + nv + 6],
                f / TARGET_MASS,
                torque / TARGET_INERTIA,
            ]
        )

    def released(_t: float, y: np.ndarray) -> float:
        x, xdot, _, _, _ = contact(y)
        return adams_unclamped(x, xdot, PROBE)

    y0 = np.concatenate([data.qpos, data.qvel, centre0, np.full(3, -SPEED), np.full(3, SPIN)])
    sol, end = _through_contact(rhs, y0, released, 1e-5)

    def total(t: float) -> float:
        return float(np.linalg.norm(contact(sol(t))[3]))

    return {
        "normal": _peak(lambda t: contact(sol(t))[2], end),
        "total": _peak(total, end),
        "duration": end,
    }


@pytest.mark.parametrize(
    ("mode", "damping"), [("damping1", DAMPING_TABLE3), ("damping2", DAMPING_2)]
)
def test_first_contact_with_free_joints_against_mujoco(mode, damping):
    """The damping rows of docs/simulate.md: the free joints make the chaser lighter at the tip
    (normal effective mass about 1.59 kg), the first peak lower than rigid."""
    ref = mujoco_reference(damping)
    ours = _ours(DockingScenario(), mode)
    assert ours["normal"] == pytest.approx(ref["normal"], rel=1e-4)
    assert ours["total"] == pytest.approx(ref["total"], rel=1e-4)
    assert ours["duration"] == pytest.approx(ref["duration"], rel=1e-4)
