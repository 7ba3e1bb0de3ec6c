"""Collision scenarios as a registry (paper Sections 5.1, 5.2 and 6, and any wrench).

Each scenario is one module of this package that registers itself
(:mod:`dock_sim.scenarios.registry`): ``pulse_6d`` and ``custom``
(:mod:`~dock_sim.scenarios.pulse`), ``unidirectional``
(:mod:`~dock_sim.scenarios.unidirectional`), ``docking``
(:mod:`~dock_sim.scenarios.docking`) and ``wrench_csv``
(:mod:`~dock_sim.scenarios.wrench_csv`). sim_node's StartScenario, ``dock simulate``
(open and closed loop), ``dock evaluate``, campaigns and ``dock tune`` all build their
:class:`ScenarioSpec` here, so they offer the same set; docs/scenarios.md tells how to
add one.

Pure: sim_node turns each request (and its ``autostart_scenario`` parameter) into a
spec with :func:`request_spec` / :func:`autostart_spec` and answers a
:class:`ScenarioError`, whose text names the offending field, with ``success: false``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from dock_common import topics

# isort: off
# Each module registers its scenarios at import; this order is the one help texts list.
from dock_sim.scenarios import pulse as _pulse  # noqa: F401  (pulse_6d, custom)
from dock_sim.scenarios import unidirectional as _unidirectional  # noqa: F401
from dock_sim.scenarios import docking as _docking
from dock_sim.scenarios import wrench_csv as _wrench_csv  # noqa: F401

# isort: on
from dock_sim.scenarios.registry import (
    FIELDS,
    Scenario,
    ScenarioError,
    ScenarioRequest,
    ScenarioSpec,
    get,
    make,
    names,
    register,
    unused,
)

DOCKING_MODES = _docking.DOCKING_MODES
DOCKING_DEFAULT_MODE = _docking.DOCKING_DEFAULT_MODE
#: The registered scenarios (StartScenario's ``scenario`` values).
SCENARIOS = names()

__all__ = [
    "DOCKING_DEFAULT_MODE",
    "DOCKING_MODES",
    "FIELDS",
    "SCENARIOS",
    "TEXT_ARGUMENTS",
    "Scenario",
    "ScenarioError",
    "ScenarioRequest",
    "ScenarioSpec",
    "autostart_spec",
    "check_autostart",
    "get",
    "make",
    "names",
    "register",
    "request_spec",
    "scenario_spec",
    "spec_from_text",
    "text_forms",
    "unused",
]


def _given_triple(v: Sequence[float]) -> tuple[float, float, float] | None:
    t = (float(v[0]), float(v[1]), float(v[2]))
    return None if t == (0.0, 0.0, 0.0) else t


def scenario_spec(
    scenario: str,
    axis: str = "",
    magnitude: float = 0.0,
    force: Sequence[float] = (0.0, 0.0, 0.0),
    torque: Sequence[float] = (0.0, 0.0, 0.0),
    duration: float = 0.0,
    *,
    mode: str = "",
    start: float = 0.0,
    file: str = "",
    target: Any = None,
) -> ScenarioSpec:
    """The spec of a request in StartScenario's convention: a zero or empty field is
    "not given" (the scenario's default: the paper's 100 N / N·m, 0.01 s, damping2).

    Raises:
        ScenarioError: naming the offending field.
    """
    request = ScenarioRequest(
        axis=axis or None,
        magnitude=None if magnitude == 0.0 else float(magnitude),
        force=_given_triple(force),
        torque=_given_triple(torque),
        duration=None if duration == 0.0 else float(duration),
        start=None if start == 0.0 else float(start),
        mode=mode or None,
        file=file or None,
        target=target,
    )
    return make(scenario, request)


#: The scenarios a one-word setting writes 'name:<argument>': the request field the
#: argument sets, and what to write when it is missing ('' = optional).
TEXT_ARGUMENTS: dict[str, tuple[str, str]] = {
    "unidirectional": ("axis", "with axis one of fx..mz"),
    "wrench_csv": ("file", "with the path of a CSV file"),
    "docking": ("mode", ""),
}


def spec_from_text(value: str) -> ScenarioSpec:
    """The scenario of a one-word setting (``dock tune --scenarios``, ``dock evaluate
    --scenario``, sim_node's ``autostart_scenario``): a registered name with its
    defaults, or 'name:<argument>' (:data:`TEXT_ARGUMENTS`: 'unidirectional:<axis>',
    'wrench_csv:<file>', 'docking[:<mode>]')."""
    name, _, arg = value.partition(":")
    if name in TEXT_ARGUMENTS:
        field, missing = TEXT_ARGUMENTS[name]
        if missing and not arg:
            raise ScenarioError(f"write '{name}:<{field}>' {missing}")
        return scenario_spec(name, **{field: arg})
    if arg:
        raise ScenarioError(f"scenario: {name!r} takes no ':<argument>', got {value!r}")
    return scenario_spec(name)


def text_forms(*, autostart: bool = False) -> list[str]:
    """How :func:`spec_from_text` writes each registered scenario ('name',
    'name:<argument>', 'name[:<argument>]' when optional); with ``autostart`` only those
    :func:`autostart_spec` accepts."""
    out = []
    for name in names():
        if autostart and not get(name).autostart:
            continue
        if name not in TEXT_ARGUMENTS:
            out.append(name)
            continue
        field, missing = TEXT_ARGUMENTS[name]
        out.append(f"{name}:<{field}>" if missing else f"{name}[:<{field}>]")
    return out


def autostart_spec(value: str) -> ScenarioSpec:
    """The scenario of sim_node's ``autostart_scenario`` parameter ('' is none: do not
    call this): :func:`spec_from_text` of a scenario that may be autostarted."""
    name = value.partition(":")[0]
    if name in names() and not get(name).autostart:
        raise ScenarioError(
            f"{name!r} cannot be autostarted; start it with the {topics.START_SCENARIO} service"
        )
    return spec_from_text(value)


def check_autostart(value: Any) -> str | None:
    """Why ``value`` cannot be the ``autostart_scenario`` parameter, or None."""
    if value == "":
        return None
    try:
        autostart_spec(value)
    except ScenarioError as err:
        return str(err)
    return None


def request_spec(request: Any) -> ScenarioSpec | None:
    """The collision of a StartScenario request (dock_msgs/srv/StartScenario fields), or
    None for a reset alone (empty ``scenario`` with ``reset``).

    Raises:
        ScenarioError: naming the offending field.
    """
    if request.scenario == "" and request.reset:
        return None
    f, m = request.force, request.torque
    return scenario_spec(
        request.scenario,
        request.axis,
        request.magnitude,
        (f.x, f.y, f.z),
        (m.x, m.y, m.z),
        request.duration,
        mode=request.mode,
        start=float(getattr(request, "start", 0.0)),
        file=str(getattr(request, "file", "")),
    )
