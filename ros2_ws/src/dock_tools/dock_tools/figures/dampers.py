"""MR damping (commanded, reached, commands), damper/lock effort and clutch/brake lock states."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dock_common import topics
from dock_common.units import JOINT_NAMES, damping_to_paper
from dock_sim.signals import break_gaps, lock_events
from dock_tools.analysis.labels import DAMPING_UNITS, EFFORT_UNITS, JOINT_LABELS, LOCK_NAMES
from dock_tools.analysis.run import Run
from dock_tools.figures.common import crop, finish, mark_scenarios, pyplot, shade_gaps, time_label


def plot_dampers(path: str | Path, run: Run) -> Path | None:
    """MR damping (commanded, reached, commands), damper/lock effort and lock states."""
    ds, dc = run.damper_state, run.damper_command
    if (ds is None or ds.t.size == 0) and (dc is None or dc.t.size == 0):
        return None
    plt = pyplot()
    fig, axes = plt.subplots(3, 4, figsize=(15, 9), sharex=True, layout="constrained")
    for j, name in enumerate(JOINT_NAMES):
        ax_b, ax_e, ax_l = axes[0, j], axes[1, j], axes[2, j]
        first = j == 0
        if ds is not None and ds.t.size:
            keep = crop(ds.t, run)
            t = ds.t[keep]
            lines = (
                (
                    ax_b,
                    damping_to_paper(ds.commanded[keep])[:, j],
                    "commanded (DamperState)",
                    {"lw": 2.2, "alpha": 0.45, "color": "tab:blue"},
                ),
                (
                    ax_b,
                    damping_to_paper(ds.damping[keep])[:, j],
                    "reached (DamperState)",
                    {"lw": 1.0, "color": "tab:green"},
                ),
                (ax_e, ds.effort[keep, j], "damper effort", {"lw": 1.0, "color": "tab:blue"}),
                (
                    ax_e,
                    ds.lock_effort[keep, j],
                    "lock effort",
                    {"lw": 1.0, "color": "tab:red", "ls": "--"},
                ),
                (
                    ax_l,
                    ds.lock_state[keep, j],
                    "lock state",
                    {"drawstyle": "steps-post", "lw": 1.3, "color": "tab:brown"},
                ),
            )
            for ax, y, label, style in lines:
                ax.plot(*break_gaps(t, y), label=label if first else None, **style)
            for e in lock_events(ds.t, ds.lock_state):
                if e.joint == name:
                    ax_l.axvline(e.time, color="tab:brown", lw=0.6, alpha=0.4)
        if dc is not None and dc.t.size:
            keep = crop(dc.t, run)
            ax_b.plot(
                dc.t[keep],
                damping_to_paper(dc.damping[keep])[:, j],
                ".",
                ms=3,
                color="tab:orange",
                label="DamperCommand" if first else None,
            )
            lock = dc.lock[keep, j]
            sel = np.isfinite(lock)
            if sel.any():
                # Commands drawn on the state axis: engage → "engaged" level, release → 0.
                ax_l.plot(
                    dc.t[keep][sel],
                    np.where(lock[sel] > 0.5, 2.0, 0.0),
                    "v",
                    ms=5,
                    color="tab:orange",
                    label="lock command" if first else None,
                )
        ax_b.set_title(f"{JOINT_LABELS[name]} damper")
        ax_b.set_ylabel(f"damping [{DAMPING_UNITS[j]}]")
        ax_e.set_ylabel(f"effort [{EFFORT_UNITS[j]}]")
        lock_kind = "brake" if name == "slide_z" else "clutch"
        ax_l.set_ylabel(f"{lock_kind} state")
        ax_l.set_yticks(range(len(LOCK_NAMES)), LOCK_NAMES if first else [""] * 4)
        ax_l.set_ylim(-0.4, len(LOCK_NAMES) - 0.6)
        ax_l.set_xlabel(time_label(run))
        for ax in (ax_b, ax_e, ax_l):
            ax.grid(alpha=0.3)
            mark_scenarios(ax, run, label=first and ax is ax_b)
            shade_gaps(ax, run, topics.absolute(topics.DAMPER_STATE), label=first and ax is ax_b)
        for ax in (ax_b, ax_e):
            ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4), useOffset=False)
    fig.suptitle(f"MR dampers and clutch/brake locks — {run.bag.name}")
    return finish(fig, path, axes[:, 0], ncol=7)
