"""``dock study``: the paper's repeated PSO optimisation (Section 5.1, Figs. 9 to 14), no ROS.

Runs the stiffness optimisation ``--runs`` times (default 100) with seeds ``--seed``,
``--seed + 1``, ... in this process (dock_controller.study: all runs advance in lockstep,
every iteration's swarms in one batch simulation on both cores), re-checks every
reported optimum by an independent accurate simulation (peaks below the limited
amplitudes, peaks and fitness within 1e-3 relative of what the optimiser reported),
and writes to ``--out`` (default ``out/study``):

* ``study.csv``: one row per run (seed, fitness, 4 stiffnesses, 4 peaks, iterations,
  simulations, re-check), SI and paper units;
* ``fig09_fitness.png``, ``fig10_stiffness.png``: like the paper's Figs. 9 and 10;
* ``fig11_gyro_x.png`` .. ``fig14_slide_z.png``: joint histories of the min and max
  fitness runs (Figs. 11 to 14), re-simulated accurately;
* ``summary.json``: timings, best and worst run, re-check statistics.

The PSO options are those of ``dock optimize`` (defaults: swarm 30, up to 100
iterations, 50 s horizon, stop at F_g < 1; ``--run-all`` runs all iterations). Exit code
0 when every run found an optimum that passed the re-check, 1 otherwise, 2 on bad options.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from dock_common.units import stiffness_to_paper
from dock_tools.commands.optimize import add_pso_arguments, pso_fields
from dock_tools.commands.options import SEED, count, fail

if TYPE_CHECKING:
    from dock_controller.fitness import StiffnessProblem
    from dock_controller.pso import PSOSettings
    from dock_controller.study import Study


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--runs", type=count(1, 100_000), default=100, help="number of runs (default 100)"
    )
    p.add_argument("--seed", type=SEED, default=1, help="seed of the first run (default 1)")
    p.add_argument(
        "--out",
        type=Path,
        default=Path("out/study"),
        metavar="DIR",
        help="output folder (default out/study)",
    )
    add_pso_arguments(p, "run every iteration of every run (default: stop at F_g < 1)")
    p.add_argument("--no-plots", action="store_true", help="write the CSV and summary only")
    p.add_argument("--no-check", action="store_true", help="skip the accurate re-checks")
    p.add_argument("--json", action="store_true", help="print summary.json's content on stdout")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the runs on this Dask cluster (tcp://host:8786), as dock campaign does",
    )
    p.add_argument(
        "--engine",
        choices=["inprocess", "local", "dask"],
        default="inprocess",
        help="inprocess: all runs in lockstep here (default); local: a process "
        "pool; dask: a Dask LocalCluster (or --scheduler)",
    )
    p.add_argument("--workers", type=count(1, 256), default=2, help="pool / LocalCluster workers")


def main(args: argparse.Namespace) -> int:
    from dock_controller.stiffness_request import problem_from_request, stiffness_request
    from dock_controller.study import verify_study, write_report

    try:
        problem, settings, _ = problem_from_request(stiffness_request(pso_fields(args)))
    except ValueError as err:
        return fail("study", str(err).replace("mechanism_file:", "--mechanism:", 1))

    tty = sys.stderr.isatty()
    print(
        f"dock study: {args.runs} runs, seeds {args.seed}..{args.seed + args.runs - 1}, "
        f"swarm {settings.swarm_size}, up to {settings.max_iterations} iterations, "
        f"horizon {problem.case.horizon:g} s, box [N·mm/deg, N/mm] "
        f"{np.round(stiffness_to_paper(problem.lower), 4).tolist()} .. "
        f"{np.round(stiffness_to_paper(problem.upper), 4).tolist()}",
        file=sys.stderr,
    )
    started = time.monotonic()
    study = _run(args, problem, settings, tty)
    if isinstance(study, int):
        return study
    if tty:
        print(file=sys.stderr)
    if not args.no_check:
        print(
            f"dock study: re-checking {len(study.found())} optima by accurate simulation",
            file=sys.stderr,
        )
        verify_study(study)
    from dock_tools.figures.study import write_figures

    result = write_report(study, args.out, figures=None if args.no_plots else write_figures)
    total = time.monotonic() - started
    result["total_wall_s"] = total
    with open(args.out / "summary.json", "w") as fh:
        json.dump(result, fh, indent=2)
    if args.json:
        print(json.dumps(result))
    else:
        _print_result(args, study, result, total)
    all_found = result["runs_with_optimum"] == args.runs
    checks_ok = args.no_check or result["checks_ok"] == result["checked"]
    return 0 if all_found and checks_ok else 1


def _status(line: str, tty: bool) -> None:
    """A progress line on stderr: rewritten in place on a terminal, one per line else."""
    print(
        ("\r" + line + "\x1b[K") if tty else line,
        end="" if tty else "\n",
        file=sys.stderr,
        flush=True,
    )


def _run(
    args: argparse.Namespace, problem: StiffnessProblem, settings: PSOSettings, tty: bool
) -> Study | int:
    """The runs, in this process or on the engine's workers: the study, or the exit
    status of a failure to start the engine."""
    from dock_controller.study import run_study

    if args.engine == "inprocess" and args.scheduler is None:

        def progress(iteration: int, active: int, sims: int, elapsed: float) -> None:
            _status(
                f"iteration {iteration}/{settings.max_iterations}: {active} of {args.runs} "
                f"runs active, {sims} simulations, {elapsed:.0f} s",
                tty,
            )

        return run_study(args.runs, args.seed, problem, settings, progress=progress)
    # dock_tools.campaign: the same runs, groups of seeds on the engine's workers
    from dock_tools.campaign.engines import make_engine
    from dock_tools.campaign.study_engine import run_study_on

    try:
        engine = make_engine(args.engine, args.workers, args.scheduler)
    except (OSError, TimeoutError, ValueError) as err:
        return fail("study", f"cannot start the engine: {err}")
    print(f"dock study: on {engine.describe()}", file=sys.stderr)

    def done(n: int, total: int, elapsed: float) -> None:
        _status(f"{n} of {total} runs done, {elapsed:.0f} s", tty)

    try:
        return run_study_on(engine, args.runs, args.seed, problem, settings, done)
    finally:
        engine.close()


def _print_result(args: argparse.Namespace, study: Study, result: dict, total: float) -> None:
    """The study's outcome in a few lines on stdout (without --json)."""
    print(
        f"{args.runs} runs in {total:.1f} s (optimisation {study.wall_time:.1f} s, "
        f"{study.simulations} simulations; re-checks {study.verify_time:.1f} s)"
    )
    print(
        f"optimum found in {result['runs_with_optimum']} runs, F_g < 1 in "
        f"{result['runs_meeting_criterion']}; F_g min {result['fitness_min']}, "
        f"max {result['fitness_max']}"
    )
    if not args.no_check:
        print(
            f"re-check (rel. tol. {result['check_tolerance_rel']:g}): "
            f"{result['checks_ok']}/{result['checked']} ok, max peak error "
            f"{result['check_max_peaks_rel_err']}, max fitness error "
            f"{result['check_max_fitness_rel_err']}"
        )
    print(
        f"wrote {args.out}/ (study.csv, summary.json"
        f"{', fig09..fig14 PNGs' if not args.no_plots else ''})"
    )
