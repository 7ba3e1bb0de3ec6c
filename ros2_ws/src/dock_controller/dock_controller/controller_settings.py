"""controller_node's parameters, declared once (pure, no rclpy).

:data:`PARAMETERS` gives the node its descriptors, checks and typed
:class:`ControllerSettings`; the offline closed loop (``dock simulate --controller``)
validates its ``--set`` values with the same set. Defaults: Table 6 springs, the
capture sequence's and control laws' own defaults.

The control laws' own parameters (passive_damping, skyhook_gain, groundhook_gain,
lyapunov_zeta and those of any plug-in law) are declared in the law modules
(dock_controller.laws, :class:`~dock_controller.laws.LawParameter`) and become fields
of :class:`ControllerSettings` from the registry, after the node's own
(:class:`NodeSettings`), so a new law's gains are controller_node parameters, ``dock
simulate --set`` options and YAML entries without an edit here.

The mechanism (``mechanism_file``, docs/mechanism.md) gives the defaults of
:data:`MECHANISM_DEFAULTS` (:func:`mechanism_defaults`: its springs, the critical
damping of its linearised joints, its MR maximum and lock ratings; the declared
defaults are the paper's) and the MR range that the damping parameters must lie in.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Collection, Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from dock_common import topics
from dock_common.params import (
    ParameterSet,
    Rule,
    below,
    every,
    floats,
    one_of,
    param,
    related,
    scalar,
    vector,
)
from dock_common.units import JOINT_ORDER
from dock_controller import laws, lock_strategies
from dock_controller.capture_sequence import SequenceParameters
from dock_controller.control_laws import (
    MODES,
    clip_damping,
    critical_damping,
    linearised_inertia,
)
from dock_controller.controller_core import sequence_parameters
from dock_sim.description import PAPER, Mechanism, MechanismError, mechanism_file_param
from dock_sim.description import read_mechanism as _read_mechanism

NODE_NAME = "controller_node"
DEFAULT_MODE = "lyapunov"
_SEQ = SequenceParameters()
#: The laws' own parameters whose default is a multiple of the critical damping.
_CRITICAL_LAW_PARAMETERS = tuple(p for p in laws.parameters() if p.critical_multiple is not None)
#: The laws' and lock strategies' own parameters whose default the mechanism gives.
_MECHANISM_PARAMETERS = tuple(
    p
    for p in (*laws.parameters(), *lock_strategies.parameters())
    if p.mechanism_default is not None
)

#: Parameters whose defaults the mechanism gives (:func:`mechanism_defaults`): with a
#: mechanism_file, those not given at start-up take the file's values, and when
#: mechanism_file changes at run time those still at the previous file's values follow.
MECHANISM_DEFAULTS = (
    "stiffness",
    *(p.name for p in _CRITICAL_LAW_PARAMETERS),
    "failsafe_damping",
    *(p.name for p in _MECHANISM_PARAMETERS),
)


def mechanism_defaults(mechanism: Mechanism) -> dict[str, list[float]]:
    """The values of :data:`MECHANISM_DEFAULTS` for ``mechanism``: its springs; the
    critical damping ``2·sqrt(K·I)`` of its linearised joints (control_laws, with its
    springs and Table 2 body) inside its MR range, for failsafe_damping, and its
    multiple that a law declares for each of its parameters with a
    ``critical_multiple`` (passive_damping and skyhook_gain 1, groundhook_gain 25);
    and what a law's or lock strategy's ``mechanism_default`` gives (swing: rating ×
    kinetic ratio of its locks for lock_slip_torque, its MR maximum for
    swing_brake_damping)."""
    critical = clip_damping(
        critical_damping(mechanism.stiffness, linearised_inertia(mechanism.body)),
        mechanism.damping_off,
        mechanism.damping_max,
    )
    return {
        "stiffness": floats(mechanism.stiffness),
        **{p.name: floats(p.critical_multiple * critical) for p in _CRITICAL_LAW_PARAMETERS},  # type: ignore[operator]
        "failsafe_damping": floats(critical),
        **{p.name: p.mechanism_default(mechanism) for p in _MECHANISM_PARAMETERS},  # type: ignore[misc]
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


ORDER = f"order {JOINT_ORDER}"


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


LABELS = JOINT_ORDER
_FOUR = vector(4, lo=0.0, labels=LABELS)
_POSITIVE4 = vector(4, lo=0.0, strict_lo=True, labels=LABELS)
#: 4 damping coefficients the MR dampers of mechanism_file can give.
_IN_MR_RANGE = related(
    _inside_mr_range, "inside the MR dampers' range of mechanism_file (off .. max)"
)
_MR = every(_FOUR, _IN_MR_RANGE)


@dataclass(frozen=True)
class NodeSettings:
    """controller_node's own parameters (SI units, radians): the template of
    :class:`ControllerSettings`, which adds the laws' own."""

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
        "sensor sample, sent once the inputs the tick reads are in for its stamp (the 4 "
        "joint sensors; the base odometry while the law uses the base rate; the damper "
        "state while the phase uses the lock feedback, and in FAILSAFE), for a sim_node "
        "with step_mode lockstep (use with use_sim_time; sensor_timeout then counts "
        "simulated time). Fixed at start-up.",
        one_of("free", "lockstep"),
        read_only=True,
    )
    measurement_noise_std: tuple[float, ...] = param(
        [0.0] * 4, f"Sensor noise besides quantisation, {ORDER}: [rad] x3, [m].", _FOUR
    )
    mechanism_file: str = mechanism_file_param(read_only=False)


