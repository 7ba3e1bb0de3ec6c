"""One stiffness search as a typed request (pure, no rclpy): the fields of
dock_msgs/srv/OptimizeStiffness declared once, with the parameter engine's rules.

:class:`StiffnessRequest` holds the fields that define a search (SI units and radians;
0 and empty take the paper's defaults, as the .srv says), each declared with
:func:`dock_common.params.param` (default, description, rule), so a request is checked
by the same kind of rule as every node parameter, with the same "field: reason"
(:data:`REQUEST`, :func:`stiffness_request`). :class:`SearchLimits` packs what the
host fixes besides a request (optimizer_node's parameters of the same names: the
largest swarm, iterations, horizon and work it accepts, the PSO velocity clamp, the
feasibility margin, whether an eq. (23) violation is refused).
:func:`problem_from_request` turns both into the search: the
:class:`~dock_controller.fitness.StiffnessProblem`, the PSO settings and the eq. (23)
report. ``optimizer_node``, ``dock optimize --local`` and ``dock study`` use it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dock_common import paper_tables as P
from dock_common.params import (
    ParameterSet,
    at_least,
    empty_or,
    floats,
    integer,
    param,
    vector,
)
from dock_controller.fitness import (
    DEFAULT_FEASIBILITY_MARGIN,
    DEFAULT_LOWER_BOUND,
    DEFAULT_UPPER_BOUND,
    DEFAULT_WEIGHTS,
    MAX_ESTIMATED_STEPS,
    MAX_HORIZON,
    MAX_ITERATIONS,
    MAX_PSO_COEFFICIENT,
    MAX_SWARM_SIZE,
    CollisionCase,
    StiffnessProblem,
    estimated_steps,
)
from dock_controller.pso import (
    DEFAULT_C1,
    DEFAULT_C2,
    DEFAULT_INERTIA_MAX,
    DEFAULT_INERTIA_MIN,
    DEFAULT_MAX_ITERATIONS,
    DEFAULT_STOP_BELOW,
    DEFAULT_SWARM_SIZE,
    DEFAULT_VELOCITY_CLAMP,
    ConvergenceReport,
    PSOSettings,
)
from dock_sim.description import PAPER, MechanismError, mechanism_file_param, read_mechanism
from dock_sim.limits import check_joints, check_load, fastest_time_scale

_U32 = 2**32 - 1
_JOINTS = "Gyro-X, Gyro-Y, Gyro-Z, Slide-Z"
_COUNT = integer(0, _U32)  # a uint32 field; 0: the default
_ZERO_OR_MORE = at_least(0.0, "the default")  # a float64 field
_BOUND = empty_or(vector(4, lo=0.0, strict_lo=True, labels=_JOINTS))
_LOAD = empty_or(vector(3, labels="x, y, z"))


@dataclass(frozen=True)
class StiffnessRequest:
    """The search of one OptimizeStiffness request (dock_msgs/srv/OptimizeStiffness:
    every field but ``apply_to_sim``, which says where the result goes)."""

    swarm_size: int = param(0, f"Number of particles; 0: {DEFAULT_SWARM_SIZE}.", _COUNT)
    max_iterations: int = param(0, f"Iteration limit; 0: {DEFAULT_MAX_ITERATIONS}.", _COUNT)
    horizon: float = param(
        0.0,
        f"Simulated time of each evaluation [s]; 0: {P.HORIZON_SECTION_51:g}.",
        _ZERO_OR_MORE,
    )
    lower_bound: tuple[float, ...] = param(
        [], f"Search box's lower corner, {_JOINTS}: [N*m/rad] x3, [N/m]; empty: default.", _BOUND
    )
    upper_bound: tuple[float, ...] = param(
        [], f"Search box's upper corner, {_JOINTS}: [N*m/rad] x3, [N/m]; empty: default.", _BOUND
    )
    weights: tuple[float, ...] = param(
        [],
        "Weights a_i of eq. (21): 4 values summing to 1; empty: 0.25 each.",
        empty_or(vector(4, lo=0.0, labels=_JOINTS)),
    )
    c1: float = param(0.0, f"Cognitive learning coefficient; 0: {DEFAULT_C1:g}.", _ZERO_OR_MORE)
    c2: float = param(0.0, f"Social learning coefficient; 0: {DEFAULT_C2:g}.", _ZERO_OR_MORE)
    inertia_min: float = param(
        0.0, f"Inertia weight omega_1 of eq. (22); 0: {DEFAULT_INERTIA_MIN:g}.", _ZERO_OR_MORE
    )
    inertia_max: float = param(
        0.0, f"Inertia weight omega_2 of eq. (22); 0: {DEFAULT_INERTIA_MAX:g}.", _ZERO_OR_MORE
    )
    seed: int = param(0, "Random seed.", _COUNT)
    run_all_iterations: bool = param(
        False, "false: the paper's rule, stop at the first F_g < 1; true: every iteration."
    )
    damping: tuple[float, ...] = param(
        [],
        f"Damping, {_JOINTS}: [N*m*s/rad] x3, [N*s/m]; empty: Table 3.",
        empty_or(vector(4, lo=0.0, labels=_JOINTS)),
    )
    force: tuple[float, ...] = param(
        [], "Collision force [N], inertial frame, at the tip; empty: [100, 100, 100].", _LOAD
    )
    torque: tuple[float, ...] = param(
        [], "Collision torque [N*m], inertial frame; empty: [100, 100, 100].", _LOAD
    )
    pulse: float = param(0.0, f"Pulse length [s]; 0: {P.PULSE_DURATION:g}.", _ZERO_OR_MORE)
    mechanism_file: str = mechanism_file_param()


#: The rules of the request's fields (:meth:`~dock_common.params.ParameterSet.validate`).
REQUEST: ParameterSet[StiffnessRequest] = ParameterSet(StiffnessRequest, node="optimize_stiffness")


@dataclass(frozen=True)
class SearchLimits:
    """What the host of a search fixes besides the request (optimizer_node's parameters
    of the same names; the defaults are its defaults)."""

    max_swarm_size: int = MAX_SWARM_SIZE
    max_iterations_limit: int = MAX_ITERATIONS
    max_horizon: float = MAX_HORIZON
    max_estimated_steps: float = MAX_ESTIMATED_STEPS
    velocity_clamp: float = DEFAULT_VELOCITY_CLAMP
    feasibility_margin: float = DEFAULT_FEASIBILITY_MARGIN
    #: refuse a request whose PSO parameters violate eq. (23) (False: a warning)
    require_convergence: bool = True


def stiffness_request(fields: Mapping[str, Any]) -> StiffnessRequest:
    """The typed request of ``fields`` (by name; None and absent: the default; arrays
    as any sequence), checked by :data:`REQUEST`'s rules. ValueError "field: reason"."""
    given = {k: v for k, v in fields.items() if v is not None}
    unknown = sorted(set(given) - set(REQUEST.by_name))
    if unknown:
        raise ValueError(f"{unknown[0]}: not a field of OptimizeStiffness")
    values = {
        k: floats(v) if isinstance(REQUEST.by_name[k].default, list) else v
        for k, v in given.items()
    }
    problem = REQUEST.validate(values)
    if problem is not None:
        raise ValueError(problem)
    return REQUEST.settings(values)


