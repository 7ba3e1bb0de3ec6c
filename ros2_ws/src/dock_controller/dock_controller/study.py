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
DOP853 rtol 1e-6, agrees with rtol 1e-11 to 4.5e-5 at worst; benchmarks/bench_tolerance.py).

:func:`write_report` writes ``study.csv`` (one row per run), ``summary.json``, and the
figures it is given (``dock study`` passes :func:`dock_tools.figures.study.write_figures`:
Figs. 9 to 14, the joint histories of the runs with the minimum and the maximum fitness
re-simulated by :func:`resimulate`). The CSV has SI and the paper's units.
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

from dock_common.units import displacement_to_paper, stiffness_to_paper
from dock_controller.fitness import (
    StiffnessObjective,
    StiffnessProblem,
    StiffnessResult,
    StiffnessSearch,
    fitness_from_peaks,
    is_feasible,
)
from dock_controller.pso import PSOSettings
from dock_sim.simulation import ACCURATE, Trajectory, simulate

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
    searches = [
        StiffnessSearch(problem, replace(settings, seed=first_seed + i)) for i in range(runs)
    ]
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
            progress(
                iteration,
                len(active),
                objective.simulations - start_sims,
                time.monotonic() - started,
            )
    wall = time.monotonic() - started
    study_runs = [StudyRun(i + 1, first_seed + i, s.result()) for i, s in enumerate(searches)]
    return Study(
        study_runs,
        problem,
        replace(settings, seed=first_seed),
        wall,
        objective.simulations - start_sims,
    )


def resimulate(
    stiffness: NDArray[np.float64], problem: StiffnessProblem, sample: float | None = None
) -> Trajectory:
    """The accurate single-system simulation of ``stiffness`` (sample: output interval)."""
    case = problem.case
    return simulate(
        stiffness,
        case.damping,
        case.load(),
        duration=case.horizon,
        sample=case.horizon if sample is None else sample,
        options=ACCURATE,
    )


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


def verify_study(
    study: Study, rtol: float = VERIFY_RTOL, progress: Callable[[int, int], None] | None = None
) -> None:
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
    cols = [
        "run",
        "seed",
        "fitness",
        "criterion_met",
        "iterations",
        "simulations",
        "stop_reason",
        "finished_s",
    ]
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
            row = [
                run.run,
                run.seed,
                _fmt(r.fitness),
                int(r.criterion_met),
                r.iterations,
                r.simulations,
                r.stop_reason,
                f"{r.wall_time:.3f}",
            ]
            row += [_fmt(v) for v in r.stiffness]
            row += [_fmt(v) for v in r.peaks]
            row += [_fmt(v) for v in stiffness_to_paper(r.stiffness)]
            row += [_fmt(v) for v in displacement_to_paper(r.peaks)]
            v = run.verification
            if v is None:
                row += [""] * 9
            else:
                row += [_fmt(v.fitness)] + [_fmt(x) for x in v.peaks]
                row += [_fmt(v.peaks_rel_err), _fmt(v.fitness_rel_err), int(v.feasible), int(v.ok)]
            w.writerow(row)


def _result_dict(run: StudyRun | None) -> dict[str, object] | None:
    if run is None:
        return None
    r = run.result
    out: dict[str, object] = {
        "run": run.run,
        "seed": run.seed,
        "fitness": r.fitness,
        "stiffness_si": r.stiffness.tolist(),
        "stiffness_paper": stiffness_to_paper(r.stiffness).tolist(),
        "peaks_si": r.peaks.tolist(),
        "peaks_paper": displacement_to_paper(r.peaks).tolist(),
        "iterations": r.iterations,
        "criterion_met": r.criterion_met,
    }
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


def write_report(
    study: Study, out_dir: Path, figures: Callable[[Study, Path], dict[str, str]] | None = None
) -> dict[str, object]:
    """CSV, the figures (``figures(study, out_dir)`` → name → file, e.g.
    :func:`dock_tools.figures.study.write_figures`; none if None) and summary.json in
    ``out_dir``; returns the summary."""
    out_dir.mkdir(parents=True, exist_ok=True)
    files: dict[str, str] = {}
    csv_path = out_dir / "study.csv"
    write_csv(study, csv_path)
    files["csv"] = str(csv_path)
    if figures is not None:
        files.update(figures(study, out_dir))
    result = summary(study, files)
    with open(out_dir / "summary.json", "w") as fh:
        json.dump(result, fh, indent=2)
    return result
