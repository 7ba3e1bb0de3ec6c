"""Joint displacements in deg / mm against Table 1 (the style of Figs. 11 to 14, 16 and 21).

:func:`plot_joints_report`: one run from a bag with its peaks and settling times
(``dock report``); :func:`plot_joints`: several (t, joints) series over each other
(``dock demo``: the sensors beside the offline model).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dock_common.paper_tables import CONTROL_AMPLITUDE, LIMITED_AMPLITUDE
from dock_common.units import JOINT_NAMES, displacement_to_paper
from dock_sim.signals import break_gaps
from dock_tools.analysis.labels import JOINT_LABELS, JOINT_PAPER_UNIT, JOINT_SYMBOLS
from dock_tools.analysis.run import Run
from dock_tools.figures.common import (
    crop,
    draw_signal,
    finish,
    mark_scenarios,
    pyplot,
    save,
    shade_gaps,
    time_label,
)

TITLES = tuple(f"{JOINT_LABELS[n]} joint ({JOINT_SYMBOLS[n]})" for n in JOINT_NAMES)
UNITS = tuple(JOINT_PAPER_UNIT[n][1] for n in JOINT_NAMES)


def plot_joints_report(path: str | Path, run: Run, summary: dict[str, Any]) -> Path | None:
    """Joint displacements (deg, mm) against the Table 1 amplitudes, peaks and settling marked.

    The style of Figs. 11 to 14, 16 and 21: one panel per joint. None without joint data.
    """
    if not run.joints:
        return None
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(12, 7.5), sharex=True, layout="constrained")
    for j, (name, ax) in enumerate(zip(JOINT_NAMES, axes.flat, strict=True)):
        factor, unit = JOINT_PAPER_UNIT[name]
        info = summary["joints"][name]
        control, limited = info["control_amplitude"], info["limited_amplitude"]
        series = run.joints.get(name)
        title = f"{JOINT_LABELS[name]} joint ({JOINT_SYMBOLS[name]})"
        ax.set_ylabel(f"displacement [{unit}]")
        ax.grid(alpha=0.3)
        for level, ls, what in ((control, ":", "control"), (limited, "--", "limited")):
            ax.axhline(
                level,
                color="grey",
                ls=ls,
                lw=1.0,
                label=f"±{what} amplitude (Table 1)" if j == 0 else None,
            )
            ax.axhline(-level, color="grey", ls=ls, lw=1.0)
        mark_scenarios(ax, run, label=j == 0)
        if series is None:
            ax.set_title(f"{title}: not recorded")
            ax.set_ylim(-1.12 * limited, 1.12 * limited)
            continue
        keep = crop(series.t, run)
        ax.plot(
            *break_gaps(series.t[keep], series.x[keep] * factor),
            lw=1.2,
            color="tab:blue",
            label="displacement",
        )
        shade_gaps(ax, run, series.source, label=True)
        if info["peak"] is not None:
            ax.plot(
                info["peak_time_s"],
                info["peak_signed"],
                "o",
                color="tab:orange",
                ms=6,
                label="peak",
            )
            ts = info["settling_time_s"]
            if ts is not None:
                ax.axvline(
                    ts,
                    color="tab:green",
                    lw=1.0,
                    ls="--",
                    label=f"settled ({100 * summary['settling']['fraction']:g} % of peak)",
                )
            held = info.get("held_by_lock_s")
            title += f": peak {info['peak']:.1f} {unit} at {info['peak_time_s']:.2f} s, " + (
                f"settled at {ts:.2f} s"
                if ts is not None
                else f"held by its lock from {held:.2f} s"
                if held is not None
                else "not settled"
            )
        ax.set_title(title, fontsize=11)
        peak = info["peak"] or 0.0
        if 0.0 < peak < 0.2 * limited:  # a small motion: scaled to it, not to the limits
            ax.set_ylim(-1.25 * peak, 1.25 * peak)
            ax.set_title(
                title + f"\n(limited amplitude ±{limited:g} {unit} off scale)", fontsize=10
            )
        else:
            top = 1.12 * max(limited, peak)
            ax.set_ylim(-top, top)
    for ax in axes[1]:
        ax.set_xlabel(time_label(run))
    fig.suptitle(f"Joint vibration displacements from {run.joint_source} — {run.bag.name}")
    # Legend entries from every panel (the settled line may only exist on some).
    return finish(fig, path, axes.flat, ncol=6)


def plot_joints(
    path: str | Path,
    series: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
    title: str,
) -> Path:
    """Four panels of joint displacement against time.

    Args:
        path: PNG file to write.
        series: label → (t (S,) [s], joints (S, 4) [rad ×3, m]).
        title: figure title.
    """
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True, constrained_layout=True)
    control = displacement_to_paper(CONTROL_AMPLITUDE)
    limited = displacement_to_paper(LIMITED_AMPLITUDE)
    for j, ax in enumerate(axes.flat):
        for i, (label, (t, joints)) in enumerate(series.items()):
            style = {"lw": 2.2, "alpha": 0.55} if i == 0 else {"lw": 0.9, "ls": "--"}
            draw_signal(ax, t, displacement_to_paper(joints)[:, j], label=label, **style)
        for level, style, name in (
            (control[j], ":", "control amplitude"),
            (limited[j], "--", "limited amplitude"),
        ):
            ax.axhline(level, color="grey", ls=style, lw=0.8, label=f"±{name} (Table 1)")
            ax.axhline(-level, color="grey", ls=style, lw=0.8)
        ax.set_title(TITLES[j])
        ax.set_ylabel(f"displacement [{UNITS[j]}]")
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.suptitle(title)
    return save(fig, path)
