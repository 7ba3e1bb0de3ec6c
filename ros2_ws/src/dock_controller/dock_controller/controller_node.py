"""controller_node: semi-active control of the four MR dampers and the clutch/brake locks.

A thin rclpy shell around three pure modules: :mod:`dock_controller.rate_estimator`
(joint rates from the quantised sensors), :mod:`dock_controller.control_laws`
(passive presets and semi-active laws) and :mod:`dock_controller.capture_sequence`
(STANDBY → BUFFERING → STABILISING → LOCKING → CAPTURED, RELEASED on request,
FAILSAFE on sensor loss). It uses the sensor topics alone, SI units and radians:

* subscribes the Gyro-X/Y/Z encoders (dock_msgs/EncoderReading) and the Slide-Z
  displacement sensor (dock_msgs/LinearDisplacement); while the mode is skyhook,
  skyhook_on_off or groundhook and ``use_base_rate`` is true, also the base odometry
  (nav_msgs/Odometry, twist.angular only: the spacecraft's gyro), read at the rate
  estimator's delay so that base and joint rates refer to the same instant; while
  LOCKING or CAPTURED, dock_msgs/DamperState for the lock feedback (all four
  lock_state ENGAGED ends LOCKING early; without it LOCKING ends after
  ``lock_engage_time``). Subscribing only while used matters: every topic arrives
  at the sensor rate, 500 Hz next to a sim_node at real_time_factor 5;
* publishes dock_msgs/DamperCommand (4 coefficients, 4 locks) at ``rate`` Hz on the
  node's clock: wall time by default; with ``use_sim_time:=true`` simulated time (one
  command per sensor tick at the default 100 Hz, whatever sim_node's real_time_factor,
  at the price of a /clock subscription and ``rate`` × real_time_factor callbacks per
  wall second). In FAILSAFE it publishes the fail-safe command at ``rate`` Hz on the
  steady clock instead, since a stopped sim_node also stops simulated time. The
  physical timers of the capture sequence always run on the sensor stamps;
* publishes diagnostic_msgs/DiagnosticArray on ``/diagnostics`` at 1 Hz and at every
  phase change: OK, or WARN in FAILSAFE (and when a law that needs the base rate has
  none), with the phase, mode, command and estimates as key/values;
* serves std_srvs/Trigger ``/dock/release_locks`` (RELEASED: clutches and brake
  released).

Every parameter is declared once in :data:`PARAMETERS` with description, range and
check; invalid values are refused with the reason, at start-up (exit code 2) and at
run time. ``mode`` and every other parameter can be changed while running.

Run: ``ros2 run dock_controller controller_node --ros-args -p use_sim_time:=true`` or
``python -m dock_controller.controller_node`` (same arguments).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from dock_common import topics
from dock_common.node import DockNode
from dock_common.node import main as run_node
from dock_common.paper_tables import MR_DAMPING_MAX, MR_DAMPING_OFF, STIFFNESS_TABLE6
from dock_common.params import ParameterSet, custom, one_of, param, scalar, vector
from dock_common.stamps import seconds
from dock_controller.capture_sequence import CaptureSequence, Phase, SequenceParameters
from dock_controller.control_laws import (
    BASE_RATE_MODES,
    CRITICAL_DAMPING,
    MODES,
    PASSIVE_MODES,
    LawParameters,
    carrier_rates,
    command,
)
from dock_controller.rate_estimator import DEFAULT_RESOLUTION, RateEstimator, SampleHistory
from dock_msgs.msg import DamperCommand, DamperState, EncoderReading, LinearDisplacement

NODE_NAME = "controller_node"
RELEASE_LOCKS = topics.RELEASE_LOCKS
"""std_srvs/srv/Trigger: release the clutches and the brake."""

SENSOR_QOS = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
"""Sensor subscriptions keep only the newest samples (ROS sensor-data profile): a
controller that falls behind must act on fresh data, not work through a backlog (with a
50-deep reliable queue the commands lagged the motion by up to 0.5 s next to a sim_node
at real_time_factor 5). Lost samples are what the rate estimator's stamps handle."""
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
DIAGNOSTICS_PERIOD_S = 1.0
#: A gap longer than this many nominal sensor periods restarts a joint's rate filter.
MAX_GAP_PERIODS = 10.0

