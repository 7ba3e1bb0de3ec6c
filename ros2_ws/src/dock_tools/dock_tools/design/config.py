"""Design config: a campaign's envelope and criteria plus what ``dock design`` chooses.

A design config is a campaign config (dock_tools.campaign.config: the same keys, the
same checks and one-line errors; its ``cases`` and ``seed`` are the N design cases every
candidate meets) with one more key, ``design``::

    design:
      population: 16            # NSGA-II population (candidates per generation)
      generations: 8            # generations (population × generations candidates)
      seed: 1                   # the sampler's seed
      variables:                # decision variables: [low, high], {choice: [...]} or a value
        stiffness_gyro_x: [0.2865, 5.73]    # N·m/rad (the paper's PSO box at most)
        damper_scale_gyro_x: [0.5, 4.0]     # MR damper size against the paper's
        lock_holding_gyro_x: [1.0, 10.0]    # N·m (controller modes only)
        mode: {choice: [damping2, skyhook_on_off]}
        lock_strategy: {choice: [rate, swing]}
        hold_time: [0.0, 0.5]               # controller settings of dock tune's spaces
      objectives: [success_rate, margin_min, peak_base_rate, cost]
      cost: {lock_holding_gyro_x: 1.0}      # hardware cost: Σ weight × variable
      baseline: {mode: damping2}            # the design it is compared with
      holdout: {cases: 1000, seed: 7}       # the verification case set
      verify: 3                             # front designs verified (plus the baseline)

Variables not named keep the baseline's value. Names and units (SI): ``stiffness_<joint>``
[N·m/rad ×3, N/m], ``damper_scale_<joint>`` [-], ``lock_holding_<joint>`` [N·m ×3, N],
joint one of gyro_x, gyro_y, gyro_z, slide_z; ``mode`` (the campaign's modes);
``lock_strategy`` (rate or swing) and the strategy settings of
:data:`dock_controller.tuning.SPACES` (a candidate uses those of its strategy).

:func:`load_design` checks the whole file and raises
:class:`~dock_tools.campaign.config.ConfigError` naming the key before anything runs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dock_common import paper_tables as P
from dock_controller.capture_sequence import LOCK_STRATEGIES
from dock_tools.campaign.config import (
    DOCKING_PASSIVE_MODES,
    JOINTS,
    MAX_DAMPER_SCALE,
    MAX_HARDWARE,
    PULSE_MODES,
    CampaignConfig,
    ConfigError,
    _number,
    check_contact_refinement,
    controller_modes,
    parse_config,
    read_yaml,
    to_plain,
)

#: Objectives: name → (direction, what it is).
OBJECTIVES: dict[str, tuple[str, str]] = {
    "success_rate": ("maximize", "fraction of the design cases that pass every criterion"),
    "margin_min": ("maximize", "smallest margin_min over the design cases"),
    "margin_median": ("maximize", "median margin_min over the design cases"),
    "peak_base_rate": ("minimize", "largest peak base rate over the design cases [rad/s]"),
    "cost": ("minimize", "hardware cost: Σ design.cost weight × variable"),
}
DEFAULT_OBJECTIVES = ("success_rate", "margin_min", "peak_base_rate", "cost")
HARDWARE_GROUPS = ("stiffness", "damper_scale", "lock_holding")
STRATEGIES = LOCK_STRATEGIES  # the registered lock strategies (dock_controller)
MAX_CANDIDATES = 100_000
MAX_VERIFY = 50


def _paper_box() -> tuple[np.ndarray, np.ndarray]:
    """The paper's stiffness search box (the PSO's default bounds, Section 4)."""
    from dock_controller.fitness import DEFAULT_LOWER_BOUND, DEFAULT_UPPER_BOUND

    return DEFAULT_LOWER_BOUND, DEFAULT_UPPER_BOUND


def _strategy_dims() -> dict[str, tuple[float, float]]:
    """Strategy settings a design may search: name → the widest range of dock tune's."""
    from dock_controller.tuning import SPACES

    out: dict[str, tuple[float, float]] = {}
    for dims in SPACES.values():
        for d in dims:
            lo, hi = out.get(d.name, (d.low, d.high))
            out[d.name] = (min(lo, d.low), max(hi, d.high))
    return out


