"""StartScenario requests → the collision to apply (paper Sections 5.1, 5.2 and 6).

Pure: sim_node turns each request (and its ``autostart_scenario`` parameter) into a
:class:`ScenarioSpec` here, and answers a :class:`ScenarioError`, whose text names the
offending request field, with ``success: false``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from dock_common import topics
from dock_common.paper_tables import (
    PULSE_DURATION,
    PULSE_FORCE,
    PULSE_TORQUE,
    UNIDIRECTIONAL_MAGNITUDE,
)
from dock_sim.docking_experiment import MODES
from dock_sim.limits import check_load
from dock_sim.loads import AXES, LoadSchedule

SCENARIOS = ("pulse_6d", "unidirectional", "custom", "docking")
DOCKING_MODES = tuple(MODES)  # "rigid", "damping1", "damping2" (Table 9)
DOCKING_DEFAULT_MODE = "damping2"


class ScenarioError(ValueError):
    """A StartScenario request that cannot be served; the text names the field."""


@dataclass(frozen=True)
class ScenarioSpec:
    """A collision to apply: a rectangular pulse (Section 5.1 / 5.2), or the Section 6
    docking contact (``mode`` set, no external load)."""

    name: str
    force: tuple[float, float, float]
    torque: tuple[float, float, float]
    duration: float
    mode: str = ""  # docking only: a key of dock_sim.docking_experiment.MODES

    def __post_init__(self) -> None:
        """The load limits of :mod:`dock_sim.limits` (finite, within 10 kN / 10 kN·m,
        10 µs to 1 h); a pulse_6d or unidirectional load names its ``magnitude``."""
        problem = None if self.docking else check_load(self.force, self.torque, self.duration)
        if problem is not None and self.name != "custom" and not problem.startswith("duration"):
            problem = f"magnitude: gives {problem}"
        if problem is not None:
            raise ScenarioError(problem)

    @property
    def docking(self) -> bool:
        return bool(self.mode)

    def schedule(self, start: float) -> LoadSchedule:
        if self.docking:
            return LoadSchedule.none()
        return LoadSchedule.pulse(self.force, self.torque, self.duration, start)

    def describe(self, start: float) -> str:
        """The response message of a started pulse."""
        return (
            f"{self.name}: force {list(self.force)} N, torque {list(self.torque)} N*m for "
            f"{self.duration:g} s from t = {start:.6g} s"
        )


def _triple(v: Sequence[float]) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


def scenario_spec(
    scenario: str,
    axis: str = "",
    magnitude: float = 0.0,
    force: Sequence[float] = (0.0, 0.0, 0.0),
    torque: Sequence[float] = (0.0, 0.0, 0.0),
    duration: float = 0.0,
    *,
    mode: str = "",
) -> ScenarioSpec:
    """The load of a StartScenario request; zero/empty fields take the paper's defaults.

    * "pulse_6d": Section 5.1, F = M = (m, m, m) with m = magnitude (0 → the paper's
      100 N and 100 N·m);
    * "unidirectional": Section 5.2, one component ``axis`` (fx..mz) of ``magnitude``;
    * "custom": ``force`` and ``torque`` as given; both all-zero → the Section 5.1 pulse;
    * "docking": Section 6 contact with the target in ``mode`` "rigid", "damping1" or
      "damping2" (Table 9; "" → "damping2"); no load field may be set.

    Raises:
        ScenarioError: naming the offending field.
    """
    if scenario not in SCENARIOS:
        raise ScenarioError(f"scenario: unknown {scenario!r}; expected one of {list(SCENARIOS)}")
    if scenario != "docking" and mode:
        raise ScenarioError(f"mode: only used by scenario 'docking', not {scenario!r}")
    if scenario == "docking":
        return docking_spec(mode, axis, magnitude, force, torque, duration)
    for field_name, values in (
        ("force", force),
        ("torque", torque),
        ("magnitude", [magnitude]),
        ("duration", [duration]),
    ):
        if not all(math.isfinite(v) for v in values):
            raise ScenarioError(f"{field_name}: must be finite, got {list(values)}")
    if duration < 0.0:
        raise ScenarioError(
            f"duration: must be >= 0 (0 = the paper's {PULSE_DURATION} s), got {duration}"
        )
    dur = duration if duration > 0.0 else PULSE_DURATION
    mag = magnitude if magnitude != 0.0 else UNIDIRECTIONAL_MAGNITUDE
    given_load = any(v != 0.0 for v in (*force, *torque))
    if scenario != "custom" and given_load:
        raise ScenarioError(f"force/torque: only used by scenario 'custom', not {scenario!r}")
    if scenario != "unidirectional" and axis:
        raise ScenarioError(f"axis: only used by scenario 'unidirectional', not {scenario!r}")
    if scenario == "pulse_6d":
        if magnitude == 0.0:
            return ScenarioSpec(scenario, _triple(PULSE_FORCE), _triple(PULSE_TORQUE), dur)
        return ScenarioSpec(scenario, (magnitude,) * 3, (magnitude,) * 3, dur)
    if scenario == "unidirectional":
        if axis not in AXES:
            raise ScenarioError(
                f"axis: must be one of {list(AXES)} for 'unidirectional', got {axis!r}"
            )
        w = [0.0] * 6
        w[AXES[axis]] = mag
        return ScenarioSpec(scenario, _triple(w[:3]), _triple(w[3:]), dur)
    if magnitude != 0.0:
        raise ScenarioError("magnitude: not used by scenario 'custom' (give force/torque)")
    if not given_load:
        return ScenarioSpec(scenario, _triple(PULSE_FORCE), _triple(PULSE_TORQUE), dur)
    return ScenarioSpec(scenario, _triple(force), _triple(torque), dur)


def docking_spec(
    mode: str,
    axis: str = "",
    magnitude: float = 0.0,
    force: Sequence[float] = (0.0, 0.0, 0.0),
    torque: Sequence[float] = (0.0, 0.0, 0.0),
    duration: float = 0.0,
) -> ScenarioSpec:
    """The Section 6 docking request in ``mode`` ("" → "damping2"); every load field
    must be left empty (the load is the contact with the target)."""
    mode = mode or DOCKING_DEFAULT_MODE
    if mode not in MODES:
        raise ScenarioError(
            f"mode: unknown {mode!r} for scenario 'docking'; expected one of "
            f"{list(DOCKING_MODES)} (Table 9) or '' (= {DOCKING_DEFAULT_MODE!r})"
        )
    unused = "not used by scenario 'docking' (the load is the contact with the target)"
    if axis:
        raise ScenarioError(f"axis: {unused}")
    if magnitude != 0.0:
        raise ScenarioError(f"magnitude: {unused}")
    if any(v != 0.0 for v in (*force, *torque)):
        raise ScenarioError(f"force/torque: {unused}")
    if duration != 0.0:
        raise ScenarioError(
            "duration: not used by scenario 'docking' (the run goes on until the next "
            "StartScenario)"
        )
    return ScenarioSpec("docking", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, mode=mode)


def autostart_spec(value: str) -> ScenarioSpec:
    """The scenario of sim_node's ``autostart_scenario`` parameter ('' is none: do not
    call this): 'pulse_6d', 'custom' or 'unidirectional:<axis>'."""
    name, _, axis = value.partition(":")
    if name == "docking":
        raise ScenarioError(
            f"'docking' cannot be autostarted; start it with the {topics.START_SCENARIO} service"
        )
    if name == "unidirectional" and not axis:
        raise ScenarioError("write 'unidirectional:<axis>' with axis one of fx..mz")
    return scenario_spec(name, axis=axis)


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
    )
