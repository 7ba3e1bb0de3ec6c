"""controller_node's parameters, declared once (pure, no rclpy).

:data:`PARAMETERS` gives the node its descriptors, checks and typed
:class:`ControllerSettings`; the offline closed loop (``dock simulate --controller``)
validates its ``--set`` values with the same set. Defaults: Table 6 springs, the
capture sequence's and control laws' own defaults.

The mechanism (``mechanism_file``, docs/mechanism.md) gives the defaults of
:data:`MECHANISM_DEFAULTS` (:func:`mechanism_defaults`: its springs, the critical
damping of its linearised joints, its MR maximum and lock ratings; the declared
defaults are the paper's) and the MR range that the damping parameters must lie in.
"""

from __future__ import annotations

import os
from collections.abc import Collection, Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from dock_common import topics
from dock_common.params import (
    ParameterSet,
    below,
    every,
    floats,
    one_of,
    param,
    related,
    scalar,
    vector,
)
from dock_controller import laws, lock_strategies
from dock_controller.capture_sequence import SequenceParameters
from dock_controller.control_laws import (
    MODES,
    LawParameters,
    clip_damping,
    critical_damping,
    linearised_inertia,
)
from dock_controller.controller_core import sequence_parameters
from dock_controller.swing_capture import SwingParameters
from dock_sim.description import PAPER, Mechanism, MechanismError, mechanism_file_param
from dock_sim.description import read_mechanism as _read_mechanism

NODE_NAME = "controller_node"
DEFAULT_MODE = "lyapunov"
_SEQ = SequenceParameters()
_LAW = LawParameters()
_SWING = SwingParameters()

#: Parameters whose defaults the mechanism gives (:func:`mechanism_defaults`): with a
#: mechanism_file, those not given at start-up take the file's values, and when
#: mechanism_file changes at run time those still at the previous file's values follow.
MECHANISM_DEFAULTS = (
    "stiffness",
    "passive_damping",
    "skyhook_gain",
    "groundhook_gain",
    "failsafe_damping",
    "lock_slip_torque",
    "swing_brake_damping",
)


def mechanism_defaults(mechanism: Mechanism) -> dict[str, list[float]]:
    """The values of :data:`MECHANISM_DEFAULTS` for ``mechanism``: its springs; the
    critical damping ``2·sqrt(K·I)`` of its linearised joints (control_laws, with its
    springs and Table 2 body) inside its MR range, for passive_damping, skyhook_gain
    and failsafe_damping, 25 times it for groundhook_gain; rating × kinetic ratio of its
    locks for lock_slip_torque; its MR maximum for swing_brake_damping."""
    critical = clip_damping(
        critical_damping(mechanism.stiffness, linearised_inertia(mechanism.body)),
        mechanism.damping_off,
        mechanism.damping_max,
    )
    return {
        "stiffness": floats(mechanism.stiffness),
        "passive_damping": floats(critical),
        "skyhook_gain": floats(critical),
        "groundhook_gain": floats(25.0 * critical),
        "failsafe_damping": floats(critical),
        "lock_slip_torque": floats(mechanism.lock_holding * mechanism.lock_kinetic_ratio),
        "swing_brake_damping": floats(mechanism.damping_max),
    }


_PAPER = mechanism_defaults(PAPER)


@lru_cache(maxsize=8)
def _read_cached(path: str, stamp: tuple[int, int]) -> Mechanism:
    return _read_mechanism(path)


def read_mechanism(path: str) -> Mechanism:
    """The mechanism of ``mechanism_file`` (PAPER for ''); a file is read again when it
    changed on disk. Raises MechanismError naming the element."""
    if not path:
        return PAPER
    try:
        st = os.stat(path)
    except OSError:
        return _read_mechanism(path)  # the reader's one line for a missing file
    return _read_cached(path, (st.st_mtime_ns, st.st_size))


def following_mechanism(
    before: Mapping[str, Any], mechanism_file: str, given: Collection[str]
) -> dict[str, list[float]]:
    """The :data:`MECHANISM_DEFAULTS` that follow a change to ``mechanism_file``: every
    one not in ``given`` whose value in ``before`` (the settings before the change) is
    the previous mechanism's default, with the new mechanism's value. {} when the file
    cannot be read (its own check refuses it)."""
    try:
        old = mechanism_defaults(read_mechanism(str(before.get("mechanism_file", ""))))
        new = mechanism_defaults(read_mechanism(str(mechanism_file)))
    except MechanismError:
        return {}
    return {
        name: new[name]
        for name in MECHANISM_DEFAULTS
        if name not in given and floats(before[name]) == old[name] and new[name] != old[name]
    }


def format_values(v: Any) -> str:
    return " ".join(f"{x:.6g}" for x in np.asarray(v, dtype=float).reshape(-1))


ORDER = "order Gyro-X, Gyro-Y, Gyro-Z, Slide-Z"


