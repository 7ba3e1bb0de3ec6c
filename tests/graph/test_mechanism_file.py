"""One mechanism file through the commands and nodes (docs/mechanism.md).

A 500 kg chaser base (with the inertia of the same box at that mass) written as a robot
description runs through ``dock simulate --mechanism``, ``ros2 run dock_sim sim_node
--ros-args -p mechanism_file:=...`` (its /robot_description is the file and its motion
the offline model of that mechanism) and ``/optimize_stiffness`` with ``mechanism_file``
(``dock optimize --mechanism`` sends the same field); bad files get one line.
"""

from __future__ import annotations

import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from probe import Probe
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from dock_common import paper_tables as P
from dock_common import topics
from dock_common.stamps import seconds
from dock_msgs.msg import DamperCommand, DamperState
from dock_msgs.srv import OptimizeStiffness
from dock_sim.description import PAPER, Mechanism, read_mechanism
from dock_sim.loads import LoadSchedule
from dock_sim.simulation import IntegratorOptions, simulate
from dock_sim.urdf import robot_description

LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
RATE = 100.0
HORIZON = 1.0  # s of motion compared after the pulse


def _chaser(tmp_path: Path) -> Path:
    inertia = P.TABLE2.inertia.copy()
    inertia[0] = [137.5, 137.5, 125.0]  # the same box at 500 kg
    body = P.MechanismParameters(P.TABLE2.mass * [2.5, 1, 1, 1, 1], inertia, P.TABLE2.d, P.TABLE2.r)
    path = tmp_path / "chaser_500kg.urdf"
    # and its own MR dampers: saturated at 2 N*m*s/rad and 50 N*s/m
    devices = {"damping_max": np.array([2.0, 2.0, 2.0, 50.0])}
    path.write_text(robot_description(Mechanism(body=body, stiffness=PAPER.stiffness, **devices)))
    return path


def _bad(tmp_path: Path) -> Path:
    path = tmp_path / "tilted.urdf"
    text = robot_description(PAPER).replace('<axis xyz="0 1 0"/>', '<axis xyz="1 0 0"/>', 1)
    path.write_text(text)
    return path


