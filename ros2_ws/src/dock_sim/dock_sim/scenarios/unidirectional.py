"""Scenario ``unidirectional``: the six single-component pulses of Section 5.2 (Fig. 15).

One wrench component ``axis`` (fx, fy, fz: force at the tip [N]; mx, my, mz: torque on
segment 5 [N·m]) of ``magnitude`` (default the paper's 100) for ``duration`` (default
0.01 s), ``start`` s after the scenario start.
"""

from __future__ import annotations

from dock_common.paper_tables import UNIDIRECTIONAL_MAGNITUDE
from dock_sim.loads import AXES
from dock_sim.scenarios.pulse import finite, pulse_spec
from dock_sim.scenarios.registry import (
    Scenario,
    ScenarioError,
    ScenarioRequest,
    ScenarioSpec,
    register,
)


def _unidirectional(request: ScenarioRequest) -> ScenarioSpec:
    if request.axis not in AXES:
        raise ScenarioError(
            f"axis: must be one of {list(AXES)} for 'unidirectional', got {request.axis or ''!r}"
        )
    magnitude = UNIDIRECTIONAL_MAGNITUDE
    if request.magnitude is not None:
        finite("magnitude", [request.magnitude])
        magnitude = float(request.magnitude)
    w = [0.0] * 6
    w[AXES[request.axis]] = magnitude
    return pulse_spec("unidirectional", w[:3], w[3:], request)


UNIDIRECTIONAL = register(
    Scenario(
        "unidirectional",
        "Section 5.2: one component (axis fx..mz) of magnitude m (default 100, 0.01 s)",
        ("axis", "magnitude", "duration", "start"),
        _unidirectional,
    )
)