def _inside_mr_range(value: Any, settings: Any) -> str | None:
    """Why ``value`` (4 damping coefficients) is not inside the MR dampers' range of the
    mechanism of ``settings.mechanism_file`` (its off-state .. its maximum), or None (also
    when the file cannot be read: its own check refuses it)."""
    try:
        mech = read_mechanism(settings.mechanism_file)
    except MechanismError:
        return None
    v = np.asarray(value, dtype=float)
    lo, hi = mech.damping_off, mech.damping_max
    if np.any(v < lo * (1 - 1e-12)) or np.any(v > hi * (1 + 1e-12)):
        of = f" of {settings.mechanism_file}" if settings.mechanism_file else ""
        return (
            f"values must lie in the MR dampers' range{of} [{format_values(lo)}] "
            f".. [{format_values(hi)}], got {v.tolist()}"
        )
    return None


LABELS = "Gyro-X, Gyro-Y, Gyro-Z, Slide-Z"
_FOUR = vector(4, lo=0.0, labels=LABELS)
_POSITIVE4 = vector(4, lo=0.0, strict_lo=True, labels=LABELS)
#: 4 damping coefficients the MR dampers of mechanism_file can give.
_MR = every(
    _FOUR,
    related(_inside_mr_range, "inside the MR dampers' range of mechanism_file (off .. max)"),
)


@dataclass(frozen=True)
class ControllerSettings:
    """Every controller_node parameter (SI units, radians)."""

    mode: str = param(
        DEFAULT_MODE,
        f"Law used in STABILISING (dock_controller.laws): {laws.help_text()}.",
        one_of(*MODES),
    )
    rate: float = param(
        100.0,
        "Command rate [Hz] on the node's clock (simulated time with use_sim_time).",
        scalar(1.0, 2000.0),
    )
    stiffness: tuple[float, ...] = param(
        _PAPER["stiffness"],
        f"Joint springs K of the linearised model, {ORDER}: [N*m/rad] x3, [N/m]. Default: "
        "the mechanism's springs (Table 6).",
        _POSITIVE4,
    )
    passive_damping: tuple[float, ...] = param(
        _PAPER["passive_damping"],
        f"Coefficients of mode 'passive', {ORDER}: [N*m*s/rad] x3, [N*s/m]. Default: "
        "critical damping of the linearised joints.",
        _MR,
    )
    skyhook_gain: tuple[float, ...] = param(
        _PAPER["skyhook_gain"],
        f"Skyhook gain c_sky, {ORDER}: [N*m*s/rad] x3, [N*s/m]. Default: critical damping.",
        _FOUR,
    )
    groundhook_gain: tuple[float, ...] = param(
        _PAPER["groundhook_gain"],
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
        every(_POSITIVE4, below("collision_rate_threshold")),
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
        f"How the locks are engaged: {lock_strategies.help_text()}.",
        one_of(*lock_strategies.names()),
    )
    lock_slip_torque: tuple[float, ...] = param(
        _PAPER["lock_slip_torque"],
        f"swing: the locks' slipping (kinetic) torque / force, {ORDER}: [N*m] x3, [N]. "
        "Default: rating x kinetic ratio of the mechanism's clutches and brake (paper: "
        "5 N*m, 100 N x 0.8).",
        _POSITIVE4,
    )
    swing_brake_damping: tuple[float, ...] = param(
        _PAPER["swing_brake_damping"],
        f"swing: MR coefficients while a lock brakes a joint, {ORDER}: [N*m*s/rad] x3, "
        "[N*s/m]. Default: the MR maximum.",
        _MR,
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
        _PAPER["failsafe_damping"],
        f"Damping commanded in FAILSAFE (locks are kept as they were), {ORDER}: "
        "[N*m*s/rad] x3, [N*s/m]. Default: critical damping of the linearised joints.",
        _MR,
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
    mechanism_file: str = mechanism_file_param(read_only=False)


def _check(settings: ControllerSettings) -> str | None:
    """The whole set (after the joint rules of the parameters: the thresholds' order,
    the damping parameters inside the MR range of mechanism_file): the mechanism file
    readable, the capture sequence's parameters accepted."""
    try:
        mech = read_mechanism(settings.mechanism_file)
    except MechanismError as err:
        return f"mechanism_file: {err}"
    try:
        sequence_parameters(settings, mech)
    except ValueError as err:
        return f"lock_rate_threshold/collision_rate_threshold: {err}"
    return None


PARAMETERS: ParameterSet[ControllerSettings] = ParameterSet(
    ControllerSettings,
    node=NODE_NAME,
    check=_check,
    yaml_header=(
        "controller_node parameters: the defaults (SI units, radians; REP 103).",
        "Generated by `python -m dock_controller.controller_node --print-params-yaml`;",
        "tests/unit/test_controller_params_file.py checks that it is current.",
    ),
)
