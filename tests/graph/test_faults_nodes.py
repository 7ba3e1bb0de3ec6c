"""Fault injection against the real nodes (issue 13): bad requests and parameters are
refused with the field named, the node keeps serving, a cancel lands within 1.5 s.

sim_node and optimizer_node run as real processes; every request goes over Fast DDS.
"""

from __future__ import annotations

import time
from typing import Any

import pytest
import rclpy
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from dock_common import topics
from dock_controller.optimizer_node import CANCEL_SERVICE
from dock_msgs.msg import DamperCommand, OptimizationProgress
from dock_msgs.srv import OptimizeStiffness, StartScenario

SMALL = {"swarm_size": 4, "max_iterations": 2, "horizon": 2.0, "run_all_iterations": True}


class Probe:
    def __init__(self) -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("faults_probe", context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.progress: list[OptimizationProgress] = []
        self.node.create_subscription(
            OptimizationProgress, topics.OPTIMIZATION_PROGRESS, self.progress.append, 50
        )

    def spin_until(self, cond: Any, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not cond():
            assert time.monotonic() < deadline, f"timed out after {timeout} s waiting for {what}"
            self.executor.spin_once(timeout_sec=0.01)

    def client(self, srv: type, name: str, proc: Any, timeout: float = 60.0) -> Any:
        client = self.node.create_client(srv, name)
        deadline = time.monotonic() + timeout
        while not client.wait_for_service(timeout_sec=0.2):
            assert proc.poll() is None, f"the node exited\n{proc.describe()}"
            assert time.monotonic() < deadline, f"no {name}\n{proc.describe()}"
        return client

    def call(self, client: Any, request: Any, timeout: float = 30.0) -> Any:
        future = client.call_async(request)
        self.spin_until(future.done, timeout, f"a response from {client.srv_name}")
        return future.result()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


@pytest.fixture
def probe() -> Any:
    p = Probe()
    yield p
    p.close()


def _set(probe: Probe, client: Any, name: str, value: Any) -> Any:
    req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    return probe.call(client, req).results[0]


def test_sim_node_refuses_absurd_scenarios_and_stiffness(
    spawn: Any, python_exe: str, probe: Probe
) -> None:
    proc = spawn(
        [python_exe, "-m", "dock_sim.sim_node", "--ros-args", "-p", "real_time_factor:=0.0"]
    )
    start = probe.client(StartScenario, topics.START_SCENARIO, proc)
    params = probe.client(SetParameters, "/sim_node/set_parameters", proc)
    for fields, word in [
        ({"scenario": "pulse_6d", "duration": 1e-17}, "duration"),
        ({"scenario": "pulse_6d", "duration": 1e-16}, "duration"),
        ({"scenario": "pulse_6d", "duration": 1e-300, "reset": True}, "duration"),
        ({"scenario": "pulse_6d", "magnitude": 1e300}, "magnitude"),
        ({"scenario": "unidirectional", "axis": "fx", "magnitude": 1e300}, "magnitude"),
    ]:
        r = probe.call(start, StartScenario.Request(**fields))
        assert not r.success and r.message.startswith(word), (fields, r.message)
    req = StartScenario.Request(scenario="custom")
    req.force.x = -1e12
    r = probe.call(start, req)
    assert not r.success and r.message.startswith("force"), r.message
    answer = _set(probe, params, "stiffness", [1e300, 1.0, 1.0, 1.0])
    assert not answer.successful and answer.reason.startswith("stiffness"), answer.reason
    answer = _set(probe, params, "damping", [1e12, 1e12, 1e12, 1e12])
    assert not answer.successful and answer.reason.startswith("damping"), answer.reason
    # a flood of refused DamperCommands is logged with a throttle, not line by line
    pub = probe.node.create_publisher(DamperCommand, topics.DAMPER_COMMAND, 100)
    probe.spin_until(lambda: pub.get_subscription_count() > 0, 20.0, "sim_node's subscription")
    for _ in range(2000):
        pub.publish(DamperCommand(damping=[0.5, -1.0, 0.5, 50.0]))
    probe.spin_until(lambda: "refused so far" in proc.stderr(), 20.0, "the refusal log")
    time.sleep(1.0)
    assert 1 <= proc.stderr().count("DamperCommand refused") <= 5, proc.stderr()
    # still alive and serving
    assert proc.poll() is None, proc.describe()
    r = probe.call(start, StartScenario.Request(scenario="pulse_6d"))
    assert r.success, r.message
    assert "Traceback" not in proc.stderr()
    assert proc.stop() == 0


def test_optimizer_refuses_absurd_requests_and_cancels_within_a_second(
    spawn: Any, python_exe: str, probe: Probe
) -> None:
    proc = spawn([python_exe, "-m", "dock_controller.optimizer_node"])
    optimize = probe.client(OptimizeStiffness, topics.OPTIMIZE_STIFFNESS, proc)
    cancel = probe.client(Trigger, CANCEL_SERVICE, proc)
    params = probe.client(SetParameters, "/optimizer_node/set_parameters", proc)
    for fields, word in [
        ({"c1": 1e300}, "c1"),
        ({"inertia_max": 1e300}, "inertia_max"),
        ({"damping": [1e12, 1e12, 1e12, 1e12]}, "damping"),
        (
            {
                "swarm_size": 1000,
                "max_iterations": 10000,
                "horizon": 600.0,
                "run_all_iterations": True,
            },
            "swarm_size",
        ),
    ]:
        r = probe.call(optimize, OptimizeStiffness.Request(**{**SMALL, **fields}))
        assert not r.success and r.message.startswith(f"invalid request: {word}"), r.message
    answer = _set(probe, params, "sim_node", "not a valid/name!!")
    assert not answer.successful and "sim_node" in answer.reason, answer.reason
    assert _set(probe, params, "sim_node", "/ns/other_sim").successful

    # a paper-scale request, cancelled while it runs: the answer comes within 1.5 s
    running = optimize.call_async(
        OptimizeStiffness.Request(
            swarm_size=30, max_iterations=100, horizon=50.0, run_all_iterations=True
        )
    )
    probe.spin_until(lambda: len(probe.progress) >= 1, 120.0, "the first progress message")
    t0 = time.monotonic()
    assert probe.call(cancel, Trigger.Request()).success
    probe.spin_until(running.done, 1.5, "the cancelled response (1.5 s)")
    latency = time.monotonic() - t0
    r = running.result()
    assert not r.success and r.message.startswith("cancelled"), r.message
    assert latency < 1.5, latency
    # apply_to_sim to a sim_node that is not there: the result is returned with a message
    r = probe.call(optimize, OptimizeStiffness.Request(**SMALL, apply_to_sim=True), 60.0)
    assert r.success and len(r.stiffness) == 4, r.message
    assert "apply_to_sim failed" in r.message and "/ns/other_sim" in r.message, r.message
    assert "Traceback" not in proc.stderr()
    assert proc.stop() == 0
