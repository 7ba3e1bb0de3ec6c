"""The controller as one pure object (no rclpy): sensor samples in, DamperCommand out.

:class:`ControllerCore` is what ``controller_node`` hosts on ROS topics and what
:mod:`dock_controller.closed_loop` hosts in process next to the simulator: the same
code on both sides, so an offline run and a node run give the same commands. It
combines the three pure cores:

* :class:`dock_controller.rate_estimator.RateEstimator`: joint positions and rates
  from the quantised encoders and the Slide-Z sensor (Kalman filter);
* :func:`dock_controller.control_laws.command`: the selected law, fed with the base
  angular rate (the spacecraft's gyro) read at the rate estimate's delay;
* :class:`dock_controller.capture_sequence.CaptureSequence`: STANDBY → BUFFERING →
  STABILISING → LOCKING → CAPTURED, RELEASED, FAILSAFE.

Inputs (SI, radians): :meth:`joint_sample` (encoder angle or slide displacement with
its resolution and stamp), :meth:`base_rate_sample` (base angular velocity in
base_link axes, ``twist.angular`` of the base odometry), :meth:`lock_state_sample`
(DamperState ``lock_state`` codes). Every input also takes ``now``, the host's
freshness clock: the steady clock in a free-running node, the sensor stamps
(simulated time) in lock-step and offline, where a pause of the simulation is not a
sensor failure. Output: :meth:`tick` at each control tick, a :class:`CoreCommand`
with the content of dock_msgs/DamperCommand and the stamp of the sample it answers.

Settings: the controller_node parameter values by name (``controller_node``'s
parameter table is where they are declared with units and checks);
:func:`law_parameters` and :func:`sequence_parameters` turn them into the cores'
parameter objects.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dock_common.paper_tables import MR_DAMPING_OFF
from reference.python_controller.capture_sequence import (
    LOCKED_PHASES,
    CaptureSequence,
    Command,
    Phase,
    SequenceParameters,
)
from reference.python_controller.control_laws import (
    BASE_RATE_MODES,
    PASSIVE_MODES,
    LawParameters,
    carrier_rates,
    command,
)
from reference.python_controller.rate_estimator import (
    DEFAULT_RESOLUTION,
    RateEstimator,
    SampleHistory,
)
from reference.python_controller.swing_capture import SwingParameters

Vec = NDArray[np.float64]

#: A gap longer than this many nominal sensor periods restarts a joint's rate filter.
MAX_GAP_PERIODS = 10.0
#: DamperState.LOCK_ENGAGED (dock_msgs), the code of a lock that holds.
LOCK_ENGAGED = 2

#: Settings that rebuild the rate estimator when changed.
ESTIMATOR_SETTINGS = frozenset({"rate_filter_bandwidth", "sensor_period", "measurement_noise_std"})


def sequence_parameters(values: Mapping[str, Any]) -> SequenceParameters:
    """The capture sequence's parameters from the controller settings."""
    return SequenceParameters(
        collision_rate=np.array(values["collision_rate_threshold"], dtype=float),
        buffer_time=float(values["buffer_time"]),
        lock_rate=np.array(values["lock_rate_threshold"], dtype=float),
        hold_time=float(values["hold_time"]),
        lock_engage_time=float(values["lock_engage_time"]),
        auto_lock=bool(values["auto_lock"]),
        sensor_timeout=float(values["sensor_timeout"]),
        failsafe_damping=np.array(values["failsafe_damping"], dtype=float),
        lock_strategy=str(values.get("lock_strategy", "rate")),
        swing=swing_parameters(values),
    )


def swing_parameters(values: Mapping[str, Any]) -> SwingParameters:
    """The swing-timed capture's parameters from the controller settings."""
    default = SwingParameters()

    def get(name: str, fallback: Any) -> Any:
        return np.array(values[name], dtype=float) if name in values else fallback

    return SwingParameters(
        stiffness=get("stiffness", default.stiffness),
        slip_torque=get("lock_slip_torque", default.slip_torque),
        brake_damping=get("swing_brake_damping", default.brake_damping),
        lead_time=float(values.get("swing_lead_time", default.lead_time)),
        offset_tolerance=get("swing_offset_tolerance", default.offset_tolerance),
    )


