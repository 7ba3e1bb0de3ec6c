"""dock_sim.sim_messages: what sim_node publishes, filled from a state without rclpy.

The odometry twist is checked against the rotation matrix of dock_sim.attitude (an
implementation independent of the quaternion formula used to fill it): rotated back to
"world" it is the state's inertial velocities. The sensors are checked against the
quantisation written out here; the diagnostics' levels against the integrator state.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus

from dock_common import paper_tables as P
from dock_sim import layout as L
from dock_sim.attitude import quat_to_matrix
from dock_sim.loads import LoadSchedule
from dock_sim.scenarios import ScenarioError, request_spec
from dock_sim.sensors import Encoder, LinearDisplacementSensor
from dock_sim.sim_messages import TickMessages, diagnostic_status
from dock_sim.sim_settings import damper_command_problem
from dock_sim.simulation import IntegratorOptions, Simulator


def _state(seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    s = rng.normal(size=L.N_STATE_DOCKING)
    s[L.QUAT] /= np.linalg.norm(s[L.QUAT])
    s[L.TARGET_QUAT] /= np.linalg.norm(s[L.TARGET_QUAT])
    return s


def _xyz(v: object) -> np.ndarray:
    return np.array([v.x, v.y, v.z])  # type: ignore[attr-defined]


def test_odometry_twist_is_in_body_axes() -> None:
    s, m, stamp = _state(), TickMessages(), Time(sec=2, nanosec=500)
    sin_x2 = m.fill_odometry(s, stamp)
    rot = quat_to_matrix(s[L.QUAT])  # base_link → world
    tw = m.odom.twist.twist
    np.testing.assert_allclose(rot @ _xyz(tw.linear), s[L.BASE_VEL], atol=1e-12)
    np.testing.assert_allclose(rot @ _xyz(tw.angular), s[L.BASE_OMEGA], atol=1e-12)
    np.testing.assert_allclose(_xyz(m.odom.pose.pose.position), s[L.BASE_POS])
    assert (m.odom.header.frame_id, m.odom.child_frame_id) == ("world", "base_link")
    assert m.odom.header.stamp == stamp
    assert math.isclose(sin_x2, abs(rot[0, 2]), abs_tol=1e-12)  # eq. (2): A_1[0, 2]
    m.fill_target(s, stamp)
    rot = quat_to_matrix(s[L.TARGET_QUAT])
    np.testing.assert_allclose(rot @ _xyz(m.target.twist.twist.linear), s[L.TARGET_VEL], atol=1e-12)
    assert m.target.child_frame_id == "target"


def test_sensors_are_quantised_and_the_load_keeps_its_zeros() -> None:
    s, m, stamp = _state(), TickMessages(), Time(sec=1)
    m.fill_sensors(s, stamp, Encoder(2**17, 0.0), LinearDisplacementSensor(1e-6, 0.0))
    res = 2 * math.pi / 2**17
    for i, enc in enumerate(m.encoders):
        assert enc.counts == round(s[L.I_GYRO + i] / res) and enc.angle == enc.counts * res
    assert m.displacement.counts == round(s[L.I_SLIDE] / 1e-6)
    assert list(m.joints.position) == s[L.JOINT_X].tolist()
    assert m.clock.clock == stamp
    m.fill_load(np.arange(6.0), stamp)
    assert _xyz(m.load.wrench.torque).tolist() == [3.0, 4.0, 5.0]
    m.fill_load(None, stamp)  # after a load: exact zeros
    assert _xyz(m.load.wrench.force).tolist() == [0.0, 0.0, 0.0]


def test_diagnostics_levels() -> None:
    sim = Simulator(P.STIFFNESS_TABLE6, P.DAMPING_TABLE3)
    ok = diagnostic_status("sim_node: x", sim, 0.0, 1.0, 0.0, "dopri5", "mechanism")
    assert ok.level == DiagnosticStatus.OK and ok.message == "running"
    warn = diagnostic_status("sim_node: x", sim, 0.0, 1.0, 0.9999, "dopri5", "mechanism")
    assert warn.level == DiagnosticStatus.WARN and "89.2 deg" in warn.message
    values = {kv.key: kv.value for kv in ok.values}
    assert values["model"] == "mechanism" and values["integrator"] == "dopri5"
    # rk4 at 100x its stability limit turns the state non-finite within a few steps
    sim = Simulator([1e9] * 4, P.DAMPING_TABLE3, options=IntegratorOptions(method="rk4", dt=0.01))
    sim.load = LoadSchedule.pulse()
    sim.advance(1.0)
    assert not sim.ok
    err = diagnostic_status("sim_node: x", sim, 0.0, 1.0, 0.0, "dopri5", "mechanism")
    assert err.level == DiagnosticStatus.ERROR and "reset = true" in err.message


class _V:
    def __init__(self, x: float = 0.0, y: float = 0.0, z: float = 0.0) -> None:
        self.x, self.y, self.z = x, y, z


class _Request:  # the fields of dock_msgs/srv/StartScenario.Request
    def __init__(self, **fields: object) -> None:
        self.scenario, self.axis, self.magnitude, self.duration = "", "", 0.0, 0.0
        self.mode, self.reset, self.force, self.torque = "", False, _V(), _V()
        self.__dict__.update(fields)


def test_requests_and_damper_commands() -> None:
    assert request_spec(_Request(reset=True)) is None  # a reset alone
    spec = request_spec(_Request(scenario="custom", torque=_V(z=3.0)))
    assert spec is not None and spec.torque == (0.0, 0.0, 3.0)
    try:
        request_spec(_Request(scenario="custom", magnitude=2.0))
    except ScenarioError as err:
        assert str(err).startswith("magnitude")
    else:
        raise AssertionError("magnitude with 'custom' was accepted")
    assert damper_command_problem([1.0] * 4, []) is None
    assert damper_command_problem([1.0] * 4, [True] * 4) is None
    assert damper_command_problem([1.0] * 3, []).startswith("damping: needs exactly 4")
    assert damper_command_problem([-1.0] + [1.0] * 3, []).startswith("damping: values must")
    assert damper_command_problem([1.0] * 4, [True]) == "lock: needs 0 or 4 values, got 1"
