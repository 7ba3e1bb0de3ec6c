"""The paper's 100-run PSO study (Section 5.1, Figs. 9 to 14, Tables 4 and 5), no ROS.

:func:`run_study` repeats the stiffness optimisation of :mod:`dock_controller.fitness`
with seeds ``first_seed, first_seed + 1, ...``. The runs are independent searches but
advance in lockstep: in every iteration the swarms of all runs still going are
evaluated by one batch simulation (so the batch is large and both cores stay busy).
Every system of a batch is integrated independently, so run i gives exactly what a
single ``optimize_stiffness`` call with the same seed gives.

Each reported optimum is then re-checked by :func:`verify`: an independent simulation
through ``dock_sim.simulation.simulate`` (the single-system path at the ACCURATE
tolerance, DOP853 rtol 1e-9, no staged horizon), which must give peaks below the limited
amplitudes of Table 1 and peaks and fitness equal to what the optimiser reported
within a relative tolerance of ``VERIFY_RTOL`` = 1e-3 (the optimiser's integration,
DOP853 rtol 1e-6, agrees with rtol 1e-11 to 6e-5 at worst; benchmarks/bench_tolerance.py).

:func:`write_report` writes ``study.csv`` (one row per run), ``summary.json``, and the
figures: ``fig09_fitness.png`` and ``fig10_stiffness.png`` (like the paper's Figs. 9 and
10), and ``fig11_gyro_x.png`` .. ``fig14_slide_z.png``: the joint histories of the
runs with the minimum and the maximum fitness, re-simulated accurately (Figs. 11 to 14).
Plots use the paper's units (deg, mm, N·mm/deg, N/mm); the CSV has both.
"""

from __future__ import annotations

import csv
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dock_controller.fitness import (
    JOINT_LABELS,
    StiffnessObjective,
    StiffnessProblem,
    StiffnessResult,
    StiffnessSearch,
    fitness_from_peaks,
    is_feasible,
)
from dock_controller.pso import PSOSettings
from dock_sim import parameters as P
from dock_sim.simulation import ACCURATE, Trajectory, simulate
from dock_sim.units import displacement_to_paper, stiffness_to_paper

VERIFY_RTOL = 1e-3
"""Relative tolerance between the optimiser's peaks/fitness and the accurate re-check."""

JOINT_KEYS = ("gyro_x", "gyro_y", "gyro_z", "slide_z")
SI_STIFFNESS_UNITS = ("n_m_per_rad", "n_m_per_rad", "n_m_per_rad", "n_per_m")
PAPER_STIFFNESS_UNITS = ("n_mm_per_deg", "n_mm_per_deg", "n_mm_per_deg", "n_per_mm")
SI_PEAK_UNITS = ("rad", "rad", "rad", "m")
PAPER_PEAK_UNITS = ("deg", "deg", "deg", "mm")
PAPER_STIFFNESS_LABELS = ("N·mm/deg", "N·mm/deg", "N·mm/deg", "N/mm")
PAPER_DISPLACEMENT_LABELS = ("deg", "deg", "deg", "mm")


@dataclass(frozen=True)
class Verification:
    """The accurate re-simulation of one reported optimum.

    Attributes:
        peaks: (4,) peaks of the accurate run [rad ×3, m].
        fitness: eq. (21) of those peaks.
        feasible: every peak ≤ its limited amplitude (no margin) and the run succeeded.
        peaks_rel_err: max_i |p_i − p_i,opt| / p_i over the four joints.
        fitness_rel_err: |F − F_opt| / F.
        ok: feasible and both errors ≤ the tolerance.
    """

    peaks: NDArray[np.float64]
    fitness: float
    feasible: bool
    peaks_rel_err: float
    fitness_rel_err: float
    ok: bool


@dataclass
class StudyRun:
    """One run of the study: its seed, the optimiser's result, the re-check."""

    run: int
    seed: int
    result: StiffnessResult
    verification: Verification | None = None


