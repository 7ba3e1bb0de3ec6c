"""Lock-step co-simulation through the real nodes (real rclpy, Fast DDS, processes).

- ``dock evaluate`` twice (sim_node and controller_node in step_mode lockstep, sensor
  noise and quantisation on, seeded): the two bags, read with the independent ``mcap``
  reader, hold the same messages (serialised data, stamps included) on every topic
  the closed loop drives, and the two printed tables are identical;
- the offline loop (dock_controller.closed_loop) with the same settings gives the same
  command sequence as the node run (from its bag) and the same capture time;
- a controller that falls silent: sim_node goes on after lockstep_timeout (changed at
  run time) with the last command held and says so with a WARN on /diagnostics.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from mcap.reader import make_reader
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock

from dock_controller import closed_loop
from dock_controller.controller_settings import PARAMETERS
from dock_msgs.msg import DamperCommand, DamperState
from dock_msgs.srv import StartScenario
from dock_common import topics

DURATION = 2.5
CONTROLLER = ["collision_rate_threshold=[0.5,0.5,0.5,0.1]", "hold_time=0.05",
              "lock_rate_threshold=[0.05,0.05,0.05,0.01]"]
NOISE = {"encoder_noise_std": 2e-5, "displacement_noise_std": 2e-6, "noise_seed": 11}
#: Topics the closed loop determines (wall-clock-paced ones, /diagnostics, /rosout,
#: parameter events and service introspection, are not part of the comparison).
LOOP_TOPICS = (topics.CLOCK, *topics.ENCODERS, topics.SLIDE_DISPLACEMENT, topics.JOINT_STATES,
               topics.BASE_ODOM, topics.LOAD, topics.DAMPER_STATE, topics.DAMPER_COMMAND,
               topics.SCENARIO_EVENT)
TICKS = int(round(DURATION * 100))


def _evaluate(out: Path) -> subprocess.CompletedProcess[str]:
    args = [sys.executable, "-m", "dock_tools.cli", "evaluate", "--modes", "lyapunov",
            "--duration", str(DURATION), "--output", str(out)]
    for item in CONTROLLER:
        args += ["--set", item]
    for name, value in NOISE.items():
        args += ["--sim-set", f"{name}={value}"]
    return subprocess.run(args, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    outs = []
    for name in ("a", "b"):
        out = tmp_path_factory.mktemp(f"evaluate_{name}")
        done = _evaluate(out)
        assert done.returncode == 0, done.stdout + done.stderr
        outs.append(out)
    return outs


def _bag_messages(out: Path) -> dict[str, list[bytes]]:
    bag = out / "bags" / "lyapunov"
    msgs: dict[str, list[bytes]] = {t: [] for t in LOOP_TOPICS}
    for path in sorted(bag.glob("*.mcap")):
        with open(path, "rb") as f:
            for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
                if channel.topic in msgs:
                    msgs[channel.topic].append(message.data)
    return msgs


def test_two_lockstep_runs_give_the_same_bag_and_table(two_runs: list[Path]) -> None:
    a, b = (_bag_messages(out) for out in two_runs)
    for topic in LOOP_TOPICS:
        n = min(len(a[topic]), len(b[topic]))
        # the runs end when the evaluator sees the duration on /clock: compare the
        # common length, which covers the whole evaluated window
        expected = 1 if topic == topics.SCENARIO_EVENT else TICKS
        assert n >= expected, (topic, len(a[topic]), len(b[topic]))
        assert a[topic][:n] == b[topic][:n], topic
    tables = [(out / "evaluation.md").read_text() for out in two_runs]
    assert tables[0] == tables[1]
    assert "lock-step" in tables[0]


def test_offline_loop_gives_the_node_run_commands_and_capture(two_runs: list[Path]) -> None:
    node_cmds = [deserialize_message(data, DamperCommand)
                 for data in _bag_messages(two_runs[0])[topics.DAMPER_COMMAND]]
    node_cmds = [m for m in node_cmds
                 if m.sensor_stamp.sec + 1e-9 * m.sensor_stamp.nanosec <= DURATION + 1e-9]
    values = {p.name: p.default for p in PARAMETERS}
    for item in CONTROLLER:
        name, text = item.split("=")
        values[name] = [float(v) for v in text.strip("[]").split(",")] if "[" in text \
            else float(text)
    plant = closed_loop.PlantSettings(**NOISE)
    offline = closed_loop.run("lyapunov", values, DURATION, plant)
    assert len(node_cmds) == offline.t.size == TICKS
    stamps = np.array([m.sensor_stamp.sec + 1e-9 * m.sensor_stamp.nanosec for m in node_cmds])
    np.testing.assert_allclose(stamps, offline.t, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(np.array([list(m.lock) for m in node_cmds]), offline.lock)
    np.testing.assert_allclose(np.array([list(m.damping) for m in node_cmds]), offline.damping,
                               rtol=1e-9, atol=1e-12)
    node = json.loads((two_runs[0] / "evaluation.json").read_text())["runs"]["lyapunov"]
    off = closed_loop.evaluate(offline, DURATION)
    assert node["capture_s"] is not None and off["capture_s"] is not None
    assert abs(node["capture_s"] - off["capture_s"]) < 1e-6
    np.testing.assert_allclose(node["peaks"], off["peaks"], rtol=1e-7)


QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


class Probe:
    def __init__(self) -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("lockstep_test_probe", context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.clock = 0.0
        self.commands: list[DamperCommand] = []
        self.states: list[DamperState] = []
        self.warnings: list[str] = []
        self.node.create_subscription(Clock, topics.CLOCK, self._on_clock, QOS)
        self.node.create_subscription(DamperCommand, topics.DAMPER_COMMAND,
                                      self.commands.append, QOS)
        self.node.create_subscription(DamperState, topics.DAMPER_STATE, self.states.append, QOS)
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag, QOS)

    def _on_clock(self, msg: Clock) -> None:
        self.clock = msg.clock.sec + 1e-9 * msg.clock.nanosec

    def _on_diag(self, msg: DiagnosticArray) -> None:
        self.warnings += [s.message for s in msg.status
                          if s.name.startswith("sim_node") and s.level == DiagnosticStatus.WARN]

    def spin_until(self, cond: Callable[[], bool], timeout: float, what: str) -> None:
        end = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > end:
                raise AssertionError(f"timed out waiting for {what}")
            self.executor.spin_once(timeout_sec=0.05)

    def start(self) -> Any:
        client = self.node.create_client(StartScenario, topics.START_SCENARIO)
        assert client.wait_for_service(timeout_sec=30.0)
        future = client.call_async(StartScenario.Request(scenario="pulse_6d", reset=True))
        self.spin_until(future.done, 30.0, "StartScenario")
        return future.result()

    def set_sim_parameter(self, name: str, value: float) -> bool:
        client = self.node.create_client(SetParameters, "/sim_node/set_parameters")
        assert client.wait_for_service(timeout_sec=30.0)
        future = client.call_async(SetParameters.Request(
            parameters=[Parameter(name, value=value).to_parameter_msg()]))
        self.spin_until(future.done, 30.0, f"setting {name}")
        return bool(future.result().results[0].successful)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def test_silent_controller_times_out_holds_the_last_command_and_warns(
        spawn: Callable[..., Any]) -> None:
    py = sys.executable
    sim = spawn([py, "-m", "dock_sim.sim_node", "--ros-args", "-p", "step_mode:=lockstep",
                 "-p", "lockstep_timeout:=10.0", "-p", "real_time_factor:=0.0"])
    ctl = spawn([py, "-m", "dock_controller.controller_node", "--ros-args", "-p",
                 "use_sim_time:=true", "-p", "step_mode:=lockstep", "-p",
                 "mode:=skyhook_on_off"])
    probe = Probe()
    try:
        sim.wait_for_output("sim_node ready", 60.0, stream="stderr")
        ctl.wait_for_output("controller_node ready", 60.0, stream="stderr")
        probe.spin_until(lambda: probe.node.count_subscribers(topics.DAMPER_STATE) >= 2
                         and probe.node.count_publishers(topics.DAMPER_COMMAND) >= 1,
                         30.0, "the controller's subscriptions")
        time.sleep(0.5)
        assert probe.clock == 0.0  # lock-step holds until the scenario starts
        assert probe.start().success
        probe.spin_until(lambda: probe.clock >= 0.5, 60.0, "0.5 s of simulated time")
        assert not probe.warnings
        # a live controller on a loaded machine was never skipped (10 s); now a short
        # timeout (set at run time), and the controller falls silent
        assert probe.set_sim_parameter("lockstep_timeout", 0.5)
        ctl.popen.send_signal(signal.SIGKILL)
        ctl.popen.wait(timeout=10)
        time.sleep(0.2)
        probe.executor.spin_once(timeout_sec=0.05)
        last = probe.commands[-1]
        t_silent = probe.clock
        probe.spin_until(lambda: probe.clock >= t_silent + 0.03, 20.0,
                         "ticks after the controller fell silent")
        probe.spin_until(lambda: any("lockstep" in w for w in probe.warnings), 5.0,
                         "the WARN on /diagnostics")
        held = [s for s in probe.states
                if s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec > t_silent + 0.015]
        assert held
        for s in held:
            np.testing.assert_array_equal(s.commanded_damping, last.damping)
        assert "last command held" in next(w for w in probe.warnings if "lockstep" in w)
        assert "lockstep: no DamperCommand" in sim.stderr()
    finally:
        probe.close()