@dataclass(frozen=True)
class Variable:
    """One decision variable: ``kind`` fixed (``value``), float (``low``..``high``) or
    choice (``choices``)."""

    name: str
    kind: str
    low: float = math.nan
    high: float = math.nan
    choices: tuple[str, ...] = ()
    value: Any = None


@dataclass(frozen=True)
class DesignConfig:
    """A checked design config (``raw``: the normalised mapping)."""

    campaign: CampaignConfig
    variables: dict[str, Variable]
    baseline: dict[str, Any]
    objectives: tuple[str, ...]
    cost: dict[str, float]
    population: int
    generations: int
    seed: int
    holdout_cases: int
    holdout_seed: int
    verify: int
    raw: dict[str, Any] = field(repr=False)

    @property
    def searched(self) -> dict[str, Variable]:
        return {k: v for k, v in self.variables.items() if v.kind != "fixed"}

    def holdout_campaign(self) -> CampaignConfig:
        """The verification campaign: the envelope with another seed and case count."""
        return parse_config(
            {**self.campaign.raw, "cases": self.holdout_cases, "seed": self.holdout_seed}
        )


def variable_names(scenario: str) -> list[str]:
    """Every decision variable a design of ``scenario`` may name."""
    names = [f"{g}_{j}" for g in ("stiffness", "damper_scale") for j in JOINTS] + ["mode"]
    if scenario == "docking":
        names += [f"lock_holding_{j}" for j in JOINTS]
        names += ["lock_strategy", *_strategy_dims()]
    return names


def _nominal(campaign: CampaignConfig) -> dict[str, Any]:
    """The baseline's default: the campaign's nominal mode and springs, the paper's
    dampers, locks and controller settings."""
    from dock_controller.controller_settings import PARAMETERS
    from dock_controller.tuning import SPACES
    from dock_tools.campaign.cases import STIFFNESS

    d = campaign.dispersions.get("mode")
    mode = d.params[0] if d is not None else next(i for i in campaign.inputs).nominal
    k = STIFFNESS[next(i for i in campaign.inputs if i.name == "stiffness_set").nominal]
    if campaign.hardware.stiffness is not None:
        k = np.asarray(campaign.hardware.stiffness)
    out: dict[str, Any] = {"mode": mode}
    for i, j in enumerate(JOINTS):
        out[f"stiffness_{j}"] = float(k[i])
        out[f"damper_scale_{j}"] = float(campaign.hardware.damper_scale[i])
    if campaign.scenario == "docking":
        holding = campaign.hardware.lock_holding or P.LOCK_HOLDING
        for i, j in enumerate(JOINTS):
            out[f"lock_holding_{j}"] = float(holding[i])
        base = PARAMETERS.defaults()
        out["lock_strategy"] = base["lock_strategy"]
        for dims in SPACES.values():
            for dim in dims:
                out[dim.name] = float(dim.current(base))
    return out


def _bounds(name: str) -> tuple[float, float, bool]:
    """(low, high, low excluded) of a real variable."""
    group, _, joint = name.rpartition("_")
    for g in HARDWARE_GROUPS:
        if name.startswith(g + "_"):
            i = JOINTS.index(name[len(g) + 1 :])
            if g == "stiffness":
                lo, hi = _paper_box()
                return float(lo[i]), float(hi[i]), False
            if g == "damper_scale":
                return 0.0, MAX_DAMPER_SCALE, True
            return 0.0, float(MAX_HARDWARE[i]), True
    lo, hi = _strategy_dims()[name]
    del group, joint
    return lo, hi, False


