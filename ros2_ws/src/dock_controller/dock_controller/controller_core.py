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

Settings: the typed :class:`~dock_controller.controller_settings.ControllerSettings`
(controller_node's parameters, declared once with units and checks in
:data:`~dock_controller.controller_settings.PARAMETERS`); :func:`law_parameters` and
:func:`sequence_parameters` turn it into the cores' parameter objects. The plant's
mechanism (dock_sim.description.Mechanism, default the paper's) gives the MR damper
range, the linearised model (the Lyapunov law's inertias) and the swing rule's return
damping (the settings' defaults follow it: controller_settings.MECHANISM_DEFAULTS).

Compiled: every input and the tick are calls of :mod:`dock_controller.controller_kernel`
on the core's two packed arrays, :attr:`ControllerCore.st` (state) and
:attr:`ControllerCore.par` (parameters, rebuilt by :meth:`ControllerCore.configure`);
:mod:`dock_controller.fused_loop` runs the same kernels inside the compiled rollout.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import typeof
from numpy.typing import ArrayLike, NDArray

from dock_controller import controller_kernel as K
from dock_controller import laws
from dock_controller.capture_sequence import (
    CaptureSequence,
    Command,
    Phase,
    SequenceParameters,
)
from dock_controller.control_laws import (
    LawParameters,
    linearised_inertia,
    pack_law,
)
from dock_controller.rate_estimator import DEFAULT_RESOLUTION, RateEstimator, SampleHistory
from dock_controller.swing_capture import SwingParameters

if TYPE_CHECKING:
    from dock_controller.controller_settings import ControllerSettings
    from dock_sim.description import Mechanism

Vec = NDArray[np.float64]

#: A gap longer than this many nominal sensor periods restarts a joint's rate filter.
MAX_GAP_PERIODS = 10.0
#: DamperState.LOCK_ENGAGED (dock_msgs), the code of a lock that holds.
LOCK_ENGAGED = 2

#: Settings that rebuild the rate estimator when changed.
ESTIMATOR_SETTINGS = frozenset({"rate_filter_bandwidth", "sensor_period", "measurement_noise_std"})


def compiled_overload(kernel: Any, *example: Any) -> Callable[..., Any]:
    """The compiled overload of the numba kernel for the types of ``example``: called
    directly, it skips the dispatcher's typing of every argument at every call, which
    for a CompiledLaw (a ``FunctionType`` found by numba's Python ``typeof``) costs
    more than the tick itself. Same machine code as ``kernel(*args)``; the caller
    passes arguments of exactly these types (float64 C arrays, floats)."""
    return kernel.compile(tuple(typeof(a) for a in example))


def sequence_parameters(
    settings: ControllerSettings, mechanism: Mechanism | None = None
) -> SequenceParameters:
    """The capture sequence's parameters from the controller settings (the swing
    rule's defaults from ``mechanism``, see :func:`swing_parameters`)."""
    return SequenceParameters(
        collision_rate=np.array(settings.collision_rate_threshold, dtype=float),
        buffer_time=float(settings.buffer_time),
        lock_rate=np.array(settings.lock_rate_threshold, dtype=float),
        hold_time=float(settings.hold_time),
        lock_engage_time=float(settings.lock_engage_time),
        auto_lock=bool(settings.auto_lock),
        sensor_timeout=float(settings.sensor_timeout),
        failsafe_damping=np.array(settings.failsafe_damping, dtype=float),
        lock_strategy=str(settings.lock_strategy),
        swing=swing_parameters(settings, mechanism),
    )


def swing_parameters(
    settings: ControllerSettings, mechanism: Mechanism | None = None
) -> SwingParameters:
    """The swing-timed capture's parameters from the controller settings; the return
    damping comes from ``mechanism`` (its MR off-state) or, without one, from
    dock_common.paper_tables (the other defaults are those of the settings, which
    follow the mechanism: controller_settings.MECHANISM_DEFAULTS)."""
    off = SwingParameters().return_damping if mechanism is None else mechanism.damping_off
    return SwingParameters(
        stiffness=np.array(settings.stiffness, dtype=float),
        slip_torque=np.array(settings.lock_slip_torque, dtype=float),
        brake_damping=np.array(settings.swing_brake_damping, dtype=float),
        lead_time=float(settings.swing_lead_time),
        offset_tolerance=np.array(settings.swing_offset_tolerance, dtype=float),
        return_damping=off,
    )


def law_parameters(
    settings: ControllerSettings, mechanism: Mechanism | None = None
) -> LawParameters:
    """The control laws' parameters from the controller settings: every law's own
    parameters (the settings fields that dock_controller.laws.parameters() declares)
    and the linearised model's springs; the MR range and the linearised inertias from
    ``mechanism`` (default: dock_common.paper_tables)."""
    extra: dict[str, Any] = {}
    if mechanism is not None:
        extra = {
            "damping_off": mechanism.damping_off,
            "damping_max": mechanism.damping_max,
            "inertia": linearised_inertia(mechanism.body),
        }
    own = {p.name: getattr(settings, p.name) for p in laws.parameters()}
    return LawParameters(stiffness=settings.stiffness, **own, **extra)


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
        settings: the controller settings (controller_node's parameters, validated:
            controller_settings.PARAMETERS).
        now: the freshness clock at construction [s]; a sensor that never delivered
            counts as silent since then.
        mechanism: the plant's mechanism (dock_sim.description.Mechanism: MR range,
            linearised model, swing defaults); None: the paper's.

    Attributes:
        st: (controller_kernel.N_STATE,) the packed controller state.
        par: (controller_kernel.N_PAR,) the packed parameters.
        law_fn: the mode's compiled law (dock_controller.laws.CompiledLaw), passed to
            the kernels with st and par (through :func:`compiled_overload`: one
            specialisation for every law, resolved when the law is set).
    """

    def __init__(
        self, settings: ControllerSettings, now: float = 0.0, mechanism: Mechanism | None = None
    ) -> None:
        self.settings = settings
        self.mechanism = mechanism
        self.st = K.new_state(float(now))
        self.par = np.zeros(K.N_PAR)
        self.law = law_parameters(settings, mechanism)
        self.sequence = CaptureSequence(
            sequence_parameters(settings, mechanism), wall=now, state=self.st, par=self.par
        )
        self._pack_law()
        self._make_estimator()
        self.omega = SampleHistory(K.HISTORY, state=self.st)  # base rate, base_link axes
        self.last: CoreCommand | None = None  # last command returned

    # ----------------------------------------------------------------- settings
    def _pack_law(self) -> None:
        pack_law(self.par, self.mode, self.law)
        self.law_fn = laws.compiled(self.mode)  # the kernels' first-class law
        self._resolve_kernels()
        self.par[K.P_USE_BASE_RATE] = 1.0 if self.settings.use_base_rate else 0.0

    def _resolve_kernels(self) -> None:
        """The law-taking kernels' compiled overloads for law_fn, st and par."""
        v = np.empty(4)
        self._core_tick = compiled_overload(K.core_tick, self.law_fn, self.st, self.par, 0.0)
        self._core_estimates = compiled_overload(
            K.core_estimates, self.law_fn, self.st, self.par, 0.0, v, v, v
        )

    def __getstate__(self) -> dict[str, Any]:
        """Picklable: the compiled overloads are resolved again where it is loaded."""
        state = dict(self.__dict__)
        del state["_core_tick"], state["_core_estimates"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._resolve_kernels()

    def _make_estimator(self) -> None:
        period = float(self.settings.sensor_period)
        self.estimator = RateEstimator(
            resolution=DEFAULT_RESOLUTION,
            bandwidth_hz=float(self.settings.rate_filter_bandwidth),
            noise_std=np.array(self.settings.measurement_noise_std, dtype=float),
            nominal_dt=period,
            max_gap=MAX_GAP_PERIODS * period,
            state=self.st,
            par=self.par,
        )
        self.rate_delay = float(np.mean(self.estimator.rate_delay))
        self.par[K.P_RATE_DELAY] = self.rate_delay

    def configure(self, settings: ControllerSettings, mechanism: Mechanism | None = None) -> None:
        """Apply new settings (already validated) and, if given, another mechanism, from
        the next tick on."""
        changed = {
            f.name
            for f in fields(settings)  # type: ignore[arg-type]
            if getattr(settings, f.name) != getattr(self.settings, f.name)
        }
        self.settings = settings
        if mechanism is not None:
            self.mechanism = mechanism
        self.law = law_parameters(settings, self.mechanism)
        self.sequence.params = sequence_parameters(settings, self.mechanism)
        self._pack_law()
        if ESTIMATOR_SETTINGS & set(changed):
            self._make_estimator()
        if "mode" in changed or "use_base_rate" in changed:
            if not self.uses_base_rate:
                self.omega.clear()

    @property
    def mode(self) -> str:
        return str(self.settings.mode)

    @property
    def passive(self) -> bool:
        return laws.get(self.mode).passive

    @property
    def uses_base_rate(self) -> bool:
        """The mode's law uses the base rate (and ``use_base_rate`` is on)."""
        return bool(self.settings.use_base_rate) and laws.get(self.mode).base_rate

    @property
    def wants_lock_feedback(self) -> bool:
        """The lock feedback (DamperState) is used in this phase."""
        return bool(K.wants_lock_feedback(self.st, self.par))

    @property
    def phase(self) -> Phase:
        return self.sequence.phase

    @property
    def arrival(self) -> Vec:
        """(4,) freshness clock of each joint sensor's latest sample (-inf: none)."""
        return self.st[K.S_ARRIVAL : K.S_ARRIVAL + 4]

    # ----------------------------------------------------------------- inputs
    def joint_sample(
        self, joint: int, t: float, value: float, resolution: float, now: float
    ) -> None:
        """One encoder angle [rad] or slide displacement [m] stamped t [s]."""
        K.core_joint_sample(
            self.st, self.par, int(joint), float(t), float(value), float(resolution), float(now)
        )

    def base_rate_sample(self, t: float, omega: ArrayLike, now: float) -> None:
        """The base angular velocity (3,) [rad/s] in base_link axes, stamped t."""
        w = np.ascontiguousarray(omega, dtype=float).reshape(3)
        K.core_base_rate_sample(self.st, float(t), w, float(now))

    def lock_state_sample(self, lock_state: ArrayLike, now: float) -> None:
        """DamperState ``lock_state`` (4 codes); others than 4 values are ignored."""
        codes = np.asarray(lock_state).reshape(-1)
        if codes.size == 4:
            K.core_lock_state_sample(self.st, codes.astype(np.int64), float(now))

    @property
    def lock_feedback(self) -> NDArray[np.bool_] | None:
        """The latest lock feedback (True = engaged), None if none."""
        if self.st[K.S_HAS_FEEDBACK] == 0.0:
            return None
        return self.st[K.S_FEEDBACK : K.S_FEEDBACK + 4] != 0.0

    def clear_lock_feedback(self) -> None:
        """Forget the lock feedback (a host that stopped receiving it)."""
        self.st[K.S_HAS_FEEDBACK] = 0.0

    def fresh(self, arrival: float, now: float) -> bool:
        return now - arrival <= float(self.settings.sensor_timeout)

    # ----------------------------------------------------------------- outputs
    def base_rate(self, now: float, t: float | None = None) -> Vec | None:
        """Base angular rate at time t (default: latest), None if unused or stale.

        Read at the joint rate estimate's delay behind t, so that the carrier rate and
        the joint rate refer to the same instant (their ratio is what skyhook and
        groundhook use)."""
        out = np.empty(3)
        at = math.nan if t is None else float(t)
        return out if K.core_base_rate(self.st, self.par, float(now), at, out) else None

    def law_now(self, now: float) -> tuple[float, Vec, Vec] | None:
        """(t, joint rates, law output) at the newest sample, or None before every
        joint has been measured."""
        q, qd, law = np.empty(4), np.empty(4), np.empty(4)
        ready, t = self._core_estimates(self.law_fn, self.st, self.par, float(now), q, qd, law)
        return (float(t), qd, law) if ready else None

    def _out(self, damping: Vec, stamp: float | None) -> CoreCommand:
        seq = self.sequence
        self.last = CoreCommand(damping.copy(), seq.locks, seq.phase, stamp)
        return self.last

    def tick(self, now: float) -> CoreCommand | None:
        """The control tick: the command for the newest samples, or None (nothing
        measured yet, or FAILSAFE: then :meth:`failsafe_command` is what to send)."""
        before, count = self.sequence.phase, float(self.st[K.S_TRANSITIONS])
        if not self._core_tick(self.law_fn, self.st, self.par, float(now)):
            return None
        self.sequence.note(before, count)
        return self._out(self.st[K.S_DAMPING : K.S_DAMPING + 4], float(self.st[K.S_STAMP_OUT]))

    def watchdog(self, now: float) -> bool:
        """Sensor timeout check on the freshness clock; True when the phase changed."""
        return self.sequence.watchdog(now, self.arrival)

    def failsafe_command(self) -> CoreCommand:
        """The command of FAILSAFE (no sample answered)."""
        K.core_failsafe(self.st, self.par)
        return self._out(self.st[K.S_DAMPING : K.S_DAMPING + 4], None)

    def sensor_age(self, now: float) -> Vec:
        return self.sequence.sensor_age(now, self.arrival)

    def release(self, now: float) -> tuple[bool, str, CoreCommand | None]:
        """Release the clutches and the brake: (accepted, message, command to send now)."""
        ok, message = self.sequence.request_release()
        state = self.law_now(now)
        out = None
        if state is not None or self.sequence.phase is Phase.FAILSAFE:  # locks open now
            law = state[2] if state is not None else self.law.damping_off
            cmd: Command = self.sequence.command(law, passive=self.passive)
            out = self._out(cmd.damping, state[0] if state is not None else None)
        return ok, message, out
