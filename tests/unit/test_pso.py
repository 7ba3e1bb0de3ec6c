"""The particle swarm optimiser (dock_controller.pso, paper Section 4.3) on synthetic problems.

No simulation and no ROS graph: known minima of bounded test functions, the eq. (22)
inertia schedule, the eq. (23) parameter check, reproducibility with a seed, the
stopping rule, and that an infeasible particle (non-finite value) is never returned.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from dock_controller.pso import (
    ParticleSwarm,
    PSOSettings,
    check_convergence,
    inertia_weight,
    minimize,
)

# A box with very different scales per dimension, like the stiffness box (N·m/rad vs N/m).
LOWER = np.array([0.3, 3.0, 0.5, 200.0])
UPPER = np.array([6.0, 23.0, 11.0, 2000.0])
TARGET = np.array([1.7, 10.8, 1.4, 890.0])


def shifted_sphere(z: np.ndarray) -> np.ndarray:
    """(P, 4) → (P,): Σ ((z − target)/range)², minimum 0 at TARGET (inside the box)."""
    assert z.ndim == 2 and z.shape[1] == 4
    return np.sum(((z - TARGET) / (UPPER - LOWER)) ** 2, axis=1)


def test_finds_the_known_minimum_of_a_bounded_function() -> None:
    settings = PSOSettings(swarm_size=20, max_iterations=150, stop_below=None, seed=3)
    result = minimize(shifted_sphere, LOWER, UPPER, settings)
    assert result.found and result.stop_reason == "max_iterations"
    assert result.iterations == 150 and result.evaluations == 20 * 150
    np.testing.assert_allclose(result.best_position, TARGET, rtol=1e-3)
    assert result.best_value < 1e-8
    # the best value never gets worse
    assert np.all(np.diff(result.history) <= 0)


def test_minimum_on_the_boundary_is_reached_and_bounds_hold() -> None:
    def f(z: np.ndarray) -> np.ndarray:  # decreasing in every coordinate: minimum at UPPER
        return -np.sum(z / UPPER, axis=1)

    seen: list[np.ndarray] = []

    def objective(z: np.ndarray) -> np.ndarray:
        seen.append(z.copy())
        return f(z)

    result = minimize(
        objective,
        LOWER,
        UPPER,
        PSOSettings(swarm_size=10, max_iterations=60, stop_below=None, seed=1),
    )
    allz = np.concatenate(seen)
    assert np.all(allz >= LOWER) and np.all(allz <= UPPER)
    np.testing.assert_allclose(result.best_position, UPPER, rtol=1e-6)


def test_fixed_seed_reproduces_a_run_exactly_and_seeds_differ() -> None:
    settings = PSOSettings(swarm_size=8, max_iterations=25, stop_below=None, seed=42)
    a = minimize(shifted_sphere, LOWER, UPPER, settings)
    b = minimize(shifted_sphere, LOWER, UPPER, settings)
    np.testing.assert_array_equal(a.best_position, b.best_position)
    np.testing.assert_array_equal(a.history, b.history)
    c = minimize(
        shifted_sphere,
        LOWER,
        UPPER,
        PSOSettings(swarm_size=8, max_iterations=25, stop_below=None, seed=43),
    )
    assert not np.array_equal(a.history, c.history)


def test_whole_swarm_is_evaluated_in_one_call_per_iteration() -> None:
    calls: list[tuple[int, ...]] = []

    def objective(z: np.ndarray) -> np.ndarray:
        calls.append(z.shape)
        return shifted_sphere(z)

    minimize(objective, LOWER, UPPER, PSOSettings(swarm_size=7, max_iterations=5, stop_below=None))
    assert calls == [(7, 4)] * 5


def test_infeasible_particle_is_never_returned_as_the_optimum() -> None:
    # Unconstrained minimum at LOWER; everything with z0 < 3 is infeasible (inf or nan).
    def objective(z: np.ndarray) -> np.ndarray:
        f = np.sum((z - LOWER) / (UPPER - LOWER), axis=1)
        f = np.where(z[:, 0] < 3.0, np.inf, f)
        return np.where((z[:, 0] < 3.0) & (z[:, 1] < 10.0), np.nan, f)

    for seed in range(5):
        result = minimize(
            objective,
            LOWER,
            UPPER,
            PSOSettings(swarm_size=12, max_iterations=40, stop_below=None, seed=seed),
        )
        assert result.found
        assert result.best_position[0] >= 3.0
        assert math.isfinite(result.best_value)
        assert result.best_value == pytest.approx(objective(result.best_position[None])[0])
        assert result.best_position[0] == pytest.approx(3.0, abs=0.05)


def test_no_feasible_particle_returns_nothing() -> None:
    result = minimize(
        lambda z: np.full(z.shape[0], np.inf),
        LOWER,
        UPPER,
        PSOSettings(swarm_size=5, max_iterations=4, stop_below=None),
    )
    assert not result.found and result.best_position is None
    assert result.best_value == math.inf and not result.criterion_met
    assert result.iterations == 4


def test_papers_stopping_rule_and_run_all_iterations() -> None:
    # F < 1 everywhere in the right half of the box: the paper's rule stops early.
    def objective(z: np.ndarray) -> np.ndarray:
        return 2.0 - (z[:, 0] - LOWER[0]) / (UPPER[0] - LOWER[0]) * 1.5

    stop = minimize(
        objective,
        LOWER,
        UPPER,
        PSOSettings(swarm_size=10, max_iterations=50, stop_below=1.0, seed=0),
    )
    assert stop.criterion_met and stop.stop_reason == "criterion"
    assert stop.iterations < 50 and stop.best_value < 1.0
    assert stop.evaluations == 10 * stop.iterations
    every = minimize(
        objective,
        LOWER,
        UPPER,
        PSOSettings(swarm_size=10, max_iterations=50, stop_below=None, seed=0),
    )
    assert every.iterations == 50 and every.best_value <= stop.best_value
    assert every.stop_reason == "max_iterations"


def test_callback_sees_every_iteration_and_can_cancel() -> None:
    reports = []

    def callback(report: Any) -> bool:
        reports.append(report)
        return report.iteration < 3

    result = minimize(
        shifted_sphere,
        LOWER,
        UPPER,
        PSOSettings(swarm_size=6, max_iterations=20, stop_below=None),
        callback,
    )
    assert [r.iteration for r in reports] == [1, 2, 3]
    assert result.stop_reason == "cancelled" and result.iterations == 3
    assert reports[-1].evaluations == 18 and reports[-1].max_iterations == 20
    assert 0.0 <= reports[-1].feasible_fraction <= 1.0


def test_inertia_weight_decreases_linearly_from_omega2_to_omega1() -> None:
    w = [inertia_weight(t, 11, 0.4, 0.9) for t in range(1, 12)]
    assert w[0] == pytest.approx(0.9) and w[-1] == pytest.approx(0.4)
    np.testing.assert_allclose(np.diff(w), -0.05)
    assert inertia_weight(1, 1, 0.4, 0.9) == pytest.approx(0.9)


def test_eq23_check_on_the_default_and_broken_parameters() -> None:
    ok = check_convergence(2.0, 2.0, 0.4, 0.9)
    assert ok.ok and ok.phi_max == 4.0 and ok.phi_mean == 2.0
    # (23a) ω − φ − 1 < 0 at φ = 0 needs ω2 < 1
    bad = check_convergence(2.0, 2.0, 0.4, 1.0)
    assert not bad.ok and any("(23a)" in r for r in bad.reasons)
    # (23b) at φ = c1 + c2 = 2: (1 − 0.9 + 2)² − 8 = −3.59 < 0
    bad = check_convergence(1.0, 1.0, 0.4, 0.9)
    assert not bad.ok and any("(23b)" in r for r in bad.reasons)
    assert (1 - 0.9 + 2.0) ** 2 - 4 * 2.0 < 0  # the same number, by hand
    # mean recurrence: (c1 + c2)/2 = 4 ≥ 2·(1 + 0.4)
    bad = check_convergence(4.0, 4.0, 0.4, 0.9)
    assert not bad.ok and any("diverges" in r for r in bad.reasons)
    for args in [
        (2.0, 2.0, 0.0, 0.9),
        (2.0, 2.0, 0.8, 0.5),
        (-1.0, 2.0, 0.4, 0.9),
        (math.nan, 2.0, 0.4, 0.9),
    ]:
        assert not check_convergence(*args).ok
    with pytest.raises(ValueError, match="convergence"):
        PSOSettings(c1=1.0, c2=1.0).validate()
    assert not PSOSettings(c1=1.0, c2=1.0).validate(require_convergence=False).ok
    with pytest.raises(ValueError, match="convergence"):
        ParticleSwarm(LOWER, UPPER, PSOSettings(inertia_max=1.2))


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"swarm_size": 0}, "swarm_size"),
        ({"max_iterations": 0}, "max_iterations"),
        ({"velocity_clamp": 0.0}, "velocity_clamp"),
        ({"velocity_clamp": 1.5}, "velocity_clamp"),
    ],
)
def test_invalid_settings_name_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        PSOSettings(**kwargs).validate()


def test_bounds_and_value_shapes_are_checked() -> None:
    with pytest.raises(ValueError, match="lower bound above upper"):
        ParticleSwarm(UPPER, LOWER)
    with pytest.raises(ValueError, match="same length"):
        ParticleSwarm(LOWER[:3], UPPER)
    swarm = ParticleSwarm(LOWER, UPPER, PSOSettings(swarm_size=4))
    assert swarm.ask().shape == (4, 4)
    with pytest.raises(ValueError, match="shape"):
        swarm.tell(np.zeros(3))