def _dock(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "dock_tools.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_dock_simulate_runs_the_file_and_refuses_a_bad_one(tmp_path: Path) -> None:
    path = _chaser(tmp_path)
    r = _dock("simulate", "--mechanism", str(path), "--duration", "5")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    cli_options = IntegratorOptions(method="dopri5", rtol=1e-8, atol=1e-10)  # its defaults
    ours = simulate(
        P.STIFFNESS_TABLE6,
        P.DAMPING_TABLE3,
        None,
        5.0,
        mechanism=read_mechanism(path).body,
        options=cli_options,
    )
    peaks = [summary[f"peak_{n}"] for n in ("x4", "x5", "x6", "x10")]
    np.testing.assert_allclose(peaks, ours.peaks, rtol=1e-9)
    paper = simulate(P.STIFFNESS_TABLE6, P.DAMPING_TABLE3, None, 5.0)
    assert not np.allclose(ours.peaks, paper.peaks, rtol=1e-3)  # the base mass matters
    assert summary["mechanism"] == str(path)

    for bad, names in (
        (_bad(tmp_path), '<joint name="gyro_y"> <axis> xyz'),
        (tmp_path / "no.urdf", "no such file"),
    ):
        r = _dock("simulate", "--mechanism", str(bad))
        assert r.returncode == 2, (r.returncode, r.stderr)
        assert "Traceback" not in r.stderr + r.stdout
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("dock simulate: error: --mechanism:"), lines
        assert names in lines[0]


def _joint_positions(msgs: list[Any], t0: float, t1: float) -> dict[int, np.ndarray]:
    return {
        round(seconds(m) * RATE): np.array(m.position) for m in msgs if t0 < seconds(m) <= t1 + 1e-9
    }


def test_sim_node_with_mechanism_file(
    spawn: Any, python_exe: str, probe: Probe, tmp_path: Path
) -> None:
    path = _chaser(tmp_path)
    node = spawn(
        [
            python_exe,
            "-m",
            "dock_sim.sim_node",
            "--ros-args",
            "-p",
            f"mechanism_file:={path}",
            "-p",
            "real_time_factor:=0.0",
        ]
    )
    description = probe.listen(String, topics.ROBOT_DESCRIPTION, LATCHED)
    joints = probe.listen(JointState, topics.JOINT_STATES)
    clock = probe.listen(Clock, topics.CLOCK)
    probe.spin_until(
        lambda: bool(description) and bool(clock), 60.0, "sim_node's /robot_description"
    )
    # /robot_description is the file itself, with its masses
    assert description[-1].data == path.read_text()
    masses = [float(m.get("value")) for m in ET.fromstring(description[-1].data).iter("mass")]
    assert masses == [500.0, 1.9, 1.7, 1.7, 8.0]

    # the motion is the offline model of that mechanism
    resp = probe.scenario(scenario="pulse_6d", reset=True)
    assert resp.success, resp.message
    start = resp.start_time
    probe.wait_sim_time(clock, start + HORIZON, timeout=120.0)
    for _ in range(50):
        probe.executor.spin_once(timeout_sec=0.005)
    mech = read_mechanism(path)
    traj = simulate(
        mech.stiffness,
        P.DAMPING_TABLE3,
        LoadSchedule.pulse().shifted(start),
        duration=start + HORIZON + 0.05,
        sample=1.0 / RATE,
        mechanism=mech.body,
    )
    got = _joint_positions(joints, start, start + HORIZON)
    assert len(got) > 0.9 * HORIZON * RATE
    for k, q in got.items():
        np.testing.assert_allclose(q, traj.state[k][[4, 5, 6, 10]], atol=1e-6)
    assert max(abs(q[1]) for q in got.values()) > 0.01  # it moved

    # the file's MR dampers: a command far above their range saturates at damping_max
    command = probe.node.create_publisher(DamperCommand, topics.DAMPER_COMMAND, 10)
    states = probe.listen(DamperState, topics.DAMPER_STATE)
    probe.spin_until(lambda: command.get_subscription_count() > 0, 10.0, "sim_node's commands")
    wanted = DamperCommand(damping=[1e3, 1e3, 1e3, 1e4])

    def arrived() -> bool:  # re-sent until sim_node's end of the connection is up too
        command.publish(wanted)
        return bool(states) and states[-1].commanded_damping[0] > 1.0

    probe.spin_until(arrived, 30.0, "the DamperCommand in DamperState")
    t_cmd = seconds(states[-1])
    probe.spin_until(
        lambda: seconds(states[-1]) > t_cmd + 0.3, 60.0, "DamperState 0.3 s after the command"
    )
    np.testing.assert_allclose(states[-1].damping, mech.damping_max, rtol=1e-6)
    np.testing.assert_allclose(states[-1].damping, mech.damping_max, rtol=1e-6)
    np.testing.assert_array_equal(mech.damping_max, [2.0, 2.0, 2.0, 50.0])

    # a bad file is refused with the element named; the node keeps running
    result = probe.set_parameter("mechanism_file", str(_bad(tmp_path)))
    assert not result.successful
    assert '<joint name="gyro_y"> <axis> xyz' in result.reason, result.reason
    n = len(clock)
    probe.spin_until(lambda: len(clock) > n + 10, 30.0, "sim_node still ticking")
    assert node.poll() is None
    values = probe.get_parameters(["mechanism_file"])
    assert values == {"mechanism_file": str(path)}, values


@pytest.mark.timeout(600)
def test_optimize_stiffness_with_mechanism_file(
    spawn: Any, python_exe: str, probe: Probe, tmp_path: Path
) -> None:
    spawn([python_exe, "-m", "dock_controller.optimizer_node"])
    small = dict(swarm_size=4, max_iterations=2, horizon=2.0, run_all_iterations=True, seed=3)

    def request(**more: Any) -> OptimizeStiffness.Response:
        req = OptimizeStiffness.Request(**small, **more)
        return probe.call(OptimizeStiffness, topics.OPTIMIZE_STIFFNESS, req, timeout=300.0)

    paper = request()
    chaser_file = str(_chaser(tmp_path))
    chaser = request(mechanism_file=chaser_file)
    assert paper.success and chaser.success, (paper.message, chaser.message)
    # same swarm (seed), other mechanism: other peaks, other fitness
    assert chaser.fitness != paper.fitness
    bad = request(mechanism_file=str(_bad(tmp_path)))
    assert not bad.success
    assert bad.message.startswith("invalid request: mechanism_file:"), bad.message
    assert '<joint name="gyro_y"> <axis> xyz' in bad.message

    # dock optimize --mechanism sends the same request (same seed: the same answer)
    small_cli = ["--swarm-size", "4", "--iterations", "2", "--horizon", "2", "--run-all"]
    r = _dock(
        "optimize", "--mechanism", chaser_file, *small_cli, "--seed", "3", "--json", "--no-start"
    )
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["fitness"] == chaser.fitness

    # dock optimize --mechanism: refused locally with one line, exit 2
    r = _dock("optimize", "--mechanism", str(tmp_path / "missing.urdf"), "--no-start")
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.strip().startswith("dock optimize: error: --mechanism:")


def test_dock_simulate_docking_with_a_target_file(tmp_path: Path) -> None:
    from dock_sim.target_description import default_target_file

    heavy = tmp_path / "target_20kg.urdf"
    heavy.write_text(
        default_target_file().read_text().replace('<mass value="2.0"/>', '<mass value="20.0"/>')
    )
    runs = {}
    for name, extra in (("table7", []), ("heavy", ["--target", str(heavy)])):
        r = _dock("simulate", "--scenario", "docking", "--duration", "1", *extra)
        assert r.returncode == 0, r.stderr
        runs[name] = json.loads(r.stdout)
    # ten times the target's mass: a harder impact on the plate
    assert runs["heavy"]["peak_contact_force_n"] > 1.2 * runs["table7"]["peak_contact_force_n"]
    r = _dock("simulate", "--target", str(heavy))
    assert r.returncode == 2
    assert r.stderr.strip() == (
        "dock simulate: error: --target: only used by --scenario docking (without --controller)"
    )