DEFAULT_MODE = "lyapunov"
_SEQ = SequenceParameters()
_LAW = LawParameters()


# --------------------------------------------------------------------------- parameters
def _in_mr_range(value: Any) -> str | None:
    problem = _FOUR(value)
    if problem is not None:
        return problem
    v = np.asarray(value, dtype=float)
    if np.any(v < MR_DAMPING_OFF * (1 - 1e-12)) or np.any(v > MR_DAMPING_MAX * (1 + 1e-12)):
        return (f"values must lie in the MR dampers' range [{_fmt(MR_DAMPING_OFF)}] .. "
                f"[{_fmt(MR_DAMPING_MAX)}], got {v.tolist()}")
    return None


def _fmt(v: Any) -> str:
    return " ".join(f"{x:.6g}" for x in np.asarray(v, dtype=float).reshape(-1))


def _floats(v: Any) -> list[float]:
    return [float(x) for x in np.asarray(v, dtype=float).reshape(-1)]


ORDER = "order Gyro-X, Gyro-Y, Gyro-Z, Slide-Z"
MR = "4 values inside [MR_DAMPING_OFF, MR_DAMPING_MAX]"

LABELS = "Gyro-X, Gyro-Y, Gyro-Z, Slide-Z"
_FOUR = vector(4, lo=0.0, labels=LABELS)
_POSITIVE4 = vector(4, lo=0.0, strict_lo=True, labels=LABELS)


