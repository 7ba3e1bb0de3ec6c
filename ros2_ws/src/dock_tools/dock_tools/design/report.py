"""Held-out verification of the front designs and what ``dock design`` writes.

Verification: the first ``design.verify`` front designs (best design-case success
rate first) and the baseline each run the same held-out campaign (the envelope with
``design.holdout``'s seed and case count, never seen by the search); each gets its
success rate with the 95 % Wilson interval (dock_tools.campaign.report's) and the
criterion that limits it (the one its failed cases fail most often). The
recommended design is the verified one with the highest lower Wilson bound.

Files in ``DIR``: ``front.csv`` (every front design: variables, design-case objectives,
held-out results where verified), ``trials.csv`` (every candidate), ``front.png``,
``summary.json``, ``summary.md``, and per front design ``designs/<name>/``:
``mechanism.urdf`` (the mechanism variant: springs, MR damper range, lock ratings),
``sim_node.yaml`` and, for a controller design, ``controller_node.yaml`` (``dock up
--sim-params ... --controller-params ...``; a passive design's ``dock up --sim-params ...
--no-controller``, its dampers held as in its cases), ``campaign.yaml`` (``dock
campaign`` of the held-out set) and a campaign folder (``holdout/`` if verified, else
``design_cases/``) whose worst case ``dock simulate --campaign DIR --case ID`` replays.
"""

from __future__ import annotations

import csv
import json
import math
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from dock_tools.campaign.config import JOINTS, parse_config
from dock_tools.campaign.report import failed_criteria, wilson_interval
from dock_tools.design.candidate import campaign_raw, is_controller, key_of
from dock_tools.design.config import OBJECTIVES, DesignConfig
from dock_tools.design.search import RowStore, Trial, front, run_pairs

HOLDOUT = "holdout.jsonl"