def _or(value: float, default: float, name: str = "", limit: float = float("inf")) -> float:
    """``default`` for 0, else ``value`` (at most ``limit``: ValueError naming ``name``)."""
    if value > limit:
        raise ValueError(f"{name}: {value:g} is above the limit {limit:g}")
    return default if value == 0 else float(value)


def _array(value: tuple[float, ...], default: NDArray[np.float64]) -> NDArray[np.float64]:
    return default.copy() if len(value) == 0 else np.array(value, dtype=float)


def problem_from_request(
    request: StiffnessRequest, limits: SearchLimits | None = None
) -> tuple[StiffnessProblem, PSOSettings, ConvergenceReport]:
    """The search of ``request`` within ``limits``: (problem, PSO settings, eq. (23)
    report; a warning when ``limits.require_convergence`` is False and it failed).

    Refused, with a ValueError whose message starts with the field's name, besides the
    fields' own rules: a swarm, iteration count or horizon above ``limits``, loads
    beyond :mod:`dock_sim.limits` (force, torque, pulse), a zero load, springs or
    dampers faster than its MIN_TIME_SCALE (upper_bound, damping), a lower bound above
    the upper one, weights that do not sum to 1, c1, c2, inertia_min, inertia_max above
    MAX_PSO_COEFFICIENT, inertia_min above inertia_max, a request whose
    :func:`~dock_controller.fitness.estimated_steps` exceed ``limits.max_estimated_steps``,
    a ``mechanism_file`` that :mod:`dock_sim.description` refuses."""
    r, lim = request, limits or SearchLimits()
    try:
        mechanism = read_mechanism(r.mechanism_file) if r.mechanism_file else PAPER
    except MechanismError as err:
        raise ValueError(f"mechanism_file: {err}") from None
    n_swarm = int(_or(r.swarm_size, DEFAULT_SWARM_SIZE, "swarm_size", lim.max_swarm_size))
    n_iter = int(
        _or(r.max_iterations, DEFAULT_MAX_ITERATIONS, "max_iterations", lim.max_iterations_limit)
    )
    horizon = _or(r.horizon, P.HORIZON_SECTION_51)
    if horizon > lim.max_horizon:
        raise ValueError(f"horizon: {horizon:g} s is above the limit {lim.max_horizon:g} s")
    case = CollisionCase(
        damping=_array(r.damping, P.DAMPING_TABLE3),
        force=_array(r.force, P.PULSE_FORCE),
        torque=_array(r.torque, P.PULSE_TORQUE),
        pulse=_or(r.pulse, P.PULSE_DURATION),
        horizon=horizon,
    )
    problem_text = check_load(case.force, case.torque, case.pulse)
    if problem_text is not None:
        raise ValueError(problem_text.replace("duration:", "pulse:", 1))
    if not (np.any(case.force != 0.0) or np.any(case.torque != 0.0)):
        raise ValueError(
            "force, torque: the load is zero, so every peak would be 0 and the fitness of "
            "eq. (21) (control amplitude / peak) is undefined; give a non-zero force or "
            "torque (empty: the Section 5.1 pulse)"
        )
    problem = StiffnessProblem(
        case,
        _array(r.lower_bound, DEFAULT_LOWER_BOUND),
        _array(r.upper_bound, DEFAULT_UPPER_BOUND),
        _array(r.weights, DEFAULT_WEIGHTS),
        lim.feasibility_margin,
        mechanism,
    )
    body = mechanism.body
    for problem_text in (
        check_joints("damping", case.damping, stiffness=problem.lower, mechanism=body),
        check_joints("upper_bound", problem.upper, damping=case.damping, mechanism=body),
    ):
        if problem_text is not None:
            raise ValueError(problem_text)
    steps = estimated_steps(
        n_swarm, n_iter, horizon, fastest_time_scale(problem.upper, case.damping, body)
    )
    if steps > lim.max_estimated_steps:
        raise ValueError(
            f"swarm_size, max_iterations, horizon: {n_swarm} x {n_iter} x {horizon:g} s "
            f"is about {steps:.2g} integrator steps, above the limit "
            f"{lim.max_estimated_steps:.2g} (the paper's search is 1.5e8)"
        )
    return problem, *_pso_settings(r, lim, n_swarm, n_iter)


