"""The capture sequence of the docking mechanism as a pure state machine (no rclpy).

Phases (paper Sections 2 and 6: the springs and MR dampers buffer and unload the
collision, the electromagnetic clutches and the brake slide hold the mechanism after
the target is acquired):

``STANDBY``
    Waiting for a collision: locks released, dampers soft (off-state, Table 9
    Damping 1), so that the first contact meets only the springs.
``BUFFERING``
    Entered when any joint rate exceeds ``collision_rate``. Off-state damping for
    ``buffer_time``: a soft mechanism lengthens the contact and lowers the contact
    force; damping the joints during the contact would stiffen it. The default
    0.05 s covers the 0.01 s pulse of Section 5.1 and the detection delay; every
    10 ms more raises the peaks of that collision by roughly 5-15 % (0.2 s: Slide-Z
    passes its 17 mm control amplitude), so use about 0.2 s only for contacts as
    long as Section 6's (0.18 s with the mechanism).
``STABILISING``
    The selected law (:mod:`dock_controller.control_laws`) damps the joints. With
    ``lock_strategy = "swing"`` the joints are instead captured one by one by
    :mod:`dock_controller.swing_capture`: each lock is engaged at the moment of the
    swing at which its slip stops the joint at the spring's zero, the MR damper
    braking while the lock does; CAPTURED once every joint is held (lock feedback).
``LOCKING``
    Entered when every joint rate has stayed below ``lock_rate`` for ``hold_time``
    (and ``auto_lock`` is on): the clutches and the brake are commanded engaged and
    the dampers to maximum; ends as soon as the lock feedback (DamperState) reports
    all four engaged, or, where no feedback arrives, after ``lock_engage_time``.
``CAPTURED``
    Locks engaged, maximum damping (it takes over if a lock slips): the base and the
    target move as one body. If a joint moves faster than ``collision_rate`` again
    (a lock lost its grip), back to STABILISING with the locks released.
``RELEASED``
    On request (:meth:`CaptureSequence.request_release`), from any phase: locks
    released, the law damps the springs' return; once every joint has stayed below
    ``lock_rate`` for ``hold_time``, back to STANDBY, ready for the next capture.
    No automatic locking happens in RELEASED.
``FAILSAFE``
    When no sample has arrived from some joint sensor for longer than
    ``sensor_timeout`` (arrival times on a steady clock, :meth:`watchdog`). The
    controller cannot observe the joints, so it commands a sensor-free passive
    state: dampers at ``failsafe_damping`` (default: critical damping of the
    linearised joints) and *every lock kept as it was*. Rationale for a space
    capture: (1) engaging the locks blind could clamp a moving joint: clutch slip
    and a rigid link that passes the target's momentum straight to the base, the
    "rigidity" case of Section 6 that the mechanism exists to avoid; (2) releasing
    the locks of a captured target would let it go and spring back; (3) the
    off-state (Damping 1) leaves the "long-term oscillation" of Section 6, while
    critical damping is the fastest passive decay without sensors, with bounded
    (viscous) torques on the base. When every sensor delivers again, the sequence
    resumes: LOCKING and CAPTURED as they were (their locks were held), BUFFERING
    and STABILISING in STABILISING, STANDBY and RELEASED as they were, with the
    hold timers restarted.

Time: the physical timers (buffer, hold, lock engagement) run on ``t``, the stamp
of the joint measurements (simulated time next to sim_node); a ``t`` that runs
backwards restarts them. The sensor timeout runs on the caller's steady clock.

The state machine runs compiled (:mod:`dock_controller.controller_kernel`, ``seq_*``)
on the controller's packed state; :class:`CaptureSequence` is its Python face (the
phase as a :class:`Phase`, the reasons as text, the transitions list).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dock_common.paper_tables import MR_DAMPING_MAX, MR_DAMPING_OFF
from dock_controller import controller_kernel as K
from dock_controller import lock_strategies
from dock_controller.control_laws import CRITICAL_DAMPING
from dock_controller.lock_strategies import LockStrategy
from dock_controller.swing_capture import SwingCapture, SwingParameters, pack_swing

Vec = NDArray[np.float64]


class Phase(enum.Enum):
    """Phases of the capture sequence (module docstring)."""

    STANDBY = "STANDBY"
    BUFFERING = "BUFFERING"
    STABILISING = "STABILISING"
    LOCKING = "LOCKING"
    CAPTURED = "CAPTURED"
    RELEASED = "RELEASED"
    FAILSAFE = "FAILSAFE"


LOCKED_PHASES = frozenset({Phase.LOCKING, Phase.CAPTURED})
RATE = lock_strategies.register(
    LockStrategy(
        "rate",
        "LOCKING once every joint rate stays below lock_rate_threshold for hold_time, "
        "all locks at once",
        0.0,
    )
)
#: The registered lock strategies (dock_controller.lock_strategies; "swing" registers
#: in dock_controller.swing_capture).
LOCK_STRATEGIES = lock_strategies.names()


@dataclass(frozen=True)
class SequenceParameters:
    """Thresholds and times of the capture sequence (SI: rad/s ×3, m/s; s).

    Attributes:
        collision_rate: (4,) a joint rate above this starts BUFFERING (and, in
            CAPTURED, means a lock lost its grip).
        buffer_time: time in BUFFERING [s].
        lock_rate: (4,) every joint rate below this for hold_time starts LOCKING
            (from STABILISING) or STANDBY (from RELEASED).
        hold_time: [s].
        lock_engage_time: LOCKING → CAPTURED without lock feedback [s].
        auto_lock: False: stay in STABILISING (no locking).
        sensor_timeout: FAILSAFE when a joint sensor is silent this long [s].
        failsafe_damping: (4,) damping commanded in FAILSAFE.
        lock_strategy: ``"rate"`` (LOCKING once every joint is slow, all locks at
            once) or ``"swing"`` (each lock timed on its joint's swing, see
            :mod:`dock_controller.swing_capture`).
        swing: settings of the swing strategy.
    """

    collision_rate: Vec = field(default_factory=lambda: np.array([0.05, 0.05, 0.05, 0.01]))
    buffer_time: float = 0.05
    lock_rate: Vec = field(default_factory=lambda: np.array([0.005, 0.005, 0.005, 0.001]))
    hold_time: float = 0.5
    lock_engage_time: float = 0.1
    auto_lock: bool = True
    sensor_timeout: float = 0.25
    failsafe_damping: Vec = field(default_factory=lambda: CRITICAL_DAMPING.copy())
    lock_strategy: str = "rate"
    swing: SwingParameters = field(default_factory=SwingParameters)

    def __post_init__(self) -> None:
        for name in ("collision_rate", "lock_rate", "failsafe_damping"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (4,) or not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ValueError(f"{name} must be 4 finite values >= 0, got {v.tolist()}")
            object.__setattr__(self, name, v)
        if np.any(self.lock_rate >= self.collision_rate):
            raise ValueError("lock_rate must be below collision_rate on every joint")
        for name in ("buffer_time", "hold_time", "lock_engage_time"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")
        if not (math.isfinite(self.sensor_timeout) and self.sensor_timeout > 0.0):
            raise ValueError(f"sensor_timeout must be positive, got {self.sensor_timeout}")
        lock_strategies.get(self.lock_strategy)  # ValueError naming lock_strategy


@dataclass(frozen=True)
class Command:
    """What the dampers and locks are to do now.

    Attributes:
        damping: (4,) coefficients, inside the MR range.
        lock: 4 bools, clutches Gyro-X/Y/Z and brake slide (True = engage).
        phase: the phase that produced it.
    """

    damping: Vec
    lock: tuple[bool, bool, bool, bool]
    phase: Phase


RELEASED_LOCKS = (False, False, False, False)
ENGAGED_LOCKS = (True, True, True, True)


SENSOR_NAMES = ("gyro_x", "gyro_y", "gyro_z", "slide_z")


def pack_sequence(par: NDArray[np.float64], p: SequenceParameters) -> None:
    """Write the sequence's (and its swing rule's) parameters into the packed array."""
    par[K.V_COLLISION : K.V_COLLISION + 4] = p.collision_rate
    par[K.V_LOCK_RATE : K.V_LOCK_RATE + 4] = p.lock_rate
    par[K.V_FAILSAFE : K.V_FAILSAFE + 4] = p.failsafe_damping
    par[K.P_BUFFER_TIME] = p.buffer_time
    par[K.P_HOLD_TIME] = p.hold_time
    par[K.P_ENGAGE_TIME] = p.lock_engage_time
    par[K.P_AUTO_LOCK] = 1.0 if p.auto_lock else 0.0
    par[K.P_TIMEOUT] = p.sensor_timeout
    par[K.P_SWING] = lock_strategies.get(p.lock_strategy).code
    pack_swing(par, p.swing)


def reason_text(code: int, p: SequenceParameters, stale: int = 0) -> str:
    """The text of a phase change's reason code (controller_kernel.REASONS)."""
    names = ", ".join(n for j, n in enumerate(SENSOR_NAMES) if stale & (1 << j))
    return {
        K.R_WAITING: "waiting for a collision",
        K.R_COLLISION: "joint motion above collision_rate: collision",
        K.R_BUFFERED: f"buffered for {p.buffer_time:g} s",
        K.R_SWING_DONE: "every joint held at its spring's zero (swing-timed locks, feedback)",
        K.R_HELD: f"joints below lock_rate for {p.hold_time:g} s",
        K.R_LOCKS_FEEDBACK: "locks engaged (feedback)",
        K.R_LOCKS_TIME: f"locks engaged ({p.lock_engage_time:g} s engage time)",
        K.R_SWING_SLIPPED: "a lock slipped while captured: swing capture of the joint resumed",
        K.R_RATE_SLIPPED: "joint motion above collision_rate while "
        "captured: a lock slipped; locks released, law damping",
        K.R_RELEASED_REST: "released joints at rest: ready for a collision",
        K.R_FAILSAFE: f"no sample from {names} for more than {p.sensor_timeout:g} s",
        K.R_SENSORS_BACK: "sensors back: resumed after FAILSAFE",
    }.get(code, "release requested")


