"""``dock evaluate --sweep``: capture time against the base disturbance, one point per run."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from dock_common.units import DEG
from dock_tools.figures.common import pyplot, save


def plot_tradeoff(
    path: str | Path,
    results: dict[str, dict[str, Any]],
    parameter: str,
    scenario: str,
    duration: float,
) -> None:
    """Capture time against peak base angular rate (and, for docking, peak contact
    force), one labelled point per run; uncaptured runs drawn hollow at the horizon."""
    plt = pyplot()
    docking = scenario == "docking"
    fig, axes = plt.subplots(
        1, 2 if docking else 1, figsize=(12 if docking else 8, 5.5), squeeze=False
    )
    panels = [("base_peak_rate", 1 / DEG, "peak base angular rate [deg/s]")]
    if docking:
        panels.append(("peak_contact_force", 1.0, "peak contact force [N]"))
    for ax, (key, scale, xlabel) in zip(axes[0], panels, strict=True):
        for label, r in results.items():
            x = r.get(key)
            if x is None:
                continue
            captured = r["capture_s"] is not None
            y = r["capture_s"] if captured else r["simulated_s"]
            ax.plot(x * scale, y, "o", ms=8, mfc="C0" if captured else "none", mec="C0")
            text = _short(label.split(f"{parameter}=", 1)[-1])
            ax.annotate(
                text if captured else text + " (not captured)",
                (x * scale, y),
                textcoords="offset points",
                xytext=(6, 6),
                fontsize=8,
            )
        ax.set_xlabel(xlabel)
        ax.set_ylabel("capture time after the collision [s]")
        ax.grid(True, alpha=0.3)
        ax.set_title(f"capture time vs {xlabel.split(' [')[0]}")
    mode = next(iter(results.values()))["mode"] if results else ""
    fig.suptitle(
        f"Trade-off over {parameter} ({mode}, {scenario}, {duration:g} s simulated)\n"
        "hollow marker: not captured within the run",
        fontsize=10,
    )
    fig.tight_layout()
    save(fig, path, dpi=120)


def _short(text: str) -> str:
    """A point's label with its numbers rounded to 3 significant digits."""
    return re.sub(
        r"-?\d+\.\d+(?:[eE][-+]?\d+)?|-?\d+[eE][-+]?\d+", lambda m: f"{float(m.group()):.3g}", text
    ).replace(" ", "")
