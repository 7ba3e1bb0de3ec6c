"""sim_node's parameters (dock_sim.sim_settings), without rclpy: the default parameter
file is the paper's tables (read straight from dock_common.paper_tables) and current."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from dock_common import paper_tables as P
from dock_sim.sim_settings import PARAMETERS, mechanism

ROOT = Path(__file__).resolve().parents[2]
PARAMS_FILE = ROOT / "ros2_ws/src/dock_sim/config/sim_node.yaml"


def test_params_file_is_the_papers_defaults_and_current() -> None:
    loaded = yaml.safe_load(PARAMS_FILE.read_text())["sim_node"]["ros__parameters"]
    assert loaded == PARAMETERS.defaults()
    assert PARAMS_FILE.read_text() == PARAMETERS.yaml(), "regenerate with --print-params-yaml"
    # independent of the node module: straight from the paper's tables (2, 3, 6)
    np.testing.assert_array_equal(loaded["stiffness"], P.STIFFNESS_TABLE6)
    np.testing.assert_array_equal(loaded["damping"], P.DAMPING_TABLE3)
    np.testing.assert_array_equal(loaded["mass"], P.TABLE2.mass)
    np.testing.assert_array_equal(np.reshape(loaded["inertia"], (5, 3)), P.TABLE2.inertia)
    np.testing.assert_array_equal(loaded["d"], P.TABLE2.d[:, 2])
    np.testing.assert_array_equal(loaded["r"], P.TABLE2.r[:, 2])
    assert loaded["stiffness"][3] == pytest.approx(850.0)  # Table 6: 0.85 N/mm
    assert loaded["encoder_counts_per_revolution"] == 2**17
    assert loaded["displacement_resolution"] == 1e-6
    assert {p.name for p in PARAMETERS} == set(loaded)
    assert all(p.description for p in PARAMETERS)


def test_table2_is_checked_as_a_whole() -> None:
    s = PARAMETERS.settings()
    np.testing.assert_array_equal(mechanism(s).inertia, P.TABLE2.inertia)
    problem = PARAMETERS.validate({"mass": [200.0, 1.9, 1.7, 1.7, -8.0]}, s)
    assert problem is not None and problem.startswith("mass: values must be > 0")
    # the gyro axes cross: the rule of d itself (the one MechanismParameters applies)
    problem = PARAMETERS.validate({"d": [6.71, 0.1, 0.0, 0.21, 0.22]}, s)
    assert problem is not None and problem.startswith("d: d_2 and d_3 must be zero"), problem
    with pytest.raises(ValueError, match="d_2 and d_3 must be zero"):
        mechanism(PARAMETERS.replace(s, {"d": [6.71, 0.1, 0.0, 0.21, 0.22]}))
    assert "d_2 = d_3 = 0" in PARAMETERS.by_name["d"].constraints
    # issue 21 item 3: a mechanism the model cannot integrate, refused naming it
    problem = PARAMETERS.validate({"d": [1.0e300, 0.0, 0.0, 0.21, 0.22]}, s)
    assert problem is not None and problem.startswith("d: values must be >= -100"), problem
    # within every bound, but J at the initial state too ill-conditioned to solve
    tiny = {"inertia": [55.0, 55.0, 50.0] + [1e-12] * 12, "mass": [200.0] + [1e-9] * 4}
    problem = PARAMETERS.validate(tiny, s)
    assert problem is not None and "condition number" in problem, problem
    assert PARAMETERS.validate({"integrator": "euler"}, s).startswith("integrator: must be one")
    assert PARAMETERS.validate({"autostart_scenario": "warp"}, s).startswith("autostart")


def test_every_period_a_parameter_makes_is_bounded() -> None:
    """Issue 21 item 1: real_time_factor 1e-17 asked for a 1e24 ns tick period."""
    s = PARAMETERS.settings()
    for name in ("real_time_factor", "marker_rate"):
        assert PARAMETERS.validate({name: 0.0}, s) is None  # as fast as possible / off
        assert PARAMETERS.validate({name: 1.0e-17}, s).startswith(f"{name}: must be 0 (")
        assert PARAMETERS.validate({name: float("nan")}, s) is not None
    assert PARAMETERS.validate({"real_time_factor": 1e-3}, s) is None
    assert PARAMETERS.validate({"marker_rate": 0.01}, s) is None
    # the longest tick timer period the ranges allow: 1000 s (sensor_rate 1 Hz, rtf 1e-3)
    from dock_sim.pacing import timer_period

    assert timer_period(1.0, 1e-3) == 1000.0
