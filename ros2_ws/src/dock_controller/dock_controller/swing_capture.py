"""Swing-timed capture: each lock engaged when its slip stops the joint at the spring's zero.

A pure per-joint state machine (no rclpy) for the capture sequence's ``swing``
locking strategy, the paper's future work on closed-loop capture made physical.

Physics. A clutch (brake slide) that slips at its kinetic rating T_s opposes the
joint rate with a constant torque (force), so it takes energy out at T_s·|q̇| and
stops the joint within a known travel. On a joint with stiffness k moving toward the
spring's zero from q_e with rate q̇_e, the clutch engaged there stops it at the zero
when its work equals the joint's energy,

    T_s·|q_e| = ½·I·q̇_e² + ½·k·q_e² = E,        i.e.   |q_e| = E / T_s.

The effective inertia I of a joint on a free-floating, coupled chain is not known,
but E is: at a turning point (q̇ = 0) it is all in the spring, E = ½·k·q_s². So the
sequence makes the turning point itself:

1. ``BRAKE``: right after the collision (the capture sequence's BUFFERING), the
   lock is engaged and the MR damper is driven to ``brake_damping``: the joint is
   stopped after a short travel q_s (both devices only dissipate). The lock sticks
   (lock feedback ENGAGED).
2. ``RETURN``: if |q_s| is beyond ``offset_tolerance`` the lock is released and the
   damper set to its off-state: the spring drives the joint back toward its zero with
   E = ½·k·q_s² (the off-state damping of Table 9 removes a fraction of a percent).
3. ``FINAL``: the lock is engaged again when the joint, moving toward the zero,
   reaches |q| ≤ E/T_s + |q̇|·``lead_time`` (the lead covers the lock's capacity ramp
   and the rate estimator's delay): it slips to rest near the zero and sticks.
4. ``HELD``: stuck within ``offset_tolerance`` of the zero: the joint is captured.
   A joint that sticks farther out goes back to RETURN from its new turning point
   (a smaller swing), at most ``max_cycles`` times; one that passes the zero moving
   away is braked again (BRAKE). A held joint that moves again (the lock slipped) is
   braked again.

The energy rule needs k and T_s, which the controller knows (the fitted springs and
the locks' ratings), and the joint's position, rate sign and lock feedback, which
the sensors give; it needs no model of the coupled dynamics. The time to capture is
the braking time plus about a quarter of the joint's natural period (the spring's
return), for Table 6 about 1.3 s on the Section 5.1 pulse.

Units: SI and radians, joints ordered Gyro-X, Gyro-Y, Gyro-Z, Slide-Z.

The rule runs compiled (:mod:`dock_controller.controller_kernel`, ``swing_*``) on the
controller's packed state; :class:`SwingCapture` is its Python face.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dock_common.paper_tables import (
    LOCK_HOLDING,
    LOCK_KINETIC_RATIO,
    MR_DAMPING_MAX,
    MR_DAMPING_OFF,
    STIFFNESS_TABLE6,
)
from dock_common.params import floats, scalar, vector
from dock_common.units import JOINT_ORDER
from dock_controller import controller_kernel as K
from dock_controller import lock_strategies
from dock_controller.lock_strategies import LockStrategy, StrategyParameter

Vec = NDArray[np.float64]


class JointPhase(enum.IntEnum):
    """Per-joint phase of the swing-timed capture (module docstring)."""

    FREE = 0
    BRAKE = 1
    RETURN = 2
    FINAL = 3
    HELD = 4


@dataclass(frozen=True)
class SwingParameters:
    """Settings of the swing-timed capture (SI: N·m/rad ×3, N/m; N·m ×3, N; s).

    Attributes:
        stiffness: (4,) joint springs k [N·m/rad ×3, N/m] (default Table 6).
        slip_torque: (4,) the locks' kinetic (slipping) torque / force T_s (default:
            rating × kinetic ratio of dock_common.paper_tables).
        brake_damping: (4,) MR coefficient while braking (default: the MR maximum).
        return_damping: (4,) MR coefficient during the spring's return (default: the
            off-state, Table 9 Damping 1).
        lead_time: engagement lead [s]: the lock's capacity ramp (half of its 30 ms)
            plus the rate estimator's delay.
        offset_tolerance: (4,) a joint stuck within this of its spring's zero is
            captured [rad ×3, m] (default 1 deg, 1 deg, 1 deg, 0.5 mm).
        max_cycles: RETURN attempts per joint before it is held where it sticks.
    """

    stiffness: Vec = field(default_factory=lambda: STIFFNESS_TABLE6.copy())
    slip_torque: Vec = field(default_factory=lambda: LOCK_HOLDING * LOCK_KINETIC_RATIO)
    brake_damping: Vec = field(default_factory=lambda: MR_DAMPING_MAX.copy())
    return_damping: Vec = field(default_factory=lambda: MR_DAMPING_OFF.copy())
    lead_time: float = 0.02
    offset_tolerance: Vec = field(
        default_factory=lambda: np.array([math.radians(1.0)] * 3 + [0.5e-3])
    )
    max_cycles: int = 4

    def __post_init__(self) -> None:
        for name in (
            "stiffness",
            "slip_torque",
            "brake_damping",
            "return_damping",
            "offset_tolerance",
        ):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (4,) or not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ValueError(f"{name} must be 4 finite values >= 0, got {v.tolist()}")
            object.__setattr__(self, name, v)
        if np.any(self.slip_torque <= 0):
            raise ValueError("slip_torque must be positive on every joint")
        if not (math.isfinite(self.lead_time) and self.lead_time >= 0):
            raise ValueError(f"lead_time must be finite and >= 0, got {self.lead_time}")
        if int(self.max_cycles) != self.max_cycles or self.max_cycles < 0:
            raise ValueError(f"max_cycles must be an integer >= 0, got {self.max_cycles}")

    def engage_offset(self, turning_point: ArrayLike) -> Vec:
        """|q_e| = E/T_s with E = ½·k·q_s² (module docstring) (4,)."""
        qs = np.asarray(turning_point, dtype=float)
        return 0.5 * self.stiffness * qs**2 / self.slip_torque


def pack_swing(par: NDArray[np.float64], p: SwingParameters) -> None:
    """Write the swing rule's parameters into the packed parameter array."""
    par[K.V_SW_K : K.V_SW_K + 4] = p.stiffness
    par[K.V_SW_TS : K.V_SW_TS + 4] = p.slip_torque
    par[K.V_SW_BRAKE : K.V_SW_BRAKE + 4] = p.brake_damping
    par[K.V_SW_RETURN : K.V_SW_RETURN + 4] = p.return_damping
    par[K.V_SW_TOL : K.V_SW_TOL + 4] = p.offset_tolerance
    par[K.P_LEAD_TIME] = p.lead_time
    par[K.P_MAX_CYCLES] = p.max_cycles