def _modes(scenario: str) -> tuple[str, ...]:
    """The modes a design of ``scenario`` may choose: a load scenario's (pulse,
    unidirectional, wrench_csv) damping sets, a docking's passive and controller modes."""
    if scenario != "docking":
        return PULSE_MODES
    return tuple(m for m in DOCKING_PASSIVE_MODES if m != "rigid") + controller_modes()


def _variable(scenario: str, name: str, spec: Any) -> Variable:
    key = f"design.variables.{name}"
    if name in ("mode", "lock_strategy"):
        allowed = _modes(scenario) if name == "mode" else STRATEGIES
        if isinstance(spec, str):
            values: list[Any] = [spec]
        elif isinstance(spec, Mapping) and set(spec) == {"choice"}:
            values = spec["choice"]
            if not isinstance(values, list) or not values:
                raise ConfigError(f"{key}.choice: must be a non-empty list, got {values!r}")
        else:
            raise ConfigError(f"{key}: must be a name or {{choice: [...]}}, got {spec!r}")
        for i, v in enumerate(values):
            if v not in allowed:
                raise ConfigError(
                    f"{key}.choice[{i}]: unknown {name} {v!r}; expected one of {list(allowed)}"
                )
        if len(set(values)) != len(values):
            raise ConfigError(f"{key}.choice: names a value twice")
        if len(values) == 1:
            return Variable(name, "fixed", value=values[0])
        return Variable(name, "choice", choices=tuple(values))
    lo_ok, hi_ok, open_low = _bounds(name)
    where = (
        " (the paper's stiffness box, dock_controller.fitness)"
        if name.startswith("stiffness_")
        else ""
    )

    def inside(k: str, v: float) -> float:
        if (v <= lo_ok if open_low else v < lo_ok) or v > hi_ok:
            left = "(" if open_low else "["
            raise ConfigError(f"{k}: must be in {left}{lo_ok:g}, {hi_ok:g}]{where}, got {v:g}")
        return v

    if isinstance(spec, list):
        if len(spec) != 2:
            raise ConfigError(f"{key}: must be [low, high] or a number, got {spec!r}")
        lo = inside(f"{key}[0]", _number(f"{key}[0]", spec[0]))
        hi = inside(f"{key}[1]", _number(f"{key}[1]", spec[1]))
        if not lo < hi:
            raise ConfigError(f"{key}: empty range [{lo:g}, {hi:g}] (need low < high)")
        return Variable(name, "float", low=lo, high=hi)
    return Variable(name, "fixed", value=inside(key, _number(key, spec)))


def _count(key: str, value: Any, lo: int, hi: int) -> int:
    v = _number(key, value, integer=True)
    if not lo <= v <= hi:
        raise ConfigError(f"{key}: must be in [{lo}, {hi}], got {v}")
    return int(v)


def parse_design(data: Any, source: str = "config") -> DesignConfig:
    """Check a design config mapping (module docstring); ConfigError names the key.

    The steps: the campaign part and the ``design`` mapping (:func:`_design_mapping`),
    the variables (:func:`_design_variables`), the baseline (:func:`_design_baseline`),
    that a controller mode uses every controller variable, the objectives
    (:func:`_design_objectives`), the cost weights (:func:`_design_cost`), and the
    search's budget (:func:`_design_budget`)."""
    campaign, spec = _design_mapping(data, source)
    names = variable_names(campaign.scenario)
    variables = _design_variables(spec, campaign, names)
    baseline = _design_baseline(spec, campaign, names)
    modes = _candidate_modes(variables, baseline)
    controllers = [m for m in modes if m in controller_modes()]
    for name in variables:
        if (name.startswith("lock_holding_") or name not in _hardware_or_mode()) and not (
            controllers
        ):
            raise ConfigError(
                f"design.variables.{name}: no candidate mode uses it (modes {list(modes)} "
                "are passive: no locks, no controller)"
            )
    obj_in = _design_objectives(spec)
    cost = _design_cost(spec, names, obj_in)
    budget = _design_budget(spec, campaign)
    raw = {
        **campaign.raw,
        "design": {
            "population": budget["population"],
            "generations": budget["generations"],
            "seed": budget["seed"],
            "variables": {k: to_plain(v) for k, v in spec["variables"].items()},
            "objectives": list(obj_in),
            "cost": cost,
            "baseline": baseline,
            "holdout": {"cases": budget["holdout_cases"], "seed": budget["holdout_seed"]},
            "verify": budget["verify"],
        },
    }
    return DesignConfig(
        campaign=campaign,
        variables=variables,
        baseline=baseline,
        objectives=tuple(obj_in),
        cost=cost,
        raw=raw,
        **budget,
    )