@dataclass
class Study:
    """All runs plus what the study cost.

    Attributes:
        runs: one entry per run, in seed order.
        problem, settings: what was optimised (settings.seed is the first seed).
        wall_time: seconds of the optimisation (lockstep, all runs).
        verify_time: seconds of the accurate re-checks.
        simulations: simulations evaluated by the optimiser in total.
    """

    runs: list[StudyRun]
    problem: StiffnessProblem
    settings: PSOSettings
    wall_time: float
    simulations: int
    verify_time: float = 0.0

    def found(self) -> list[StudyRun]:
        """Runs that returned a feasible optimum."""
        return [r for r in self.runs if r.result.success]

    def best(self) -> StudyRun | None:
        """The run with the minimum fitness (Table 4 "Min Fitness")."""
        found = self.found()
        return min(found, key=lambda r: r.result.fitness) if found else None

    def worst(self) -> StudyRun | None:
        """The run with the maximum fitness among those that found an optimum."""
        found = self.found()
        return max(found, key=lambda r: r.result.fitness) if found else None


ProgressFn = Callable[[int, int, int, float], None]
"""progress(iteration, active_runs, simulations_so_far, elapsed_s)."""


def run_study(
    runs: int = 100,
    first_seed: int = 1,
    problem: StiffnessProblem | None = None,
    settings: PSOSettings | None = None,
    *,
    progress: ProgressFn | None = None,
    objective: StiffnessObjective | None = None,
) -> Study:
    """Run ``runs`` optimisations with seeds first_seed .. first_seed + runs − 1."""
    if runs < 1:
        raise ValueError(f"runs must be at least 1, got {runs}")
    problem = StiffnessProblem() if problem is None else problem
    settings = PSOSettings() if settings is None else settings
    objective = problem.objective() if objective is None else objective
    start_sims = objective.simulations
    searches = [StiffnessSearch(problem, replace(settings, seed=first_seed + i))
                for i in range(runs)]  # fmt: skip
    started = time.monotonic()
    iteration = 0
    while True:
        active = [s for s in searches if not s.done]
        if not active:
            break
        asks = [s.ask() for s in active]
        z = np.concatenate(asks, axis=0)  # (Σ P, 4): every active swarm in one batch
        evaluation = objective.evaluate(z)
        offset = 0
        for search, positions in zip(active, asks, strict=True):
            n = positions.shape[0]
            search.tell(positions, evaluation.take(slice(offset, offset + n)))
            offset += n
        iteration += 1
        if progress is not None:
            progress(iteration, len(active), objective.simulations - start_sims,
                     time.monotonic() - started)  # fmt: skip
    wall = time.monotonic() - started
    study_runs = [StudyRun(i + 1, first_seed + i, s.result()) for i, s in enumerate(searches)]
    return Study(study_runs, problem, replace(settings, seed=first_seed), wall,
                 objective.simulations - start_sims)  # fmt: skip


def resimulate(
    stiffness: NDArray[np.float64], problem: StiffnessProblem, sample: float | None = None
) -> Trajectory:
    """The accurate single-system simulation of ``stiffness`` (sample: output interval)."""
    case = problem.case
    return simulate(stiffness, case.damping, case.load(), duration=case.horizon,
                    sample=case.horizon if sample is None else sample,
                    options=ACCURATE)  # fmt: skip


def verify(
    result: StiffnessResult,
    problem: StiffnessProblem,
    rtol: float = VERIFY_RTOL,
    trajectory: Trajectory | None = None,
) -> Verification:
    """Re-check one optimum by an independent accurate simulation (see module docstring)."""
    traj = resimulate(result.stiffness, problem) if trajectory is None else trajectory
    peaks = np.asarray(traj.peaks, dtype=float)
    fitness = float(fitness_from_peaks(peaks, problem.weights))
    feasible = bool(traj.ok and is_feasible(peaks))
    with np.errstate(divide="ignore", invalid="ignore"):
        peaks_err = float(np.max(np.abs(peaks - result.peaks) / peaks))
        fitness_err = abs(fitness - result.fitness) / fitness
    peaks_err = peaks_err if math.isfinite(peaks_err) else math.inf
    fitness_err = fitness_err if math.isfinite(fitness_err) else math.inf
    ok = feasible and peaks_err <= rtol and fitness_err <= rtol
    return Verification(peaks, fitness, feasible, peaks_err, fitness_err, ok)


