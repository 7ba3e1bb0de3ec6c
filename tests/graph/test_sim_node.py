"""sim_node with real rclpy and Fast DDS: the node runs as a real process.

What is checked, against independent expectations (the parameter file, scenario
parsing and load averaging are checked without rclpy in tests/unit):
- the Section 5.1 collision, started through the StartScenario service, produces
  encoder and Slide-Z readings equal to the offline model (``simulate``, same
  stiffness and damping, load shifted to the reported start time), quantised with
  an independently computed resolution, over 5 s of simulated time;
- /joint_states, odometry, /dock/load, /dock/damper_state and the ScenarioEvent
  carry the right names, frames and values;
- invalid parameters, scenario requests and damper commands are refused with a
  reason and the node keeps publishing; a valid damper command changes the
  physics; an integrator failure is reported as ERROR and a reset recovers;
- SIGINT ends the node with exit code 0 and no traceback.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3, WrenchStamped
from nav_msgs.msg import Odometry
from probe import Probe, wrench_values
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from dock_common import paper_tables as P
from dock_common import topics
from dock_common.stamps import seconds
from dock_msgs.msg import (
    DamperCommand,
    DamperState,
    EncoderReading,
    LinearDisplacement,
    ScenarioEvent,
)
from dock_sim.attitude import quat_to_matrix
from dock_sim.loads import LoadSchedule
from dock_sim.simulation import simulate

ROOT = Path(__file__).resolve().parents[2]
PARAMS_FILE = ROOT / "ros2_ws/src/dock_sim/config/sim_node.yaml"
INSTALLED_EXE = ROOT / "ros2_ws/install/dock_sim/lib/dock_sim/sim_node"
RATE = 100.0  # default sensor_rate [Hz]
HORIZON = 5.0  # simulated seconds compared after the collision
RTF = 5.0  # real_time_factor of the node under test

QOS = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


# ------------------------------------------------------------------ helpers
def _t(msg: Any) -> float:
    return seconds(msg)


def _sim_node_cmd(python_exe: str, *params: str, installed: bool = False) -> list[str]:
    exe = [str(INSTALLED_EXE)] if installed else [python_exe, "-m", "dock_sim.sim_node"]
    args = ["--ros-args", "--params-file", str(PARAMS_FILE), "-p", f"real_time_factor:={RTF}"]
    for p in params:
        args += ["-p", p]
    return exe + args


def _by_tick(msgs: list[Any], t0: float, t1: float) -> dict[int, Any]:
    """Messages with t0 < stamp <= t1, keyed by tick index round(stamp·rate)."""
    return {round(_t(m) * RATE): m for m in msgs if t0 < _t(m) <= t1 + 1e-9}


def _offline(start: float, horizon: float, damping: Any = P.DAMPING_TABLE3) -> Any:
    """The offline model: the Section 5.1 pulse at ``start``, zero state before it."""
    return simulate(
        P.STIFFNESS_TABLE6,
        damping,
        LoadSchedule.pulse().shifted(start),
        duration=start + horizon + 0.05,
        sample=1.0 / RATE,
    )


# ------------------------------------------------------------------ ROS tests
def test_collision_matches_offline_model(spawn: Any, python_exe: str, probe: Probe) -> None:
    assert INSTALLED_EXE.exists(), "run scripts/setup.sh first"
    node = spawn(_sim_node_cmd(python_exe, installed=True))
    enc = {topic: probe.listen(EncoderReading, topic) for topic in topics.ENCODERS}
    disp = probe.listen(LinearDisplacement, topics.SLIDE_DISPLACEMENT)
    joints = probe.listen(JointState, topics.JOINT_STATES)
    odom = probe.listen(Odometry, topics.BASE_ODOM)
    load = probe.listen(WrenchStamped, topics.LOAD)
    damper = probe.listen(DamperState, topics.DAMPER_STATE)
    clock = probe.listen(Clock, topics.CLOCK)
    events = probe.listen(ScenarioEvent, topics.SCENARIO_EVENT, LATCHED)
    streams = [*enc.values(), disp, joints, odom, load, damper, clock]
    probe.spin_until(lambda: all(streams), 20.0, "every sensor topic of sim_node")

    resp = probe.scenario(scenario="pulse_6d", reset=True)
    assert resp.success, resp.message
    start = resp.start_time
    assert start >= 0.0 and abs(start * RATE - round(start * RATE)) < 1e-6  # a tick boundary
    probe.wait_sim_time(clock, start + HORIZON, timeout=HORIZON / RTF + 15.0)
    probe.spin_until(lambda: bool(events), 5.0, "the ScenarioEvent")
    for _ in range(50):  # drain what is in flight
        probe.executor.spin_once(timeout_sec=0.005)

    traj = _offline(start, HORIZON)
    k0, k1 = round(start * RATE) + 1, round((start + HORIZON) * RATE)
    ticks = range(k0, k1 + 1)

    def truth(k: int) -> np.ndarray:
        assert traj.t[k] == pytest.approx(k / RATE, abs=1e-9)
        return traj.state[k]

    # ---- encoders: within half a count (+ integrator tolerance) of the offline model
    res = 2 * math.pi / 2**17
    for j, topic in enumerate(topics.ENCODERS):
        got = _by_tick(enc[topic], start, start + HORIZON)
        assert len(got) >= 0.95 * len(ticks), f"{topic}: {len(got)} of {len(ticks)} ticks"
        sample = next(iter(got.values()))
        assert sample.joint_name == ("gyro_x", "gyro_y", "gyro_z")[j]
        assert sample.header.frame_id == topics.JOINT_FRAMES[j]
        assert sample.counts_per_revolution == 2**17
        true = np.array([truth(k)[4 + j] for k in got])
        angle = np.array([m.angle for m in got.values()])
        counts = np.array([m.counts for m in got.values()])
        np.testing.assert_array_equal(angle, counts * res)
        assert np.max(np.abs(angle - true)) <= 0.5 * res + 1e-7, topic
        assert np.mean(counts == np.rint(true / res)) > 0.99
        assert np.max(np.abs(counts)) > 1000, f"{topic}: the joint hardly moved"

    # ---- Slide-Z linear displacement sensor, 1 µm per count
    got = _by_tick(disp, start, start + HORIZON)
    assert len(got) >= 0.95 * len(ticks)
    assert next(iter(got.values())).header.frame_id == topics.FRAME_SLIDING_2
    true = np.array([truth(k)[10] for k in got])
    x = np.array([m.displacement for m in got.values()])
    assert all(m.resolution == 1e-6 for m in got.values())
    assert np.max(np.abs(x - true)) <= 0.5e-6 + 1e-9
    assert np.max(np.abs(true)) > 1e-4

    # ---- ground truth: joint states and base odometry
    got = _by_tick(joints, start, start + HORIZON)
    assert len(got) >= 0.95 * len(ticks)
    assert list(next(iter(got.values())).name) == ["gyro_x", "gyro_y", "gyro_z", "slide_z"]
    pos = np.array([m.position for m in got.values()])
    vel = np.array([m.velocity for m in got.values()])
    ref = np.array([truth(k) for k in got])
    np.testing.assert_allclose(pos, ref[:, [4, 5, 6, 10]], rtol=0, atol=1e-7)
    np.testing.assert_allclose(vel, ref[:, [14, 15, 16, 20]], rtol=0, atol=1e-6)

    got = _by_tick(odom, start, start + HORIZON)
    assert len(got) >= 0.95 * len(ticks)
    m = got[k1] if k1 in got else list(got.values())[-1]
    ref = truth(round(_t(m) * RATE))
    assert m.header.frame_id == "world" and m.child_frame_id == "base_link"
    p, q = m.pose.pose.position, m.pose.pose.orientation
    np.testing.assert_allclose([p.x, p.y, p.z], ref[7:10], atol=1e-8)
    np.testing.assert_allclose([q.w, q.x, q.y, q.z], ref[0:4], atol=1e-8)
    rot = quat_to_matrix(ref[0:4])  # base_link → world; the twist is in base_link axes
    lin, ang = m.twist.twist.linear, m.twist.twist.angular
    np.testing.assert_allclose(rot @ [lin.x, lin.y, lin.z], ref[17:20], atol=1e-8)
    np.testing.assert_allclose(rot @ [ang.x, ang.y, ang.z], ref[11:14], atol=1e-8)
    assert np.linalg.norm(ref[17:20]) > 1e-4  # the base really drifts after the collision

    # ---- the applied load: 100 N / 100 N·m during the first step, nothing after
    got = _by_tick(load, start - 1.0 / RATE, start + HORIZON)
    first = got[k0]
    assert first.header.frame_id == "world"
    np.testing.assert_allclose(wrench_values(first), 100.0, rtol=1e-12)
    assert all(m.wrench.force.x == 0.0 for k, m in got.items() if k > k0)

    # ---- damper state (viscous only for now) and the scenario event
    d = damper[-1]
    assert list(d.joint_names) == ["gyro_x", "gyro_y", "gyro_z", "slide_z"]
    np.testing.assert_allclose(d.damping, P.DAMPING_TABLE3)
    np.testing.assert_allclose(d.commanded_damping, P.DAMPING_TABLE3)
    assert list(d.lock_state) == [DamperState.LOCK_RELEASED] * 4
    assert list(d.coil_current) == [0.0] * 4
    assert d.dissipated_energy > 0.0
    ev = events[-1]
    assert ev.scenario == "pulse_6d" and ev.start_time == start and ev.duration == 0.01
    assert (ev.force.x, ev.torque.z) == (100.0, 100.0)

    assert node.poll() is None
    assert node.stop() == 0
    assert "Traceback" not in node.stderr()


def test_refusals_damper_commands_and_recovery(spawn: Any, python_exe: str, probe: Probe) -> None:
    node = spawn(_sim_node_cmd(python_exe))
    clock = probe.listen(Clock, topics.CLOCK)
    damper = probe.listen(DamperState, topics.DAMPER_STATE)
    joints = probe.listen(JointState, topics.JOINT_STATES)
    diags = probe.listen(DiagnosticArray, topics.DIAGNOSTICS)
    probe.spin_until(lambda: len(clock) > 5, 20.0, "/clock from sim_node")

    # ---- invalid parameters are refused with a reason naming the parameter
    for name, value, words in [
        ("stiffness", [1.0, 2.0, 3.0], ["stiffness", "4 values"]),
        ("stiffness", [-1.0, 1.0, 1.0, 1.0], ["stiffness", ">= 0"]),
        ("damping", [0.1, math.nan, 0.1, 0.1], ["damping", "finite"]),
        ("mass", [200.0, 1.9, 1.7, 1.7, -8.0], ["mass"]),
        ("integrator", "euler", ["integrator", "dopri5"]),
        ("sensor_rate", -5.0, ["sensor_rate"]),
        ("autostart_scenario", "warp", ["scenario"]),
    ]:
        result = probe.set_parameter(name, value)
        assert not result.successful, (name, value)
        assert all(w in result.reason for w in words), result.reason
    # ...and the node keeps publishing
    n = len(clock)
    probe.spin_until(lambda: len(clock) > n + 10, 10.0, "/clock after the refusals")
    assert node.poll() is None

    # ---- sensor noise switched on at runtime: the resting Gyro-X encoder jitters by ~1 mrad
    encoder = probe.listen(EncoderReading, topics.ENCODER_GYRO_X)
    probe.spin_until(lambda: len(encoder) > 5, 10.0, "Gyro-X encoder readings")
    assert all(m.counts == 0 for m in encoder)  # at rest, ideal sensor
    assert probe.set_parameter("encoder_noise_std", 1e-3).successful
    n = len(encoder)
    probe.spin_until(lambda: len(encoder) > n + 300, 10.0, "noisy encoder readings")
    noisy = np.array([m.angle for m in encoder[-250:]])
    assert np.std(noisy) == pytest.approx(1e-3, rel=0.3) and abs(np.mean(noisy)) < 4e-4
    assert probe.set_parameter("encoder_noise_std", 0.0).successful

    # ---- invalid scenario requests: success false with a message naming the field
    for fields, word in [
        ({"scenario": "warp"}, "scenario"),
        ({"scenario": "unidirectional", "axis": "fq"}, "axis"),
        ({"scenario": "pulse_6d", "duration": -1.0}, "duration"),
        ({"scenario": "docking", "mode": "soft"}, "mode"),
    ]:
        resp = probe.scenario(**fields)
        assert not resp.success and word in resp.message, resp.message

    # ---- malformed damper commands are ignored, a valid one is applied
    pub = probe.node.create_publisher(DamperCommand, topics.DAMPER_COMMAND, 10)
    probe.spin_until(lambda: pub.get_subscription_count() > 0, 10.0, "sim_node's subscription")
    for bad in ([0.5, 0.5, 0.5], [0.5, math.nan, 0.5, 50.0], [0.5, -0.1, 0.5, 50.0]):
        pub.publish(DamperCommand(damping=bad))
    pub.publish(DamperCommand(damping=[0.5, 0.5, 0.5, 50.0], lock=[True, False, True, False]))
    strong = np.array([0.5, 0.5, 0.5, 50.0])

    def damper_is(values: np.ndarray) -> bool:
        return bool(damper) and np.allclose(damper[-1].commanded_damping, values, rtol=1e-15)

    probe.spin_until(lambda: damper_is(strong), 10.0, "DamperState with the new damping")
    # only the valid command arrived at the physics: the bad ones in between changed nothing
    changed = [np.array(m.commanded_damping) for m in damper]
    assert all(np.allclose(c, P.DAMPING_TABLE3) or np.allclose(c, strong) for c in changed)
    # the MR dampers reach the command with their lag (15 ms), the current follows
    probe.spin_until(
        lambda: np.allclose(damper[-1].damping, strong, rtol=1e-6),
        10.0,
        "the MR coefficients reaching the command",
    )
    assert all(0.0 < i <= P.MR_CURRENT_MAX for i in damper[-1].coil_current)
    engaged = (DamperState.LOCK_ENGAGING, DamperState.LOCK_ENGAGED, DamperState.LOCK_SLIPPING)
    state = list(damper[-1].lock_state)
    assert state[0] in engaged and state[2] in engaged, state
    assert state[1] == state[3] == DamperState.LOCK_RELEASED, state

    # the physics uses it: a collision now follows the offline model with that damping
    resp = probe.scenario(scenario="pulse_6d", reset=True)
    assert resp.success, resp.message
    start, horizon = resp.start_time, 1.0
    probe.wait_sim_time(clock, start + horizon, timeout=horizon / RTF + 10.0)
    for _ in range(20):
        probe.executor.spin_once(timeout_sec=0.005)
    got = _by_tick(joints, start, start + horizon)
    assert len(got) > 0.9 * horizon * RATE
    pos = np.array([m.position for m in got.values()])
    ks = list(got)
    damped = _offline(start, horizon, damping=strong).state[ks][:, [4, 5, 6, 10]]
    default = _offline(start, horizon).state[ks][:, [4, 5, 6, 10]]
    np.testing.assert_allclose(pos, damped, atol=1e-7)
    assert np.max(np.abs(pos - default)) > 1e-3

    # ---- a valid runtime parameter change applies (stiffness/damping from the next step)
    assert probe.set_parameter("damping", list(P.DAMPING_TABLE3)).successful
    probe.spin_until(lambda: damper_is(P.DAMPING_TABLE3), 10.0, "the damping parameter")

    # ---- integrator failure: ERROR on /diagnostics, node alive, reset recovers
    for name, value in [("integrator", "rk4"), ("rk4_dt", 0.01), ("stiffness", [1e9] * 4)]:
        result = probe.set_parameter(name, value)
        assert result.successful, (name, result.reason)
    # (the state still moves after the last collision: rk4 at 100x its stability limit
    # turns it non-finite within a few steps)

    def level_is(level: bytes) -> Callable[[], bool]:
        return lambda: bool(diags) and diags[-1].status[0].level == level

    probe.spin_until(level_is(DiagnosticStatus.ERROR), 10.0, "ERROR diagnostics")
    assert "integrator stopped" in diags[-1].status[0].message  # non-finite or J(x) lost
    resp = probe.scenario(scenario="pulse_6d")
    assert not resp.success and "reset" in resp.message
    assert node.poll() is None
    for name, value in [("stiffness", list(P.STIFFNESS_TABLE6)), ("integrator", "dopri5")]:
        assert probe.set_parameter(name, value).successful
    resp = probe.scenario(scenario="", reset=True)
    assert resp.success, resp.message
    probe.spin_until(level_is(DiagnosticStatus.OK), 10.0, "OK diagnostics after the reset")
    n = len(clock)
    probe.spin_until(lambda: len(clock) > n + 10, 10.0, "/clock after the reset")

    # ---- WARN near the Euler singularity: a 10 kN·m pulse about Y tips the base past
    # x2 = 85° after about 6 s (offline model); run as fast as possible to get there
    assert probe.set_parameter("real_time_factor", 0.0).successful
    resp = probe.scenario(scenario="custom", torque=Vector3(y=1e4), reset=True)
    assert resp.success, resp.message
    probe.spin_until(level_is(DiagnosticStatus.WARN), 15.0, "WARN diagnostics")
    assert "singularity" in diags[-1].status[0].message
    assert node.stop() == 0
    assert "Traceback" not in node.stderr()
