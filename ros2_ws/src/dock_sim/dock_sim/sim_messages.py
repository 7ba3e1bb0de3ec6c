"""sim_node's messages, filled from the model state (message types only, no rclpy).

:class:`TickMessages` holds the message objects sim_node publishes every tick (reused:
publish serialises them at once) and fills them from the state (layout of
dock_sim.layout), with the conventions of the node's docstring: the odometry pose in
"world", its twist in the child frame (REP 105), A_1ᵀ·(y7, y8, y9) and A_1ᵀ·(y1, y2,
y3) for the base; the target likewise in its body axes. :func:`diagnostic_status` is the
node's /diagnostics status: OK, WARN near the x2 = ±90° Euler singularity, ERROR when the
integrator stopped.
"""

from __future__ import annotations

import array
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from numpy.typing import NDArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from dock_common import topics
from dock_common.rotation import to_body
from dock_common.units import JOINT_NAMES
from dock_msgs.msg import DamperState, EncoderReading, LinearDisplacement
from dock_sim import layout as L
from dock_sim.devices import DeviceSimulator
from dock_sim.integrator import EULER_WARN_SIN
from dock_sim.sensors import Encoder, LinearDisplacementSensor
from dock_sim.simulation import Simulator


def set_vector3(v: Any, values: Sequence[float]) -> None:
    """Set a geometry_msgs Vector3/Point from three floats."""
    v.x, v.y, v.z = float(values[0]), float(values[1]), float(values[2])


def doubles(values: NDArray[np.float64]) -> array.array:
    """A float64[] message field's value from a float array: the array.array the field
    holds, made from the array's bytes (assigned as is: no per-element check or copy in
    Python; the same values as ``values.tolist()``)."""
    return array.array("d", np.asarray(values, dtype=np.float64).tobytes())


class TickMessages:
    """The messages of one tick, reused every tick."""

    def __init__(self) -> None:
        self.clock = Clock()
        self.encoders: list[EncoderReading] = []
        for name, frame in zip(JOINT_NAMES[:3], topics.JOINT_FRAMES[:3], strict=True):
            m = EncoderReading(joint_name=name)
            m.header.frame_id = frame
            self.encoders.append(m)
        self.displacement = LinearDisplacement(joint_name=JOINT_NAMES[3])
        self.displacement.header.frame_id = topics.JOINT_FRAMES[3]
        self.joints = JointState(name=list(JOINT_NAMES))
        self.odom = Odometry(child_frame_id=topics.FRAME_BASE)
        self.odom.header.frame_id = topics.FRAME_INERTIAL
        self.target = Odometry(child_frame_id=topics.FRAME_TARGET)
        self.target.header.frame_id = topics.FRAME_INERTIAL
        self.load = WrenchStamped()
        self.load.header.frame_id = topics.FRAME_INERTIAL
        self.damper = DamperState(
            joint_names=list(JOINT_NAMES),
            coil_current=[0.0] * 4,
            lock_state=[DamperState.LOCK_RELEASED] * 4,
            lock_effort=[0.0] * 4,
        )
        self._load_active = False

    def fill_sensors(
        self,
        s: NDArray[np.float64],
        stamp: Time,
        encoder: Encoder,
        slide: LinearDisplacementSensor,
    ) -> None:
        """/clock, the encoders, the Slide-Z sensor and /joint_states at ``stamp``."""
        self.clock.clock = stamp
        counts, angles = encoder.measure(s[L.GYRO])
        cpr = encoder.counts_per_revolution
        for msg, c, a in zip(self.encoders, counts.tolist(), angles.tolist(), strict=True):
            msg.header.stamp = stamp
            msg.counts = c
            msg.counts_per_revolution = cpr
            msg.angle = a
        c, x = slide.measure(s[L.I_SLIDE])
        disp = self.displacement
        disp.header.stamp = stamp
        disp.counts = int(c)
        disp.resolution = slide.resolution
        disp.displacement = float(x)
        js = self.joints
        js.header.stamp = stamp
        js.position = doubles(s[L.JOINT_X])
        js.velocity = doubles(s[L.JOINT_Y])

    def fill_odometry(self, s: NDArray[np.float64], stamp: Time) -> float:
        """The base odometry; returns |sin x2| = |A_1[0, 2]| (eq. 2), which sim_node
        tracks every tick so that its 1 Hz diagnostics see any pass near x2 = ±90°."""
        odom = self.odom
        odom.header.stamp = stamp
        pose = odom.pose.pose
        pose.position.x, pose.position.y, pose.position.z = s[L.BASE_POS].tolist()
        w, x, y, z = s[L.QUAT].tolist()
        q = pose.orientation
        q.w, q.x, q.y, q.z = w, x, y, z
        v = to_body((w, x, y, z), s[L.BASE_VEL].tolist())  # y7..y9, inertial → base_link
        set_vector3(odom.twist.twist.linear, v)
        set_vector3(odom.twist.twist.angular, to_body((w, x, y, z), s[L.BASE_OMEGA].tolist()))
        return abs(2.0 * (x * z + w * y))

    def fill_target(self, s: NDArray[np.float64], stamp: Time) -> None:
        """The docking target's odometry (docking runs only)."""
        odom = self.target
        odom.header.stamp = stamp
        pose = odom.pose.pose
        set_vector3(pose.position, s[L.TARGET_POS].tolist())
        q = s[L.TARGET_QUAT].tolist()
        o = pose.orientation
        o.w, o.x, o.y, o.z = q
        set_vector3(odom.twist.twist.linear, to_body(q, s[L.TARGET_VEL].tolist()))
        set_vector3(odom.twist.twist.angular, to_body(q, s[L.TARGET_OMEGA].tolist()))

    def fill_load(self, w: NDArray[np.float64] | None, stamp: Time) -> None:
        """/dock/load: the tick's mean wrench (dock_sim.tick_wrench), exact zeros if None."""
        msg = self.load
        msg.header.stamp = stamp
        if w is not None or self._load_active:
            values = (0.0,) * 6 if w is None else w
            set_vector3(msg.wrench.force, values[0:3])
            set_vector3(msg.wrench.torque, values[3:6])
            self._load_active = w is not None

    def fill_damper_state(
        self,
        s: NDArray[np.float64],
        stamp: Time,
        dev: DeviceSimulator | None,
        sim: Simulator,
        energy_offset: float,
    ) -> None:
        """The MR dampers and locks (``dev``), or with ``dev`` None the ideal locks of the
        rigid docking mode and the viscous damping of ``sim``."""
        ds = self.damper
        ds.header.stamp = stamp
        if dev is not None:
            rep = dev.report()
            ds.commanded_damping = doubles(rep["commanded_damping"])
            ds.damping = doubles(rep["damping"])
            ds.coil_current = doubles(rep["coil_current"])
            ds.effort = doubles(rep["effort"])
            ds.lock_state = array.array("B", rep["lock_state"].tolist())
            ds.lock_effort = doubles(rep["lock_effort"])
            ds.dissipated_energy = float(rep["dissipated_energy"]) - energy_offset
            ds.lock_energy = float(rep["lock_energy"])
        else:
            b = sim.damping
            vel = s[L.JOINT_Y].tolist()
            ds.commanded_damping = b.tolist()
            ds.damping = ds.commanded_damping
            ds.effort = [-float(b[i]) * vel[i] for i in range(4)]
            ds.dissipated_energy = float(s[L.I_DISSIPATED]) - energy_offset

    def set_locks(self, held: Sequence[bool]) -> None:
        """Lock states reported while no MR devices run (rigid docking: all engaged)."""
        self.damper.lock_state = [
            DamperState.LOCK_ENGAGED if h else DamperState.LOCK_RELEASED for h in held
        ]


