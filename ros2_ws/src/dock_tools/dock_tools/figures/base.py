"""Base linear and angular velocity in inertial axes (the style of Fig. 20)."""

from __future__ import annotations

from pathlib import Path

from dock_common.units import DEG, MM
from dock_sim.signals import break_gaps
from dock_tools.analysis.labels import AXES
from dock_tools.analysis.run import Run
from dock_tools.figures.common import crop, finish, mark_scenarios, pyplot, shade_gaps, time_label


def plot_base_velocity(path: str | Path, run: Run) -> Path | None:
    """Base linear (mm/s) and angular (deg/s) velocity in inertial axes, like Fig. 20."""
    base = run.base
    if base is None or base.t.size == 0:
        return None
    plt = pyplot()
    keep = crop(base.t, run)
    t = base.t[keep]
    v, w = base.v_inertial[keep] / MM, base.w_inertial[keep] / DEG
    fig, axes = plt.subplots(2, 3, figsize=(13, 7), sharex=True, layout="constrained")
    frame = base.frame_id
    for k, axis in enumerate(AXES):
        for row, data, kind, sym, unit in (
            (0, v, "line", "v", "mm/s"),
            (1, w, "angle", "ω", "deg/s"),
        ):
            ax = axes[row, k]
            ax.plot(
                *break_gaps(t, data[:, k]),
                lw=1.2,
                color="tab:blue" if row == 0 else "tab:purple",
                label=("base frame origin velocity" if row == 0 else "base angular velocity")
                + f" ({frame} axes)"
                if k == 0
                else None,
            )
            ax.axhline(0.0, color="grey", lw=0.6)
            mark_scenarios(ax, run, label=row == 0 and k == 0)
            shade_gaps(ax, run, base.topic, label=row == 0 and k == 0)
            ax.set_title(f"{axis}-{kind} velocity of base")
            ax.set_ylabel(f"{sym}_{axis}, inertial frame ({frame}) [{unit}]")
            ax.grid(alpha=0.3)
            ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4), useOffset=False)
    for ax in axes[1]:
        ax.set_xlabel(time_label(run))
    fig.suptitle(
        f"Base velocity in the inertial frame (twist from {base.child_frame_id} "
        f"rotated by the pose) — {run.bag.name}"
    )
    return finish(fig, path, (axes[0, 0], axes[1, 0]), ncol=4)
