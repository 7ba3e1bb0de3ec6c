"""Contact forces and torques on segment 5 around the contact (the style of Fig. 19)."""

from __future__ import annotations

from pathlib import Path

from dock_sim.signals import break_gaps, nominal_period
from dock_tools.analysis.episodes import CONTACT_THRESHOLD, contact_episodes
from dock_tools.analysis.labels import AXES
from dock_tools.analysis.run import Run
from dock_tools.figures.common import finish, pyplot, time_label


def plot_contact(path: str | Path, run: Run, threshold: float = CONTACT_THRESHOLD) -> Path | None:
    """Contact forces (N) and torques (N·m) around the contact, like Fig. 19.

    None when the bag has no load topic or the wrench is zero throughout.
    """
    load = run.load
    if load is None or load.t.size == 0:
        return None
    episodes = contact_episodes(load.t, load.wrench, threshold)
    if not episodes:
        return None
    plt = pyplot()
    period = nominal_period(load.t)
    start, end = episodes[0].start, episodes[-1].end
    pad = max(5 * period, 0.25 * (end - start), 1e-3)
    lo, hi = start - pad, end + pad
    keep = (load.t >= lo - period) & (load.t <= hi + period)
    t, wr = load.t[keep], load.wrench[keep]
    fig, axes = plt.subplots(2, 3, figsize=(13, 7), sharex=True, layout="constrained")
    for k in range(6):
        ax = axes[k // 3, k % 3]
        axis = AXES[k % 3]
        is_force = k < 3
        ax.plot(
            *break_gaps(t, wr[:, k]),
            drawstyle="steps-pre",
            lw=1.3,
            color="tab:blue" if is_force else "tab:purple",
            label=("contact force" if is_force else "contact torque") + " (mean over each step)"
            if k % 3 == 0
            else None,
        )
        for i, e in enumerate(episodes):
            if e.end >= lo and e.start <= hi:
                ax.axvspan(
                    e.start,
                    e.end,
                    color="tab:orange",
                    alpha=0.15,
                    label="contact episode" if k == 0 and i == 0 else None,
                )
        ax.axhline(0.0, color="grey", lw=0.6)
        ax.set_title(f"{axis}-{'line contact force' if is_force else 'angle contact torque'}")
        unit = "N" if is_force else "N·m"
        ax.set_ylabel(f"{'F' if is_force else 'M'}_{axis}, {load.frame_id} frame [{unit}]")
        ax.grid(alpha=0.3)
        ax.set_xlim(lo, hi)
    for ax in axes[1]:
        ax.set_xlabel(time_label(run))
    total = sum(e.duration for e in episodes)
    fig.suptitle(
        f"Contact forces and torques on segment 5 ({load.topic}): "
        f"{total:.3g} s of contact in {len(episodes)} episode(s) — {run.bag.name}"
    )
    return finish(fig, path, (axes[0, 0], axes[1, 0]), ncol=3)
