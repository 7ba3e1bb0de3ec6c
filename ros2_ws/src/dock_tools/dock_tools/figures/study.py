"""The PSO study's figures (Section 5.1): Figs. 9 and 10 over the runs, Figs. 11 to 14 joint
histories of the min and max fitness runs; the paper's units (deg, mm, N·mm/deg, N/mm).

:func:`write_figures` is what ``dock study`` hands to
:func:`dock_controller.study.write_report`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.ticker import MaxNLocator

from dock_common import paper_tables as P
from dock_common.units import displacement_to_paper, stiffness_to_paper
from dock_controller.fitness import JOINT_LABELS
from dock_controller.study import (
    PAPER_DISPLACEMENT_LABELS,
    PAPER_STIFFNESS_LABELS,
    Study,
    resimulate,
)
from dock_sim.simulation import Trajectory
from dock_tools.figures.common import draw_signal, pyplot, save


def plot_fitness(study: Study, path: Path) -> None:
    """Fig. 9: the fitness of every run, min and max marked, the criterion F_g = 1."""
    plt = pyplot()
    runs = np.array([r.run for r in study.runs])
    fit = np.array([r.result.fitness if r.result.success else np.nan for r in study.runs])
    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.plot(runs, fit, "-o", ms=3, lw=1, color="tab:blue", label="best F_g of the run")
    best, worst = study.best(), study.worst()
    for run, marker, colour, which in (
        (worst, "v", "tab:red", "max"),
        (best, "^", "tab:green", "min"),
    ):
        if run is not None:
            label = f"{which} fitness: run {run.run}, F_g = {run.result.fitness:.4f}"
            ax.plot(run.run, run.result.fitness, marker, ms=10, color=colour, label=label)
    ax.axhline(1.0, ls="--", color="k", lw=1, label="criterion F_g = 1")
    ax.set_xlabel("run (seed = first seed + run − 1)")
    ax.set_ylabel("fitness F_g, eq. (21) [–]")
    ax.set_title(f"Fig. 9: fitness values of {len(study.runs)} PSO runs")
    ax.grid(alpha=0.3)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.tight_layout()
    save(fig, path, dpi=120)


def plot_stiffness(study: Study, path: Path) -> None:
    """Fig. 10: the optimised stiffness of every run, one panel per joint (paper units)."""
    plt = pyplot()
    runs = np.array([r.run for r in study.runs])
    k = np.array(
        [
            stiffness_to_paper(r.result.stiffness) if r.result.success else np.full(4, np.nan)
            for r in study.runs
        ]
    )
    lo = stiffness_to_paper(study.problem.lower)
    hi = stiffness_to_paper(study.problem.upper)
    best, worst = study.best(), study.worst()
    fig, axes = plt.subplots(4, 1, figsize=(11, 9), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(runs, k[:, i], "-o", ms=3, lw=1, label=f"{JOINT_LABELS[i]} stiffness")
        if best is not None:
            ax.plot(
                best.run, k[best.run - 1, i], "^", ms=9, color="tab:green", label="min fitness run"
            )
        if worst is not None:
            ax.plot(
                worst.run, k[worst.run - 1, i], "v", ms=9, color="tab:red", label="max fitness run"
            )
        ax.axhline(lo[i], ls=":", color="gray", lw=1, label="search bounds")
        ax.axhline(hi[i], ls=":", color="gray", lw=1)
        ax.set_ylabel(f"{JOINT_LABELS[i]} [{PAPER_STIFFNESS_LABELS[i]}]")
        ax.grid(alpha=0.3)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)  # not over runs
    axes[-1].set_xlabel("run")
    axes[0].set_title(f"Fig. 10: torsion/linear spring stiffness of {len(study.runs)} runs")
    fig.tight_layout()
    save(fig, path, dpi=120)


FIGURE_NAMES = ("fig11_gyro_x.png", "fig12_gyro_y.png", "fig13_gyro_z.png", "fig14_slide_z.png")


def plot_joint_histories(
    best: Trajectory,
    worst: Trajectory,
    out_dir: Path,
    labels: tuple[str, str] = ("min fitness", "max fitness"),
) -> list[Path]:
    """Figs. 11 to 14: each joint's displacement under the min and max fitness stiffness."""
    plt = pyplot()
    paths = []
    limited = displacement_to_paper(P.LIMITED_AMPLITUDE)
    control = displacement_to_paper(P.CONTROL_AMPLITUDE)
    for i, name in enumerate(FIGURE_NAMES):
        fig, ax = plt.subplots(figsize=(9, 4))
        for traj, label, color in ((best, labels[0], "tab:green"), (worst, labels[1], "tab:red")):
            y = displacement_to_paper(traj.joints)[:, i]
            draw_signal(ax, traj.t, y, lw=0.8, color=color, label=label)
        ax.axhline(limited[i], ls="--", color="k", lw=0.8, label="± limited amplitude")
        ax.axhline(-limited[i], ls="--", color="k", lw=0.8)
        ax.axhline(control[i], ls=":", color="gray", lw=0.8, label="± control amplitude")
        ax.axhline(-control[i], ls=":", color="gray", lw=0.8)
        unit = PAPER_DISPLACEMENT_LABELS[i]
        ax.set_xlabel("time t [s]")
        ax.set_ylabel(f"{JOINT_LABELS[i]} displacement [{unit}]")
        ax.set_title(
            f"Fig. {11 + i}: {JOINT_LABELS[i]} joint vibration displacement "
            "under min and max fitness"
        )
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
        fig.tight_layout()
        paths.append(save(fig, out_dir / name, dpi=120))
    return paths


def write_figures(study: Study, out_dir: Path) -> dict[str, str]:
    """fig09_fitness.png, fig10_stiffness.png and fig11..fig14 in ``out_dir`` (the joint
    histories re-simulated accurately every 0.01 s); name → file. None without an optimum."""
    best, worst = study.best(), study.worst()
    if best is None or worst is None:
        return {}
    files: dict[str, str] = {}
    plot_fitness(study, out_dir / "fig09_fitness.png")
    plot_stiffness(study, out_dir / "fig10_stiffness.png")
    files["fig09"] = str(out_dir / "fig09_fitness.png")
    files["fig10"] = str(out_dir / "fig10_stiffness.png")
    traj_best = resimulate(best.result.stiffness, study.problem, sample=0.01)
    traj_worst = resimulate(worst.result.stiffness, study.problem, sample=0.01)
    paths = plot_joint_histories(
        traj_best,
        traj_worst,
        out_dir,
        (
            f"min fitness (run {best.run}, F_g = {best.result.fitness:.4f})",
            f"max fitness (run {worst.run}, F_g = {worst.result.fitness:.4f})",
        ),
    )
    for i, p in enumerate(paths):
        files[f"fig{11 + i}"] = str(p)
    return files
