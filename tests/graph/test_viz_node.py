"""/tf, /tf_static, /dock/markers and /robot_description from the real sim_node.

sim_node runs as a real process (Fast DDS); a probe node records what it publishes
during a docking run. Every transform received is checked against the model's
kinematics (dock_sim.geometry.world_poses → kane_model.segment_kinematics) applied
to the pose and joints the same tick reports on /dock/base/odom, /joint_states and
/dock/target/odom; the plate marker sits on the model's tip (kane_model.tip_positions)
and the target marker on the target's centroid.
"""

from __future__ import annotations

import time
import xml.etree.ElementTree as ET
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from dock_common import topics
from dock_common.paper_tables import TABLE2
from dock_common.proc import node_command
from dock_common.units import JOINT_NAMES
from dock_msgs.srv import StartScenario
from dock_sim import geometry as G
from dock_sim import markers as M
from dock_sim.attitude import quat_to_matrix
from dock_sim.docking_experiment import DockingScenario
from dock_sim.kane_model import tip_positions
from dock_sim.packed import body_of

ROOT = Path(__file__).resolve().parents[2]
PARAMS_FILE = ROOT / "ros2_ws/src/dock_sim/config/sim_node.yaml"
QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
HORIZON = 1.0  # simulated seconds of the docking run that are checked


def _t(header: Any) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def _pose(tr: Any) -> G.Pose:
    p, q = tr.transform.translation, tr.transform.rotation
    return G.Pose(np.array([p.x, p.y, p.z]), quat_to_matrix([q.w, q.x, q.y, q.z]))