def _design_mapping(data: Any, source: str) -> tuple[CampaignConfig, Mapping[str, Any]]:
    """The campaign part (parse_config of every key but ``design``) and the ``design``
    mapping with known keys only."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: must be a YAML mapping, got {type(data).__name__}")
    if "design" not in data:
        raise ConfigError("design: missing (what dock design chooses; see docs/dock-design.md)")
    spec = data["design"]
    if data.get("controller"):
        raise ConfigError(
            "controller: a design sets the controller (design.variables, design.baseline)"
        )
    campaign = parse_config({k: v for k, v in data.items() if k != "design"}, source)
    if not isinstance(spec, Mapping):
        raise ConfigError("design: must be a mapping (variables, objectives, cost, ...)")
    known = {
        "population",
        "generations",
        "seed",
        "variables",
        "objectives",
        "cost",
        "baseline",
        "holdout",
        "verify",
    }
    unknown = sorted(set(spec) - known)
    if unknown:
        raise ConfigError(f"design.{unknown[0]}: unknown key (known: {sorted(known)})")
    for key in ("mode", "stiffness_set"):
        d = campaign.dispersions.get(key)
        if d is not None and len(d.params) > 1:
            raise ConfigError(
                f"dispersions.{key}: a design chooses this (design.variables); give the "
                "baseline's value alone or leave it out"
            )
    return campaign, spec


def _design_variables(
    spec: Mapping[str, Any], campaign: CampaignConfig, names: list[str]
) -> dict[str, Variable]:
    """``design.variables``: each a known variable of the scenario with its bounds or
    choices; the searched modes' contact refinement checked."""
    scenario = campaign.scenario
    variables_in = spec.get("variables")
    if not isinstance(variables_in, Mapping) or not variables_in:
        raise ConfigError("design.variables: must be a non-empty mapping of variable → bounds")
    variables: dict[str, Variable] = {}
    for name, v in variables_in.items():
        if name not in names:
            raise ConfigError(
                f"design.variables.{name}: unknown variable for scenario {scenario!r} "
                f"(known: {names})"
            )
        variables[name] = _variable(scenario, str(name), v)
    if (mode := variables.get("mode")) is not None:  # the modes the design searches
        check_contact_refinement(
            scenario, campaign.settings, mode.choices or (mode.value,), " of design.variables.mode"
        )
    return variables


def _design_baseline(
    spec: Mapping[str, Any], campaign: CampaignConfig, names: list[str]
) -> dict[str, Any]:
    """The baseline design: the campaign's nominal values, overridden by
    ``design.baseline`` (one value per variable)."""
    baseline = _nominal(campaign)
    base_in = spec.get("baseline") or {}
    if not isinstance(base_in, Mapping):
        raise ConfigError("design.baseline: must be a mapping of variable → value")
    for name, v in base_in.items():
        if name not in names:
            raise ConfigError(f"design.baseline.{name}: unknown variable (known: {names})")
        var = _variable(campaign.scenario, str(name), v)
        if var.kind != "fixed":
            raise ConfigError(f"design.baseline.{name}: must be one value, got {v!r}")
        baseline[str(name)] = var.value
    return baseline


