"""Input limits (dock_sim.limits) and the requests they refuse, without ROS.

The joint inertias behind the time-scale limit are checked against a hand calculation:
at the initial state every centroid lies on the common Z axis, so the Slide-Z joint
moves segment 5 along that axis against the rest of the free-floating mechanism, and
its effective mass is the reduced mass m5·(M − m5)/M.
"""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from dock_common import paper_tables as P
from dock_controller.fitness import (
    Cancelled,
    CollisionCase,
    StiffnessObjective,
    optimize_stiffness,
)
from dock_controller.stiffness_request import (
    StiffnessRequest,
    problem_from_request,
    stiffness_request,
)
from dock_sim.limits import (
    MAX_FORCE,
    MIN_TIME_SCALE,
    check_joints,
    check_load,
    joint_inertias,
    joint_time_scales,
)
from dock_sim.scenarios import ScenarioError, scenario_spec
from dock_sim.sim_settings import PARAMETERS


def test_slide_inertia_is_the_reduced_mass() -> None:
    m = P.TABLE2.mass
    reduced = m[4] * (m.sum() - m[4]) / m.sum()
    assert joint_inertias()[3] == pytest.approx(reduced, rel=1e-9)
    assert np.all(joint_inertias() > 0)


def test_papers_springs_and_dampers_are_far_from_the_limit() -> None:
    scales = joint_time_scales(P.STIFFNESS_TABLE6, P.DAMPING_TABLE3)
    assert np.all(scales > 1e3 * MIN_TIME_SCALE)
    assert check_joints("stiffness", P.STIFFNESS_TABLE6, damping=P.DAMPING_TABLE3) is None


@pytest.mark.parametrize(
    "values, word",
    [
        ([1e300, 1.0, 1.0, 1.0], "time scale"),
        ([1.0, math.nan, 1.0, 1.0], "finite"),
        ([1.0, -1.0, 1.0, 1.0], ">= 0"),
        ([1.0, 1.0, 1.0], "4 values"),
    ],
)
def test_joint_values_refused_with_the_field(values: list[float], word: str) -> None:
    problem = check_joints("stiffness", values, damping=P.DAMPING_TABLE3)
    assert problem is not None and problem.startswith("stiffness:") and word in problem


def test_load_limits() -> None:
    assert check_load((100.0,) * 3, (100.0,) * 3, 0.01) is None
    assert "force" in check_load((-2 * MAX_FORCE, 0, 0), (0, 0, 0), 0.01)
    assert "torque" in check_load((0, 0, 0), (0, 1e300, 0), 0.01)
    assert "duration" in check_load((1, 0, 0), (0, 0, 0), 1e-17)


@pytest.mark.parametrize(
    "fields, word",
    [
        ({"scenario": "pulse_6d", "duration": 1e-17}, "duration"),
        ({"scenario": "pulse_6d", "duration": 1e-300}, "duration"),
        ({"scenario": "pulse_6d", "magnitude": 1e300}, "magnitude"),
        ({"scenario": "unidirectional", "axis": "fx", "magnitude": 1e300}, "magnitude"),
        ({"scenario": "custom", "force": (-1e12, 0.0, 0.0)}, "force"),
        ({"scenario": "custom", "torque": (0.0, 0.0, 1e300)}, "torque"),
    ],
)
def test_absurd_scenarios_are_refused(fields: dict, word: str) -> None:
    with pytest.raises(ScenarioError, match=f"^{word}:"):
        scenario_spec(**fields)


def test_sim_node_refuses_stiffness_1e300() -> None:
    current = PARAMETERS.settings()
    reason = PARAMETERS.validate({"stiffness": [1e300, 1.0, 1.0, 1.0]}, current)
    assert reason is not None and "stiffness" in reason and "time scale" in reason, reason
    reason = PARAMETERS.validate({"damping": [1e12] * 4}, current)
    assert reason is not None and "damping" in reason, reason
    assert PARAMETERS.validate({"stiffness": [2.0, 10.0, 5.0, 900.0]}, current) is None


@pytest.mark.parametrize(
    "fields, word",
    [
        ({"c1": 1e300}, "c1"),
        ({"inertia_max": 1e300}, "inertia_max"),
        ({"damping": [1e12] * 4}, "damping"),
        ({"upper_bound": [1e300, 20.0, 10.0, 2000.0]}, "upper_bound"),
        ({"force": [1e300, 0.0, 0.0]}, "force"),
        ({"pulse": 1e-17}, "pulse"),
        ({"swarm_size": 1000, "max_iterations": 10000, "horizon": 600.0}, "swarm_size"),
    ],
)
def test_optimizer_requests_refused_with_the_field(fields: dict, word: str) -> None:
    with pytest.raises(ValueError, match=f"^{word}"):
        problem_from_request(stiffness_request(fields))


def test_papers_default_request_is_accepted() -> None:
    problem_from_request(StiffnessRequest())
    problem_from_request(
        stiffness_request(
            dict(swarm_size=30, max_iterations=100, horizon=50.0, run_all_iterations=True)
        )
    )


def test_chunked_evaluation_equals_the_batch_and_stops_on_cancel() -> None:
    objective = StiffnessObjective(CollisionCase(horizon=1.0), stage_ends=(0.5,))
    rng = np.random.default_rng(3)
    k = P.STIFFNESS_TABLE6 * rng.uniform(0.5, 2.0, size=(7, 4))
    whole = objective.evaluate(k)
    chunked = objective.evaluate(k, cancel=threading.Event(), chunk=3)
    np.testing.assert_array_equal(whole.peaks, chunked.peaks)
    np.testing.assert_array_equal(whole.fitness, chunked.fitness)
    stop = threading.Event()
    stop.set()
    with pytest.raises(Cancelled):
        objective.evaluate(k, cancel=stop)
    problem, settings, _ = problem_from_request(
        stiffness_request(dict(swarm_size=4, max_iterations=5, horizon=1.0))
    )
    result = optimize_stiffness(problem, settings, cancel=stop)
    assert not result.success and result.stop_reason == "cancelled"