def verify_study(study: Study, rtol: float = VERIFY_RTOL,
                 progress: Callable[[int, int], None] | None = None) -> None:  # fmt: skip
    """Fill ``verification`` of every run that found an optimum."""
    started = time.monotonic()
    found = study.found()
    for i, run in enumerate(found):
        run.verification = verify(run.result, study.problem, rtol)
        if progress is not None:
            progress(i + 1, len(found))
    study.verify_time = time.monotonic() - started


# ------------------------------------------------------------------------ output
def _fmt(x: float) -> str:
    return f"{x:.10g}" if math.isfinite(x) else ("inf" if x > 0 else "nan")


def csv_header() -> list[str]:
    cols = ["run", "seed", "fitness", "criterion_met", "iterations", "simulations",
            "stop_reason", "finished_s"]  # fmt: skip
    cols += [f"k_{j}_{u}" for j, u in zip(JOINT_KEYS, SI_STIFFNESS_UNITS, strict=True)]
    cols += [f"peak_{j}_{u}" for j, u in zip(JOINT_KEYS, SI_PEAK_UNITS, strict=True)]
    cols += [f"k_{j}_{u}" for j, u in zip(JOINT_KEYS, PAPER_STIFFNESS_UNITS, strict=True)]
    cols += [f"peak_{j}_{u}" for j, u in zip(JOINT_KEYS, PAPER_PEAK_UNITS, strict=True)]
    cols += ["check_fitness"]
    cols += [f"check_peak_{j}_{u}" for j, u in zip(JOINT_KEYS, SI_PEAK_UNITS, strict=True)]
    cols += ["check_peaks_rel_err", "check_fitness_rel_err", "check_feasible", "check_ok"]
    return cols