@dataclass(frozen=True)
class ControllerSettings:
    """Every controller_node parameter (SI units, radians)."""

    mode: str = param(
        DEFAULT_MODE,
        "Law used in STABILISING: passive_damping1 | passive_damping2 (Table 9) | passive "
        "(passive_damping) | skyhook | skyhook_on_off (Karnopp 1974) | groundhook "
        "(Valasek 1997) | balance (Rakheja & Sankar 1985) | lyapunov (Leitmann 1994).",
        one_of(*MODES))
    rate: float = param(
        100.0, "Command rate [Hz] on the node's clock (simulated time with use_sim_time).",
        scalar(1.0, 2000.0))
    stiffness: tuple[float, ...] = param(
        _floats(STIFFNESS_TABLE6),
        f"Joint springs K of the linearised model, {ORDER}: [N*m/rad] x3, [N/m]. "
        "Default Table 6.", _POSITIVE4)
    passive_damping: tuple[float, ...] = param(
        _floats(CRITICAL_DAMPING),
        f"Coefficients of mode 'passive', {ORDER}: [N*m*s/rad] x3, [N*s/m]. Default: "
        "critical damping of the linearised joints.", custom(_in_mr_range, MR))
    skyhook_gain: tuple[float, ...] = param(
        _floats(_LAW.skyhook_gain),
        f"Skyhook gain c_sky, {ORDER}: [N*m*s/rad] x3, [N*s/m]. Default: critical damping.",
        _FOUR)
    groundhook_gain: tuple[float, ...] = param(
        _floats(_LAW.groundhook_gain),
        f"Groundhook gain c_g, {ORDER}: [N*m*s/rad] x3, [N*s/m]. Default: 25 x critical "
        "(the base turns back at about 4 % of the Gyro-X/Y rates).", _FOUR)
    lyapunov_zeta: float = param(
        _LAW.lyapunov_zeta,
        "Nominal damping ratio of the linearised joint model that sets the Lyapunov "
        "matrix P (dimensionless).", scalar(0.0, 1000.0, strict_lo=True))
    collision_rate_threshold: tuple[float, ...] = param(
        _floats(_SEQ.collision_rate),
        f"A joint rate above this starts BUFFERING (collision detected), {ORDER}: "
        "[rad/s] x3, [m/s].", _POSITIVE4)
    lock_rate_threshold: tuple[float, ...] = param(
        _floats(_SEQ.lock_rate),
        f"Every joint rate below this for hold_time starts LOCKING, {ORDER}: [rad/s] x3, "
        "[m/s]; below collision_rate_threshold.",
        vector(4, lo=0.0, strict_lo=True, labels=LABELS,
               constraints="4 finite values > 0, below collision_rate_threshold"))
    buffer_time: float = param(
        _SEQ.buffer_time, "Time in BUFFERING (off-state damping during the collision) [s].",
        scalar(0.0, 10.0))
    hold_time: float = param(
        _SEQ.hold_time,
        "How long every joint rate must stay below lock_rate_threshold before LOCKING "
        "(and before RELEASED returns to STANDBY) [s].", scalar(0.0, 60.0))
    lock_engage_time: float = param(
        _SEQ.lock_engage_time,
        "LOCKING -> CAPTURED after this time [s] unless DamperState reports the locks "
        "engaged earlier.", scalar(0.0, 10.0))
    auto_lock: bool = param(
        True, "Engage the clutches and the brake once the joints are at rest (false: stay in "
        "STABILISING).")
    sensor_timeout: float = param(
        _SEQ.sensor_timeout,
        "FAILSAFE when a joint sensor has been silent this long [s] (steady clock).",
        scalar(0.01, 60.0))
    failsafe_damping: tuple[float, ...] = param(
        _floats(_SEQ.failsafe_damping),
        f"Damping commanded in FAILSAFE (locks are kept as they were), {ORDER}: "
        "[N*m*s/rad] x3, [N*s/m]. Default: critical damping of the linearised joints.",
        custom(_in_mr_range, MR))
    use_base_rate: bool = param(
        True, f"Use the base angular rate from {topics.BASE_ODOM} (twist.angular) in the "
        "skyhook and groundhook laws (false: taken as zero).")
    rate_filter_bandwidth: float = param(
        10.0, "Bandwidth of the joint rate estimator (Kalman filter) [Hz].",
        scalar(0.1, 1000.0))
    sensor_period: float = param(
        0.01,
        "Nominal interval of the joint sensor samples [s] (sim_node: 1/sensor_rate); "
        "sets the rate filter's process noise, and 10 periods are the longest gap the "
        "filter bridges.", scalar(1e-4, 1.0))
    measurement_noise_std: tuple[float, ...] = param(
        [0.0] * 4, f"Sensor noise besides quantisation, {ORDER}: [rad] x3, [m].", _FOUR)


def _check_thresholds(settings: ControllerSettings) -> str | None:
    try:
        sequence_parameters(settings)
    except ValueError as err:
        return f"lock_rate_threshold/collision_rate_threshold: {err}"
    return None


def sequence_parameters(p: ControllerSettings) -> SequenceParameters:
    return SequenceParameters(
        collision_rate=np.array(p.collision_rate_threshold, dtype=float),
        buffer_time=float(p.buffer_time),
        lock_rate=np.array(p.lock_rate_threshold, dtype=float),
        hold_time=float(p.hold_time),
        lock_engage_time=float(p.lock_engage_time),
        auto_lock=bool(p.auto_lock),
        sensor_timeout=float(p.sensor_timeout),
        failsafe_damping=np.array(p.failsafe_damping, dtype=float),
    )


def law_parameters(p: ControllerSettings) -> LawParameters:
    return LawParameters(
        passive_damping=np.array(p.passive_damping, dtype=float),
        skyhook_gain=np.array(p.skyhook_gain, dtype=float),
        groundhook_gain=np.array(p.groundhook_gain, dtype=float),
        lyapunov_zeta=float(p.lyapunov_zeta),
        stiffness=np.array(p.stiffness, dtype=float),
    )