def default_law_range(par: NDArray[np.float64]) -> None:
    """The MR range of dock_common.paper_tables into ``par`` (a sequence run alone)."""
    par[K.V_C_OFF : K.V_C_OFF + 4] = MR_DAMPING_OFF
    par[K.V_C_MAX : K.V_C_MAX + 4] = MR_DAMPING_MAX


class CaptureSequence:
    """The capture state machine; feed it with :meth:`step` and :meth:`watchdog`.

    Args:
        params: thresholds and times (default :class:`SequenceParameters`).
        wall: steady-clock time of construction [s]; a sensor that never delivered
            counts as silent since then.
        state, par: the controller's packed arrays to run on (default: its own, with
            the MR range of dock_common.paper_tables); ``state`` is reset.
    """

    def __init__(
        self,
        params: SequenceParameters | None = None,
        wall: float = 0.0,
        *,
        state: NDArray[np.float64] | None = None,
        par: NDArray[np.float64] | None = None,
    ) -> None:
        if par is None:
            par = np.zeros(K.N_PAR)
            default_law_range(par)
        self.st = K.new_state(float(wall)) if state is None else state
        self.st[K.S_START_WALL] = float(wall)
        self.par = par
        self.swing = SwingCapture(state=self.st, par=self.par)
        self.params = SequenceParameters() if params is None else params
        self.transitions: list[tuple[Phase, Phase, str]] = []
        self._release_reason = ""

    # ------------------------------------------------------------------ settings
    @property
    def params(self) -> SequenceParameters:
        return self._params

    @params.setter
    def params(self, value: SequenceParameters) -> None:
        self._params = value
        pack_sequence(self.par, value)
        self.swing._params = value.swing

    # ------------------------------------------------------------------ state
    @property
    def phase(self) -> Phase:
        return _PHASES[int(self.st[K.S_PHASE])]

    @property
    def reason(self) -> str:
        if int(self.st[K.S_REASON]) == K.R_RELEASE:
            return self._release_reason
        return reason_text(int(self.st[K.S_REASON]), self.params, int(self.st[K.S_STALE]))

    @property
    def locks(self) -> tuple[bool, bool, bool, bool]:
        """The lock command of the current phase."""
        return tuple(bool(v) for v in self.st[K.S_LOCKS : K.S_LOCKS + 4])  # type: ignore[return-value]

    def note(self, before: Phase, count: float) -> None:
        """Record a phase change a kernel made (``count``: S_TRANSITIONS before it)."""
        if self.st[K.S_TRANSITIONS] != count:
            self.transitions.append((before, self.phase, self.reason))

    def _command(self, damping: Vec) -> Command:
        return Command(damping, self.locks, self.phase)

    # ------------------------------------------------------------------ inputs
    def step(
        self,
        t: float,
        qd: ArrayLike,
        law_damping: ArrayLike,
        *,
        passive: bool = False,
        locks_engaged: ArrayLike | None = None,
        q: ArrayLike | None = None,
    ) -> Command:
        """Advance the sequence to time ``t`` and return the command.

        Args:
            t: stamp of the joint estimates [s].
            qd: (4,) joint rate estimates [rad/s ×3, m/s].
            law_damping: (4,) what the selected law commands now.
            passive: the selected law is a passive preset (it is used in STANDBY and
                BUFFERING too: a passive damper does not switch).
            locks_engaged: (4,) lock feedback (True = holding), or None if unknown.
            q: (4,) joint position estimates [rad ×3, m]; the ``swing`` strategy needs
                them and the lock feedback in STABILISING.
        """
        swinging = self.params.lock_strategy == "swing"
        if q is None and swinging and self.phase is Phase.STABILISING:
            raise ValueError("the swing lock strategy needs the joint positions q")
        kept = self.par[K.P_PASSIVE]
        self.par[K.P_PASSIVE] = 1.0 if passive else 0.0
        has = locks_engaged is not None
        feedback = np.asarray(locks_engaged, dtype=float).reshape(4) if has else np.zeros(4)
        before, count = self.phase, float(self.st[K.S_TRANSITIONS])
        out = np.empty(4)
        K.seq_step(
            self.st,
            self.par,
            float(t),
            np.ascontiguousarray(qd, dtype=float).reshape(4),
            np.ascontiguousarray(law_damping, dtype=float).reshape(4),
            has,
            np.ascontiguousarray(feedback),
            np.zeros(4) if q is None else np.ascontiguousarray(q, dtype=float).reshape(4),
            out,
        )
        self.par[K.P_PASSIVE] = kept
        self.note(before, count)
        return self._command(out)

    def command(self, law_damping: ArrayLike, *, passive: bool = False) -> Command:
        """The command of the current phase for the given law output."""
        kept = self.par[K.P_PASSIVE]
        self.par[K.P_PASSIVE] = 1.0 if passive else 0.0
        out = np.empty(4)
        K.seq_command(
            self.st, self.par, np.ascontiguousarray(law_damping, dtype=float).reshape(4), out
        )
        self.par[K.P_PASSIVE] = kept
        return self._command(out)

    def watchdog(self, wall: float, last_arrival: ArrayLike) -> bool:
        """Check the sensors on the steady clock; True when the phase changed.

        Args:
            wall: now [s], steady clock.
            last_arrival: (4,) arrival time of each joint sensor's latest sample on
                the same clock; NaN or -inf for never (counted from construction).
        """
        before, count = self.phase, float(self.st[K.S_TRANSITIONS])
        changed = bool(
            K.seq_watchdog(
                self.st,
                self.par,
                float(wall),
                np.ascontiguousarray(last_arrival, dtype=float).reshape(4),
            )
        )
        self.note(before, count)
        return changed

    def sensor_age(self, wall: float, last_arrival: ArrayLike) -> Vec:
        """(4,) seconds since each sensor's latest sample (since construction if none)."""
        last = np.asarray(last_arrival, dtype=float)
        return float(wall) - np.where(np.isfinite(last), last, self.st[K.S_START_WALL])

    def request_release(self) -> tuple[bool, str]:
        """Release the clutches and the brake: (accepted, message).

        From any phase; in FAILSAFE the locks are released at once and the sequence
        resumes in RELEASED when the sensors return.
        """
        before, count = self.phase, float(self.st[K.S_TRANSITIONS])
        self._release_reason = f"release requested in {before.value}"
        code = K.seq_release(self.st, self.par)
        self.note(before, count)
        if code == 0:
            return True, "already RELEASED: locks released"
        if code == 1:
            return True, (
                "locks released in FAILSAFE (sensors lost); RELEASED when the sensors return"
            )
        return True, f"locks released ({before.value} -> RELEASED)"


_PHASES: tuple[Phase, ...] = tuple(Phase(name) for name in K.PHASES)