def law_parameters(values: Mapping[str, Any]) -> LawParameters:
    """The control laws' parameters from the controller settings."""
    return LawParameters(
        passive_damping=np.array(values["passive_damping"], dtype=float),
        skyhook_gain=np.array(values["skyhook_gain"], dtype=float),
        groundhook_gain=np.array(values["groundhook_gain"], dtype=float),
        lyapunov_zeta=float(values["lyapunov_zeta"]),
        stiffness=np.array(values["stiffness"], dtype=float),
    )


@dataclass(frozen=True)
class CoreCommand:
    """The content of one dock_msgs/DamperCommand.

    Attributes:
        damping: (4,) coefficients [N·m·s/rad ×3, N·s/m], inside the MR range.
        lock: 4 bools, clutches Gyro-X/Y/Z and brake slide (True = engage).
        phase: the capture-sequence phase that produced it.
        sensor_stamp: stamp [s] of the newest joint sample it answers (None: not an
            answer to a sample, e.g. the fail-safe command on the steady clock).
    """

    damping: Vec
    lock: tuple[bool, bool, bool, bool]
    phase: Phase
    sensor_stamp: float | None


class ControllerCore:
    """The controller (module docstring): feed samples, call :meth:`tick`.

    Args:
        values: controller settings by parameter name (all of controller_node's).
        now: the freshness clock at construction [s]; a sensor that never delivered
            counts as silent since then.
    """

    def __init__(self, values: Mapping[str, Any], now: float = 0.0) -> None:
        self.values: dict[str, Any] = dict(values)
        self.law = law_parameters(self.values)
        self.sequence = CaptureSequence(sequence_parameters(self.values), wall=now)
        self._make_estimator()
        self.arrival = np.full(4, -math.inf)  # freshness clock of each sensor's latest sample
        self.omega = SampleHistory()  # base angular rate (base_link axes) by stamp
        self._omega_arrival = -math.inf
        self._lock_feedback: NDArray[np.bool_] | None = None
        self._feedback_arrival = -math.inf
        self.last: CoreCommand | None = None  # last command returned

    # ----------------------------------------------------------------- settings
    def _make_estimator(self) -> None:
        period = float(self.values["sensor_period"])
        self.estimator = RateEstimator(
            resolution=DEFAULT_RESOLUTION,
            bandwidth_hz=float(self.values["rate_filter_bandwidth"]),
            noise_std=np.array(self.values["measurement_noise_std"], dtype=float),
            nominal_dt=period,
            max_gap=MAX_GAP_PERIODS * period,
        )
        self.rate_delay = float(np.mean(self.estimator.rate_delay))

    def configure(self, changed: Mapping[str, Any]) -> None:
        """Apply changed settings (already validated) from the next tick on."""
        self.values.update(changed)
        self.law = law_parameters(self.values)
        self.sequence.params = sequence_parameters(self.values)
        if ESTIMATOR_SETTINGS & set(changed):
            self._make_estimator()
        if "mode" in changed or "use_base_rate" in changed:
            if not self.uses_base_rate:
                self.omega.clear()

    @property
    def mode(self) -> str:
        return str(self.values["mode"])

    @property
    def passive(self) -> bool:
        return self.mode in PASSIVE_MODES

    @property
    def uses_base_rate(self) -> bool:
        """The mode's law uses the base rate (and ``use_base_rate`` is on)."""
        return bool(self.values["use_base_rate"]) and self.mode in BASE_RATE_MODES

    @property
    def wants_lock_feedback(self) -> bool:
        """The lock feedback (DamperState) is used in this phase."""
        swinging = self.sequence.params.lock_strategy == "swing" and self.sequence.phase in (
            Phase.BUFFERING,
            Phase.STABILISING,
        )
        return swinging or self.sequence.phase in LOCKED_PHASES

    @property
    def phase(self) -> Phase:
        return self.sequence.phase

    # ----------------------------------------------------------------- inputs
    def joint_sample(
        self, joint: int, t: float, value: float, resolution: float, now: float
    ) -> None:
        """One encoder angle [rad] or slide displacement [m] stamped t [s]."""
        if resolution > 0.0 and math.isfinite(resolution):
            self.estimator.set_resolution(joint, resolution)
        self.estimator.update_one(joint, t, value)
        self.arrival[joint] = now

    def base_rate_sample(self, t: float, omega: ArrayLike, now: float) -> None:
        """The base angular velocity (3,) [rad/s] in base_link axes, stamped t."""
        self.omega.push(t, omega)
        self._omega_arrival = now

    def lock_state_sample(self, lock_state: ArrayLike, now: float) -> None:
        """DamperState ``lock_state`` (4 codes); others than 4 values are ignored."""
        codes = np.asarray(lock_state).reshape(-1)
        if codes.size == 4:
            self._lock_feedback = codes == LOCK_ENGAGED
            self._feedback_arrival = now

    @property
    def lock_feedback(self) -> NDArray[np.bool_] | None:
        """The latest lock feedback (True = engaged), None if none."""
        return self._lock_feedback

    def clear_lock_feedback(self) -> None:
        """Forget the lock feedback (a host that stopped receiving it)."""
        self._lock_feedback = None

    def fresh(self, arrival: float, now: float) -> bool:
        return now - arrival <= float(self.values["sensor_timeout"])

    # ----------------------------------------------------------------- outputs
    def base_rate(self, now: float, t: float | None = None) -> Vec | None:
        """Base angular rate at time t (default: latest), None if unused or stale.

        Read at the joint rate estimate's delay behind t, so that the carrier rate and
        the joint rate refer to the same instant (their ratio is what skyhook and
        groundhook use)."""
        if not (
            self.values["use_base_rate"]
            and len(self.omega)
            and self.fresh(self._omega_arrival, now)
        ):
            return None
        if t is None:
            return self.omega.at(self.omega.latest_stamp)
        return self.omega.at(t - self.rate_delay)

    def law_now(self, now: float) -> tuple[float, Vec, Vec] | None:
        """(t, joint rates, law output) at the newest sample, or None before every
        joint has been measured."""
        state = self._estimates(now)
        return None if state is None else (state[0], state[2], state[3])

    def _estimates(self, now: float) -> tuple[float, Vec, Vec, Vec] | None:
        """(t, joint positions, joint rates, law output) at the newest sample."""
        est = self.estimator
        if not np.all(np.isfinite(est.stamp)):
            return None
        t = float(np.max(est.stamp))
        q, qd = est.predict(t)
        carrier = carrier_rates(q, qd, self.base_rate(now, t))
        return t, q, qd, command(self.mode, q, qd, carrier, self.law)

    def _out(self, cmd: Command, stamp: float | None) -> CoreCommand:
        self.last = CoreCommand(cmd.damping, cmd.lock, cmd.phase, stamp)
        return self.last

    def tick(self, now: float) -> CoreCommand | None:
        """The control tick: the command for the newest samples, or None (nothing
        measured yet, or FAILSAFE: then :meth:`failsafe_command` is what to send)."""
        state = self._estimates(now)
        if self.sequence.phase is Phase.FAILSAFE or state is None:
            return None
        t, q, qd, law = state
        feedback = (
            self._lock_feedback
            if self.wants_lock_feedback and self.fresh(self._feedback_arrival, now)
            else None
        )
        before = self.sequence.phase
        cmd = self.sequence.step(t, qd, law, passive=self.passive, locks_engaged=feedback, q=q)
        if self.sequence.phase is not before and not self.wants_lock_feedback:
            self._lock_feedback = None
        return self._out(cmd, t)

    def watchdog(self, now: float) -> bool:
        """Sensor timeout check on the freshness clock; True when the phase changed."""
        return self.sequence.watchdog(now, self.arrival)

    def failsafe_command(self) -> CoreCommand:
        """The command of FAILSAFE (no sample answered)."""
        return self._out(self.sequence.command(MR_DAMPING_OFF), None)

    def sensor_age(self, now: float) -> Vec:
        return self.sequence.sensor_age(now, self.arrival)

    def release(self, now: float) -> tuple[bool, str, CoreCommand | None]:
        """Release the clutches and the brake: (accepted, message, command to send now)."""
        ok, message = self.sequence.request_release()
        state = self.law_now(now)
        out = None
        if state is not None or self.sequence.phase is Phase.FAILSAFE:  # locks open now
            law = state[2] if state is not None else MR_DAMPING_OFF
            out = self._out(
                self.sequence.command(law, passive=self.passive),
                state[0] if state is not None else None,
            )
        return ok, message, out
