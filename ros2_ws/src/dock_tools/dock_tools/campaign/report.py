"""What a campaign found: success rate with its Wilson interval, margins, worst cases,
envelope plots (success and margin over two inputs).

Written into the campaign folder: ``summary.json``, ``summary.md`` and one
``envelope_<x>__<y>.png`` per plotted pair.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from dock_tools.campaign.cases import CRITERIA
from dock_tools.campaign.config import CampaignConfig

CONFIDENCE = 0.95


def wilson_interval(successes: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (scipy.stats.binomtest)."""
    from scipy.stats import binomtest

    if n == 0:
        return math.nan, math.nan
    ci = binomtest(successes, n).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def _rate(rows: list[dict[str, Any]], key: str = "pass") -> dict[str, Any]:
    n = len(rows)
    k = sum(1 for r in rows if r[key])
    lo, hi = wilson_interval(k, n)
    return {"cases": n, "passed": k, "rate": k / n if n else math.nan, "wilson95": [lo, hi]}


def _margin_key(row: dict[str, Any]) -> float:
    m = row["margin_min"]
    return -math.inf if m is None or (isinstance(m, float) and math.isnan(m)) else m


def _stats(values: list[float]) -> dict[str, float] | None:
    v = np.array([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return None
    return {
        "min": float(v.min()),
        "p05": float(np.percentile(v, 5)),
        "median": float(np.median(v)),
        "max": float(v.max()),
    }


def failed_criteria(row: dict[str, Any]) -> list[str]:
    names = [c for c, _ in CRITERIA if f"pass_{c}" in row and not row[f"pass_{c}"]]
    if row["status"] != "ok":
        names.insert(0, "status")
    return names


def summarize(
    config: CampaignConfig,
    rows: dict[int, dict[str, Any]],
    campaign_dir: str | Path,
    run_info: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The JSON summary (rows by case id, every case of the config finished or not)."""
    ordered = [rows[c] for c in sorted(rows)]
    criteria = {}
    for name, key in CRITERIA:
        if config.criteria.get(key) is None or f"pass_{name}" not in ordered[0]:
            continue
        criteria[name] = {
            "limit": config.criteria[key],
            "setting": key,
            **_rate(ordered, f"pass_{name}"),
            "margin": _stats([r[f"margin_{name}"] for r in ordered]),
        }
    modes: dict[str, Any] = {}
    for mode in sorted({r["mode"] for r in ordered}):
        modes[mode] = _rate([r for r in ordered if r["mode"] == mode])
    worst = sorted(ordered, key=lambda r: (_margin_key(r), r["case_id"]))
    worst = worst[: config.settings["worst_cases"]]
    out: dict[str, Any] = {
        "scenario": config.scenario,
        "description": config.raw.get("description", ""),
        "seed": config.seed,
        "cases_planned": config.cases,
        "cases_done": len(ordered),
        "settings": {k: v for k, v in config.settings.items() if k not in ("cases", "seed")},
        "dispersed": sorted(config.dispersions),
        "criteria_settings": config.criteria,
        "success": _rate(ordered),
        "criteria": criteria,
        "modes": modes,
        "errors": sum(1 for r in ordered if r["status"] != "ok"),
        "margin_min": _stats([r["margin_min"] for r in ordered]),
        "worst_cases": [
            {
                "case_id": r["case_id"],
                "margin_min": r["margin_min"],
                "failed": failed_criteria(r),
                "mode": r["mode"],
                "rerun": f"dock simulate --campaign {campaign_dir} --case {r['case_id']}",
            }
            for r in worst
        ],
    }
    if run_info:
        out["run"] = run_info
    return out


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _fmt(x: Any) -> str:
    if x is None:
        return "—"
    if isinstance(x, float):
        return "nan" if math.isnan(x) else f"{x:.4g}"
    return str(x)


def markdown(
    summary: dict[str, Any], rows: dict[int, dict[str, Any]], images: list[str], columns: list[str]
) -> str:
    """summary.md: settings, success rate, criteria, modes, worst cases, pictures."""
    s = summary["success"]
    lines = [f"# Campaign: {summary['scenario']}", ""]
    if summary["description"]:
        lines += [summary["description"].strip(), ""]
    st = summary["settings"]
    lines += [
        f"seed {summary['seed']}, {summary['cases_done']} of {summary['cases_planned']} "
        f"cases, duration {st['duration_s']:g} s, rtol {st['rtol']:g}, "
        f"dispersed: {', '.join(summary['dispersed']) or 'nothing'}",
        "",
        f"**Success: {s['passed']} / {s['cases']} = {_pct(s['rate'])}** "
        f"(95 % Wilson interval {_pct(s['wilson95'][0])} to {_pct(s['wilson95'][1])})"
        f"; simulation errors: {summary['errors']}",
        "",
        "| criterion | limit | passed | rate | margin min | margin 5 % | margin median |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, c in summary["criteria"].items():
        m = c["margin"] or {}
        lines.append(
            f"| {name} | {c['setting']} = {_fmt(c['limit'])} | {c['passed']} | "
            f"{_pct(c['rate'])} | {_fmt(m.get('min'))} | {_fmt(m.get('p05'))} | "
            f"{_fmt(m.get('median'))} |"
        )
    lines += ["", "| mode | cases | passed | rate (95 % Wilson) |", "|---|---|---|---|"]
    for mode, r in summary["modes"].items():
        lines.append(
            f"| {mode} | {r['cases']} | {r['passed']} | {_pct(r['rate'])} "
            f"({_pct(r['wilson95'][0])} to {_pct(r['wilson95'][1])}) |"
        )
    if summary["worst_cases"]:
        shown = [c for c in columns if c not in ("case_id", "mode")][:6]
        lines += [
            "",
            "Worst cases (smallest margin first; margins relative, > 0 passes):",
            "",
            "| case | margin | failed | mode | " + " | ".join(shown) + " |",
            "|---" * (4 + len(shown)) + "|",
        ]
        for w in summary["worst_cases"]:
            r = rows[w["case_id"]]
            lines.append(
                f"| {w['case_id']} | {_fmt(w['margin_min'])} | "
                f"{', '.join(w['failed']) or '—'} | {w['mode']} | "
                + " | ".join(_fmt(r[c]) for c in shown)
                + " |"
            )
        lines += ["", f"Re-run one alone: `{summary['worst_cases'][0]['rerun']}`"]
    for img in images:
        lines += ["", f"![envelope]({img})"]
    return "\n".join(lines) + "\n"


def plot_envelope(path: Path, rows: dict[int, dict[str, Any]], x: str, y: str, title: str) -> Path:
    """Two panels over inputs x and y: pass/fail, and the smallest margin (colour)."""
    from matplotlib.colors import TwoSlopeNorm

    from dock_tools.figures.common import pyplot

    plt = pyplot()

    ordered = [rows[c] for c in sorted(rows)]
    xs = np.array([r[x] for r in ordered], dtype=float)
    ys = np.array([r[y] for r in ordered], dtype=float)
    ok = np.array([bool(r["pass"]) for r in ordered])
    m = np.array([_margin_key(r) for r in ordered], dtype=float)
    m = np.clip(np.where(np.isfinite(m), m, -1.0), -1.0, 1.0)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    ax = axes[0]
    ax.scatter(xs[ok], ys[ok], s=9, c="tab:green", marker="o", label=f"pass ({ok.sum()})")
    ax.scatter(xs[~ok], ys[~ok], s=12, c="tab:red", marker="x", label=f"fail ({(~ok).sum()})")
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.legend(loc="best", fontsize=8)
    ax.set_title("success")
    ax = axes[1]
    lo = min(float(m.min()), -1e-3)
    hi = max(float(m.max()), 1e-3)
    sc = ax.scatter(xs, ys, s=9, c=m, cmap="RdYlGn", norm=TwoSlopeNorm(0.0, lo, hi))
    fig.colorbar(sc, ax=ax, label="smallest relative margin (> 0 passes; clipped to ±1)")
    ax.set_xlabel(x)
    ax.set_title("margin")
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def write_report(
    config: CampaignConfig,
    rows: dict[int, dict[str, Any]],
    campaign_dir: Path,
    columns: list[str],
    plots: bool = True,
    run_info: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """summary.json, summary.md and the envelope PNGs in ``campaign_dir``."""
    summary = summarize(config, rows, campaign_dir, run_info)
    images: list[str] = []
    if plots:
        s = summary["success"]
        for x, y in config.plots:
            name = f"envelope_{x}__{y}.png"
            title = (
                f"{config.scenario} campaign, seed {config.seed}, {s['cases']} cases: "
                f"success {_pct(s['rate'])} (95 % Wilson {_pct(s['wilson95'][0])}"
                f"–{_pct(s['wilson95'][1])})"
            )
            plot_envelope(campaign_dir / name, rows, x, y, title)
            images.append(name)
    summary["images"] = images
    with open(campaign_dir / "summary.json", "w") as fh:
        json.dump(summary, fh, indent=2)
    (campaign_dir / "summary.md").write_text(markdown(summary, rows, images, columns))
    return summary