def test_tf_and_markers_follow_the_model(spawn: Any, python_exe: str) -> None:
    node = spawn(
        node_command(
            "dock_sim.sim_node",
            "real_time_factor:=5.0",
            params_file=PARAMS_FILE,
            python=python_exe,
        )
    )
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    probe = rclpy.create_node("viz_probe", context=ctx, start_parameter_services=False)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(probe)
    got: dict[str, list[Any]] = defaultdict(list)
    try:
        for msg_type, topic, qos in (
            (TFMessage, topics.TF, QOS),
            (TFMessage, topics.TF_STATIC, LATCHED),
            (String, topics.ROBOT_DESCRIPTION, LATCHED),
            (MarkerArray, topics.MARKERS, QOS),
            (JointState, topics.JOINT_STATES, QOS),
            (Odometry, topics.BASE_ODOM, QOS),
            (Odometry, topics.TARGET_ODOM, QOS),
            (WrenchStamped, topics.LOAD, QOS),
        ):
            probe.create_subscription(msg_type, topic, got[topic].append, qos)

        def spin_until(cond: Any, timeout: float, what: str) -> None:
            deadline = time.monotonic() + timeout
            while not cond():
                assert node.poll() is None, node.describe()
                assert time.monotonic() < deadline, f"timed out waiting for {what}"
                ex.spin_once(timeout_sec=0.02)

        spin_until(
            lambda: got[topics.TF_STATIC] and got[topics.ROBOT_DESCRIPTION] and got[topics.MARKERS],
            90.0,
            "the latched topics and markers",
        )
        client = probe.create_client(StartScenario, topics.START_SCENARIO)
        assert client.wait_for_service(timeout_sec=20.0)
        future = client.call_async(StartScenario.Request(scenario="docking", mode="damping2"))
        spin_until(future.done, 30.0, "the StartScenario response")
        resp = future.result()
        assert resp.success, resp.message
        start = round(resp.start_time * 1e9)
        end = start + round(HORIZON * 1e9)
        # every topic the check below reads must have reached the end (they arrive in
        # no set order: on a loaded machine /tf was in while /odom of the same tick was not)
        spin_until(
            lambda: (
                all(
                    got[name] and _t(got[name][-1].header) >= end
                    for name in (topics.TARGET_ODOM, topics.BASE_ODOM, topics.JOINT_STATES)
                )
                and got[topics.TF]
                and _t(got[topics.TF][-1].transforms[0].header) >= end
            ),
            60.0,
            f"{HORIZON} s of the docking run",
        )
        ex.spin_once(timeout_sec=0.2)
    finally:
        ex.shutdown()
        probe.destroy_node()
        rclpy.try_shutdown(context=ctx)

    # ---- latched: the URDF names the joints of /joint_states; the static edges
    urdf = ET.fromstring(got[topics.ROBOT_DESCRIPTION][-1].data)
    assert [j.get("name") for j in urdf.findall("joint")][:4] == list(JOINT_NAMES)
    static = [
        G.Transform(tr.header.frame_id, tr.child_frame_id, _pose(tr))
        for tr in got[topics.TF_STATIC][-1].transforms
    ]
    assert {(s.parent, s.child) for s in static} == {
        (topics.FRAME_SLIDING_2, G.FRAME_PLATE),
        (topics.FRAME_TARGET, G.FRAME_PROBE),
    }

    joints = {_t(m.header): m for m in got[topics.JOINT_STATES]}
    base = {_t(m.header): m for m in got[topics.BASE_ODOM]}
    target = {_t(m.header): m for m in got[topics.TARGET_ODOM]}
    markers = {_t(m.markers[0].header): m for m in got[topics.MARKERS]}
    checked = 0
    stamps = []
    scenario = DockingScenario()
    for msg in got[topics.TF]:
        t = _t(msg.transforms[0].header)
        if not start < t <= end:
            continue
        stamps.append(t)
        assert all(_t(tr.header) == t for tr in msg.transforms)
        # the state this tick reported on the odometry and joint topics
        s = scenario.initial_state()
        o, js, tg = base[t].pose.pose, joints[t], target[t].pose.pose
        s[0:4] = [o.orientation.w, o.orientation.x, o.orientation.y, o.orientation.z]
        s[7:10] = [o.position.x, o.position.y, o.position.z]
        s[[4, 5, 6, 10]] = js.position
        s[23:26] = [tg.position.x, tg.position.y, tg.position.z]
        s[26:30] = [tg.orientation.w, tg.orientation.x, tg.orientation.y, tg.orientation.z]
        model = G.world_poses(s, TABLE2)
        edges = [
            G.Transform(tr.header.frame_id, tr.child_frame_id, _pose(tr)) for tr in msg.transforms
        ]
        assert {e.child for e in edges} == {
            topics.FRAME_BASE,
            *topics.JOINT_FRAMES,
            topics.FRAME_TARGET,
        }
        tree = G.compose_tree(edges + static)
        assert set(tree) == {topics.FRAME_INERTIAL, *model}
        for name, pose in model.items():
            np.testing.assert_allclose(
                tree[name].position, pose.position, atol=1e-9, rtol=0, err_msg=name
            )
            np.testing.assert_allclose(
                tree[name].rotation, pose.rotation, atol=1e-9, rtol=0, err_msg=name
            )
        tip = tip_positions(np.ascontiguousarray(s[None, :23]), body_of(TABLE2))[0]
        np.testing.assert_allclose(tree[G.FRAME_PLATE].position, tip, atol=1e-9, rtol=0)
        # the markers of the same tick: plate on the tip, target cube on the centroid
        ms = {(m.ns, m.id): m for m in markers[t].markers if m.action == Marker.ADD}
        assert markers[t].markers[0].action == Marker.DELETEALL
        for key, where in ((("plate", 0), tip), (("target", 0), s[23:26])):
            p = ms[key].pose.position
            np.testing.assert_allclose([p.x, p.y, p.z], where, atol=1e-9, rtol=0)
            assert ms[key].header.frame_id == topics.FRAME_INERTIAL
        checked += 1
    # 30 Hz of simulated time on a 100 Hz tick: 3 or 4 ticks apart, none lost
    gaps = np.diff(stamps) * 1e-9
    assert checked >= 28, checked
    assert np.all((gaps > 0.029) & (gaps < 0.041)), gaps
    # the contact arrow: the largest mean force on the plate (/dock/load) of the ticks
    # since the previous marker array (first contact ≈ 0.3 s after the start)
    loads = {
        _t(m.header): np.array([m.wrench.force.x, m.wrench.force.y, m.wrench.force.z])
        for m in got[topics.LOAD]
    }
    shown = 0
    for t0, t1 in zip(stamps[:-1], stamps[1:], strict=True):
        window = [f for t, f in loads.items() if t0 < t <= t1]
        peak = max(window, key=np.linalg.norm)
        arrows = [m for m in markers[t1].markers if m.ns == "contact" and m.type == Marker.ARROW]
        if np.linalg.norm(peak) == 0.0:
            assert not arrows
            continue
        a, b = arrows[0].points
        np.testing.assert_allclose(
            [b.x - a.x, b.y - a.y, b.z - a.z], M.FORCE_SCALE * peak, rtol=1e-9, atol=1e-12
        )
        shown += 1
    assert shown >= 2, "the contacts of the docking run show as arrows"