def judge(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Success rate, Wilson interval, limiting criterion and worst case of rows."""
    n = len(rows)
    k = sum(1 for r in rows if r["pass"])
    lo, hi = wilson_interval(k, n)
    fails = Counter(c for r in rows if not r["pass"] for c in failed_criteria(r))
    worst = min(
        rows,
        key=lambda r: (
            r["margin_min"]
            if isinstance(r["margin_min"], float) and math.isfinite(r["margin_min"])
            else -math.inf
        ),
    )
    return {
        "cases": n,
        "passed": k,
        "success_rate": k / n,
        "wilson_low": lo,
        "wilson_high": hi,
        "limiting_criterion": fails.most_common(1)[0][0] if fails else None,
        "failures_by_criterion": dict(fails.most_common()),
        "worst_case": int(worst["case_id"]),
        "worst_margin": worst["margin_min"],
    }


def verify(
    design: DesignConfig,
    candidates: list[dict[str, Any]],
    out_dir: Path,
    engine: Any,
    chunk: int,
    progress: bool = True,
) -> dict[str, list[dict[str, Any]]]:
    """Held-out rows of every candidate (values dicts), by key (resumable); a progress bar
    on stderr as the search has (the verification is most of a run's wall time)."""
    from dock_tools.campaign.run import case_bar

    store = RowStore(out_dir / HOLDOUT)
    store.load()
    configs = {key_of(v): campaign_raw(design, v, holdout=True) for v in candidates}
    pairs = [(k, c) for k in configs for c in range(design.holdout_cases)]
    done = sum(1 for p in pairs if p in store.rows)
    with case_bar(len(pairs), "dock design: held-out", progress, initial=done) as bar:
        run_pairs(store, configs, pairs, engine, chunk, bar.update)
    return {k: [store.rows[(k, c)] for c in range(design.holdout_cases)] for k in configs}


# ------------------------------------------------------------------ files per design
def mechanism_urdf(values: dict[str, Any]) -> str:
    """The paper's mechanism file with the design's springs, MR damper range (off-state
    and saturated coefficients × damper_scale) and lock ratings (controller modes)."""
    from dock_sim.description import DOCK_NS, default_file, parse_mechanism

    ET.register_namespace("dock", DOCK_NS)
    tree = ET.parse(default_file())
    root = tree.getroot()
    paper = parse_mechanism(default_file().read_text())
    for i, j in enumerate(JOINTS):
        s = float(values[f"damper_scale_{j}"])
        joint = root.find(f"joint[@name='{j}']")
        joint.find("dynamics").set("damping", repr(float(paper.damping_off[i]) * s))
        if f"lock_holding_{j}" in values:
            joint.find("limit").set("effort", repr(float(values[f"lock_holding_{j}"])))
        ext = root.find(f"{{{DOCK_NS}}}joint[@name='{j}']")
        ext.set("stiffness", repr(float(values[f"stiffness_{j}"])))
        ext.set("damping_max", repr(float(paper.damping_max[i]) * s))
    text = ET.tostring(root, encoding="unicode")
    text = '<?xml version="1.0"?>\n<!-- written by dock design -->\n' + text + "\n"
    parse_mechanism(text, "design mechanism")  # the suite's own reader accepts it
    return text


def passive_damping(scenario: str, values: dict[str, Any]) -> list[float]:
    """The MR damper coefficients a passive candidate holds through the run, as its
    campaign cases hold them (dock_tools.campaign.cases: the mode's Table 9 set, Damping 1
    of a docking being the MR dampers' off-state, × damper_scale) [N·m·s/rad ×3, N·s/m]."""
    from dock_tools.campaign.cases import PULSE_DAMPING

    mode = values["mode"]
    if scenario != "docking":  # a load scenario: pulse, unidirectional, wrench_csv
        b0 = PULSE_DAMPING[mode]
    elif mode == "damping1":
        from dock_sim.description import default_file, parse_mechanism

        b0 = parse_mechanism(default_file().read_text()).damping_off
    else:
        from dock_sim.docking_experiment import MODES

        b0 = MODES[mode][1]
    scale = [float(values[f"damper_scale_{j}"]) for j in JOINTS]
    return [float(b) * s for b, s in zip(b0, scale, strict=True)]


def node_params(scenario: str, values: dict[str, Any], mechanism: Path) -> tuple[str, str | None]:
    """sim_node.yaml and (controller modes) controller_node.yaml for ``dock up``.

    sim_node gets the design's mechanism file (its MR range and lock ratings) and
    springs; a passive design also its held damper coefficients (:func:`passive_damping`;
    ``dock up --no-controller``, as its cases ran without one). A controller design's
    controller_node gets its mode, the springs its linearised model believes and the
    strategy settings that differ from the defaults (what its campaign cases ran)."""
    k = [float(values[f"stiffness_{j}"]) for j in JOINTS]
    sim: dict[str, Any] = {"mechanism_file": str(mechanism), "stiffness": k}
    ctl = None
    if is_controller(values["mode"]):
        from dock_tools.design.candidate import _controller_settings

        params = {"mode": values["mode"], "stiffness": k, **_controller_settings(values)}
        ctl = yaml.safe_dump({"controller_node": {"ros__parameters": params}}, sort_keys=False)
    else:
        sim["damping"] = passive_damping(scenario, values)
    text = yaml.safe_dump({"sim_node": {"ros__parameters": sim}}, sort_keys=False)
    return text, ctl


def write_design_files(
    design: DesignConfig,
    name: str,
    values: dict[str, Any],
    out_dir: Path,
    rows: list[dict[str, Any]],
    holdout: bool,
) -> dict[str, Any]:
    """The files of one design (module docstring); their paths and the replay command."""
    from dock_tools.campaign.store import CampaignStore

    d = out_dir / "designs" / name
    d.mkdir(parents=True, exist_ok=True)
    mech = d / "mechanism.urdf"
    mech.write_text(mechanism_urdf(values))
    sim, ctl = node_params(design.campaign.scenario, values, mech.resolve())
    (d / "sim_node.yaml").write_text(sim)
    files = {"mechanism": str(mech), "sim_params": str(d / "sim_node.yaml")}
    up = f"dock up --sim-params {d / 'sim_node.yaml'}"
    if ctl is not None:
        (d / "controller_node.yaml").write_text(ctl)
        files["controller_params"] = str(d / "controller_node.yaml")
        up += f" --controller-params {d / 'controller_node.yaml'}"
    else:
        up += " --no-controller"
    hold_cfg = parse_config(campaign_raw(design, values, holdout=True))
    (d / "campaign.yaml").write_text(
        "# dock campaign of this design over the held-out cases (written by dock design)\n"
        + yaml.safe_dump(hold_cfg.raw, sort_keys=False, allow_unicode=True)
    )
    files["campaign"] = str(d / "campaign.yaml")
    folder = d / ("holdout" if holdout else "design_cases")
    cfg = hold_cfg if holdout else parse_config(campaign_raw(design, values))
    store = CampaignStore(folder)
    if store.stored_config() is not None and not store.load():
        pass
    store.open(cfg)
    if not store.load():
        store.append([{k: v for k, v in r.items() if k != "candidate"} for r in rows])
    worst = judge(rows)["worst_case"]
    return {
        "files": files,
        "dock_up": up,
        "replay_worst_case": f"dock simulate --campaign {folder} --case {worst}",
    }


# ------------------------------------------------------------------ report
def _design_entry(t: Trial, name: str) -> dict[str, Any]:
    return {
        "name": name,
        "trial": t.number,
        "generation": t.generation,
        "values": t.values,
        "design_cases": dict(t.objectives),
    }


def write_outputs(
    design: DesignConfig,
    trials: list[Trial],
    baseline: Trial,
    holdout_rows: dict[str, list[dict[str, Any]]],
    out_dir: Path,
    run_info: dict[str, Any],
) -> dict[str, Any]:
    """front.csv, trials.csv, front.png, summary.json, summary.md and designs/."""
    fr = front(trials)
    entries = []
    for i, t in enumerate(fr):
        e = _design_entry(t, f"d{i:02d}")
        e["is_baseline"] = t.key == baseline.key
        rows = holdout_rows.get(t.key)
        if rows is not None:
            e["holdout"] = judge(rows)
        e.update(
            write_design_files(design, e["name"], t.values, out_dir, rows or t.rows, bool(rows))
        )
        entries.append(e)
    base = _design_entry(baseline, "baseline")
    base["holdout"] = judge(holdout_rows[baseline.key])
    base.update(
        write_design_files(
            design, "baseline", baseline.values, out_dir, holdout_rows[baseline.key], True
        )
    )
    verified = [e for e in entries if "holdout" in e]
    recommended = max(
        verified,
        key=lambda e: (e["holdout"]["wilson_low"], -e["design_cases"]["cost"]),
        default=None,
    )
    _csv(out_dir / "front.csv", design, fr, entries)
    _csv(out_dir / "trials.csv", design, trials, None)
    _figure(out_dir / "front.png", design, trials, baseline, entries)

    def flat(e: dict[str, Any] | None) -> dict[str, Any] | None:
        if e is None:
            return None
        h = e["holdout"]
        return {
            "name": e["name"],
            "success_rate": h["success_rate"],
            "wilson_low": h["wilson_low"],
            "wilson_high": h["wilson_high"],
            "limiting_criterion": h["limiting_criterion"],
            "above_baseline": h["wilson_low"] > base["holdout"]["wilson_high"],
            **{k: e[k] for k in ("values", "design_cases", "holdout", "files", "dock_up")},
            "replay_worst_case": e["replay_worst_case"],
        }

    summary = {
        "scenario": design.campaign.scenario,
        "design_cases": {"cases": design.campaign.cases, "seed": design.campaign.seed},
        "holdout_cases": {"cases": design.holdout_cases, "seed": design.holdout_seed},
        "objectives": {o: OBJECTIVES[o][0] for o in design.objectives},
        "baseline": flat(base),
        "recommended": flat(recommended),
        "front": entries,
        "run": run_info,
    }
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1, default=_json))
    (out_dir / "summary.md").write_text(_markdown(design, summary))
    return summary


