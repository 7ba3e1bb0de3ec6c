"""Scenario ``docking``: the Section 6 contact with a free target (no external load).

``mode`` is a Table 9 mode (rigid, damping1, damping2; default damping2) for the
passive paths; ``target`` any :class:`dock_sim.docking_experiment.DockingScenario`
(default the Section 6 one: the campaign draws its own). The run always starts from
the Section 6 initial state; the load is the contact with the target.
"""

from __future__ import annotations

from dock_sim.docking_experiment import MODES, DockingScenario
from dock_sim.scenarios.registry import (
    Scenario,
    ScenarioError,
    ScenarioRequest,
    ScenarioSpec,
    register,
)

DOCKING_MODES = tuple(MODES)  # "rigid", "damping1", "damping2" (Table 9)
DOCKING_DEFAULT_MODE = "damping2"


def _docking(request: ScenarioRequest) -> ScenarioSpec:
    mode = request.mode or DOCKING_DEFAULT_MODE
    if mode not in MODES:
        raise ScenarioError(
            f"mode: unknown {mode!r} for scenario 'docking'; expected one of "
            f"{list(DOCKING_MODES)} (Table 9) or '' (= {DOCKING_DEFAULT_MODE!r})"
        )
    if request.target is not None and not isinstance(request.target, DockingScenario):
        raise ScenarioError(f"target: must be a DockingScenario, got {type(request.target)}")
    zero = (0.0, 0.0, 0.0)
    return ScenarioSpec("docking", zero, zero, 0.0, mode=mode, target=request.target)


DOCKING = register(
    Scenario(
        "docking",
        "Section 6: a free target meets the docking plate (mode rigid/damping1/damping2)",
        ("mode", "target"),
        _docking,
        autostart=False,
    )
)