def _law_field(p: laws.LawParameter) -> tuple[str, Any, Any]:
    """The settings field of a law's own parameter: its default (a critical multiple:
    the paper's, :func:`mechanism_defaults`), description and rule (and the MR range of
    mechanism_file for damping coefficients)."""
    default = _PAPER[p.name] if p.name in MECHANISM_DEFAULTS else p.default
    rule: Rule | None = p.rule
    if p.mr_range:
        rule = _MR if p.rule is None else every(p.rule, _IN_MR_RANGE)
    return p.name, p.annotation, param(default, p.description, rule)


#: The node parameters after which the laws' own and the lock strategies' own come
#: (the order of the YAML file).
LAWS_AFTER = "stiffness"
STRATEGIES_AFTER = "lock_strategy"


def _settings_type() -> type:
    """:class:`NodeSettings`'s fields with a field per registered law parameter after
    :data:`LAWS_AFTER`, as one frozen dataclass."""
    node = dataclasses.fields(NodeSettings)
    seen = {f.name for f in node}
    for p in (*laws.parameters(), *lock_strategies.parameters()):
        if p.name in seen:
            raise ValueError(
                f"parameter {p.name!r} of a control law or lock strategy is declared twice "
                "or has the name of a controller_node parameter"
            )
        seen.add(p.name)
    fields: list[tuple[str, Any, Any]] = []
    for f in node:
        fields.append((f.name, f.type, dataclasses.field(default=f.default, metadata=f.metadata)))
        if f.name == LAWS_AFTER:
            fields.extend(_law_field(p) for p in laws.parameters())
        if f.name == STRATEGIES_AFTER:
            fields.extend(_law_field(p) for p in lock_strategies.parameters())
    cls = dataclasses.make_dataclass("ControllerSettings", fields, frozen=True)
    cls.__module__ = __name__  # pickled settings (worker processes) are found by name
    cls.__doc__ = (
        "Every controller_node parameter (SI units, radians): those of :class:`NodeSettings` "
        "and the registered laws' own (dock_controller.laws.parameters())."
    )
    return cls


#: Every controller_node parameter: the node's own and the laws' (module docstring).
ControllerSettings: Any = _settings_type()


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