def _design_objectives(spec: Mapping[str, Any]) -> list[str]:
    """``design.objectives``: known, distinct, success_rate among them."""
    obj_in = spec.get("objectives", list(DEFAULT_OBJECTIVES))
    if not isinstance(obj_in, list) or not obj_in:
        raise ConfigError(f"design.objectives: must be a non-empty list of {list(OBJECTIVES)}")
    for i, o in enumerate(obj_in):
        if o not in OBJECTIVES:
            raise ConfigError(
                f"design.objectives[{i}]: unknown objective {o!r}; expected one of "
                f"{list(OBJECTIVES)}"
            )
    if len(set(obj_in)) != len(obj_in):
        raise ConfigError("design.objectives: names an objective twice")
    if "success_rate" not in obj_in:
        raise ConfigError("design.objectives: must include success_rate (what a design is for)")
    return obj_in


def _design_cost(
    spec: Mapping[str, Any], names: list[str], objectives: list[str]
) -> dict[str, float]:
    """``design.cost``: a weight per real-valued variable (needed by objective cost)."""
    cost_in = spec.get("cost") or {}
    if not isinstance(cost_in, Mapping):
        raise ConfigError("design.cost: must be a mapping of variable → weight")
    cost: dict[str, float] = {}
    for name, w in cost_in.items():
        if name not in names or name in ("mode", "lock_strategy"):
            raise ConfigError(
                f"design.cost.{name}: not a real-valued variable (known: "
                f"{[n for n in names if n not in ('mode', 'lock_strategy')]})"
            )
        cost[str(name)] = _number(f"design.cost.{name}", w)
    if "cost" in objectives and not cost:
        raise ConfigError("design.cost: the objective 'cost' needs weights (variable → weight)")
    return cost


def _design_budget(spec: Mapping[str, Any], campaign: CampaignConfig) -> dict[str, int]:
    """The search's size and seeds: population, generations (at most MAX_CANDIDATES
    candidates), seed, held-out cases and their seed (not the design cases'), verify."""
    population = _count("design.population", spec.get("population", 16), 2, 10_000)
    generations = _count("design.generations", spec.get("generations", 8), 1, 10_000)
    if population * generations > MAX_CANDIDATES:
        raise ConfigError(
            f"design.generations: population × generations = {population * generations} "
            f"candidates, more than {MAX_CANDIDATES}"
        )
    seed = _count("design.seed", spec.get("seed", 0), 0, 2**32 - 1)
    hold = spec.get("holdout") or {}
    if not isinstance(hold, Mapping) or set(hold) - {"cases", "seed"}:
        raise ConfigError("design.holdout: must be {cases: N, seed: S}")
    holdout_cases = _count("design.holdout.cases", hold.get("cases", 1000), 1, 10_000_000)
    holdout_seed = _count("design.holdout.seed", hold.get("seed", campaign.seed + 1), 0, 2**32 - 1)
    if holdout_seed == campaign.seed:
        raise ConfigError(
            f"design.holdout.seed: {holdout_seed} is the design cases' seed; held-out cases "
            "need another"
        )
    verify = _count("design.verify", spec.get("verify", 3), 0, MAX_VERIFY)
    return {
        "population": population,
        "generations": generations,
        "seed": seed,
        "holdout_cases": holdout_cases,
        "holdout_seed": holdout_seed,
        "verify": verify,
    }


def _hardware_or_mode() -> set[str]:
    return {f"{g}_{j}" for g in ("stiffness", "damper_scale") for j in JOINTS} | {"mode"}


def _candidate_modes(variables: dict[str, Variable], baseline: dict[str, Any]) -> tuple[str, ...]:
    v = variables.get("mode")
    if v is None:
        return (baseline["mode"],)
    return v.choices if v.kind == "choice" else (v.value,)


def load_design(path: str | Path) -> DesignConfig:
    """Read and check a design config file; ConfigError (naming the key) if it is bad."""
    return parse_design(read_yaml(Path(path)), str(path))
