"""The scenario registry: what a collision scenario is and how it is asked for (pure).

A scenario is one module of this package that calls :func:`register` once with a
:class:`Scenario`: its name, a one-line summary, the request fields it uses and a
function from a :class:`ScenarioRequest` to the :class:`ScenarioSpec` every path runs
(sim_node's StartScenario, ``dock simulate`` open and closed loop, ``dock evaluate``,
campaigns, ``dock tune``). A request field that the chosen scenario does not use is
refused with a :class:`ScenarioError` naming the field, never dropped.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING

from dock_sim.loads import LoadSchedule

if TYPE_CHECKING:  # the docking geometry; imported lazily (it loads numba kernels)
    from dock_sim.docking_experiment import DockingScenario

#: Every request field, in the order the help lists them (SI units).
FIELDS = ("axis", "magnitude", "force", "torque", "duration", "start", "mode", "file", "target")


class ScenarioError(ValueError):
    """A scenario request that cannot be served; the text names the field."""


@dataclass(frozen=True)
class ScenarioRequest:
    """The fields of a scenario request; None is "not given" (the scenario's default).

    Attributes:
        axis: unidirectional component, one of fx, fy, fz, mx, my, mz.
        magnitude: pulse magnitude [N or N·m].
        force, torque: (3,) pulse force at the tip of segment 5 [N] and torque on
            segment 5 [N·m], inertial frame.
        duration: pulse length [s].
        start: delay of the load after the scenario start [s].
        mode: docking mode (Table 9: rigid, damping1, damping2).
        file: path of a wrench time series (CSV: t, Fx, Fy, Fz, Mx, My, Mz; SI).
        target: the docking geometry and target (a DockingScenario).
    """

    axis: str | None = None
    magnitude: float | None = None
    force: tuple[float, float, float] | None = None
    torque: tuple[float, float, float] | None = None
    duration: float | None = None
    start: float | None = None
    mode: str | None = None
    file: str | None = None
    target: DockingScenario | None = None

    def given(self) -> list[str]:
        """The names of the fields set, in :data:`FIELDS` order."""
        return [f.name for f in fields(self) if getattr(self, f.name) is not None]


@dataclass(frozen=True)
class ScenarioSpec:
    """A collision to apply, as every path runs it.

    Attributes:
        name: the registered scenario.
        force, torque: a rectangular pulse's force [N] and torque [N·m] (zero otherwise).
        duration: how long the load lasts [s] (0: docking, the contact is the load).
        mode: docking only, a key of dock_sim.docking_experiment.MODES.
        start: the load begins this long after the scenario start [s].
        wrench: a wrench time series (times from the load's beginning) replacing the
            pulse; None for a pulse.
        target: docking only, the DockingScenario (None: the Section 6 default).
        source: where a wrench series came from (a file path), for messages.
    """

    name: str
    force: tuple[float, float, float]
    torque: tuple[float, float, float]
    duration: float
    mode: str = ""
    start: float = 0.0
    wrench: LoadSchedule | None = field(default=None, compare=False)
    target: DockingScenario | None = field(default=None, compare=False)
    source: str = ""

    @property
    def docking(self) -> bool:
        return bool(self.mode)

    def schedule(self, start: float) -> LoadSchedule:
        """The external load for a scenario started at ``start`` [s] (none: docking)."""
        if self.docking:
            return LoadSchedule.none()
        if self.wrench is not None:
            return self.wrench.shifted(start + self.start)
        return LoadSchedule.pulse(self.force, self.torque, self.duration, start + self.start)

    def describe(self, start: float) -> str:
        """The response message of a started scenario."""
        at = f"from t = {start + self.start:.6g} s"
        if self.wrench is not None:
            return (
                f"{self.name}: {self.wrench.t0.size} wrench segments from {self.source} "
                f"over {self.duration:g} s {at}"
            )
        return (
            f"{self.name}: force {list(self.force)} N, torque {list(self.torque)} N*m for "
            f"{self.duration:g} s {at}"
        )


@dataclass(frozen=True)
class Scenario:
    """One registered scenario.

    Attributes:
        name: what a request names it by.
        summary: one line for help texts and docs/scenarios.md.
        uses: the :class:`ScenarioRequest` fields it reads; any other is refused.
        build: the request (only ``uses`` fields set) -> the spec; raises ScenarioError.
        autostart: whether sim_node's ``autostart_scenario`` may name it.
    """

    name: str
    summary: str
    uses: tuple[str, ...]
    build: Callable[[ScenarioRequest], ScenarioSpec]
    autostart: bool = True

    def __post_init__(self) -> None:
        unknown = set(self.uses) - set(FIELDS)
        if unknown:
            raise ValueError(f"scenario {self.name!r}: unknown fields {sorted(unknown)}")


_REGISTRY: dict[str, Scenario] = {}


def register(scenario: Scenario) -> Scenario:
    """Add a scenario (one call per scenario module, at import)."""
    if scenario.name in _REGISTRY and _REGISTRY[scenario.name] is not scenario:
        raise ValueError(f"scenario {scenario.name!r} is registered twice")
    _REGISTRY[scenario.name] = scenario
    return scenario


def names() -> tuple[str, ...]:
    """The registered scenarios, in registration order."""
    return tuple(_REGISTRY)


def get(name: str) -> Scenario:
    """The scenario called ``name``; ScenarioError naming ``scenario`` if none is."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ScenarioError(
            f"scenario: unknown {name!r}; expected one of {list(_REGISTRY)}"
        ) from None


def unused(name: str, request: ScenarioRequest) -> list[str]:
    """The fields of ``request`` that scenario ``name`` does not use."""
    uses = get(name).uses
    return [f for f in request.given() if f not in uses]


def make(name: str, request: ScenarioRequest | None = None) -> ScenarioSpec:
    """The spec of scenario ``name`` for ``request``.

    Raises:
        ScenarioError: an unknown scenario, a field it does not use, or a bad value,
            the text starting with the field's name.
    """
    request = request or ScenarioRequest()
    scenario = get(name)
    extra = unused(name, request)
    if extra:
        uses = ", ".join(scenario.uses) or "no field"
        raise ScenarioError(f"{extra[0]}: not used by scenario {name!r} (it uses {uses})")
    return scenario.build(request)
