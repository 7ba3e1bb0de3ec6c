"""Scenarios ``pulse_6d`` and ``custom``: a rectangular pulse (paper Section 5.1).

* ``pulse_6d``: F = M = (m, m, m) with m = ``magnitude`` (default: the paper's 100 N
  and 100 N·m) for ``duration`` (default 0.01 s), ``start`` s after the scenario start;
* ``custom``: any ``force`` and ``torque`` (default: the Section 5.1 pulse), same
  ``duration`` and ``start``.

Loads within :mod:`dock_sim.limits` (finite, 10 kN / 10 kN·m, 10 µs to 1 h).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from dock_common.paper_tables import PULSE_DURATION, PULSE_FORCE, PULSE_TORQUE
from dock_sim.limits import MAX_PULSE_DURATION, check_load
from dock_sim.scenarios.registry import (
    Scenario,
    ScenarioError,
    ScenarioRequest,
    ScenarioSpec,
    register,
)

Triple = tuple[float, float, float]


def triple(v: Sequence[float]) -> Triple:
    return float(v[0]), float(v[1]), float(v[2])


def finite(name: str, values: Sequence[float]) -> None:
    """ScenarioError naming ``name`` unless every value is finite."""
    if not all(math.isfinite(float(v)) for v in values):
        raise ScenarioError(f"{name}: must be finite, got {list(values)}")


def start_of(request: ScenarioRequest) -> float:
    """The request's ``start`` [s] (default 0), finite and within [0, 1 h]."""
    if request.start is None:
        return 0.0
    s = float(request.start)
    if not (math.isfinite(s) and 0.0 <= s <= MAX_PULSE_DURATION):
        raise ScenarioError(f"start: must be in [0, {MAX_PULSE_DURATION:g}] s, got {s:g}")
    return s


def duration_of(request: ScenarioRequest) -> float:
    """The request's ``duration`` [s] (default: the paper's 0.01 s)."""
    if request.duration is None:
        return PULSE_DURATION
    finite("duration", [request.duration])
    return float(request.duration)


def pulse_spec(
    name: str, force: Sequence[float], torque: Sequence[float], request: ScenarioRequest
) -> ScenarioSpec:
    """A checked rectangular pulse; a load made from ``magnitude`` names that field."""
    duration, start = duration_of(request), start_of(request)
    problem = check_load(force, torque, duration)
    if problem is not None and request.magnitude is not None and not problem.startswith("dur"):
        problem = f"magnitude: gives {problem}"
    if problem is not None:
        raise ScenarioError(problem)
    return ScenarioSpec(name, triple(force), triple(torque), duration, start=start)


def _pulse_6d(request: ScenarioRequest) -> ScenarioSpec:
    if request.magnitude is None:
        return pulse_spec("pulse_6d", PULSE_FORCE, PULSE_TORQUE, request)
    finite("magnitude", [request.magnitude])
    m = float(request.magnitude)
    return pulse_spec("pulse_6d", (m,) * 3, (m,) * 3, request)


def _custom(request: ScenarioRequest) -> ScenarioSpec:
    if request.force is None and request.torque is None:
        return pulse_spec("custom", PULSE_FORCE, PULSE_TORQUE, request)
    force = request.force if request.force is not None else (0.0, 0.0, 0.0)
    torque = request.torque if request.torque is not None else (0.0, 0.0, 0.0)
    finite("force", force)
    finite("torque", torque)
    return pulse_spec("custom", force, torque, request)


PULSE_6D = register(
    Scenario(
        "pulse_6d",
        "Section 5.1: F = M = (m, m, m) on every axis (default 100 N, 100 N·m, 0.01 s)",
        ("magnitude", "duration", "start"),
        _pulse_6d,
    )
)
CUSTOM = register(
    Scenario(
        "custom",
        "a rectangular pulse of any force [N] and torque [N·m] (default: Section 5.1's)",
        ("force", "torque", "duration", "start"),
        _custom,
    )
)
