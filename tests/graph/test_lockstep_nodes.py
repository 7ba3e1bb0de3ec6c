"""Lock-step co-simulation through the real nodes (real rclpy, Fast DDS, processes).

- ``dock evaluate`` twice (sim_node and controller_node in step_mode lockstep, sensor
  noise and quantisation on, seeded): the two bags, read with the independent ``mcap``
  reader, hold the same messages (serialised data, stamps included) on every topic
  the closed loop drives, and the two printed tables are identical;
- neither run had a lock-step timeout (sim_node's own count on /diagnostics, in the
  bag, and sim_node's log as dock evaluate reports it): a timeout means the sim went
  on with a held command, and the run is no longer the deterministic one;
- each bag holds every tick: /clock without a gap from the first tick to past the
  evaluated window, every sensor topic once per tick, a command for every tick;
- the offline loop (dock_controller.closed_loop) with the same settings gives the same
  command sequence as the node run (from its bag) and the same capture time; also for
  skyhook_on_off with swing capture, whose ticks also wait for the base odometry and,
  in the swing's phases, the damper state;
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
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock

from dock_common import topics
from dock_common.stamps import seconds
from dock_controller import closed_loop
from dock_controller.controller_settings import PARAMETERS
from dock_msgs.msg import DamperCommand, DamperState
from dock_tools.commands.evaluate import split_item

DURATION = 2.5
CONTROLLER = [
    "collision_rate_threshold=[0.5,0.5,0.5,0.1]",
    "hold_time:=0.05",  # ROS syntax, accepted as well as NAME=VALUE
    "lock_rate_threshold=[0.05,0.05,0.05,0.01]",
]
NOISE = {"encoder_noise_std": 2e-5, "displacement_noise_std": 2e-6, "noise_seed": 11}
#: Topics the closed loop determines (wall-clock-paced ones, /diagnostics, /rosout,
#: parameter events and service introspection, are not part of the comparison).
LOOP_TOPICS = (
    topics.CLOCK,
    *topics.ENCODERS,
    topics.SLIDE_DISPLACEMENT,
    topics.JOINT_STATES,
    topics.BASE_ODOM,
    topics.LOAD,
    topics.DAMPER_STATE,
    topics.DAMPER_COMMAND,
    topics.SCENARIO_EVENT,
)
TICKS = int(round(DURATION * 100))
TICK_NS = 10_000_000  # sim_node's default sensor_rate, 100 Hz


def _evaluate(
    out: Path, mode: str = "lyapunov", controller: list[str] = CONTROLLER
) -> subprocess.CompletedProcess[str]:
    args = [
        sys.executable,
        "-m",
        "dock_tools.cli",
        "evaluate",
        "--modes",
        mode,
        "--duration",
        str(DURATION),
        "--output",
        str(out),
    ]
    for item in controller:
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


def _bag_messages(
    out: Path, names: tuple[str, ...] = LOOP_TOPICS, mode: str = "lyapunov"
) -> dict[str, list[bytes]]:
    bag = out / "bags" / mode
    msgs: dict[str, list[bytes]] = {t: [] for t in names}
    for path in sorted(bag.glob("*.mcap")):
        with open(path, "rb") as f:
            for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
                name = next(
                    (t for t in msgs if t.lstrip("/") == channel.topic.lstrip("/")), None
                )  # topic names may be relative (resolved to /name)
                if name is not None:
                    msgs[name].append(message.data)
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


def _stamp_ns(stamp: Any) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_lockstep_runs_had_no_timeout_and_their_bags_hold_every_tick(
    two_runs: list[Path],
) -> None:
    for out in two_runs:
        run = json.loads((out / "evaluation.json").read_text())["runs"]["lyapunov"]
        assert run["lockstep_timeouts"] == 0, out  # counted in sim_node's log
        msgs = _bag_messages(out, (*LOOP_TOPICS, topics.DIAGNOSTICS))
        sim = [
            st
            for data in msgs[topics.DIAGNOSTICS]
            for st in deserialize_message(data, DiagnosticArray).status
            if st.name.startswith("sim_node")
        ]
        assert sim, "no sim_node diagnostics in the bag"
        for st in sim:  # the count is since the node started; the last one is after the run
            values = {kv.key: kv.value for kv in st.values}
            assert values["lockstep_timeouts"] == "0", (out, st.message)
            assert st.level == DiagnosticStatus.OK or "lockstep" not in st.message, st.message
        ticks = np.array(
            [_stamp_ns(deserialize_message(d, Clock).clock) for d in msgs[topics.CLOCK]]
        )
        assert ticks[0] == TICK_NS and ticks[-1] >= TICKS * TICK_NS, ticks[[0, -1]]
        np.testing.assert_array_equal(np.diff(ticks), TICK_NS)  # no tick missing or twice
        for topic in LOOP_TOPICS:
            if topic not in (topics.CLOCK, topics.DAMPER_COMMAND, topics.SCENARIO_EVENT):
                assert len(msgs[topic]) == ticks.size, (topic, len(msgs[topic]), ticks.size)
        commands = np.array(
            [
                _stamp_ns(deserialize_message(d, DamperCommand).sensor_stamp)
                for d in msgs[topics.DAMPER_COMMAND]
            ]
        )
        # the evaluator stops the controller once /clock passed the window, so the
        # answers to the last ticks may be lost with it; the window's are all there
        assert commands.size >= TICKS, commands.size
        np.testing.assert_array_equal(commands, ticks[: commands.size])


def _node_commands_and_offline(
    out: Path, mode: str = "lyapunov", controller: list[str] = CONTROLLER
) -> tuple[list[DamperCommand], Any]:
    """The node run's commands of the window (from its bag) and the offline loop's run
    with the same settings."""
    node_cmds = [
        deserialize_message(data, DamperCommand)
        for data in _bag_messages(out, mode=mode)[topics.DAMPER_COMMAND]
    ]
    node_cmds = [
        m
        for m in node_cmds
        if m.sensor_stamp.sec + 1e-9 * m.sensor_stamp.nanosec <= DURATION + 1e-9
    ]
    values = {p.name: p.default for p in PARAMETERS}
    for item in controller:
        name, text = split_item(item)
        values[name] = (
            [float(v) for v in text.strip("[]").split(",")]
            if "[" in text
            else text
            if isinstance(values[name], str)
            else float(text)
        )
    plant = closed_loop.PlantSettings(**NOISE)
    return node_cmds, closed_loop.run(mode, values, DURATION, plant)


def test_offline_loop_gives_the_node_run_commands_and_capture(two_runs: list[Path]) -> None:
    node_cmds, offline = _node_commands_and_offline(two_runs[0])
    assert len(node_cmds) == offline.t.size == TICKS
    stamps = np.array([m.sensor_stamp.sec + 1e-9 * m.sensor_stamp.nanosec for m in node_cmds])
    np.testing.assert_allclose(stamps, offline.t, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(np.array([list(m.lock) for m in node_cmds]), offline.lock)
    np.testing.assert_allclose(
        np.array([list(m.damping) for m in node_cmds]), offline.damping, rtol=1e-9, atol=1e-12
    )
    node = json.loads((two_runs[0] / "evaluation.json").read_text())["runs"]["lyapunov"]
    off = closed_loop.evaluate(offline, DURATION)
    assert node["capture_s"] is not None and off["capture_s"] is not None
    assert abs(node["capture_s"] - off["capture_s"]) < 1e-6
    np.testing.assert_allclose(node["peaks"], off["peaks"], rtol=1e-7)


def test_base_rate_law_with_swing_capture_gives_the_offline_commands(
    tmp_path: Path,
) -> None:
    """skyhook_on_off (reads the base rate) with swing capture (reads the lock feedback
    in BUFFERING and STABILISING as well): the controller awaits the odometry and, in
    those phases, the damper state of every tick (controller_node._awaited), so the
    node run's commands are the offline loop's, command for command."""
    mode, controller = "skyhook_on_off", [*CONTROLLER, "lock_strategy=swing"]
    done = _evaluate(tmp_path, mode, controller)
    assert done.returncode == 0, done.stdout + done.stderr
    node_cmds, offline = _node_commands_and_offline(tmp_path, mode, controller)
    assert len(node_cmds) == offline.t.size == TICKS
    np.testing.assert_array_equal(np.array([list(m.lock) for m in node_cmds]), offline.lock)
    np.testing.assert_allclose(
        np.array([list(m.damping) for m in node_cmds]), offline.damping, rtol=1e-9, atol=1e-12
    )
    assert offline.lock.any(), "the swing engaged no lock in the window: nothing was tested"


def test_silent_controller_times_out_holds_the_last_command_and_warns(
    spawn: Callable[..., Any], probe: Any
) -> None:
    py = sys.executable
    sim = spawn(
        [
            py,
            "-m",
            "dock_sim.sim_node",
            "--ros-args",
            "-p",
            "step_mode:=lockstep",
            "-p",
            "lockstep_timeout:=10.0",
            "-p",
            "real_time_factor:=0.0",
        ]
    )
    ctl = spawn(
        [
            py,
            "-m",
            "dock_controller.controller_node",
            "--ros-args",
            "-p",
            "use_sim_time:=true",
            "-p",
            "step_mode:=lockstep",
            "-p",
            "mode:=skyhook_on_off",
        ]
    )
    clock = probe.listen(Clock, topics.CLOCK)
    commands = probe.listen(DamperCommand, topics.DAMPER_COMMAND)
    states = probe.listen(DamperState, topics.DAMPER_STATE)
    diags = probe.listen(DiagnosticArray, topics.DIAGNOSTICS)

    def warnings() -> list[str]:
        return [
            st.message
            for d in diags
            for st in d.status
            if st.name.startswith("sim_node") and st.level == DiagnosticStatus.WARN
        ]

    def now() -> float:
        return seconds(clock[-1].clock) if clock else 0.0

    sim.wait_for_output("sim_node ready", 60.0, stream="stderr")
    ctl.wait_for_output("controller_node ready", 60.0, stream="stderr")
    probe.spin_until(
        lambda: (
            probe.node.count_subscribers(topics.DAMPER_STATE) >= 2
            and probe.node.count_publishers(topics.DAMPER_COMMAND) >= 1
        ),
        30.0,
        "the controller's subscriptions",
    )
    time.sleep(0.5)
    probe.executor.spin_once(timeout_sec=0.05)
    assert not clock  # lock-step holds until the scenario starts
    assert probe.scenario(scenario="pulse_6d", reset=True).success
    probe.wait_sim_time(clock, 0.5, 60.0)
    assert not warnings()
    # a live controller on a loaded machine was never skipped (10 s); now a short
    # timeout (set at run time), and the controller falls silent
    assert probe.set_parameter("lockstep_timeout", 0.5).successful
    ctl.popen.send_signal(signal.SIGKILL)
    ctl.popen.wait(timeout=10)
    time.sleep(0.2)
    probe.executor.spin_once(timeout_sec=0.05)
    last = commands[-1]
    t_silent = now()
    probe.wait_sim_time(clock, t_silent + 0.03, 20.0)
    probe.spin_until(
        lambda: any("lockstep" in w for w in warnings()), 5.0, "the WARN on /diagnostics"
    )
    held = [st for st in states if seconds(st) > t_silent + 0.015]
    assert held
    for st in held:
        np.testing.assert_array_equal(st.commanded_damping, last.damping)
    assert "last command held" in next(w for w in warnings() if "lockstep" in w)
    assert "lockstep: no DamperCommand" in sim.stderr()
