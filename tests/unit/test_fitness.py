"""Fitness (eq. 21), feasibility (Step 2(1)), request parsing and the study core.

Hand-computed eq. (21) values from Table 1; the staged, batch evaluation of the
optimiser against an unstaged one and against the independent single-system path
(``simulate``); the service's field validation; the lockstep study against a single
optimisation with the same seed. Short horizons keep this file to a few seconds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dock_common import paper_tables as P
from dock_common.units import DEG, MM, stiffness_from_paper
from dock_controller.fitness import (
    DEFAULT_LOWER_BOUND,
    DEFAULT_UPPER_BOUND,
    CollisionCase,
    StiffnessObjective,
    StiffnessProblem,
    check_weights,
    fitness_from_peaks,
    is_feasible,
    optimize_stiffness,
)
from dock_controller.pso import PSOSettings
from dock_controller.stiffness_request import (
    SearchLimits,
    StiffnessRequest,
    problem_from_request,
    stiffness_request,
)
from dock_controller.study import run_study, verify
from dock_sim.simulation import ACCURATE, simulate

CONTROL_DEG_MM = np.array([50.0, 20.0, 70.0, 17.0])  # Table 1, control amplitude
LIMITED_DEG_MM = np.array([70.0, 30.0, 90.0, 25.0])  # Table 1, limited amplitude
SI = np.array([DEG, DEG, DEG, MM])


def test_eq21_against_hand_computed_values() -> None:
    # peaks 25°, 40°, 70°, 34 mm → ratios C/p = 2, 0.5, 1, 0.5
    peaks = np.array([25.0, 40.0, 70.0, 34.0]) * SI
    assert fitness_from_peaks(peaks) == pytest.approx((2 + 0.5 + 1 + 0.5) / 4)
    assert fitness_from_peaks(peaks, [0.1, 0.2, 0.3, 0.4]) == pytest.approx(
        0.1 * 2 + 0.2 * 0.5 + 0.3 * 1 + 0.4 * 0.5
    )
    # peaks at the control amplitudes: F_g = 1 exactly (the criterion's edge)
    assert fitness_from_peaks(CONTROL_DEG_MM * SI) == pytest.approx(1.0)
    # peaks at the limited amplitudes: the best F_g any feasible particle can reach
    best = np.mean(CONTROL_DEG_MM / LIMITED_DEG_MM)
    assert fitness_from_peaks(LIMITED_DEG_MM * SI) == pytest.approx(best)
    assert best == pytest.approx((50 / 70 + 20 / 30 + 70 / 90 + 17 / 25) / 4)
    # batched (P, 4) → (P,), and a joint that does not move gives +inf
    batch = np.stack([peaks, CONTROL_DEG_MM * SI, [0.0, 0.1, 0.1, 0.01]])
    out = fitness_from_peaks(batch)
    assert out.shape == (3,) and out[2] == math.inf
    # a zero weight ignores that joint, even if it did not move
    assert fitness_from_peaks(
        [0.0, 40 * DEG, 70 * DEG, 34 * MM], [0, 0.5, 0.25, 0.25]
    ) == pytest.approx(0.5 * 0.5 + 0.25 * 1 + 0.25 * 0.5)


def test_feasibility_against_the_limited_amplitudes() -> None:
    limit = LIMITED_DEG_MM * SI
    np.testing.assert_allclose(limit, P.LIMITED_AMPLITUDE)
    assert is_feasible(limit)  # equal to the limit is not "more than" it
    for i in range(4):
        over = limit.copy()
        over[i] *= 1.0001
        assert not is_feasible(over)
    assert not is_feasible(limit, margin=1e-3)
    assert is_feasible(limit * 0.998, margin=1e-3)
    assert not is_feasible([np.nan, 0.1, 0.1, 0.01])
    np.testing.assert_array_equal(is_feasible(np.stack([limit, limit * 2])), [True, False])


def test_weights_must_be_four_non_negative_values_summing_to_one() -> None:
    np.testing.assert_array_equal(check_weights([0.25] * 4), [0.25] * 4)
    for bad in (
        [0.5, 0.5, 0.5, 0.5],
        [0.5, 0.5, 0.0],
        [1.5, -0.5, 0.0, 0.0],
        [np.nan, 0.5, 0.25, 0.25],
    ):
        with pytest.raises(ValueError, match="weights"):
            check_weights(bad)


def test_request_fields_take_the_papers_defaults() -> None:
    problem, settings, report = problem_from_request(StiffnessRequest())
    assert report.ok
    assert settings.swarm_size == 30 and settings.max_iterations == 100
    assert settings.c1 == settings.c2 == 2.0
    assert (settings.inertia_min, settings.inertia_max) == (0.4, 0.9)
    assert settings.stop_below == 1.0 and settings.seed == 0
    assert problem.case.horizon == 50.0 and problem.case.pulse == 0.01
    np.testing.assert_array_equal(problem.case.damping, P.DAMPING_TABLE3)
    np.testing.assert_array_equal(problem.case.force, [100.0, 100.0, 100.0])
    np.testing.assert_array_equal(problem.case.torque, [100.0, 100.0, 100.0])
    np.testing.assert_array_equal(problem.weights, [0.25] * 4)
    np.testing.assert_array_equal(problem.lower, DEFAULT_LOWER_BOUND)
    np.testing.assert_array_equal(problem.upper, DEFAULT_UPPER_BOUND)
    # the default box brackets the paper's Table 4 (min and max fitness runs)
    for k in (P.STIFFNESS_MIN_FITNESS, P.STIFFNESS_MAX_FITNESS, P.STIFFNESS_TABLE6):
        assert np.all(problem.lower < k) and np.all(k < problem.upper)
    _, every, _ = problem_from_request(
        stiffness_request(dict(run_all_iterations=True, seed=7, swarm_size=5))
    )
    assert every.stop_below is None and every.seed == 7 and every.swarm_size == 5


@pytest.mark.parametrize(
    "fields, name",
    [
        ({"horizon": math.nan}, "horizon"),
        ({"horizon": -1.0}, "horizon"),
        ({"horizon": 1e6}, "horizon"),
        ({"pulse": math.inf}, "pulse"),
        ({"swarm_size": 100_000}, "swarm_size"),
        ({"max_iterations": 10**7}, "max_iterations"),
        ({"lower_bound": [1.0, 1.0, 1.0]}, "lower_bound"),
        ({"upper_bound": [1.0, 1.0, 1.0, 1.0, 1.0]}, "upper_bound"),
        ({"lower_bound": [0.0, 1.0, 1.0, 100.0]}, "lower_bound"),
        ({"upper_bound": [-1.0, 20.0, 10.0, 2000.0]}, "upper_bound"),
        (
            {"lower_bound": [9.0, 3.0, 0.6, 200.0], "upper_bound": [6.0, 23.0, 11.0, 2000.0]},
            "lower_bound",
        ),
        ({"lower_bound": [math.nan, 3.0, 0.6, 200.0]}, "lower_bound"),
        ({"weights": [0.3, 0.3, 0.3, 0.3]}, "weights"),
        ({"weights": [1.0]}, "weights"),
        ({"damping": [0.1, 0.1]}, "damping"),
        ({"damping": [-0.1, 0.1, 0.1, 0.1]}, "damping"),
        ({"force": [1.0, 2.0]}, "force"),
        ({"torque": [math.nan, 0.0, 0.0]}, "torque"),
        ({"c1": math.nan}, "c1"),
        ({"c1": -2.0}, "c1"),
        ({"inertia_max": 1.2}, "inertia_max"),
        ({"inertia_min": 0.95}, "inertia_min"),
    ],
)
def test_bad_request_fields_are_refused_naming_the_field(fields: dict, name: str) -> None:
    with pytest.raises(ValueError, match=f"^{name}"):
        problem_from_request(stiffness_request(fields))


def test_eq23_violation_can_be_downgraded_to_a_warning() -> None:
    with pytest.raises(ValueError, match="eq. \\(23\\)"):
        problem_from_request(stiffness_request(dict(c1=1.0, c2=1.0)))
    _, settings, report = problem_from_request(
        stiffness_request({"c1": 1.0, "c2": 1.0}), SearchLimits(require_convergence=False)
    )
    assert not report.ok and settings.c1 == 1.0


SHORT = CollisionCase(horizon=4.0)
# soft (exceeds the limits early), Table 6 and stiff stiffness sets
K_SET = np.stack(
    [
        stiffness_from_paper([6.0, 55.0, 11.0, 0.25]),
        P.STIFFNESS_TABLE6,
        P.STIFFNESS_MIN_FITNESS,
        stiffness_from_paper([90.0, 380.0, 190.0, 1.9]),
    ]
)


def test_staged_batch_evaluation_matches_a_single_stage_and_the_accurate_path() -> None:
    staged = StiffnessObjective(SHORT, stage_ends=(0.5, 1.0, 2.0), feasibility_margin=0.0)
    whole = StiffnessObjective(SHORT, stage_ends=None, feasibility_margin=0.0)
    a, b = staged.evaluate(K_SET), whole.evaluate(K_SET)
    assert staged.stage_ends == (0.5, 1.0, 2.0, 4.0) and whole.stage_ends == (4.0,)
    np.testing.assert_array_equal(a.feasible, b.feasible)
    assert not a.feasible[0] and a.feasible[3]  # the soft set exceeds a limit, the stiff not
    assert a.fitness[0] == math.inf and not a.complete[0]
    assert staged.simulated_time < whole.simulated_time  # the soft set was dropped early
    assert staged.simulations == whole.simulations == 4
    ok = a.feasible
    np.testing.assert_allclose(a.peaks[ok], b.peaks[ok], rtol=1e-4)
    for i in np.flatnonzero(ok):
        ref = simulate(
            K_SET[i],
            SHORT.damping,
            SHORT.load(),
            duration=SHORT.horizon,
            sample=SHORT.horizon,
            options=ACCURATE,
        )
        np.testing.assert_allclose(a.peaks[i], ref.peaks, rtol=1e-3)
        assert a.fitness[i] == pytest.approx(fitness_from_peaks(ref.peaks), rel=1e-3)
    # one particle alone and the same particle in a batch give the same numbers
    one = staged.evaluate(K_SET[1:2])
    np.testing.assert_array_equal(one.peaks[0], a.peaks[1])


def test_no_feasible_particle_gives_a_failed_result() -> None:
    soft = stiffness_from_paper([1.0, 5.0, 1.0, 0.02])
    problem = StiffnessProblem(CollisionCase(horizon=2.0), soft, soft * 1.5)
    result = optimize_stiffness(problem, PSOSettings(swarm_size=4, max_iterations=2))
    assert not result.success and not result.criterion_met
    assert np.all(np.isnan(result.stiffness)) and result.fitness == math.inf
    assert "no feasible" in result.message


def test_lockstep_study_equals_single_runs_and_passes_the_accurate_recheck() -> None:
    problem = StiffnessProblem(CollisionCase(horizon=2.0))
    settings = PSOSettings(swarm_size=5, max_iterations=3, stop_below=None)
    study = run_study(3, first_seed=11, problem=problem, settings=settings)
    assert [r.seed for r in study.runs] == [11, 12, 13]
    assert study.simulations == 3 * 5 * 3
    for run in study.runs:
        alone = optimize_stiffness(
            problem, PSOSettings(swarm_size=5, max_iterations=3, stop_below=None, seed=run.seed)
        )
        np.testing.assert_array_equal(run.result.stiffness, alone.stiffness)
        np.testing.assert_array_equal(run.result.peaks, alone.peaks)
        assert run.result.fitness == alone.fitness
        assert run.result.fitness == pytest.approx(fitness_from_peaks(run.result.peaks))
        assert np.all(problem.lower <= run.result.stiffness)
        assert np.all(run.result.stiffness <= problem.upper)
        check = verify(run.result, problem)
        assert check.ok, check
        assert check.peaks_rel_err < 1e-3 and check.fitness_rel_err < 1e-3


def test_the_request_is_one_typed_object_checked_by_the_field_rules() -> None:
    """Issue 22: the OptimizeStiffness fields are declared once (StiffnessRequest, the
    .srv's fields but apply_to_sim) with parameter rules; the refusal names the field
    and is the rule's own reason, the constraint text is the rule's."""
    from dock_common.params import ParameterSet
    from dock_controller.stiffness_request import REQUEST
    from dock_msgs.srv import OptimizeStiffness

    srv = set(OptimizeStiffness.Request.get_fields_and_field_types()) - {"apply_to_sim"}
    assert set(REQUEST.by_name) == srv
    assert isinstance(REQUEST, ParameterSet)
    typed = stiffness_request({"swarm_size": 5, "force": (1.0, 2.0, 3.0), "seed": None})
    assert typed == StiffnessRequest(swarm_size=5, force=(1.0, 2.0, 3.0))
    for fields in ({"pulse": -1.0}, {"damping": [0.1, 0.1]}, {"swarm_size": -3}):
        (name,) = fields
        reason = REQUEST.validate(fields)
        assert reason is not None and reason.startswith(f"{name}: ")
        with pytest.raises(ValueError) as err:
            stiffness_request(fields)
        assert str(err.value) == reason
    with pytest.raises(ValueError, match="^swarm: not a field of OptimizeStiffness"):
        stiffness_request({"swarm": 5})
    assert REQUEST.by_name["lower_bound"].constraints == "empty or 4 finite values > 0"
    assert REQUEST.by_name["pulse"].constraints == "a finite number >= 0 (0: the default)"
    # the limits are the host's, packed apart from the request
    with pytest.raises(ValueError, match="^swarm_size: 50 is above the limit 40"):
        problem_from_request(stiffness_request({"swarm_size": 50}), SearchLimits(max_swarm_size=40))
