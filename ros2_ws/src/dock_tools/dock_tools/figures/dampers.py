"""MR damping (commanded, reached, commands), damper/lock effort and clutch/brake lock states.

The first three rows span the whole record; the fourth zooms in on the collision and the
capture (:func:`zoom_window`): a 1.4 s capture on a 48 s axis is a few pixels wide.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dock_common import topics
from dock_common.units import JOINT_NAMES, damping_to_paper
from dock_sim.signals import break_gaps, lock_events
from dock_tools.analysis.labels import DAMPING_UNITS, EFFORT_UNITS, JOINT_LABELS, LOCK_NAMES
from dock_tools.analysis.run import Run
from dock_tools.figures.common import crop, finish, mark_scenarios, pyplot, shade_gaps, time_label

#: Zoom window margins [s]: before the collision, after the capture (or the last lock change).
ZOOM_BEFORE_S, ZOOM_AFTER_S = 0.2, 0.5
#: Zoom window without any lock change: this long after the collision [s].
ZOOM_DEFAULT_S = 2.0


def zoom_window(run: Run) -> tuple[float, float] | None:
    """(start, end) [s] of the zoomed row: from just before the first scenario's load
    (t = 0 without one) to just after the capture (all four locks engaged for good) or,
    without a capture, the last lock state change after it; None when that window is
    not much shorter than the record (nothing to zoom in on)."""
    from dock_sim.response_times import capture_time

    ds = run.damper_state
    start = run.scenarios[0].time if run.scenarios else 0.0
    end = start + ZOOM_DEFAULT_S
    if ds is not None and ds.t.size:
        locks = np.nan_to_num(ds.lock_state, nan=-1.0)
        captured = capture_time(ds.t, locks, t_from=start)
        changes = [e.time for e in lock_events(ds.t, ds.lock_state) if e.time >= start]
        if captured is not None:
            end = captured
        elif changes:
            end = max(changes)
    window = (start - ZOOM_BEFORE_S, end + ZOOM_AFTER_S)
    first = -0.03 * max(run.end, 1e-3)
    if window[1] - window[0] > 0.5 * (run.end - first):
        return None
    return window


def plot_dampers(path: str | Path, run: Run) -> Path | None:
    """MR damping (commanded, reached, commands), damper/lock effort and lock states."""
    ds, dc = run.damper_state, run.damper_command
    if (ds is None or ds.t.size == 0) and (dc is None or dc.t.size == 0):
        return None
    plt = pyplot()
    window = zoom_window(run)
    rows = 3 if window is None else 4
    fig, axes = plt.subplots(rows, 4, figsize=(15, 3 * rows), layout="constrained")
    for ax in axes[:3].flat:  # the whole record shares one time axis; the zoom its own
        if ax is not axes[0, 0]:
            ax.sharex(axes[0, 0])
    for j in range(len(JOINT_NAMES)):
        ax_b, ax_e, ax_l = axes[0, j], axes[1, j], axes[2, j]
        first = j == 0
        if ds is not None and ds.t.size:
            _plot_state(ax_b, ax_e, ax_l, j, run, first)
        if dc is not None and dc.t.size:
            _plot_commands(ax_b, ax_l, j, run, first)
        _label_joint(ax_b, ax_e, ax_l, j, run, first)
        if window is not None:
            _zoom(axes[3, j], j, run, window, first)
    for ax in axes[:2].flat:
        ax.set_xlabel("")
    fig.suptitle(f"MR dampers and clutch/brake locks — {run.bag.name}")
    return finish(fig, path, axes[:, 0], ncol=7)


def _plot_state(ax_b: Any, ax_e: Any, ax_l: Any, j: int, run: Run, first: bool) -> None:
    """Joint ``j``'s DamperState: commanded and reached damping, efforts, lock state."""
    ds = run.damper_state
    name = JOINT_NAMES[j]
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


def _plot_commands(ax_b: Any, ax_l: Any, j: int, run: Run, first: bool) -> None:
    """Joint ``j``'s DamperCommands: the damping asked for and the lock commands."""
    dc = run.damper_command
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


def _label_joint(ax_b: Any, ax_e: Any, ax_l: Any, j: int, run: Run, first: bool) -> None:
    """Titles, units, lock levels, scenario marks and gaps of joint ``j``'s column."""
    name = JOINT_NAMES[j]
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
    for ax in (ax_b, ax_e):
        ax.tick_params(labelbottom=False)


def _zoom(ax: Any, j: int, run: Run, window: tuple[float, float], first: bool) -> None:
    """Joint ``j``'s reached damping (left axis) and lock state (right axis) in ``window``."""
    ds = run.damper_state
    lo, hi = window
    ax.set_xlim(lo, hi)
    ax.set_xlabel(time_label(run))
    ax.grid(alpha=0.3)
    mark_scenarios(ax, run, label=False)
    if ds is None or not ds.t.size:
        ax.set_title(f"zoom: collision, {lo:.2f} to {hi:.2f} s", fontsize=9)
        return
    keep = (ds.t >= lo - 0.1) & (ds.t <= hi + 0.1)
    t = ds.t[keep]
    ax.plot(
        *break_gaps(t, damping_to_paper(ds.damping[keep])[:, j]),
        lw=1.0,
        color="tab:green",
    )
    ax.set_ylabel(f"damping [{DAMPING_UNITS[j]}]")
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4), useOffset=False)
    twin = ax.twinx()
    twin.plot(
        *break_gaps(t, ds.lock_state[keep, j]),
        drawstyle="steps-post",
        lw=1.3,
        color="tab:brown",
    )
    twin.set_yticks(range(len(LOCK_NAMES)), LOCK_NAMES if j == 3 else [""] * 4, fontsize=8)
    twin.set_ylim(-0.4, len(LOCK_NAMES) - 0.6)
    from dock_sim.response_times import capture_time

    captured = capture_time(ds.t, np.nan_to_num(ds.lock_state, nan=-1.0), t_from=lo)
    shown = captured is not None and lo <= captured <= hi
    if shown:
        ax.axvline(captured, color="k", lw=0.8, ls="--", label="captured" if first else None)
    what = "collision and capture" if shown else "collision"
    ax.set_title(f"zoom: {what}, {lo:.2f} to {hi:.2f} s", fontsize=9)
