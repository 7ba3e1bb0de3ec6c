"""A design candidate: values of the decision variables → a campaign config, its cost,
and the worker task that runs candidates over cases.

A candidate is the baseline's values with the searched ones replaced
(:func:`values_of`). It runs as a campaign config (:func:`campaign_raw`): its mode as
``dispersions.mode``, its springs, MR damper sizes and (controller modes) lock ratings
as ``hardware``, its strategy settings as ``controller`` (dock_controller.tuning's
settings_of: the same mapping from a point to controller settings as ``dock tune``).
Every case of that campaign is the case of the same id of every other candidate
(inputs drawn from (seed, case id) alone): common random numbers, so two candidates
differ by the design only.

A passive candidate (no controller) carries no locks and no controller settings: the
searched lock ratings and strategy settings of such a trial are not used, and its
lock ratings count 0 in the cost (it buys no clutch).
"""

from __future__ import annotations

import json
import math
from typing import Any

from dock_tools.campaign.config import JOINTS, controller_modes
from dock_tools.design.config import DesignConfig


def key_of(values: dict[str, Any]) -> str:
    """A candidate's identity: its used values as canonical JSON."""
    return json.dumps(values, sort_keys=True)


def is_controller(mode: str) -> bool:
    return mode in controller_modes()


def values_of(design: DesignConfig, params: dict[str, Any]) -> dict[str, Any]:
    """The values a candidate uses: the baseline's, the fixed and searched ones over
    them; for a passive mode, without locks and controller settings."""
    v = dict(design.baseline)
    for name, var in design.variables.items():
        if var.kind == "fixed":
            v[name] = var.value
    v.update(params)
    if design.campaign.scenario != "docking":
        return v
    if not is_controller(v["mode"]):
        return {k: x for k, x in v.items() if k.startswith(("stiffness_", "damper_scale_", "mode"))}
    # a controller candidate uses the settings of its lock strategy alone (dock tune's
    # SPACES): the others' values are dropped, so that they do not make it another design
    from dock_controller.tuning import SPACES

    unused = set(_strategy_names()) - {d.name for d in SPACES[v["lock_strategy"]]}
    return {k: x for k, x in v.items() if k not in unused}


def _strategy_names() -> set[str]:
    from dock_controller.tuning import SPACES

    return {d.name for dims in SPACES.values() for d in dims}


def cost_of(design: DesignConfig, values: dict[str, Any]) -> float:
    """Σ weight × value over design.cost (a variable the candidate does not use: 0)."""
    return float(sum(w * float(values.get(name, 0.0)) for name, w in design.cost.items()))


def _controller_settings(values: dict[str, Any]) -> dict[str, Any]:
    """The controller settings that differ from controller_node's defaults."""
    from dock_controller.controller_settings import PARAMETERS
    from dock_controller.tuning import SPACES, settings_of

    base = PARAMETERS.defaults()
    strategy = values["lock_strategy"]
    x = {d.name: float(values[d.name]) for d in SPACES[strategy]}
    full = settings_of(base, strategy, x)
    out = {}
    for k, v in full.items():
        if k == "mode":
            continue
        d = base.get(k)
        same = list(v) == list(d) if isinstance(v, list | tuple) else v == d
        if not same:
            out[k] = list(v) if isinstance(v, list | tuple) else v
    return out


def campaign_raw(design: DesignConfig, values: dict[str, Any], holdout: bool = False) -> dict:
    """The campaign config (normalised mapping) of a candidate over the design cases, or
    over the held-out cases (``holdout``)."""
    base = design.holdout_campaign().raw if holdout else design.campaign.raw
    raw = {k: v for k, v in base.items() if k not in ("hardware", "controller")}
    raw["dispersions"] = {
        k: v for k, v in base["dispersions"].items() if k not in ("mode", "stiffness_set")
    }
    raw["dispersions"]["mode"] = values["mode"]
    hardware: dict[str, Any] = {
        "stiffness": [float(values[f"stiffness_{j}"]) for j in JOINTS],
        "damper_scale": [float(values[f"damper_scale_{j}"]) for j in JOINTS],
    }
    if design.campaign.scenario == "docking" and is_controller(values["mode"]):
        hardware["lock_holding"] = [float(values[f"lock_holding_{j}"]) for j in JOINTS]
        controller = _controller_settings(values)
        if controller:
            raw["controller"] = controller
    raw["hardware"] = hardware
    from dock_tools.campaign.config import parse_config

    return parse_config(raw).raw


# ------------------------------------------------------------------ worker task
def evaluate(payload: dict[str, Any], chunk: list[list[Any]]) -> list[dict[str, Any]]:
    """Worker entry point (an engine task): ``chunk`` is a list of [candidate key, case
    id]; ``payload["configs"]`` maps each key to its campaign config. Each candidate's
    cases of the chunk run in one call of the campaign's case API
    (dock_tools.campaign.cases.run_cases: controller-mode cases go through its batched
    closed loop). Returns each case's campaign row with ``candidate`` (its key) and
    ``wall_s``, in the chunk's order."""
    from dock_tools.campaign.cases import run_cases

    by_key: dict[str, list[int]] = {}
    for key, case_id in chunk:
        by_key.setdefault(key, []).append(int(case_id))
    done: dict[tuple[str, int], dict[str, Any]] = {}
    for key, ids in by_key.items():
        for case_id, row in zip(ids, run_cases(payload["configs"][key], ids), strict=True):
            row["candidate"] = key
            done[(key, case_id)] = row
    return [done[(key, int(case_id))] for key, case_id in chunk]


def objectives_of(
    design: DesignConfig, values: dict[str, Any], rows: list[dict[str, Any]]
) -> dict[str, float]:
    """Every objective of a candidate from its rows over the design cases (see
    dock_tools.design.config.OBJECTIVES; a failed simulation's NaN margin counts −1)."""
    import numpy as np

    margins = np.array(
        [r["margin_min"] if _finite(r["margin_min"]) else -1.0 for r in rows], dtype=float
    )
    rates = np.array(
        [
            r["peak_base_rate_rad_s"] if _finite(r["peak_base_rate_rad_s"]) else math.inf
            for r in rows
        ]
    )
    return {
        "success_rate": sum(1 for r in rows if r["pass"]) / len(rows),
        "margin_min": float(margins.min()),
        "margin_median": float(np.median(margins)),
        "peak_base_rate": float(rates.max()),
        "cost": cost_of(design, values),
    }


def _finite(x: Any) -> bool:
    return isinstance(x, int | float) and math.isfinite(x)