def diagnostic_status(
    name: str,
    sim: Simulator,
    t: float,
    measured_rtf: float,
    max_sin_x2: float,
    integrator: str,
    model: str,
) -> DiagnosticStatus:
    """sim_node's status: ERROR if the integrator stopped, WARN if |x2| came near 90°
    since the last report (``max_sin_x2``), else OK; the key values of the model."""
    status = DiagnosticStatus(name=name, hardware_id="dock_sim")
    x = sim.x
    if not sim.ok:
        status.level = DiagnosticStatus.ERROR
        status.message = (
            f"integrator stopped at t = {sim.t:.6g} s: {sim.message}; "
            "send StartScenario with reset = true"
        )
    elif sim.euler_singular or max_sin_x2 > EULER_WARN_SIN:
        status.level = DiagnosticStatus.WARN
        peak = math.degrees(math.asin(min(1.0, max(max_sin_x2, abs(math.sin(x[1]))))))
        status.message = (
            f"base Euler angle |x2| reached {peak:.1f} deg since the last "
            "report: near the +-90 deg singularity x1 and x3 are ill-defined "
            "(physics unaffected: the model integrates a quaternion)"
        )
    else:
        status.level = DiagnosticStatus.OK
        status.message = "running"
    status.values = [
        KeyValue(key=k, value=v)
        for k, v in (
            ("sim_time_s", f"{t:.6f}"),
            ("real_time_factor_measured", f"{measured_rtf:.3f}"),
            ("integrator", integrator),
            ("integrator_status", sim.message),
            ("steps", str(sim.steps)),
            ("base_euler_x1_x2_x3_deg", " ".join(f"{math.degrees(v):.3f}" for v in x[:3])),
            ("damping", " ".join(f"{v:.6g}" for v in sim.damping)),
            ("stiffness", " ".join(f"{v:.6g}" for v in sim.stiffness)),
            ("model", model),
        )
    ]
    return status
