"""optimizer_node with real rclpy and Fast DDS: the node runs as a real process.

What is checked:
- a small request (swarm 6, 3 iterations, 5 s horizon) answers with consistent fields:
  4 SI stiffness values inside the box, F_g equal to eq. (21) of the reported peaks,
  criterion_met equal to F_g < 1, iterations × swarm = simulations, and one progress
  message per iteration;
- bad requests are refused with a message naming the field, and the node keeps serving;
- a second request while one runs is refused at once ("busy"), and
  /optimize_stiffness/cancel stops the running one (success false, "cancelled");
- apply_to_sim sets the optimum on a real sim_node's ``stiffness`` parameter, and says
  so in the message when no sim_node answers;
- SIGINT ends the node with exit code 0.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import pytest
from probe import Probe
from rcl_interfaces.srv import GetParameters
from std_srvs.srv import Trigger

from dock_common import topics
from dock_controller.fitness import DEFAULT_LOWER_BOUND, DEFAULT_UPPER_BOUND, fitness_from_peaks
from dock_controller.optimizer_node import CANCEL_SERVICE
from dock_msgs.msg import OptimizationProgress
from dock_msgs.srv import OptimizeStiffness

SMALL = {"swarm_size": 6, "max_iterations": 3, "horizon": 5.0, "run_all_iterations": True}


class OptimizerProbe:
    """The shared probe plus the optimizer's clients and its progress topic."""

    def __init__(self, probe: Probe) -> None:
        self.probe = probe
        self.progress = probe.listen(OptimizationProgress, topics.OPTIMIZATION_PROGRESS, 50)
        self.optimize = probe.client(OptimizeStiffness, topics.OPTIMIZE_STIFFNESS)
        self.cancel = probe.client(Trigger, CANCEL_SERVICE)

    def __getattr__(self, name: str) -> Any:  # everything else: the shared probe
        return getattr(self.probe, name)

    def wait_for_node(self, proc: Any, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while not self.optimize.wait_for_service(timeout_sec=0.2):
            assert proc.poll() is None, f"optimizer_node exited\n{proc.describe()}"
            assert time.monotonic() < deadline, f"no /optimize_stiffness\n{proc.describe()}"
        assert self.cancel.wait_for_service(timeout_sec=10.0)

    def result(self, future: Any, timeout: float = 60.0) -> Any:
        self.probe.spin_until(future.done, timeout, "a service response")
        return future.result()

    def request(self, timeout: float = 60.0, **fields: Any) -> OptimizeStiffness.Response:
        return self.result(self.optimize.call_async(OptimizeStiffness.Request(**fields)), timeout)


@pytest.fixture
def probe(probe: Probe) -> OptimizerProbe:
    """The shared probe (graph/conftest.py), with the optimizer's clients."""
    return OptimizerProbe(probe)


def _node_cmd(python_exe: str, *params: str) -> list[str]:
    cmd = [python_exe, "-m", "dock_controller.optimizer_node", "--ros-args"]
    for p in params:
        cmd += ["-p", p]
    return cmd


def _check_consistent(resp: OptimizeStiffness.Response, swarm: int, iterations: int) -> None:
    assert resp.success, resp.message
    assert len(resp.stiffness) == 4 and len(resp.peaks) == 4
    k = np.asarray(resp.stiffness)
    assert np.all(DEFAULT_LOWER_BOUND <= k) and np.all(k <= DEFAULT_UPPER_BOUND)
    assert resp.fitness == pytest.approx(float(fitness_from_peaks(resp.peaks)), rel=1e-12)
    assert resp.criterion_met == (resp.fitness < 1.0)
    assert resp.iterations == iterations and resp.simulations == swarm * iterations
    assert 0.0 < resp.wall_time < 60.0
    assert np.all(np.asarray(resp.peaks) > 0)


def test_small_request_bad_requests_and_apply_without_sim(
    spawn: Any, python_exe: str, probe: OptimizerProbe
) -> None:
    proc = spawn(_node_cmd(python_exe, "apply_timeout:=0.5"))
    probe.wait_for_node(proc)
    resp = probe.request(**SMALL)
    _check_consistent(resp, 6, 3)
    probe.spin_until(lambda: len(probe.progress) >= 3, 5.0, "3 progress messages")
    assert [m.iteration for m in probe.progress] == [1, 2, 3]
    last = probe.progress[-1]
    assert last.max_iterations == 3 and last.simulations == 18
    assert last.best_fitness == pytest.approx(resp.fitness)
    np.testing.assert_allclose(last.best_stiffness, resp.stiffness)
    # the same seed gives the same answer
    again = probe.request(**SMALL)
    np.testing.assert_array_equal(again.stiffness, resp.stiffness)

    bad: list[tuple[dict[str, Any], str]] = [
        ({"horizon": math.nan}, "horizon"),
        ({"swarm_size": 100_000}, "swarm_size"),
        ({"lower_bound": [1.0, 1.0, 1.0]}, "lower_bound"),
        ({"lower_bound": [0.0, 3.0, 0.6, 200.0]}, "lower_bound"),
        (
            {"lower_bound": [9.0, 3.0, 0.6, 200.0], "upper_bound": [6.0, 23.0, 11.0, 2000.0]},
            "lower_bound",
        ),
        ({"weights": [0.5, 0.5, 0.5, 0.5]}, "weights"),
        ({"damping": [0.1]}, "damping"),
        ({"inertia_max": 1.5}, "inertia_max"),
        ({"c1": math.inf}, "c1"),
    ]
    for fields, name in bad:
        r = probe.request(**{**SMALL, **fields})
        assert not r.success, fields
        assert name in r.message, (fields, r.message)
    assert probe.request(**SMALL).success  # still serving

    r = probe.request(**SMALL, apply_to_sim=True)
    assert r.success
    assert "apply_to_sim failed" in r.message and "/sim_node/set_parameters" in r.message


def test_second_request_is_refused_and_cancel_stops_the_first(
    spawn: Any, python_exe: str, probe: OptimizerProbe
) -> None:
    proc = spawn(_node_cmd(python_exe))
    probe.wait_for_node(proc)
    r = probe.result(probe.cancel.call_async(Trigger.Request()))
    assert not r.success and "no optimisation" in r.message
    long = probe.optimize.call_async(
        OptimizeStiffness.Request(
            swarm_size=30, max_iterations=200, horizon=10.0, run_all_iterations=True
        )
    )
    probe.spin_until(lambda: len(probe.progress) >= 1, 30.0, "the first progress message")
    second = probe.request(**SMALL, timeout=10.0)
    assert not second.success and second.message.startswith("busy"), second.message
    t0 = time.monotonic()
    r = probe.result(probe.cancel.call_async(Trigger.Request()), timeout=10.0)
    assert r.success, r.message
    assert time.monotonic() - t0 < 3.0  # answered while the swarm runs, not after the run
    first = probe.result(long, timeout=30.0)
    assert not first.success and first.message.startswith("cancelled"), first.message
    assert 1 <= first.iterations < 200 and len(first.stiffness) == 4
    # served normally afterwards
    _check_consistent(probe.request(**SMALL), 6, 3)
    assert proc.stop() == 0


def test_apply_to_sim_sets_the_sim_nodes_stiffness(
    spawn: Any, python_exe: str, probe: OptimizerProbe
) -> None:
    sim = spawn(
        [python_exe, "-m", "dock_sim.sim_node", "--ros-args", "-p", "real_time_factor:=1.0"]
    )
    proc = spawn(_node_cmd(python_exe))
    probe.wait_for_node(proc)
    get = probe.node.create_client(GetParameters, "/sim_node/get_parameters")
    deadline = time.monotonic() + 30.0
    while not get.wait_for_service(timeout_sec=0.2):
        assert sim.poll() is None, sim.describe()
        assert time.monotonic() < deadline, "sim_node did not come up"
    r = probe.request(**SMALL, apply_to_sim=True)
    assert r.success and "applied" in r.message and "failed" not in r.message, r.message
    values = probe.result(get.call_async(GetParameters.Request(names=["stiffness"]))).values
    np.testing.assert_allclose(values[0].double_array_value, r.stiffness)
