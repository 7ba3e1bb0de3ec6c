"""controller_node: semi-active control of the four MR dampers and the clutch/brake locks.

A thin rclpy host of :class:`dock_controller.controller_core.ControllerCore`, the
controller that :mod:`dock_controller.closed_loop` also runs offline. The core combines
:mod:`dock_controller.rate_estimator` (joint rates from the quantised sensors),
:mod:`dock_controller.control_laws` (passive presets and semi-active laws) and
:mod:`dock_controller.capture_sequence` (STANDBY → BUFFERING → STABILISING → LOCKING →
CAPTURED, RELEASED on request, FAILSAFE on sensor loss). It uses the sensor topics
alone, SI units and radians:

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
* publishes diagnostic_msgs/DiagnosticArray on ``/diagnostics`` at 1 Hz, at every
  phase change and, in lock-step, at the first sample answered (the phase a run starts
  from): OK, or WARN in FAILSAFE (and when a law that needs the base rate has
  none), with the phase, mode, command and estimates as key/values; stamped with the
  node's clock, in lock-step with the stamp of the samples last answered;
* serves std_srvs/Trigger ``/dock/release_locks`` (RELEASED: clutches and brake
  released).

``step_mode: lockstep`` (next to a sim_node in lock-step, with ``use_sim_time``): all
six inputs are subscribed from the start (reliable), and once every input the next tick
uses has arrived for one stamp (:meth:`ControllerNode._awaited`: the four joint sensors;
the base odometry while the law uses the base rate; the damper state while the phase
uses the lock feedback, and in FAILSAFE) the node answers it with one DamperCommand
whose ``sensor_stamp`` and header stamp are that stamp. The inputs it does not await are
still taken as they come (each topic's samples arrive in order, so a later wait for one
finds all its earlier samples in). No timers command, and ``sensor_timeout`` counts
simulated time between samples (a paused simulation is not a sensor failure).

Every parameter is declared once in :data:`PARAMETERS` with description, range and
check; invalid values are refused with the reason, at start-up (exit code 2) and at
run time. ``mode`` and every other parameter can be changed while running.

``mechanism_file`` (docs/mechanism.md): the mechanism controlled, '' for the paper's.
Its Table 2 body gives the linearised joint inertias, its MR range the clip of every
command (off-state, maximum), and it gives the defaults of the parameters in
:data:`~dock_controller.controller_settings.MECHANISM_DEFAULTS` (springs, critical
damping, lock slip torques, the swing's brake damping): at start-up those not given,
and when the file is set at run time (``ros2 param set``) those still at the previous
file's values, take the file's. A file the model cannot use is refused naming the
element (at start-up exit code 2; at run time the node keeps the one it has).

Run: ``ros2 run dock_controller controller_node --ros-args -p use_sim_time:=true`` or
``python -m dock_controller.controller_node`` (same arguments).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.executors import Executor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from std_srvs.srv import Trigger

from dock_common import topics
from dock_common.node import DockNode, events_executor, single_threaded
from dock_common.node import main as run_node
from dock_common.stamps import seconds
from dock_controller.capture_sequence import Phase
from dock_controller.controller_core import ControllerCore, CoreCommand
from dock_controller.controller_settings import (
    NODE_NAME,
    PARAMETERS,
    ControllerSettings,
    following_mechanism,
    format_values,
    read_mechanism,
)
from dock_msgs.msg import DamperCommand, DamperState, EncoderReading, LinearDisplacement

RELEASE_LOCKS = topics.RELEASE_LOCKS
"""std_srvs/srv/Trigger: release the clutches and the brake."""

SENSOR_QOS = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
"""Sensor subscriptions keep only the newest samples (ROS sensor-data profile): a
controller that falls behind must act on fresh data, not work through a backlog (with a
50-deep reliable queue the commands lagged the motion by up to 0.5 s next to a sim_node
at real_time_factor 5). Lost samples are what the rate estimator's stamps handle."""
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
DIAGNOSTICS_PERIOD_S = 1.0
LOCKSTEP_DEPTH = topics.LOCKSTEP_HISTORY_DEPTH
LOCKSTEP_QOS = QoSProfile(
    depth=LOCKSTEP_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""Lock-step inputs: reliable, every sample is answered (the simulation waits for it);
transient local like sim_node's lock-step publishers, so that samples sent just before
the match still arrive (needs a sim_node in step_mode lockstep)."""

#: Lock-step inputs awaited besides the joint sensors (indices 0..3 of
#: ``ControllerNode._stamps``) per (base rate used, lock feedback used): 4 the base
#: odometry, 5 the damper state.
_AWAITED: dict[tuple[bool, bool], tuple[int, ...]] = {
    (False, False): (),
    (True, False): (4,),
    (False, True): (5,),
    (True, True): (4, 5),
}


# --------------------------------------------------------------------------- node
class ControllerNode(DockNode[ControllerSettings]):
    """Hosts :class:`ControllerCore` on the sensor topics (module docstring)."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME, PARAMETERS)
        self._lockstep = self.settings.step_mode == "lockstep"
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._core = ControllerCore(
            self.settings,
            now=0.0 if self._lockstep else self._wall(),
            mechanism=read_mechanism(self.settings.mechanism_file),
        )
        # lock-step: newest stamp [ns] of each input (4 joints, base odometry, damper
        # state) and the stamp last answered
        self._stamps = [-1] * 6
        self._answered = -1

        # lock-step: a deep reliable history, so that a reader that falls behind (the
        # recorder) still gets every command; a KEEP_LAST 10 writer overwrote unacknowledged
        # commands when the simulation ran ahead of the recorder
        cmd_qos = (
            QoSProfile(depth=LOCKSTEP_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
            if self._lockstep
            else COMMAND_QOS
        )
        self._pub_cmd = self.create_publisher(DamperCommand, topics.DAMPER_COMMAND, cmd_qos)
        self._cmd_msg = DamperCommand()  # refilled by every _publish
        self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)
        qos = LOCKSTEP_QOS if self._lockstep else SENSOR_QOS
        for i, name in enumerate(topics.ENCODERS):
            self.create_subscription(
                EncoderReading, name, lambda m, i=i: self._on_encoder(i, m), qos
            )
        self.create_subscription(
            LinearDisplacement, topics.SLIDE_DISPLACEMENT, self._on_displacement, qos
        )
        self._sub_odom: Any = None  # free: only while a law uses the base rate
        self._sub_state: Any = None  # free: only while LOCKING or CAPTURED
        if self._lockstep:  # every input of every tick, from the start
            self._sub_odom = self.create_subscription(
                Odometry, topics.BASE_ODOM, self._on_odometry, qos
            )
            self._sub_state = self.create_subscription(
                DamperState, topics.DAMPER_STATE, self._on_damper_state, qos
            )
        self._update_subscriptions()
        self.create_service(Trigger, RELEASE_LOCKS, self._on_release)

        self._control_timer = None
        self._watchdog_timer = None
        self._schedule()
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics, clock=self._steady)
        pace = (
            "lockstep: one command per sensor sample"
            if self._lockstep
            else f"{self.settings.rate:g} Hz"
        )
        self.get_logger().info(
            f"controller_node ready: mode {self.settings.mode}, {pace}, phase "
            f"{self._core.phase.value}; mechanism {self._mechanism_name()}; "
            f"release service {RELEASE_LOCKS}"
        )

    # ----------------------------------------------------------------- set-up helpers
    def _mechanism_name(self) -> str:
        return self.settings.mechanism_file or "the paper's"

    @staticmethod
    def _wall() -> float:
        """Steady clock [s] (CLOCK_MONOTONIC, as the steady timers; cheaper than Clock.now)."""
        return time.monotonic()

    def _now(self, stamp: float) -> float:
        """The core's freshness clock: sensor stamps in lock-step, else the steady clock."""
        return stamp if self._lockstep else self._wall()

    def _update_subscriptions(self) -> None:
        """Free mode: subscribe the base odometry and the lock feedback only while they
        are used (each arrives at the sensor rate: 6 topics instead of 4 would cost a
        third more CPU). Lock-step keeps all of them (one sample set per command)."""
        if self._lockstep:
            return
        self._sub_odom = self._subscribed_while(
            self._core.uses_base_rate,
            self._sub_odom,
            (Odometry, topics.BASE_ODOM, self._on_odometry),
            self._core.omega.clear,
        )
        self._sub_state = self._subscribed_while(
            self._core.wants_lock_feedback,
            self._sub_state,
            (DamperState, topics.DAMPER_STATE, self._on_damper_state),
            self._core.clear_lock_feedback,
        )

    def _subscribed_while(
        self,
        want: bool,
        sub: Subscription | None,
        what: tuple[type, str, Callable[[Any], None]],
        on_drop: Callable[[], None],
    ) -> Subscription | None:
        """The subscription to (type, topic, callback) while ``want``: created when
        missing, destroyed (then ``on_drop``, which forgets its samples) when not."""
        if want and sub is None:
            return self.create_subscription(*what, SENSOR_QOS)
        if not want and sub is not None:
            self.destroy_subscription(sub)
            on_drop()
            return None
        return sub

    def _schedule(self) -> None:
        for timer in (self._control_timer, self._watchdog_timer):
            if timer is not None:
                self.destroy_timer(timer)
        self._control_timer = self._watchdog_timer = None
        if self._lockstep:  # the samples drive the ticks
            return
        period = 1.0 / float(self.settings.rate)
        self._control_timer = self.create_timer(period, self._on_control)
        self._watchdog_timer = self.create_timer(period, self._on_watchdog, clock=self._steady)

    # ----------------------------------------------------------------- sensors
    def _input(self, k: int, msg: Any) -> float:
        t = seconds(msg)
        if self._lockstep:
            self._stamps[k] = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        return t

    def _on_encoder(self, i: int, msg: EncoderReading) -> None:
        t = self._input(i, msg)
        cpr = msg.counts_per_revolution
        self._core.joint_sample(
            i, t, msg.angle, 2.0 * math.pi / cpr if cpr > 0 else 0.0, self._now(t)
        )
        self._lockstep_answer()

    def _on_displacement(self, msg: LinearDisplacement) -> None:
        t = self._input(3, msg)
        self._core.joint_sample(3, t, msg.displacement, msg.resolution, self._now(t))
        self._lockstep_answer()

    def _on_odometry(self, msg: Odometry) -> None:
        t = self._input(4, msg)
        w = msg.twist.twist.angular
        self._core.base_rate_sample(t, (w.x, w.y, w.z), self._now(t))
        self._lockstep_answer()

    def _on_damper_state(self, msg: DamperState) -> None:
        t = self._input(5, msg)
        self._core.lock_state_sample(msg.lock_state, self._now(t))
        self._lockstep_answer()

    # ----------------------------------------------------------------- control
    def _lockstep_answer(self) -> None:
        """Lock-step: once every input the tick reads (:meth:`_awaited`) is in for one
        stamp, answer it with one command."""
        if not self._lockstep:
            return
        stamps = self._stamps
        s = stamps[0]
        if s < 0 or s == self._answered or not stamps[1] == stamps[2] == stamps[3] == s:
            return  # the joint sensors first: the cheap test of every callback
        if any(stamps[k] != s for k in self._awaited()):
            return
        first = self._answered < 0
        self._answered = s
        if first:
            # the phase the run starts from, stamped with its first sample: the 1 Hz
            # diagnostics before it may come before or after the recorder matched, so a
            # run's phase list would start with it or not by timing (the offline loop's
            # starts with it at t = 0)
            self._publish_diagnostics()
        t = seconds(s)
        before = self._core.phase
        self._core.watchdog(t)
        cmd = self._core.tick(t)
        if cmd is None:  # FAILSAFE: a sensor missed more than sensor_timeout of sim time
            cmd = self._core.failsafe_command()
        self._publish(cmd, stamp=s)
        if self._core.phase is not before:
            self._phase_changed(before)

    def _awaited(self) -> tuple[int, ...]:
        """Lock-step: the inputs (indices of ``_stamps``) a tick waits for besides the
        four joint sensors: the base odometry while the law uses the base rate; the damper state
        while the phase uses the lock feedback (the tick reads it in the phase it starts
        from) or is FAILSAFE (the watchdog may resume a phase that does). What the tick
        does not read need not hold it up: sim_node publishes it after the joints."""
        core = self._core
        feedback = core.wants_lock_feedback or core.phase is Phase.FAILSAFE
        return _AWAITED[(core.uses_base_rate, feedback)]

    def _on_control(self) -> None:
        before = self._core.phase
        cmd = self._core.tick(self._wall())
        if cmd is None:
            return  # the watchdog commands the fail-safe state; nothing measured yet
        self._publish(cmd)
        if cmd.phase is not before:
            self._phase_changed(before)

    def _on_watchdog(self) -> None:
        before = self._core.phase
        if self._core.watchdog(self._wall()):
            self._phase_changed(before)
        if self._core.phase is Phase.FAILSAFE:
            self._publish(self._core.failsafe_command())

    def _publish(self, cmd: CoreCommand, stamp: int | None = None) -> None:
        """DamperCommand; ``sensor_stamp`` = the sample answered (zero for none). In
        lock-step the header stamp is that sample's stamp too (the simulation waits at
        that instant). One message object, refilled (publish serialises it at once):
        building a new one cost about 45 µs of every lock-step answer."""
        msg = self._cmd_msg
        msg.damping = cmd.damping.tolist()
        msg.lock = list(cmd.lock)
        sec = nanosec = 0
        if cmd.sensor_stamp is not None:
            ns = round(cmd.sensor_stamp * 1e9) if stamp is None else stamp
            sec, nanosec = divmod(ns, 1_000_000_000)
        msg.sensor_stamp.sec, msg.sensor_stamp.nanosec = sec, nanosec
        if stamp is not None:
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        else:
            msg.header.stamp = self.get_clock().now().to_msg()
        self._pub_cmd.publish(msg)

    def _phase_changed(self, before: Phase) -> None:
        seq = self._core.sequence
        ph, reason = seq.phase, seq.reason
        text = f"{before.value} -> {ph.value}: {reason}"
        self._update_subscriptions()
        if ph is Phase.FAILSAFE:
            self.get_logger().warning(
                f"{text}; commanding failsafe_damping "
                f"[{format_values(seq.params.failsafe_damping)}]"
                f" with the locks held as they were {list(seq.locks)}"
            )
        else:
            self.get_logger().info(text)
        self._publish_diagnostics()

    # ----------------------------------------------------------------- diagnostics
    def _publish_diagnostics(self) -> None:
        core, mode = self._core, self.settings.mode
        seq = core.sequence
        now = seconds(self._answered) if self._lockstep else self._wall()
        status = DiagnosticStatus(
            name=f"{NODE_NAME}: capture sequence", hardware_id="dock_controller"
        )
        base_missing = core.uses_base_rate and core.base_rate(now) is None
        if seq.phase is Phase.FAILSAFE:
            status.level = DiagnosticStatus.WARN
            status.message = (
                f"FAILSAFE: {seq.reason}; failsafe_damping, locks held {list(seq.locks)}"
            )
        elif base_missing:
            status.level = DiagnosticStatus.WARN
            status.message = (
                f"{seq.phase.value}: mode {mode} without a base rate from "
                f"{topics.BASE_ODOM} (taken as zero)"
            )
        else:
            status.level = DiagnosticStatus.OK
            status.message = f"{seq.phase.value}: {seq.reason}"
        q, qd = core.estimator.predict()
        last = core.last
        age = core.sensor_age(now)
        status.values = [
            KeyValue(key=k, value=v)
            for k, v in (
                ("phase", seq.phase.value),
                ("mode", mode),
                ("step_mode", self.settings.step_mode),
                ("damping", format_values(last.damping) if last is not None else ""),
                ("lock", " ".join(str(b).lower() for b in last.lock) if last is not None else ""),
                ("joint_positions", format_values(q)),
                ("joint_rates", format_values(qd)),
                ("sensor_age_s", format_values(np.minimum(age, 1e9))),
                (
                    "base_rate",
                    "unused"
                    if self._sub_odom is None
                    else "fresh"
                    if core.base_rate(now) is not None
                    else "missing",
                ),
                (
                    "lock_feedback",
                    "not monitored"
                    if not core.wants_lock_feedback
                    else "none"
                    if core.lock_feedback is None
                    else " ".join(str(bool(b)).lower() for b in core.lock_feedback),
                ),
                ("transitions", str(len(seq.transitions))),
            )
        ]
        msg = DiagnosticArray(status=[status])
        if self._lockstep and self._answered >= 0:
            # the stamp of the samples last answered: a phase change is stamped with the
            # tick that made it, whether or not that tick's /clock is in yet (sim_node
            # publishes /clock after the controller's inputs)
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(self._answered, 1_000_000_000)
        else:
            msg.header.stamp = self.get_clock().now().to_msg()
        self._pub_diag.publish(msg)

    # ----------------------------------------------------------------- services
    def _on_release(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        before = self._core.phase
        now = seconds(self._answered) if self._lockstep else self._wall()
        response.success, response.message, cmd = self._core.release(now)
        if cmd is not None:  # the locks open now
            self._publish(cmd)
        if self._core.phase is not before:
            self._phase_changed(before)
        self.get_logger().info(f"release_locks: {response.message}")
        return response

    # ----------------------------------------------------------------- parameters
    def following(
        self, changed: Mapping[str, Any], before: Mapping[str, Any], given: frozenset[str]
    ) -> dict[str, Any]:
        """The mechanism defaults that follow mechanism_file (module docstring)."""
        if "mechanism_file" not in changed:
            return {}
        return following_mechanism(before, str(changed["mechanism_file"]), given)

    def on_parameters_changed(self, changed: frozenset[str], before: ControllerSettings) -> None:
        mechanism = None
        if "mechanism_file" in changed:
            mechanism = read_mechanism(self.settings.mechanism_file)
            self.get_logger().info(f"mechanism: {self._mechanism_name()}")
        self._core.configure(self.settings, mechanism=mechanism)
        if changed & {"mode", "use_base_rate"}:
            self._update_subscriptions()
        if "rate" in changed:
            self._schedule()
        self.get_logger().info(f"parameters applied: {sorted(changed)} (mode {self.settings.mode})")


def executor(node: ControllerNode) -> Executor:
    """lockstep: rclpy's EventsExecutor (one callback per message, each tick waits for the
    other node; dock_common.node.events_executor); free: SingleThreadedExecutor."""
    lockstep = node.settings.step_mode == "lockstep"
    return events_executor(node) if lockstep else single_threaded(node)


def main(args: list[str] | None = None) -> int:
    """Entry point: init, spin, clean exit on Ctrl-C or SIGTERM (exit code 0); exit code 2
    for invalid parameters."""
    return run_node(ControllerNode, args, name=NODE_NAME, parameters=PARAMETERS, executor=executor)


if __name__ == "__main__":
    sys.exit(main())