def write_csv(study: Study, path: Path) -> None:
    """One row per run: seed, fitness, 4 stiffnesses, 4 peaks, iterations, re-check (SI + paper)."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(csv_header())
        for run in study.runs:
            r = run.result
            row = [run.run, run.seed, _fmt(r.fitness), int(r.criterion_met), r.iterations,
                   r.simulations, r.stop_reason, f"{r.wall_time:.3f}"]  # fmt: skip
            row += [_fmt(v) for v in r.stiffness]
            row += [_fmt(v) for v in r.peaks]
            row += [_fmt(v) for v in stiffness_to_paper(r.stiffness)]
            row += [_fmt(v) for v in displacement_to_paper(r.peaks)]
            v = run.verification
            if v is None:
                row += [""] * 9
            else:
                row += [_fmt(v.fitness)] + [_fmt(x) for x in v.peaks]
                row += [_fmt(v.peaks_rel_err), _fmt(v.fitness_rel_err), int(v.feasible),
                        int(v.ok)]  # fmt: skip
            w.writerow(row)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_fitness(study: Study, path: Path) -> None:
    """Fig. 9: the fitness of every run, min and max marked, the criterion F_g = 1."""
    plt = _pyplot()
    runs = np.array([r.run for r in study.runs])
    fit = np.array([r.result.fitness if r.result.success else np.nan for r in study.runs])
    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.plot(runs, fit, "-o", ms=3, lw=1, color="tab:blue", label="best F_g of the run")
    best, worst = study.best(), study.worst()
    if worst is not None:
        ax.plot(worst.run, worst.result.fitness, "v", ms=10, color="tab:red",
                label=f"max fitness: run {worst.run}, F_g = {worst.result.fitness:.4f}")
    if best is not None:
        ax.plot(best.run, best.result.fitness, "^", ms=10, color="tab:green",
                label=f"min fitness: run {best.run}, F_g = {best.result.fitness:.4f}")
    ax.axhline(1.0, ls="--", color="k", lw=1, label="criterion F_g = 1")
    ax.set_xlabel("run (seed = first seed + run − 1)")
    ax.set_ylabel("fitness F_g, eq. (21) [–]")
    ax.set_title(f"Fig. 9: fitness values of {len(study.runs)} PSO runs")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_stiffness(study: Study, path: Path) -> None:
    """Fig. 10: the optimised stiffness of every run, one panel per joint (paper units)."""
    plt = _pyplot()
    runs = np.array([r.run for r in study.runs])
    k = np.array([stiffness_to_paper(r.result.stiffness) if r.result.success
                  else np.full(4, np.nan) for r in study.runs])  # fmt: skip
    lo = stiffness_to_paper(study.problem.lower)
    hi = stiffness_to_paper(study.problem.upper)
    best, worst = study.best(), study.worst()
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(runs, k[:, i], "-o", ms=3, lw=1, label=f"{JOINT_LABELS[i]} stiffness")
        if best is not None:
            ax.plot(best.run, k[best.run - 1, i], "^", ms=9, color="tab:green",
                    label="min fitness run")
        if worst is not None:
            ax.plot(worst.run, k[worst.run - 1, i], "v", ms=9, color="tab:red",
                    label="max fitness run")
        ax.axhline(lo[i], ls=":", color="gray", lw=1, label="search bounds")
        ax.axhline(hi[i], ls=":", color="gray", lw=1)
        ax.set_ylabel(f"{JOINT_LABELS[i]} [{PAPER_STIFFNESS_LABELS[i]}]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)
    axes[-1].set_xlabel("run")
    axes[0].set_title(f"Fig. 10: torsion/linear spring stiffness of {len(study.runs)} runs")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


FIGURE_NAMES = ("fig11_gyro_x.png", "fig12_gyro_y.png", "fig13_gyro_z.png", "fig14_slide_z.png")


def plot_joint_histories(best: Trajectory, worst: Trajectory, out_dir: Path,
                         labels: tuple[str, str] = ("min fitness", "max fitness")) -> list[Path]:
    """Figs. 11 to 14: each joint's displacement under the min and max fitness stiffness."""
    plt = _pyplot()
    paths = []
    limited = displacement_to_paper(P.LIMITED_AMPLITUDE)
    control = displacement_to_paper(P.CONTROL_AMPLITUDE)
    for i, name in enumerate(FIGURE_NAMES):
        fig, ax = plt.subplots(figsize=(9, 4))
        for traj, label, color in ((best, labels[0], "tab:green"),
                                   (worst, labels[1], "tab:red")):  # fmt: skip
            y = displacement_to_paper(traj.joints)[:, i]
            ax.plot(traj.t, y, lw=0.8, color=color, label=label)
        ax.axhline(limited[i], ls="--", color="k", lw=0.8, label="± limited amplitude")
        ax.axhline(-limited[i], ls="--", color="k", lw=0.8)
        ax.axhline(control[i], ls=":", color="gray", lw=0.8, label="± control amplitude")
        ax.axhline(-control[i], ls=":", color="gray", lw=0.8)
        unit = PAPER_DISPLACEMENT_LABELS[i]
        ax.set_xlabel("time t [s]")
        ax.set_ylabel(f"{JOINT_LABELS[i]} displacement [{unit}]")
        ax.set_title(f"Fig. {11 + i}: {JOINT_LABELS[i]} joint vibration displacement "
                     "under min and max fitness")  # fmt: skip
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
        fig.tight_layout()
        path = out_dir / name
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)
    return paths


