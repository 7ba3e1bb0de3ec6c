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
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dock_common.paper_tables import MR_DAMPING_MAX, MR_DAMPING_OFF
from reference.python_controller.control_laws import CRITICAL_DAMPING, clip_damping
from reference.python_controller.swing_capture import SwingCapture, SwingParameters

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
LOCK_STRATEGIES = ("rate", "swing")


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
        if self.lock_strategy not in LOCK_STRATEGIES:
            raise ValueError(
                f"lock_strategy must be one of {', '.join(LOCK_STRATEGIES)}, "
                f"got {self.lock_strategy!r}"
            )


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


class CaptureSequence:
    """The capture state machine; feed it with :meth:`step` and :meth:`watchdog`.

    Args:
        params: thresholds and times (default :class:`SequenceParameters`).
        wall: steady-clock time of construction [s]; a sensor that never delivered
            counts as silent since then.
    """

    def __init__(self, params: SequenceParameters | None = None, wall: float = 0.0) -> None:
        self.params = SequenceParameters() if params is None else params
        self.phase = Phase.STANDBY
        self.reason = "waiting for a collision"
        self._resume = Phase.STANDBY  # phase to resume after FAILSAFE
        self._locks: tuple[bool, bool, bool, bool] = RELEASED_LOCKS
        self._since: float | None = None  # t at which the current phase started
        self._quiet_since: float | None = None  # t since which all rates are below lock_rate
        self._t: float | None = None
        self._start_wall = float(wall)
        self.swing = SwingCapture(self.params.swing)
        self.transitions: list[tuple[Phase, Phase, str]] = []

    # ------------------------------------------------------------------ inputs
    def _enter(self, phase: Phase, t: float | None, reason: str) -> None:
        if phase is not self.phase:
            self.transitions.append((self.phase, phase, reason))
        self.phase, self.reason = phase, reason
        self._since, self._quiet_since = t, None
        if phase in LOCKED_PHASES:
            self._locks = ENGAGED_LOCKS
        elif phase is not Phase.FAILSAFE:
            self._locks = RELEASED_LOCKS
        if phase is Phase.STABILISING and self._swinging:
            if self.swing.phase.max() == 0:  # first STABILISING after a collision
                self.swing.start()
            self._locks = self.swing.locks
        elif phase in (Phase.STANDBY, Phase.RELEASED):
            self.swing.reset()

    @property
    def _swinging(self) -> bool:
        return self.params.lock_strategy == "swing"

    @property
    def locks(self) -> tuple[bool, bool, bool, bool]:
        """The lock command of the current phase."""
        return self._locks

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
        t = float(t)
        qd_signed = qd
        qd = np.abs(np.asarray(qd, dtype=float))
        p = self.params
        if self._t is not None and t < self._t:  # time ran backwards: restart the timers
            self._since = t if self._since is not None else None
            self._quiet_since = None
        self._t = t
        if self._since is None:
            self._since = t
        moving = bool(np.any(qd > p.collision_rate))
        quiet = bool(np.all(qd < p.lock_rate))
        if not quiet:
            self._quiet_since = None
        elif self._quiet_since is None:
            self._quiet_since = t
        held = self._quiet_since is not None and t - self._quiet_since >= p.hold_time
        ph = self.phase

        if ph is Phase.STANDBY and moving:
            self._enter(Phase.BUFFERING, t, "joint motion above collision_rate: collision")
        elif ph is Phase.BUFFERING and t - self._since >= p.buffer_time:
            self._enter(Phase.STABILISING, t, f"buffered for {p.buffer_time:g} s")
        elif ph is Phase.STABILISING and self._swinging:
            if q is None:
                raise ValueError("the swing lock strategy needs the joint positions q")
            # without (fresh) lock feedback no joint counts as held: braking and final
            # locks stay engaged until the feedback confirms them
            stuck = np.zeros(4, bool) if locks_engaged is None else locks_engaged
            self.swing.step(t, q, np.asarray(qd_signed, dtype=float), stuck)
            self._locks = self.swing.locks
            if p.auto_lock and self.swing.done:
                self._enter(
                    Phase.CAPTURED,
                    t,
                    "every joint held at its spring's zero (swing-timed locks, feedback)",
                )
        elif ph is Phase.STABILISING and p.auto_lock and held:
            self._enter(Phase.LOCKING, t, f"joints below lock_rate for {p.hold_time:g} s")
        elif ph is Phase.LOCKING:
            # with lock feedback, CAPTURED only once it confirms all four (a slipping
            # lock is no capture); without feedback, after the engage time
            confirmed = locks_engaged is not None and bool(np.all(locks_engaged))
            if confirmed or (locks_engaged is None and t - self._since >= p.lock_engage_time):
                self._enter(
                    Phase.CAPTURED,
                    t,
                    "locks engaged (feedback)"
                    if confirmed
                    else f"locks engaged ({p.lock_engage_time:g} s engage time)",
                )
        elif ph is Phase.CAPTURED and self._swinging:
            # the joints were stopped by the locks, so the rate estimates still decay
            # for a while: a slip shows in the lock feedback first
            if locks_engaged is not None and not bool(np.all(locks_engaged)):
                self._enter(
                    Phase.STABILISING,
                    t,
                    "a lock slipped while captured: swing capture of the joint resumed",
                )
        elif ph is Phase.CAPTURED and moving:
            self._enter(
                Phase.STABILISING,
                t,
                "joint motion above collision_rate while "
                "captured: a lock slipped; locks released, law damping",
            )
        elif ph is Phase.RELEASED and held:
            self._enter(Phase.STANDBY, t, "released joints at rest: ready for a collision")
        return self.command(law_damping, passive=passive)

    def command(self, law_damping: ArrayLike, *, passive: bool = False) -> Command:
        """The command of the current phase for the given law output."""
        ph = self.phase
        if ph is Phase.FAILSAFE:
            damping = self.params.failsafe_damping
        elif ph in LOCKED_PHASES:
            damping = MR_DAMPING_MAX
        elif ph in (Phase.STANDBY, Phase.BUFFERING) and not passive:
            damping = MR_DAMPING_OFF
        elif ph is Phase.STABILISING and self._swinging:
            damping = self.swing.damping
        else:
            damping = law_damping
        return Command(clip_damping(damping), self._locks, ph)

    def watchdog(self, wall: float, last_arrival: ArrayLike) -> bool:
        """Check the sensors on the steady clock; True when the phase changed.

        Args:
            wall: now [s], steady clock.
            last_arrival: (4,) arrival time of each joint sensor's latest sample on
                the same clock; NaN or -inf for never (counted from construction).
        """
        last = np.asarray(last_arrival, dtype=float)
        last = np.where(np.isfinite(last), last, self._start_wall)
        age = float(wall) - last
        stale = age > self.params.sensor_timeout
        if self.phase is not Phase.FAILSAFE and np.any(stale):
            names = ", ".join(
                n
                for n, s in zip(
                    ("gyro_x", "gyro_y", "gyro_z", "slide_z"), stale.tolist(), strict=True
                )
                if s
            )
            self._resume = self.phase
            self._enter(
                Phase.FAILSAFE,
                None,
                f"no sample from {names} for more than {self.params.sensor_timeout:g} s",
            )
            return True
        if self.phase is Phase.FAILSAFE and not np.any(stale):
            resume = {Phase.BUFFERING: Phase.STABILISING}.get(self._resume, self._resume)
            self._enter(resume, None, "sensors back: resumed after FAILSAFE")
            return True
        return False

    def sensor_age(self, wall: float, last_arrival: ArrayLike) -> Vec:
        """(4,) seconds since each sensor's latest sample (since construction if none)."""
        last = np.asarray(last_arrival, dtype=float)
        return float(wall) - np.where(np.isfinite(last), last, self._start_wall)

    def request_release(self) -> tuple[bool, str]:
        """Release the clutches and the brake: (accepted, message).

        From any phase; in FAILSAFE the locks are released at once and the sequence
        resumes in RELEASED when the sensors return.
        """
        before = self.phase
        if before is Phase.RELEASED:
            return True, "already RELEASED: locks released"
        if before is Phase.FAILSAFE:
            self._locks = RELEASED_LOCKS
            self._resume = Phase.RELEASED
            return True, (
                "locks released in FAILSAFE (sensors lost); RELEASED when the sensors return"
            )
        self._enter(Phase.RELEASED, self._t, f"release requested in {before.value}")
        return True, f"locks released ({before.value} -> RELEASED)"