def _json(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(type(x).__name__)


def _csv(path: Path, design: DesignConfig, trials: list[Trial], entries: Any) -> None:
    names = list(design.variables) + [
        n for n in design.baseline if n not in design.variables and n.startswith("stiffness_")
    ]
    cols = ["name", "trial", "generation", "front", *names, *OBJECTIVES]
    if entries is not None:
        cols += ["holdout_success_rate", "holdout_wilson_low", "holdout_wilson_high", "limiting"]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for i, t in enumerate(trials):
            row = [
                entries[i]["name"] if entries else "",
                t.number,
                t.generation,
                t.front,
                *[t.values.get(n, "") for n in names],
                *[t.objectives[o] for o in OBJECTIVES],
            ]
            if entries is not None:
                h = entries[i].get("holdout")
                row += (
                    [h["success_rate"], h["wilson_low"], h["wilson_high"], h["limiting_criterion"]]
                    if h
                    else ["", "", "", ""]
                )
            w.writerow(row)


def _figure(
    path: Path, design: DesignConfig, trials: list[Trial], baseline: Trial, entries: list[dict]
) -> None:
    from dock_tools.figures.common import pyplot

    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, x, label in (
        (axes[0], "cost", "hardware cost (design.cost)"),
        (axes[1], "peak_base_rate", "largest peak base rate over the design cases [rad/s]"),
    ):
        others = [t for t in trials if not t.front]
        ax.scatter(
            [t.objectives[x] for t in others],
            [100 * t.objectives["success_rate"] for t in others],
            s=10,
            c="0.75",
            label="candidates",
        )
        fr = [t for t in trials if t.front]
        ax.scatter(
            [t.objectives[x] for t in fr],
            [100 * t.objectives["success_rate"] for t in fr],
            s=22,
            c="tab:blue",
            label="front",
        )
        for e in entries:
            if "holdout" in e:
                h = e["holdout"]
                ax.errorbar(
                    e["design_cases"][x],
                    100 * h["success_rate"],
                    yerr=[
                        [100 * (h["success_rate"] - h["wilson_low"])],
                        [100 * (h["wilson_high"] - h["success_rate"])],
                    ],
                    fmt="s",
                    c="tab:green",
                    ms=5,
                    capsize=3,
                )
                ax.annotate(e["name"], (e["design_cases"][x], 100 * h["success_rate"]), fontsize=7)
        ax.scatter(
            [baseline.objectives[x]],
            [100 * baseline.objectives["success_rate"]],
            marker="*",
            s=120,
            c="tab:red",
            label="baseline",
        )
        ax.set_xlabel(label)
        ax.set_ylabel("success [%]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="lower right")
    fig.suptitle(
        f"dock design ({design.campaign.scenario}): {len(trials)} candidates × "
        f"{design.campaign.cases} design cases; squares: held-out success "
        f"({design.holdout_cases} cases, 95 % Wilson)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _pct(h: dict[str, Any]) -> str:
    return (
        f"{100 * h['success_rate']:.1f} % ({100 * h['wilson_low']:.1f} to "
        f"{100 * h['wilson_high']:.1f} %)"
    )


def _markdown(design: DesignConfig, s: dict[str, Any]) -> str:
    b = s["baseline"]
    lines = [
        f"# dock design: {design.campaign.scenario}",
        "",
        f"{s['run']['candidates']} candidates ({s['run']['distinct_candidates']} distinct), "
        f"each over the same {design.campaign.cases} design cases (seed "
        f"{design.campaign.seed}); held-out verification on {design.holdout_cases} cases "
        f"(seed {design.holdout_seed}). Search {s['run']['wall_s']:.0f} s ({s['run']['ran_rows']} "
        f"runs, {s['run']['resumed_rows']} taken from an earlier run), verification "
        f"{s['run'].get('verify_wall_s', 0):.0f} s on {s['run']['engine']}.",
        "",
        "| design | held-out success (95 % Wilson) | above baseline | limited by | "
        "design-case success | cost | peak base rate [rad/s] |",
        "|---|---|---|---|---|---|---|",
    ]
    rows = [("baseline", b)] + [
        (e["name"], None) for e in s["front"] if "holdout" in e and not e["is_baseline"]
    ]
    for name, flat in rows:
        e = flat if flat is not None else next(x for x in s["front"] if x["name"] == name)
        h = e["holdout"]
        above = h["wilson_low"] > b["wilson_high"] if name != "baseline" else None
        dc = e["design_cases"]
        lines.append(
            f"| {name} | {_pct(h)} | {'' if above is None else ('yes' if above else 'no')} | "
            f"{h['limiting_criterion'] or '-'} | {100 * dc['success_rate']:.1f} % | "
            f"{dc['cost']:.4g} | {dc['peak_base_rate']:.4g} |"
        )
    r = s["recommended"]
    if r is not None:
        lines += [
            "",
            f"Recommended: **{r['name']}**, held-out {_pct(r['holdout'])} against the "
            f"baseline's {_pct(b['holdout'])}.",
            "",
            "```",
            r["dock_up"],
            r["replay_worst_case"] + "   # its worst held-out case",
            f"dock campaign {r['files']['campaign']}",
            "```",
        ]
    lines += ["", "## Front designs", ""]
    for e in s["front"]:
        v = e["values"]
        lines.append(
            f"- **{e['name']}**{' (the baseline)' if e['is_baseline'] else ''} "
            f"(trial {e['trial']}): mode {v['mode']}, springs "
            + ", ".join(f"{v[f'stiffness_{j}']:.4g}" for j in JOINTS)
            + " [N·m/rad ×3, N/m], damper scale "
            + ", ".join(f"{v[f'damper_scale_{j}']:.3g}" for j in JOINTS)
            + (
                ", locks " + ", ".join(f"{v[f'lock_holding_{j}']:.3g}" for j in JOINTS)
                if "lock_holding_gyro_x" in v
                else ""
            )
            + f"; design cases {100 * e['design_cases']['success_rate']:.1f} %; "
            f"`{e['replay_worst_case']}`"
        )
    return "\n".join(lines) + "\n"
