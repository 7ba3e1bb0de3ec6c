"""Section 6 docking: the contact law against its definitions, and the coupled
mechanism + target against conservation laws and the paper's qualitative claim."""

from __future__ import annotations

import numpy as np
import pytest

from dock_common import paper_tables as P
from dock_common.units import MM
from dock_sim.contact import TABLE8, ContactParameters, friction_coefficient, impact_force, step
from dock_sim.docking_experiment import DockingScenario, simulate_docking
from dock_sim.response_times import rest_time, settling_time
from dock_sim.simulation import IntegratorOptions

C = TABLE8


def test_table8_in_si():
    assert C.stiffness == pytest.approx(1e5 * 1000**2.2)  # 1e5 N/mm^2.2
    assert C.max_damping == 1e4 and C.penetration == 1e-4
    assert (C.stiction_velocity, C.friction_velocity) == (0.1, 1.0)


@pytest.mark.parametrize(
    ("x", "expected"),
    [
        (-1.0, 2.0),
        (0.0, 2.0),
        (0.25, 2.0 + 3.0 * 0.25**2 * (3 - 0.5)),
        (0.5, 3.5),
        (1.0, 5.0),
        (7.0, 5.0),
    ],
)
def test_step_is_the_adams_cubic(x, expected):
    assert step(x, 0.0, 2.0, 1.0, 5.0) == pytest.approx(expected)


@pytest.mark.parametrize("depth_mm", [0.01, 0.05, 0.1, 0.3])
@pytest.mark.parametrize("rate", [0.0, 0.2, -0.2])
def test_impact_force_formula(depth_mm, rate):
    depth = depth_mm * MM
    a = min(depth / C.penetration, 1.0)
    damping = C.max_damping * a * a * (3 - 2 * a)
    expected = max(0.0, C.stiffness * depth**C.exponent + damping * rate)
    got = impact_force(depth, rate, C.stiffness, C.exponent, C.max_damping, C.penetration)
    assert got == pytest.approx(expected, rel=1e-12)
    # the same in the paper's units: 1e5 N/mm^2.2 · (δ [mm])^2.2
    if rate == 0.0:
        assert got == pytest.approx(1e5 * depth_mm**2.2, rel=1e-9)


def test_impact_never_pulls_and_is_zero_apart():
    args = (C.stiffness, C.exponent, C.max_damping, C.penetration)
    assert impact_force(-1e-4, 5.0, *args) == 0.0
    assert impact_force(0.0, 5.0, *args) == 0.0
    # separating fast at a small depth: the damping term would pull; clamped to zero
    assert impact_force(0.05 * MM, -10.0, *args) == 0.0


def test_friction_follows_the_adams_piecewise_law():
    mu = lambda v: friction_coefficient(v, 0.3, 0.1, 0.1, 1.0)  # noqa: E731
    assert mu(0.0) == 0.0
    assert mu(0.1) == pytest.approx(0.3)
    assert mu(0.05) == pytest.approx(step(0.05, -0.1, -0.3, 0.1, 0.3))
    assert mu(0.55) == pytest.approx(0.2)  # halfway of the cubic from 0.3 to 0.1
    assert mu(1.0) == pytest.approx(0.1)
    assert mu(5.0) == 0.1
    speeds = np.linspace(0, 0.1, 50)
    assert np.all(np.diff([mu(v) for v in speeds]) >= 0)


@pytest.fixture(scope="module")
def runs():
    return {mode: simulate_docking(mode, 3.0) for mode in ("rigid", "damping1", "damping2")}


@pytest.mark.parametrize("mode", ["rigid", "damping1", "damping2"])
def test_momentum_conserved_through_contact(runs, mode):
    run = runs[mode]
    assert run.status == 0
    assert np.linalg.norm(run.force, axis=1).max() > 100.0  # a real collision happened
    p, h = run.momentum()
    p0 = P.TARGET_MASS * run.scenario.target_velocity
    np.testing.assert_allclose(p, np.broadcast_to(p0, p.shape), atol=1e-9)
    assert np.ptp(h, axis=0).max() < 1e-8


@pytest.mark.parametrize("mode", ["rigid", "damping2"])
def test_energy_balance(runs, mode):
    """Mechanical energy + dissipated by the joint dampers − contact work = initial."""
    run = runs[mode]
    energy = run.energy(elastic=False)  # the contact's stored energy is in its work
    total = energy + run.state[:, 21] - run.state[:, 36]
    np.testing.assert_allclose(total, energy[0], rtol=1e-6)


def test_bounce_without_damping_or_friction_conserves_energy():
    elastic = DockingScenario(
        contact=ContactParameters(max_damping=0.0, mu_static=0.0, mu_dynamic=0.0)
    )
    run = simulate_docking(
        "damping1",
        1.0,
        scenario=elastic,
        damping=np.zeros(4),
        options=IntegratorOptions(rtol=1e-10, atol=1e-12),
    )
    assert np.linalg.norm(run.force, axis=1).max() > 100.0
    energy = run.energy()
    assert np.abs(energy - energy[0]).max() / energy[0] < 1e-6


def test_locked_joints_stay_locked(runs):
    assert np.all(runs["rigid"].joints == 0.0)
    assert np.abs(runs["damping1"].joints).max() > 1e-3


def test_mechanism_lengthens_the_contact_by_an_order_of_magnitude(runs):
    """Section 6: about 0.01 s rigid against about 0.18 s with the mechanism."""
    rigid = runs["rigid"].summary()
    for mode in ("damping1", "damping2"):
        soft = runs[mode].summary()
        assert soft["contact_duration_s"] > 10 * rigid["contact_duration_s"]
        assert soft["contact_span_s"] > 10 * rigid["contact_span_s"]


def test_contact_metrics_converge_with_the_step():
    coarse = simulate_docking("damping2", 1.0, h_max=1e-3, fine_dt=1e-4).summary()
    fine = simulate_docking(
        "damping2",
        1.0,
        h_max=2.5e-4,
        fine_dt=5e-5,
        refine_dt=5e-7,
        options=IntegratorOptions(rtol=1e-10, atol=1e-12),
    ).summary()
    assert coarse["peak_contact_force_n"] == pytest.approx(fine["peak_contact_force_n"], rel=1e-3)
    assert coarse["contact_episodes"] == fine["contact_episodes"]
    assert coarse["contact_duration_s"] == pytest.approx(fine["contact_duration_s"], abs=1e-5)
    assert coarse["peak_x10"] == pytest.approx(fine["peak_x10"], rel=1e-4)


def test_settling_and_rest_time_definitions():
    t = np.linspace(0, 10, 10001)
    x = np.exp(-t) * np.cos(2 * np.pi * t)
    ts = settling_time(t, x)
    assert np.abs(x[t > ts]).max() <= 0.02 and abs(x[t <= ts][-1]) > 0.02
    rates = np.zeros((t.size, 4))
    rates[t < 3.0, 3] = 0.01  # slide moving at 10 mm/s until 3 s
    assert rest_time(t, rates) == pytest.approx(3.0, abs=1e-3)
    rates[-1, 0] = 1.0
    assert rest_time(t, rates) is None


def test_bad_scenarios_are_refused():
    with pytest.raises(ValueError, match="mode"):
        simulate_docking("stiff", 1.0)
    with pytest.raises(ValueError, match="probe"):
        DockingScenario(probe_radius=0.0)
    with pytest.raises(ValueError, match="target_velocity"):
        DockingScenario(target_velocity=np.array([1.0, np.nan, 0.0]))
