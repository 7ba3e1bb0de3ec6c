"""controller_node's parameters, declared once (pure, no rclpy).

:data:`PARAMETERS` gives the node its descriptors, checks and typed
:class:`ControllerSettings`; the offline closed loop (``dock simulate --controller``)
validates its ``--set`` values with the same set. Defaults: Table 6 springs, the
capture sequence's and control laws' own defaults.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from dock_common import topics
from dock_common.paper_tables import MR_DAMPING_MAX, MR_DAMPING_OFF, STIFFNESS_TABLE6
from dock_common.params import ParameterSet, custom, floats, one_of, param, scalar, vector
from dock_controller.capture_sequence import SequenceParameters
from dock_controller.control_laws import CRITICAL_DAMPING, MODES, LawParameters
from dock_controller.controller_core import sequence_parameters
from dock_controller.swing_capture import SwingParameters

NODE_NAME = "controller_node"
DEFAULT_MODE = "lyapunov"
_SEQ = SequenceParameters()
_LAW = LawParameters()
_SWING = SwingParameters()


def _in_mr_range(value: Any) -> str | None:
    problem = _FOUR(value)
    if problem is not None:
        return problem
    v = np.asarray(value, dtype=float)
    if np.any(v < MR_DAMPING_OFF * (1 - 1e-12)) or np.any(v > MR_DAMPING_MAX * (1 + 1e-12)):
        return (
            f"values must lie in the MR dampers' range [{format_values(MR_DAMPING_OFF)}] .. "
            f"[{format_values(MR_DAMPING_MAX)}], got {v.tolist()}"
        )
    return None


def format_values(v: Any) -> str:
    return " ".join(f"{x:.6g}" for x in np.asarray(v, dtype=float).reshape(-1))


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
        one_of(*MODES),
    )
    rate: float = param(
        100.0,
        "Command rate [Hz] on the node's clock (simulated time with use_sim_time).",
        scalar(1.0, 2000.0),
    )
    stiffness: tuple[float, ...] = param(
        floats(STIFFNESS_TABLE6),
        f"Joint springs K of the linearised model, {ORDER}: [N*m/rad] x3, [N/m]. Default Table 6.",
        _POSITIVE4,
    )
    passive_damping: tuple[float, ...] = param(
        floats(CRITICAL_DAMPING),
        f"Coefficients of mode 'passive', {ORDER}: [N*m*s/rad] x3, [N*s/m]. Default: "
        "critical damping of the linearised joints.",
        custom(_in_mr_range, MR),
    )
    skyhook_gain: tuple[float, ...] = param(
        floats(_LAW.skyhook_gain),
        f"Skyhook gain c_sky, {ORDER}: [N*m*s/rad] x3, [N*s/m]. Default: critical damping.",
        _FOUR,
    )
    groundhook_gain: tuple[float, ...] = param(
        floats(_LAW.groundhook_gain),
        f"Groundhook gain c_g, {ORDER}: [N*m*s/rad] x3, [N*s/m]. Default: 25 x critical "
        "(the base turns back at about 4 % of the Gyro-X/Y rates).",
        _FOUR,
    )
    lyapunov_zeta: float = param(
        _LAW.lyapunov_zeta,
        "Nominal damping ratio of the linearised joint model that sets the Lyapunov "
        "matrix P (dimensionless).",
        scalar(0.0, 1000.0, strict_lo=True),
    )
    collision_rate_threshold: tuple[float, ...] = param(
        floats(_SEQ.collision_rate),
        f"A joint rate above this starts BUFFERING (collision detected), {ORDER}: "
        "[rad/s] x3, [m/s].",
        _POSITIVE4,
    )
    lock_rate_threshold: tuple[float, ...] = param(
        floats(_SEQ.lock_rate),
        f"Every joint rate below this for hold_time starts LOCKING, {ORDER}: [rad/s] x3, "
        "[m/s]; below collision_rate_threshold.",
        vector(
            4,
            lo=0.0,
            strict_lo=True,
            labels=LABELS,
            constraints="4 finite values > 0, below collision_rate_threshold",
        ),
    )
    buffer_time: float = param(
        _SEQ.buffer_time,
        "Time in BUFFERING (off-state damping during the collision) [s].",
        scalar(0.0, 10.0),
    )
    hold_time: float = param(
        _SEQ.hold_time,
        "How long every joint rate must stay below lock_rate_threshold before LOCKING "
        "(and before RELEASED returns to STANDBY) [s].",
        scalar(0.0, 60.0),
    )
    lock_engage_time: float = param(
        _SEQ.lock_engage_time,
        "LOCKING -> CAPTURED after this time [s] unless DamperState reports the locks "
        "engaged earlier.",
        scalar(0.0, 10.0),
    )
    lock_strategy: str = param(
        _SEQ.lock_strategy,
        "How the locks are engaged: rate (LOCKING once every joint rate stays below "
        "lock_rate_threshold for hold_time, all locks at once) | swing (each lock "
        "engaged at the point of its joint's swing where its slip stops the joint at the "
        "spring's zero; the MR damper brakes while the lock does; see "
        "dock_controller.swing_capture).",
        one_of("rate", "swing"),
    )
    lock_slip_torque: tuple[float, ...] = param(
        floats(_SWING.slip_torque),
        f"swing: the locks' slipping (kinetic) torque / force, {ORDER}: [N*m] x3, [N]. "
        "Default: rating x kinetic ratio of the clutches and the brake (5 N*m, 100 N x 0.8).",
        _POSITIVE4,
    )
    swing_brake_damping: tuple[float, ...] = param(
        floats(_SWING.brake_damping),
        f"swing: MR coefficients while a lock brakes a joint, {ORDER}: [N*m*s/rad] x3, "
        "[N*s/m]. Default: the MR maximum.",
        custom(_in_mr_range, MR),
    )
    swing_lead_time: float = param(
        _SWING.lead_time,
        "swing: the final lock is engaged this much early (the lock's capacity ramp and "
        "the rate estimate's delay) [s].",
        scalar(0.0, 1.0),
    )
    swing_offset_tolerance: tuple[float, ...] = param(
        floats(_SWING.offset_tolerance),
        f"swing: a joint held within this of its spring's zero is captured, {ORDER}: "
        "[rad] x3, [m].",
        _POSITIVE4,
    )
    auto_lock: bool = param(
        True,
        "Engage the clutches and the brake once the joints are at rest (false: stay in "
        "STABILISING).",
    )
    sensor_timeout: float = param(
        _SEQ.sensor_timeout,
        "FAILSAFE when a joint sensor has been silent this long [s] (steady clock).",
        scalar(0.01, 60.0),
    )
    failsafe_damping: tuple[float, ...] = param(
        floats(_SEQ.failsafe_damping),
        f"Damping commanded in FAILSAFE (locks are kept as they were), {ORDER}: "
        "[N*m*s/rad] x3, [N*s/m]. Default: critical damping of the linearised joints.",
        custom(_in_mr_range, MR),
    )
    use_base_rate: bool = param(
        True,
        f"Use the base angular rate from {topics.BASE_ODOM} (twist.angular) in the "
        "skyhook and groundhook laws (false: taken as zero).",
    )
    rate_filter_bandwidth: float = param(
        10.0, "Bandwidth of the joint rate estimator (Kalman filter) [Hz].", scalar(0.1, 1000.0)
    )
    sensor_period: float = param(
        0.01,
        "Nominal interval of the joint sensor samples [s] (sim_node: 1/sensor_rate); "
        "sets the rate filter's process noise, and 10 periods are the longest gap the "
        "filter bridges.",
        scalar(1e-4, 1.0),
    )
    step_mode: str = param(
        "free",
        "free: commands at 'rate' Hz on the node's clock; lockstep: one command per "
        "sensor sample, sent once every input of a stamp (4 joint sensors, base "
        "odometry, damper state) is in, for a sim_node with step_mode lockstep (use "
        "with use_sim_time; sensor_timeout then counts simulated time). Fixed at "
        "start-up.",
        one_of("free", "lockstep"),
        read_only=True,
    )
    measurement_noise_std: tuple[float, ...] = param(
        [0.0] * 4, f"Sensor noise besides quantisation, {ORDER}: [rad] x3, [m].", _FOUR
    )


def _check_thresholds(settings: ControllerSettings) -> str | None:
    try:
        sequence_parameters(dataclasses.asdict(settings))
    except ValueError as err:
        return f"lock_rate_threshold/collision_rate_threshold: {err}"
    return None


PARAMETERS: ParameterSet[ControllerSettings] = ParameterSet(
    ControllerSettings,
    node=NODE_NAME,
    check=_check_thresholds,
    yaml_header=(
        "controller_node parameters: the defaults (SI units, radians; REP 103).",
        "Generated by `python -m dock_controller.controller_node --print-params-yaml`;",
        "tests/unit/test_controller_params_file.py checks that it is current.",
    ),
)