def _result_dict(run: StudyRun | None) -> dict[str, object] | None:
    if run is None:
        return None
    r = run.result
    out: dict[str, object] = {
        "run": run.run, "seed": run.seed, "fitness": r.fitness,
        "stiffness_si": r.stiffness.tolist(),
        "stiffness_paper": stiffness_to_paper(r.stiffness).tolist(),
        "peaks_si": r.peaks.tolist(), "peaks_paper": displacement_to_paper(r.peaks).tolist(),
        "iterations": r.iterations, "criterion_met": r.criterion_met,
    }  # fmt: skip
    if run.verification is not None:
        out["check_peaks_paper"] = displacement_to_paper(run.verification.peaks).tolist()
        out["check_ok"] = run.verification.ok
    return out


def summary(study: Study, files: dict[str, str] | None = None) -> dict[str, object]:
    """JSON-ready summary of a study (timings, best/worst run, re-check statistics)."""
    checked = [r.verification for r in study.runs if r.verification is not None]
    found = study.found()
    fits = np.array([r.result.fitness for r in found]) if found else np.empty(0)
    return {
        "runs": len(study.runs),
        "first_seed": study.settings.seed,
        "swarm_size": study.settings.swarm_size,
        "max_iterations": study.settings.max_iterations,
        "stop_rule": "all iterations" if study.settings.stop_below is None else "F_g < 1",
        "horizon_s": study.problem.case.horizon,
        "lower_bound_si": study.problem.lower.tolist(),
        "upper_bound_si": study.problem.upper.tolist(),
        "weights": study.problem.weights.tolist(),
        "optimisation_wall_s": study.wall_time,
        "verification_wall_s": study.verify_time,
        "simulations": study.simulations,
        "runs_with_optimum": len(found),
        "runs_meeting_criterion": sum(r.result.criterion_met for r in study.runs),
        "fitness_min": float(fits.min()) if fits.size else None,
        "fitness_max": float(fits.max()) if fits.size else None,
        "fitness_mean": float(fits.mean()) if fits.size else None,
        "iterations_mean": float(np.mean([r.result.iterations for r in study.runs])),
        "min_fitness_run": _result_dict(study.best()),
        "max_fitness_run": _result_dict(study.worst()),
        "check_tolerance_rel": VERIFY_RTOL,
        "checked": len(checked),
        "checks_ok": sum(v.ok for v in checked),
        "check_max_peaks_rel_err": max((v.peaks_rel_err for v in checked), default=None),
        "check_max_fitness_rel_err": max((v.fitness_rel_err for v in checked), default=None),
        "files": files or {},
    }


def write_report(study: Study, out_dir: Path, plots: bool = True) -> dict[str, object]:
    """CSV, figures and summary.json in ``out_dir``; returns the summary."""
    out_dir.mkdir(parents=True, exist_ok=True)
    files: dict[str, str] = {}
    csv_path = out_dir / "study.csv"
    write_csv(study, csv_path)
    files["csv"] = str(csv_path)
    best, worst = study.best(), study.worst()
    if plots and best is not None and worst is not None:
        plot_fitness(study, out_dir / "fig09_fitness.png")
        plot_stiffness(study, out_dir / "fig10_stiffness.png")
        files["fig09"] = str(out_dir / "fig09_fitness.png")
        files["fig10"] = str(out_dir / "fig10_stiffness.png")
        traj_best = resimulate(best.result.stiffness, study.problem, sample=0.01)
        traj_worst = resimulate(worst.result.stiffness, study.problem, sample=0.01)
        paths = plot_joint_histories(
            traj_best, traj_worst, out_dir,
            (f"min fitness (run {best.run}, F_g = {best.result.fitness:.4f})",
             f"max fitness (run {worst.run}, F_g = {worst.result.fitness:.4f})"),
        )  # fmt: skip
        for i, p in enumerate(paths):
            files[f"fig{11 + i}"] = str(p)
    result = summary(study, files)
    with open(out_dir / "summary.json", "w") as fh:
        json.dump(result, fh, indent=2)
    return result