class SwingCapture:
    """The four joints' swing-timed capture; :meth:`step` once per control period.

    Args:
        params: the rule's settings.
        state, par: the controller's packed arrays to run on (default: its own).
    """

    def __init__(
        self,
        params: SwingParameters | None = None,
        *,
        state: NDArray[np.float64] | None = None,
        par: NDArray[np.float64] | None = None,
    ) -> None:
        self.st = K.new_state() if state is None else state
        self.par = np.zeros(K.N_PAR) if par is None else par
        self.params = SwingParameters() if params is None else params
        self.reset()

    @property
    def params(self) -> SwingParameters:
        return self._params

    @params.setter
    def params(self, value: SwingParameters) -> None:
        self._params = value
        pack_swing(self.par, value)

    def reset(self) -> None:
        K.swing_reset(self.st)

    def start(self) -> None:
        """The collision is over (end of BUFFERING): brake every joint."""
        K.swing_start(self.st)

    @property
    def phase(self) -> NDArray[np.int64]:
        """(4,) JointPhase codes."""
        return self.st[K.S_SW_PHASE : K.S_SW_PHASE + 4].astype(np.int64)

    @property
    def turning_point(self) -> Vec:
        return self.st[K.S_SW_TURN : K.S_SW_TURN + 4]

    @property
    def cycles(self) -> NDArray[np.int64]:
        return self.st[K.S_SW_CYCLES : K.S_SW_CYCLES + 4].astype(np.int64)

    @property
    def captured_at(self) -> Vec:
        """(4,) time each joint was held [s] (NaN: not held)."""
        return self.st[K.S_SW_CAPTURED : K.S_SW_CAPTURED + 4]

    @property
    def locks(self) -> tuple[bool, bool, bool, bool]:
        """Lock command per joint (True = engage)."""
        out = np.empty(4)
        K.swing_locks(self.st, out)
        return tuple(bool(v) for v in out)  # type: ignore[return-value]

    @property
    def damping(self) -> Vec:
        """(4,) MR coefficients per joint for the current phases."""
        out = np.empty(4)
        K.swing_damping(self.st, self.par, out)
        return out

    @property
    def done(self) -> bool:
        """Every joint held."""
        return bool(K.swing_done(self.st))

    def step(self, t: float, q: ArrayLike, qd: ArrayLike, stuck: ArrayLike) -> None:
        """Advance every joint's phase.

        Args:
            t: stamp of the estimates [s].
            q: (4,) joint positions [rad ×3, m] (encoders, Slide-Z sensor).
            qd: (4,) joint rate estimates [rad/s ×3, m/s].
            stuck: (4,) lock feedback: the lock holds the joint (DamperState ENGAGED).
        """
        K.swing_step(
            self.st,
            self.par,
            float(t),
            np.ascontiguousarray(q, dtype=float).reshape(4),
            np.ascontiguousarray(qd, dtype=float).reshape(4),
            np.ascontiguousarray(stuck, dtype=np.bool_).reshape(4),
        )


