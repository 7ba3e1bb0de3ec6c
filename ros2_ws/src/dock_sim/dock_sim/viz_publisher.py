"""Publishes what RViz and Foxglove need to show the mechanism (used by sim_node).

* ``/dock/markers`` (visualization_msgs/MarkerArray, frame ``world``): the scene of
  :func:`dock_sim.markers.scene_markers`, at ``rate`` Hz of simulated time; every
  array starts with a DELETEALL marker, so each message is the whole scene;
* ``/tf`` (tf2_msgs/TFMessage): world → base_link, the four joint frames
  (:func:`dock_sim.geometry.tf_transforms`) and world → target in docking runs,
  with each marker array;
* ``/tf_static`` (transient local): sliding_frame_2 → docking_plate and target → probe;
* ``/robot_description`` (std_msgs/String, transient local): the URDF of
  :mod:`dock_sim.urdf`, republished with /tf_static when the mechanism changes.

The geometry is pure (:mod:`dock_sim.geometry`, :mod:`dock_sim.markers`); this module
only converts it to messages.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, TransformStamped
from numpy.typing import NDArray
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from dock_common import topics
from dock_common.paper_tables import MechanismParameters
from dock_sim import geometry as G
from dock_sim import markers as M
from dock_sim.docking_experiment import DockingScenario
from dock_sim.urdf import robot_description

MARKER_RATE_DEFAULT = M.MARKER_RATE_DEFAULT
STREAM_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
LATCHED_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


def _stamp(t: float) -> Time:
    ns = round(t * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def transform_msg(tr: G.Transform, stamp: Time) -> TransformStamped:
    """geometry_msgs/TransformStamped of one TF edge."""
    msg = TransformStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = tr.parent
    msg.child_frame_id = tr.child
    p = tr.pose.position
    msg.transform.translation.x, msg.transform.translation.y, msg.transform.translation.z = (
        float(p[0]),
        float(p[1]),
        float(p[2]),
    )
    w, x, y, z = (float(v) for v in tr.pose.quaternion)
    r = msg.transform.rotation
    r.w, r.x, r.y, r.z = w, x, y, z
    return msg


def marker_msg(spec: M.MarkerSpec, stamp: Time) -> Marker:
    """visualization_msgs/Marker of one :class:`dock_sim.markers.MarkerSpec`."""
    m = Marker()
    m.header.stamp = stamp
    m.header.frame_id = topics.FRAME_INERTIAL
    m.ns = spec.ns
    m.id = spec.id
    m.type = M.MARKER_TYPE[spec.kind]
    m.action = Marker.ADD
    p = spec.position
    m.pose.position.x, m.pose.position.y, m.pose.position.z = float(p[0]), float(p[1]), float(p[2])
    o = m.pose.orientation
    o.w, o.x, o.y, o.z = (float(v) for v in spec.orientation)
    m.scale.x, m.scale.y, m.scale.z = (float(v) for v in spec.scale)
    m.color.r, m.color.g, m.color.b, m.color.a = (float(v) for v in spec.color)
    m.points = [Point(x=float(q[0]), y=float(q[1]), z=float(q[2])) for q in spec.points]
    m.text = spec.text
    return m


class VizPublisher:
    """Markers, TF and the robot description of a node that integrates the model."""

    def __init__(
        self,
        node: Node,
        mechanism: MechanismParameters,
        describe: Callable[[MechanismParameters, float], str] = robot_description,
    ) -> None:
        """``describe(mechanism, plate_radius)`` gives /robot_description's text (sim_node:
        its mechanism_file's own text while the model is that file's)."""
        self._node = node
        self._describe = describe
        self._pub_markers = node.create_publisher(MarkerArray, topics.MARKERS, STREAM_QOS)
        self._pub_tf = node.create_publisher(TFMessage, topics.TF, STREAM_QOS)
        self._pub_tf_static = node.create_publisher(TFMessage, topics.TF_STATIC, LATCHED_QOS)
        self._pub_description = node.create_publisher(String, topics.ROBOT_DESCRIPTION, LATCHED_QOS)
        self._mechanism: MechanismParameters | None = None
        self._probe_offset: tuple[float, ...] | None = None
        self._next = -math.inf  # simulated time of the next marker array [s]
        self._held = G.Contact(math.nan, np.zeros(3), np.zeros(3))  # largest since the last
        self._latched(mechanism, None, 0.0)

    def _latched(
        self, mechanism: MechanismParameters, scenario: DockingScenario | None, t: float
    ) -> None:
        """(Re)publish /robot_description and /tf_static when the geometry changed."""
        offset = tuple(scenario.probe_offset) if scenario is not None else (0.0, 0.0, 0.0)
        if mechanism is self._mechanism and offset == self._probe_offset:
            return
        plate = scenario.plate_radius if scenario is not None else M.DEFAULT_PLATE_RADIUS
        if mechanism is not self._mechanism:
            self._pub_description.publish(String(data=self._describe(mechanism, plate)))
        self._mechanism, self._probe_offset = mechanism, offset
        stamp = _stamp(t)
        static = G.static_transforms(mechanism, np.array(offset))
        self._pub_tf_static.publish(TFMessage(transforms=[transform_msg(s, stamp) for s in static]))

    def publish(
        self,
        t: float,
        state: NDArray[np.float64],
        mechanism: MechanismParameters,
        *,
        rate: float = MARKER_RATE_DEFAULT,
        scenario: DockingScenario | None = None,
        damping: Sequence[float] | None = None,
        lock_state: Sequence[int] | None = None,
        load_force: Any = None,
    ) -> bool:
        """Publish markers and TF if one is due at simulated time t (call at every tick).

        ``state``: mechanism (23,) or, with ``scenario``, the docking state (37,).
        ``load_force``: the mean force on the plate over the tick (as on /dock/load: the
        contact reaction in docking runs, else the external load; a Vector3 or (3,)).
        The markers show the largest of these since the previous marker array, at the
        contact point (the probe centre projected on the plate) or at the tip, so that
        a contact of a millisecond still shows at 30 Hz. Returns True when something
        was published. ``rate`` 0 disables the output.
        """
        if rate <= 0.0:
            return False
        if load_force is not None:
            f = (
                np.array([load_force.x, load_force.y, load_force.z])
                if hasattr(load_force, "x")
                else np.asarray(load_force, dtype=float)
            )
            if np.linalg.norm(f) > np.linalg.norm(self._held.force_on_plate):
                where = (
                    G.contact(state, scenario.extra(False), mechanism).point
                    if scenario is not None
                    else G.world_poses(state, mechanism)[G.FRAME_PLATE].position
                )
                self._held = G.Contact(math.nan, where, f)
        if t + 1e-12 < self._next:
            return False
        period = 1.0 / rate
        self._next = (math.floor(t / period + 1e-9) + 1) * period
        self._latched(mechanism, scenario, t)
        stamp = _stamp(t)
        s = np.asarray(state, dtype=float)
        if scenario is None:
            s = s[:23]
        contact, self._held = self._held, G.Contact(math.nan, np.zeros(3), np.zeros(3))
        specs = M.scene_markers(
            s,
            mechanism,
            damping=None if damping is None else np.asarray(damping, dtype=float),
            lock_state=None if lock_state is None else list(lock_state),
            contact=contact,
            plate_radius=scenario.plate_radius if scenario else M.DEFAULT_PLATE_RADIUS,
            probe_radius=scenario.probe_radius if scenario else M.DEFAULT_PROBE_RADIUS,
            probe_offset=scenario.probe_offset if scenario else None,
        )
        clear = Marker(action=Marker.DELETEALL)
        clear.header.stamp = stamp
        clear.header.frame_id = topics.FRAME_INERTIAL
        self._pub_markers.publish(
            MarkerArray(markers=[clear] + [marker_msg(m, stamp) for m in specs])
        )
        self._pub_tf.publish(
            TFMessage(transforms=[transform_msg(tr, stamp) for tr in G.tf_transforms(s, mechanism)])
        )
        return True