PARAMETERS: ParameterSet[ControllerSettings] = ParameterSet(
    ControllerSettings, node=NODE_NAME, check=_check_thresholds)


# --------------------------------------------------------------------------- node
class ControllerNode(DockNode[ControllerSettings]):
    """Commands the MR dampers and locks from the joint sensors (module docstring)."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME, PARAMETERS)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._law = law_parameters(self.settings)
        self._seq = CaptureSequence(sequence_parameters(self.settings), wall=self._wall())
        self._make_estimator()
        self._arrival = np.full(4, -math.inf)  # steady time of each sensor's latest sample
        self._omega = SampleHistory()  # base angular rate (base_link axes) by stamp
        self._omega_arrival = -math.inf
        self._lock_feedback: np.ndarray | None = None
        self._feedback_arrival = -math.inf
        self._last: Any = None  # last command published

        self._pub_cmd = self.create_publisher(DamperCommand, topics.DAMPER_COMMAND, COMMAND_QOS)
        self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)
        for i, name in enumerate(topics.ENCODERS):
            self.create_subscription(EncoderReading, name,
                                     lambda m, i=i: self._on_encoder(i, m), SENSOR_QOS)
        self.create_subscription(LinearDisplacement, topics.SLIDE_DISPLACEMENT,
                                 self._on_displacement, SENSOR_QOS)
        self._sub_odom: Any = None  # only while a law uses the base rate
        self._sub_state: Any = None  # only while LOCKING or CAPTURED
        self._update_subscriptions()
        self.create_service(Trigger, RELEASE_LOCKS, self._on_release)

        self._control_timer = None
        self._watchdog_timer = None
        self._schedule()
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics, clock=self._steady)
        self.get_logger().info(
            f"controller_node ready: mode {self.settings.mode}, {self.settings.rate:g} Hz, phase "
            f"{self._seq.phase.value}; release service {RELEASE_LOCKS}")

    # ----------------------------------------------------------------- set-up helpers
    @staticmethod
    def _wall() -> float:
        """Steady clock [s] (CLOCK_MONOTONIC, as the steady timers; cheaper than Clock.now)."""
        return time.monotonic()

    def _update_subscriptions(self) -> None:
        """Subscribe the base odometry and the lock feedback only while they are used (each
        arrives at the sensor rate: 6 topics instead of 4 would cost a third more CPU)."""
        want_odom = bool(self.settings.use_base_rate) and self.settings.mode in BASE_RATE_MODES
        if want_odom and self._sub_odom is None:
            self._sub_odom = self.create_subscription(Odometry, topics.BASE_ODOM,
                                                      self._on_odometry, SENSOR_QOS)
        elif not want_odom and self._sub_odom is not None:
            self.destroy_subscription(self._sub_odom)
            self._sub_odom = None
            self._omega.clear()
        want_state = self._seq.phase in (Phase.LOCKING, Phase.CAPTURED)
        if want_state and self._sub_state is None:
            self._sub_state = self.create_subscription(DamperState, topics.DAMPER_STATE,
                                                       self._on_damper_state, SENSOR_QOS)
        elif not want_state and self._sub_state is not None:
            self.destroy_subscription(self._sub_state)
            self._sub_state, self._lock_feedback = None, None

    def _make_estimator(self) -> None:
        period = float(self.settings.sensor_period)
        self._est = RateEstimator(
            resolution=DEFAULT_RESOLUTION, bandwidth_hz=float(self.settings.rate_filter_bandwidth),
            noise_std=np.array(self.settings.measurement_noise_std, dtype=float),
            nominal_dt=period, max_gap=MAX_GAP_PERIODS * period)
        self._rate_delay = float(np.mean(self._est.rate_delay))

    def _schedule(self) -> None:
        for timer in (self._control_timer, self._watchdog_timer):
            if timer is not None:
                self.destroy_timer(timer)
        period = 1.0 / float(self.settings.rate)
        self._control_timer = self.create_timer(period, self._on_control)
        self._watchdog_timer = self.create_timer(period, self._on_watchdog, clock=self._steady)

    # ----------------------------------------------------------------- sensors
    def _sample(self, i: int, msg: Any, value: float, resolution: float) -> None:
        if resolution > 0.0 and math.isfinite(resolution):
            self._est.set_resolution(i, resolution)
        self._est.update_one(i, seconds(msg), value)
        self._arrival[i] = self._wall()

    def _on_encoder(self, i: int, msg: EncoderReading) -> None:
        cpr = msg.counts_per_revolution
        self._sample(i, msg, msg.angle, 2.0 * math.pi / cpr if cpr > 0 else 0.0)

    def _on_displacement(self, msg: LinearDisplacement) -> None:
        self._sample(3, msg, msg.displacement, msg.resolution)

    def _on_odometry(self, msg: Odometry) -> None:
        w = msg.twist.twist.angular
        self._omega.push(seconds(msg), (w.x, w.y, w.z))
        self._omega_arrival = self._wall()

    def _on_damper_state(self, msg: DamperState) -> None:
        if len(msg.lock_state) == 4:
            self._lock_feedback = np.array(msg.lock_state) == DamperState.LOCK_ENGAGED
            self._feedback_arrival = self._wall()

    def _fresh(self, arrival: float) -> bool:
        return self._wall() - arrival <= float(self.settings.sensor_timeout)

    # ----------------------------------------------------------------- control
    def _base_rate(self, t: float | None = None) -> np.ndarray | None:
        """Base angular rate at time t (default: latest), None if not used or stale.

        Read at the joint rate estimate's delay behind t, so that the carrier rate and
        the joint rate refer to the same instant (their ratio is what skyhook and
        groundhook use)."""
        if not (self.settings.use_base_rate and len(self._omega)
                and self._fresh(self._omega_arrival)):
            return None
        if t is None:
            return self._omega.at(self._omega.latest_stamp)
        return self._omega.at(t - float(self._rate_delay))

    def _law_now(self) -> tuple[float, np.ndarray, np.ndarray] | None:
        """(t, joint rates, law output) at the newest sample, or None before every joint
        has been measured."""
        if not np.all(np.isfinite(self._est.stamp)):
            return None
        t = float(np.max(self._est.stamp))
        q, qd = self._est.predict(t)
        carrier = carrier_rates(q, qd, self._base_rate(t))
        return t, qd, command(self.settings.mode, q, qd, carrier, self._law)

    def _on_control(self) -> None:
        now = self._law_now()
        if self._seq.phase is Phase.FAILSAFE or now is None:
            return  # the watchdog commands the fail-safe state; nothing measured yet
        t, qd, law = now
        feedback = self._lock_feedback if self._fresh(self._feedback_arrival) else None
        before = self._seq.phase
        cmd = self._seq.step(t, qd, law, passive=self.settings.mode in PASSIVE_MODES,
                             locks_engaged=feedback)
        self._publish(cmd)
        if cmd.phase is not before:
            self._phase_changed(before)

    def _on_watchdog(self) -> None:
        before = self._seq.phase
        if self._seq.watchdog(self._wall(), self._arrival):
            self._phase_changed(before)
        if self._seq.phase is Phase.FAILSAFE:
            self._publish(self._seq.command(MR_DAMPING_OFF))

    def _publish(self, cmd: Any) -> None:
        msg = DamperCommand(damping=cmd.damping.tolist(), lock=list(cmd.lock))
        msg.header.stamp = self.get_clock().now().to_msg()
        self._pub_cmd.publish(msg)
        self._last = cmd

    def _phase_changed(self, before: Phase) -> None:
        ph, reason = self._seq.phase, self._seq.reason
        text = f"{before.value} -> {ph.value}: {reason}"
        self._update_subscriptions()
        if ph is Phase.FAILSAFE:
            self.get_logger().warning(
                f"{text}; commanding failsafe_damping [{_fmt(self._seq.params.failsafe_damping)}]"
                f" with the locks held as they were {list(self._seq.locks)}")
        else:
            self.get_logger().info(text)
        self._publish_diagnostics()

    # ----------------------------------------------------------------- diagnostics
    def _publish_diagnostics(self) -> None:
        seq, mode = self._seq, self.settings.mode
        status = DiagnosticStatus(name=f"{NODE_NAME}: capture sequence",
                                  hardware_id="dock_controller")
        base_missing = (mode in BASE_RATE_MODES and self.settings.use_base_rate
                        and self._base_rate() is None)
        if seq.phase is Phase.FAILSAFE:
            status.level = DiagnosticStatus.WARN
            status.message = (f"FAILSAFE: {seq.reason}; failsafe_damping, locks held "
                              f"{list(seq.locks)}")
        elif base_missing:
            status.level = DiagnosticStatus.WARN
            status.message = (f"{seq.phase.value}: mode {mode} without a base rate from "
                              f"{topics.BASE_ODOM} (taken as zero)")
        else:
            status.level = DiagnosticStatus.OK
            status.message = f"{seq.phase.value}: {seq.reason}"
        q, qd = self._est.predict()
        last = self._last
        age = seq.sensor_age(self._wall(), self._arrival)
        status.values = [KeyValue(key=k, value=v) for k, v in (
            ("phase", seq.phase.value),
            ("mode", mode),
            ("damping", _fmt(last.damping) if last is not None else ""),
            ("lock", " ".join(str(b).lower() for b in last.lock) if last is not None else ""),
            ("joint_positions", _fmt(q)),
            ("joint_rates", _fmt(qd)),
            ("sensor_age_s", _fmt(np.minimum(age, 1e9))),
            ("base_rate", "unused" if self._sub_odom is None else
             "fresh" if self._base_rate() is not None else "missing"),
            ("lock_feedback", "not monitored" if self._sub_state is None else
             "none" if self._lock_feedback is None else
             " ".join(str(bool(b)).lower() for b in self._lock_feedback)),
            ("transitions", str(len(seq.transitions))),
        )]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._pub_diag.publish(msg)

    # ----------------------------------------------------------------- services
    def _on_release(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        before = self._seq.phase
        response.success, response.message = self._seq.request_release()
        now = self._law_now()
        if now is not None or self._seq.phase is Phase.FAILSAFE:  # the locks open now
            law = now[2] if now is not None else MR_DAMPING_OFF
            self._publish(self._seq.command(law, passive=self.settings.mode in PASSIVE_MODES))
        if self._seq.phase is not before:
            self._phase_changed(before)
        self.get_logger().info(f"release_locks: {response.message}")
        return response

    # ----------------------------------------------------------------- parameters
    def on_parameters_changed(self, changed: frozenset[str], before: ControllerSettings) -> None:
        self._law = law_parameters(self.settings)
        self._seq.params = sequence_parameters(self.settings)
        if changed & {"rate_filter_bandwidth", "sensor_period", "measurement_noise_std"}:
            self._make_estimator()
        if changed & {"mode", "use_base_rate"}:
            self._update_subscriptions()
        if "rate" in changed:
            self._schedule()
        self.get_logger().info(f"parameters applied: {sorted(changed)} (mode {self.settings.mode})")


def main(args: list[str] | None = None) -> int:
    """Entry point: init, spin, clean exit on Ctrl-C or SIGTERM (exit code 0); exit code 2
    for invalid parameters."""
    return run_node(ControllerNode, args, name=NODE_NAME, parameters=PARAMETERS)


if __name__ == "__main__":
    sys.exit(main())