_ORDER = f"order {JOINT_ORDER}"
_POSITIVE4 = vector(4, lo=0.0, strict_lo=True, labels=JOINT_ORDER)
_DEFAULTS = SwingParameters()

#: The swing strategy's own parameters (controller_node parameters, ControllerSettings
#: fields; :func:`dock_controller.controller_core.swing_parameters` reads them).
PARAMETERS = (
    StrategyParameter(
        "lock_slip_torque",
        floats(_DEFAULTS.slip_torque),
        f"swing: the locks' slipping (kinetic) torque / force, {_ORDER}: [N*m] x3, [N]. "
        "Default: rating x kinetic ratio of the mechanism's clutches and brake (paper: "
        "5 N*m, 100 N x 0.8).",
        _POSITIVE4,
        mechanism_default=lambda m: floats(m.lock_holding * m.lock_kinetic_ratio),
    ),
    StrategyParameter(
        "swing_brake_damping",
        floats(_DEFAULTS.brake_damping),
        f"swing: MR coefficients while a lock brakes a joint, {_ORDER}: [N*m*s/rad] x3, "
        "[N*s/m]. Default: the MR maximum.",
        vector(4, lo=0.0, labels=JOINT_ORDER),
        mr_range=True,
        mechanism_default=lambda m: floats(m.damping_max),
    ),
    StrategyParameter(
        "swing_lead_time",
        _DEFAULTS.lead_time,
        "swing: the final lock is engaged this much early (the lock's capacity ramp and "
        "the rate estimate's delay) [s].",
        scalar(0.0, 1.0),
    ),
    StrategyParameter(
        "swing_offset_tolerance",
        floats(_DEFAULTS.offset_tolerance),
        f"swing: a joint held within this of its spring's zero is captured, {_ORDER}: "
        "[rad] x3, [m].",
        _POSITIVE4,
    ),
)

SWING = lock_strategies.register(
    LockStrategy(
        "swing",
        "each lock engaged at the point of its joint's swing where its slip stops the "
        "joint at the spring's zero; the MR damper brakes while the lock does; see "
        "dock_controller.swing_capture",
        1.0,
        parameters=PARAMETERS,
    )
)
