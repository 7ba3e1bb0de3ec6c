"""sim_node's Section 6 docking run, with real rclpy and Fast DDS (sim_node a real process).

What is checked, against the offline reference ``dock_sim.docking_experiment.simulate_docking``
(same mode, run from t = 0; the node's run starts at the reported start_time):
- StartScenario "docking" in modes "rigid" and "damping2": the encoder and Slide-Z
  readings equal the reference at the same times since the start, within the sensor
  resolution + 1e-6, over 1.5 s; "rigid" holds every joint at zero (DamperState
  shows the locks engaged), "damping2" moves them;
- /dock/load carries the contact wrench: exact zeros until the first contact at
  about 0.3 s, then non-zero; Σ force·dt equals the impulse the reference target
  lost and Σ torque·dt the reference's contact moment about the tip, integrated;
- the target odometry follows the reference target; the mode's stiffness and damping
  are visible as the node's parameters during the run and the earlier values come
  back when a pulse scenario with reset returns to the mechanism-only model;
- an unknown mode, load fields with "docking", and a pulse without reset during the
  run are refused with a message naming the field.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from probe import Probe, wrench_values
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from dock_common import paper_tables as P
from dock_common import topics
from dock_common.proc import node_command
from dock_common.stamps import seconds
from dock_msgs.msg import DamperState, EncoderReading, LinearDisplacement, ScenarioEvent
from dock_sim.attitude import quat_to_matrix
from dock_sim.docking_experiment import MODES, DockingRun, simulate_docking

ROOT = Path(__file__).resolve().parents[2]
PARAMS_FILE = ROOT / "ros2_ws/src/dock_sim/config/sim_node.yaml"
RATE = 100.0  # default sensor_rate [Hz]
HORIZON = 1.5  # simulated seconds compared after each start
ENCODER_RES = 2 * math.pi / 2**17  # default 17-bit encoders [rad]
SLIDE_RES = 1e-6  # default Slide-Z resolution [m]

# With real_time_factor 0 the node publishes thousands of ticks per second, more than a
# Python reader takes: the probe subscribes right before each run (no backlog ahead of
# it) with deep reader queues (the run stays queued while later ticks pile up behind).
QOS = QoSProfile(depth=20000, reliability=ReliabilityPolicy.RELIABLE)
SENSORS: tuple[tuple[str, type], ...] = (
    *((topic, EncoderReading) for topic in topics.ENCODERS),
    (topics.SLIDE_DISPLACEMENT, LinearDisplacement),
    (topics.LOAD, WrenchStamped),
    (topics.DAMPER_STATE, DamperState),
)
LATCHED = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


# ------------------------------------------------------------------ ROS helpers
# (the docking request parsing is checked without rclpy in tests/unit/test_scenarios.py)
def _t(msg: Any) -> float:
    return seconds(msg)


def _listen_sensors(probe: Probe, extra: tuple[tuple[str, type], ...] = ()) -> dict[str, list[Any]]:
    """Drop the earlier sensor subscriptions, subscribe afresh, wait for data."""
    probe.drop_subscriptions()
    got = {topic: probe.listen(msg_type, topic, QOS) for topic, msg_type in SENSORS + extra}
    probe.spin_until(
        lambda: all(got[topic] for topic, _ in SENSORS), 90.0, "the sensor topics of sim_node"
    )
    return got


def _collect_until(
    probe: Probe, got: dict[str, list[Any]], t: float, timeout: float = 20.0
) -> None:
    """Spin until every list has a message stamped after t."""
    probe.spin_until(
        lambda: all(v and _t(v[-1]) > t for v in got.values()),
        timeout,
        f"messages after t = {t:.2f} s on {sorted(got)}",
    )


def _joint_parameters(probe: Probe) -> dict[str, list[float]]:
    names = ["stiffness", "damping"]
    for _ in range(2):  # a read may be repeated: a response lost on a busy machine
        try:
            values = probe.get_parameters(names)
            break
        except AssertionError:
            warnings.warn("no response from /sim_node/get_parameters; asking again", stacklevel=2)
    else:
        values = probe.get_parameters(names)
    return {n: list(v) for n, v in values.items()}


@pytest.fixture(scope="module")
def reference() -> dict[str, DockingRun]:
    """The offline runs (fine samples every 0.1 ms in the first second)."""
    return {mode: simulate_docking(mode, HORIZON + 0.02) for mode in ("rigid", "damping2")}


def _window(msgs: list[Any], start: float) -> dict[int, Any]:
    """Messages of ticks 1..HORIZON·RATE after the start, keyed by that tick.

    Judged by tick index, not by comparing stamps in seconds: the tick at the start
    itself is stamped start ± 1 ns (stamps are integer nanoseconds), and a test of
    ``start < stamp`` let it in as a 151st sample of 150 on every topic published
    before the run (all but the target's odometry), which used to be reported as
    "samples lost" and the run repeated.
    """
    n = round(HORIZON * RATE)
    ticks = ((round((_t(m) - start) * RATE), m) for m in msgs)
    return {k: m for k, m in ticks if 1 <= k <= n}


def _ref_index(run: DockingRun, k: int) -> int:
    i = int(np.searchsorted(run.t, k / RATE - 1e-9))
    assert abs(run.t[i] - k / RATE) < 1e-9
    return i


def _docking_run(probe: Probe, mode: str) -> tuple[float, dict[str, list[Any]]]:
    """Start a docking run; its start time and what arrived on the sensor topics.

    The target odometry is published only during a docking run, and with
    real_time_factor 0 the whole 1.5 s window is published within a fraction of a
    second: a subscription that discovery has not yet matched with sim_node's writer
    when the run starts misses every sample of it (volatile topics keep nothing for
    late joiners). So every fresh subscription, the target's too, must see its writer
    before the run starts; then the capture must be complete the first time.
    """
    n = round(HORIZON * RATE)
    streams = _listen_sensors(probe, ((topics.TARGET_ODOM, Odometry),))
    subs = list(probe._subs)
    probe.spin_until(
        lambda: all(sub.get_publisher_count() > 0 for sub in subs),
        30.0,
        "every sensor subscription matched with sim_node's writers",
    )
    resp = probe.scenario(scenario="docking", mode=mode)  # reset implied
    assert resp.success, resp.message
    assert "stiffness" in resp.message and "damping" in resp.message
    start = resp.start_time
    assert abs(start * RATE - round(start * RATE)) < 1e-6  # a tick boundary
    _collect_until(probe, streams, start + HORIZON)

    def counts() -> dict[str, int]:
        return {k: len(_window(v, start)) for k, v in streams.items()}

    try:  # a gap may still be repaired (reliable retransmission) for a moment
        probe.spin_until(
            lambda: all(c == n for c in counts().values()),
            5.0,
            f"a complete {mode} capture of {n} ticks per topic",
        )
    except AssertionError as err:
        raise AssertionError(f"{err}; got {counts()}") from None
    return start, streams


# ------------------------------------------------------------------ the ROS test
def test_docking_run_on_real_topics(
    spawn: Any, python_exe: str, probe: Probe, reference: dict[str, DockingRun]
) -> None:
    node = spawn(
        node_command(
            "dock_sim.sim_node",
            "real_time_factor:=0.0",
            params_file=PARAMS_FILE,
            python=python_exe,
        )
    )
    events: list[Any] = []
    probe.node.create_subscription(ScenarioEvent, topics.SCENARIO_EVENT, events.append, LATCHED)
    streams = _listen_sensors(probe, ((topics.TARGET_ODOM, Odometry),))
    probe.spin_until(lambda: len(streams[topics.LOAD]) > 20, 10.0, "20 ticks")
    assert not streams[topics.TARGET_ODOM], "target odometry outside a docking run"
    defaults = _joint_parameters(probe)
    np.testing.assert_array_equal(defaults["damping"], P.DAMPING_TABLE3)

    # ---- requests refused with the field named
    for fields, word in [
        ({"scenario": "docking", "mode": "soft"}, "mode"),
        ({"scenario": "docking", "duration": 2.0}, "duration"),
        ({"scenario": "pulse_6d", "mode": "rigid"}, "mode"),
    ]:
        resp = probe.scenario(**fields)
        assert not resp.success and resp.message.startswith(word), resp.message

    for mode in ("rigid", "damping2"):
        run = reference[mode]
        k_mode, b_mode, locked = MODES[mode]
        start, streams = _docking_run(probe, mode)
        enc = [streams[topic] for topic in topics.ENCODERS]
        disp, load, damper, target = (
            streams[topic]
            for topic in (
                topics.SLIDE_DISPLACEMENT,
                topics.LOAD,
                topics.DAMPER_STATE,
                topics.TARGET_ODOM,
            )
        )
        ticks = range(1, round(HORIZON * RATE) + 1)

        # the mode's stiffness/damping are the node's parameters for the run
        params = _joint_parameters(probe)
        np.testing.assert_array_equal(params["stiffness"], k_mode)
        np.testing.assert_array_equal(params["damping"], b_mode)
        assert events and events[-1].scenario == "docking" and events[-1].start_time == start

        # ---- joint readings = the reference at the same time since the start
        for j, topic in enumerate(topics.ENCODERS):
            got = _window(enc[j], start)
            assert len(got) >= 0.95 * len(ticks), f"{mode} {topic}: {len(got)} ticks"
            true = np.array([run.state[_ref_index(run, k), 4 + j] for k in got])
            angle = np.array([m.angle for m in got.values()])
            counts = np.array([m.counts for m in got.values()])
            np.testing.assert_array_equal(angle, counts * ENCODER_RES)
            assert np.max(np.abs(angle - true)) <= ENCODER_RES + 1e-6, f"{mode} {topic}"
            if locked:
                assert np.all(counts == 0), f"{topic} moved in rigid mode"
            else:
                # Gyro-Z gets the least (peak about 6 counts, the target's spin is small)
                least = 20 if j < 2 else 3
                assert np.max(np.abs(counts)) >= least, f"{topic} hardly moved in {mode}"
        got = _window(disp, start)
        assert len(got) >= 0.95 * len(ticks)
        true = np.array([run.state[_ref_index(run, k), 10] for k in got])
        x = np.array([m.displacement for m in got.values()])
        assert np.max(np.abs(x - true)) <= SLIDE_RES + 1e-6, mode
        assert np.all(x == 0.0) if locked else np.max(np.abs(x)) > 1e-3, mode

        # ---- the locks in DamperState
        d = [m for m in damper if start < _t(m) <= start + HORIZON][-1]
        expected_lock = DamperState.LOCK_ENGAGED if locked else DamperState.LOCK_RELEASED
        assert list(d.lock_state) == [expected_lock] * 4
        np.testing.assert_array_equal(d.damping, b_mode)

        # ---- the contact wrench: nothing before ~0.3 s, then the reference's impulses
        got = _window(load, start)
        assert set(got) == set(ticks), f"{mode}: /dock/load ticks missing"
        assert next(iter(got.values())).header.frame_id == "world"
        w = np.array([wrench_values(m) for _, m in sorted(got.items())])
        on = np.nonzero(np.any(w != 0.0, axis=1))[0]
        assert on.size, f"{mode}: no contact wrench"
        first = (on[0] + 1) / RATE
        assert 0.28 <= first <= 0.33, f"{mode}: first contact in the step ending {first} s"
        assert np.linalg.norm(w[on[0], :3]) > 10.0  # the 1.1 N·s impulse within 10 ms
        impulse = w.sum(axis=0) / RATE
        i_end = _ref_index(run, round(HORIZON * RATE))
        lost = -P.TARGET_MASS * (run.state[i_end, 30:33] - run.state[0, 30:33])
        np.testing.assert_allclose(impulse[:3], lost, rtol=1e-4, atol=1e-7)
        fine = run.t <= 1.0  # 0.1 ms samples: every contact of the run is in the first second
        assert run.depth[(run.t > 0.9) & (run.t <= HORIZON)].max() <= 0.0
        ref_force = np.trapezoid(-run.force[fine], run.t[fine], axis=0)  # on the plate
        ref_torque = np.trapezoid(run.torque[fine], run.t[fine], axis=0)  # about the tip
        np.testing.assert_allclose(impulse[:3], ref_force, rtol=5e-3)
        assert np.linalg.norm(impulse[3:] - ref_torque) <= 5e-3 * np.linalg.norm(ref_torque)

        # ---- the target odometry (pose in world, twist in the target's body axes)
        got = _window(target, start)
        assert len(got) >= 0.95 * len(ticks)
        k_last = max(got)
        m = got[k_last]
        ref = run.state[_ref_index(run, k_last)]
        assert m.header.frame_id == "world" and m.child_frame_id == "target"
        p, q = m.pose.pose.position, m.pose.pose.orientation
        np.testing.assert_allclose([p.x, p.y, p.z], ref[23:26], atol=1e-6)
        np.testing.assert_allclose([q.w, q.x, q.y, q.z], ref[26:30], atol=1e-6)
        rot = quat_to_matrix(ref[26:30])
        lin, ang = m.twist.twist.linear, m.twist.twist.angular
        np.testing.assert_allclose(rot @ [lin.x, lin.y, lin.z], ref[30:33], atol=1e-6)
        np.testing.assert_allclose(rot @ [ang.x, ang.y, ang.z], ref[33:36], atol=1e-6)

    # ---- a pulse needs a reset during the run; with one, the mechanism-only model is back
    resp = probe.scenario(scenario="pulse_6d")
    assert not resp.success and resp.message.startswith("reset"), resp.message
    streams = _listen_sensors(probe, ((topics.TARGET_ODOM, Odometry),))
    resp = probe.scenario(scenario="pulse_6d", reset=True)
    assert resp.success, resp.message
    start = resp.start_time
    damper, target = streams[topics.DAMPER_STATE], streams[topics.TARGET_ODOM]
    _collect_until(probe, {topics.DAMPER_STATE: damper}, start + 0.1)
    assert _joint_parameters(probe) == defaults
    after = [m for m in damper if _t(m) > start]
    assert all(list(m.lock_state) == [DamperState.LOCK_RELEASED] * 4 for m in after)
    np.testing.assert_array_equal(after[-1].damping, P.DAMPING_TABLE3)
    assert all(_t(m) <= start for m in target)  # none after the reset
    assert node.poll() is None
    assert node.stop() == 0
    assert "Traceback" not in node.stderr()