def _pso_settings(
    r: StiffnessRequest, lim: SearchLimits, n_swarm: int, n_iter: int
) -> tuple[PSOSettings, ConvergenceReport]:
    """The PSO settings of the request and the eq. (23) report (refused when the limits
    require convergence)."""
    top = MAX_PSO_COEFFICIENT
    settings = PSOSettings(
        swarm_size=n_swarm,
        max_iterations=n_iter,
        c1=_or(r.c1, DEFAULT_C1, "c1", top),
        c2=_or(r.c2, DEFAULT_C2, "c2", top),
        inertia_min=_or(r.inertia_min, DEFAULT_INERTIA_MIN, "inertia_min", top),
        inertia_max=_or(r.inertia_max, DEFAULT_INERTIA_MAX, "inertia_max", top),
        velocity_clamp=lim.velocity_clamp,
        stop_below=None if r.run_all_iterations else DEFAULT_STOP_BELOW,
        seed=int(r.seed),
    )
    if settings.inertia_min > settings.inertia_max:
        raise ValueError(
            f"inertia_min: ω1 = {settings.inertia_min} is above inertia_max ω2 = "
            f"{settings.inertia_max}"
        )
    report = settings.validate(require_convergence=False)
    if lim.require_convergence and not report.ok:
        first = report.reasons[0]
        name = (
            "inertia_max"
            if "(23a)" in first
            else "c1, c2, inertia_max"
            if "(23b)" in first
            else "c1, c2, inertia_min"
        )
        raise ValueError(f"{name}: PSO parameters violate eq. (23): {report}")
    return settings, report
