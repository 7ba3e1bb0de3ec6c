"""Benchmark: the PSO stiffness optimiser against scipy and pyswarms on the same fitness.

Run: ``source scripts/env.sh && python benchmarks/bench_optimizer.py`` (or ``make bench``).
Never run from tests. Prints, in one run:

1. One ``/optimize_stiffness`` call at paper scale (swarm 30, up to 100 iterations,
   50 s horizon) through a real optimizer_node process, with the paper's stopping
   rule (F_g < 1) and with all 100 iterations (the worst case); goal: under 60 s.
   Without ROS (``--no-ros``) the same calls go through the core in-process.
2. Peers at equal simulations (swarm 30 × 100 iterations = 3000 simulations, all
   iterations, the same fitness of eq. 21 with infeasible = +inf): ours; scipy
   ``differential_evolution`` (population 30 from a Latin hypercube, ``vectorized=True``,
   99 generations, no polish, tol 0); pyswarms ``GlobalBestPSO`` (30 particles, 100
   iterations, w 0.9 → 0.4 linearly, c1 = c2 = 2, velocity clamp 0.2, clipping at the
   bounds: the same algorithm as ours). Every peer gets the batch path: its objective
   receives the whole population and makes one batch evaluation. Peers search the unit
   box mapped linearly onto the stiffness box.
   Every method gets the same objective, over ``--seeds`` seeds (default 3, the
   repeats whose spread is printed): [2a] the plain objective (``simulate_batch`` over
   the whole horizon for every particle), [2b] our staged objective (a particle past
   a limited amplitude is dropped at the next stage end). Algorithm against algorithm
   at the same evaluation cost; mean and median best F_g, how often ours is at least
   as good, wall and CPU time per simulation, and the per-seed ratios' median and
   min..max.
3. The study (``dock study``): ``--study-runs`` runs (default 100, the paper's study),
   by default with all 100 iterations of every run (``--study-rule all``: 300,000
   simulations; goal under 15 minutes) or with the paper's rule (``--study-rule paper``:
   stop at F_g < 1), re-checked accurately, timed as a whole (no projection).

Ratios > 1 mean ours is faster (time) or better (peer fitness / our fitness). Wall
times depend on what else runs on the machine; the CPU time of this process per
simulation (also printed) is the steadier measure of the work per simulation.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import subprocess
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from dock_common.units import displacement_to_paper, stiffness_to_paper
from dock_controller.fitness import (
    CollisionCase,
    StiffnessObjective,
    StiffnessProblem,
    optimize_stiffness,
)
from dock_controller.pso import PSOSettings
from dock_controller.stiffness_request import (
    problem_from_request,
    stiffness_request,
)
from dock_controller.study import run_study, verify_study


@dataclass
class Row:
    name: str
    fitness: float
    wall: float
    simulations: int
    stiffness: np.ndarray
    cpu: float = math.nan
    simulated_fraction: float = math.nan

    @property
    def per_sim_ms(self) -> float:
        return 1e3 * self.wall / max(self.simulations, 1)

    @property
    def cpu_per_sim_ms(self) -> float:
        return 1e3 * self.cpu / max(self.simulations, 1)


def _timed(
    name: str, objective: StiffnessObjective, run: Callable[[], tuple[float, np.ndarray]]
) -> Row:
    """Run ``run() -> (fitness, stiffness)`` and time it (wall and this process's CPU)."""
    t, c = time.perf_counter(), time.process_time()
    with warnings.catch_warnings(), np.errstate(invalid="ignore"):
        warnings.simplefilter("ignore")
        fitness, k = run()
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    frac = objective.simulated_time / max(objective.simulations * objective.case.horizon, 1e-12)
    return Row(name, float(fitness), wall, objective.simulations, np.asarray(k), cpu, frac)


def _warm_up() -> None:
    obj = StiffnessObjective(CollisionCase(horizon=0.05), stage_ends=(0.02,))
    obj.evaluate(np.tile(StiffnessProblem().upper, (2, 1)))
    StiffnessObjective(CollisionCase(horizon=0.05), stage_ends=None).evaluate(
        np.tile(StiffnessProblem().upper, (3, 1))
    )


# ------------------------------------------------------------------ 1. the service
def service_calls(
    swarm: int, iterations: int, horizon: float, seed: int, use_ros: bool
) -> list[tuple[str, float, dict]]:
    """[(label, client wall s, response dict)] for the paper rule and all iterations."""
    fields = {"swarm_size": swarm, "max_iterations": iterations, "horizon": horizon, "seed": seed}
    out = []
    if not use_ros:
        for label, run_all in (("paper rule (stop at F_g < 1)", False), ("all iterations", True)):
            problem, settings, _ = problem_from_request(
                stiffness_request({**fields, "run_all_iterations": run_all})
            )
            t = time.perf_counter()
            r = optimize_stiffness(problem, settings)
            out.append(
                (
                    label + " [in-process core]",
                    time.perf_counter() - t,
                    {
                        "fitness": r.fitness,
                        "iterations": r.iterations,
                        "simulations": r.simulations,
                        "wall_time": r.wall_time,
                        "criterion_met": r.criterion_met,
                        "stiffness": r.stiffness,
                    },
                )
            )
        return out
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from dock_common import topics
    from dock_msgs.srv import OptimizeStiffness

    proc = subprocess.Popen(
        [sys.executable, "-m", "dock_controller.optimizer_node"],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("bench_optimizer_client", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        client = node.create_client(OptimizeStiffness, topics.OPTIMIZE_STIFFNESS)
        if not client.wait_for_service(timeout_sec=120.0):
            raise RuntimeError("optimizer_node did not come up")
        for label, run_all in (("paper rule (stop at F_g < 1)", False), ("all iterations", True)):
            req = OptimizeStiffness.Request(**fields, run_all_iterations=run_all)
            t = time.perf_counter()
            fut = client.call_async(req)
            while not fut.done():
                ex.spin_once(timeout_sec=0.05)
            wall = time.perf_counter() - t
            r = fut.result()
            out.append(
                (
                    label + " [/optimize_stiffness]",
                    wall,
                    {
                        "fitness": r.fitness,
                        "iterations": r.iterations,
                        "simulations": r.simulations,
                        "wall_time": r.wall_time,
                        "criterion_met": r.criterion_met,
                        "stiffness": np.asarray(r.stiffness),
                    },
                )
            )
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        try:
            os.killpg(proc.pid, signal.SIGINT)
            proc.wait(timeout=10)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return out


# ------------------------------------------------------------------ 2. peers
def _unit_objective(
    problem: StiffnessProblem, objective: StiffnessObjective
) -> Callable[[np.ndarray], np.ndarray]:
    """(P, 4) points of the unit box → F_g of the mapped stiffness."""
    lo, span = problem.lower, problem.upper - problem.lower

    def f(u: np.ndarray) -> np.ndarray:
        return objective(lo + np.clip(u, 0.0, 1.0) * span)

    return f


def ours(problem: StiffnessProblem, settings: PSOSettings, staged: bool) -> Row:
    objective = problem.objective() if staged else problem.objective(stage_ends=None)

    def run() -> tuple[float, np.ndarray]:
        r = optimize_stiffness(problem, settings, objective=objective)
        return r.fitness, r.stiffness

    return _timed(f"ours: PSO eq. (22), {'staged' if staged else 'plain'} batch", objective, run)


def scipy_de(
    problem: StiffnessProblem, swarm: int, iterations: int, seed: int, staged: bool
) -> Row:
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc

    objective = problem.objective() if staged else problem.objective(stage_ends=None)
    f = _unit_objective(problem, objective)
    init = qmc.LatinHypercube(d=4, seed=seed).random(swarm)

    def run() -> tuple[float, np.ndarray]:
        res = differential_evolution(
            lambda x: f(np.asarray(x).T),
            [(0.0, 1.0)] * 4,
            init=init,
            maxiter=iterations - 1,
            tol=0.0,
            atol=0.0,
            polish=False,
            seed=seed,
            vectorized=True,
            updating="deferred",
        )
        return res.fun, problem.lower + res.x * (problem.upper - problem.lower)

    name = f"scipy differential_evolution, {'staged' if staged else 'plain'} batch"
    return _timed(name, objective, run)


def pyswarms_pso(
    problem: StiffnessProblem, swarm: int, iterations: int, seed: int, staged: bool
) -> Row:
    import logging

    import pyswarms as ps

    logging.getLogger("pyswarms").setLevel(logging.ERROR)
    objective = problem.objective() if staged else problem.objective(stage_ends=None)
    f = _unit_objective(problem, objective)

    def run() -> tuple[float, np.ndarray]:
        np.random.seed(seed)  # noqa: NPY002 (pyswarms draws from numpy's global generator)
        opt = ps.single.GlobalBestPSO(
            n_particles=swarm,
            dimensions=4,
            options={"c1": 2.0, "c2": 2.0, "w": 0.9},
            bounds=(np.zeros(4), np.ones(4)),
            velocity_clamp=(-0.2, 0.2),
            bh_strategy="nearest",
            oh_strategy={"w": "lin_variation"},
        )
        cost, pos = opt.optimize(f, iters=iterations, verbose=False)
        return cost, problem.lower + np.asarray(pos) * (problem.upper - problem.lower)

    name = f"pyswarms GlobalBestPSO, {'staged' if staged else 'plain'} batch"
    return _timed(name, objective, run)


# ------------------------------------------------------------------ report
def _print_row(row: Row, tag: str = "") -> None:
    print(
        f"    {tag:8s}{row.name:47s} F_g = {row.fitness:.5f}  wall {row.wall:6.1f} s  "
        f"{row.simulations} sims  {row.per_sim_ms:6.2f} ms/sim ({row.cpu_per_sim_ms:5.2f} "
        f"CPU)  simulated {row.simulated_fraction:4.0%}  K = {_fmt_k(row.stiffness)}",
        flush=True,
    )


def _fmt_k(k: np.ndarray) -> str:
    if not np.all(np.isfinite(k)):
        return "none"
    p = stiffness_to_paper(k)
    return f"[{p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f} N·mm/deg, {p[3]:.3f} N/mm]"


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--swarm", type=int, default=30)
    ap.add_argument("--iterations", type=int, default=100)
    ap.add_argument("--horizon", type=float, default=50.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--no-ros", action="store_true", help="section 1 in-process, no ROS")
    ap.add_argument("--skip-service", action="store_true")
    ap.add_argument("--skip-peers", action="store_true")
    ap.add_argument(
        "--seeds",
        type=int,
        default=3,
        help="seeds (repeats) of the peer comparisons [2a], [2b] (0 skips them)",
    )
    ap.add_argument(
        "--study-runs",
        type=int,
        default=100,
        help="runs of the study section (0 skips it; 100 = the paper's study)",
    )
    ap.add_argument(
        "--study-rule",
        choices=("all", "paper"),
        default="all",
        help="all: every iteration of every run (the issue-11 goal); paper: stop at F_g < 1",
    )
    args = ap.parse_args()

    print(
        f"bench_optimizer: {os.cpu_count()} cores, load average "
        f"{', '.join(f'{x:.2f}' for x in os.getloadavg())} at start",
        flush=True,
    )
    print("warming up (numba cache) ...", flush=True)
    _warm_up()
    problem, settings_all, _ = problem_from_request(
        stiffness_request(
            dict(
                swarm_size=args.swarm,
                max_iterations=args.iterations,
                horizon=args.horizon,
                seed=args.seed,
                run_all_iterations=True,
            )
        )
    )
    budget = args.swarm * args.iterations

    service: list[tuple[str, float, dict]] = []
    if not args.skip_service:
        print(
            f"\n[1] one optimisation at paper scale: swarm {args.swarm}, up to "
            f"{args.iterations} iterations, horizon {args.horizon:g} s, seed {args.seed}",
            flush=True,
        )
        use_ros = not args.no_ros
        if use_ros:
            try:
                import rclpy  # noqa: F401

                import dock_msgs.srv  # noqa: F401
            except ImportError:
                print("    (rclpy/dock_msgs not importable: in-process core instead)")
                use_ros = False
        service = service_calls(args.swarm, args.iterations, args.horizon, args.seed, use_ros)
        for label, wall, r in service:
            print(
                f"    {label}: {wall:.1f} s wall (optimiser {r['wall_time']:.1f} s), "
                f"F_g = {r['fitness']:.4f}, criterion met {r['criterion_met']}, "
                f"{r['iterations']} iterations, {r['simulations']} simulations, "
                f"K = {_fmt_k(r['stiffness'])}; goal < 60 s: ratio 60/wall = "
                f"{60.0 / wall:.2f}",
                flush=True,
            )

    ratios: list[str] = []
    if not args.skip_peers and args.seeds > 0:
        seeds = list(range(args.seed, args.seed + args.seeds))
        for staged in (False, True):
            kind = "staged" if staged else "plain"
            what = (
                "early drop of particles past a limit"
                if staged
                else "whole horizon for every particle"
            )
            print(
                f"\n[2{'b' if staged else 'a'}] every method on the {kind} objective "
                f"({what}), "
                f"{budget} simulations each (swarm {args.swarm} × {args.iterations} "
                f"iterations), seeds {seeds}",
                flush=True,
            )
            seed_rows: dict[str, list[Row]] = {}
            for seed in seeds:
                for name, run in (
                    (
                        "ours",
                        lambda s=seed, g=staged: ours(problem, replace(settings_all, seed=s), g),
                    ),
                    (
                        "DE",
                        lambda s=seed, g=staged: scipy_de(
                            problem, args.swarm, args.iterations, s, g
                        ),
                    ),
                    (
                        "pyswarms",
                        lambda s=seed, g=staged: pyswarms_pso(
                            problem, args.swarm, args.iterations, s, g
                        ),
                    ),
                ):
                    row = run()
                    seed_rows.setdefault(name, []).append(row)
                    _print_row(row, f"seed {seed}")
            base = seed_rows["ours"]
            print("    over the seeds (mean F_g, median F_g, wins of ours, wall/sim, CPU/sim):")
            for name, rs in seed_rows.items():
                wins = sum(o.fitness <= r.fitness for o, r in zip(base, rs, strict=True))
                print(
                    f"      {name:9s} mean {np.mean([r.fitness for r in rs]):.5f}  median "
                    f"{np.median([r.fitness for r in rs]):.5f}  ours ≤ it in {wins}/{len(rs)}"
                    f"  {np.mean([r.per_sim_ms for r in rs]):6.2f} ms/sim wall  "
                    f"{np.mean([r.cpu_per_sim_ms for r in rs]):6.2f} ms/sim CPU"
                )
            for name, rs in seed_rows.items():
                if name == "ours":
                    continue
                wall = [r.per_sim_ms / o.per_sim_ms for o, r in zip(base, rs, strict=True)]
                cpu = [r.cpu_per_sim_ms / o.cpu_per_sim_ms for o, r in zip(base, rs, strict=True)]
                wins = sum(o.fitness <= r.fitness for o, r in zip(base, rs, strict=True))
                ratios.append(
                    f"{kind} objective, {name} / ours over {len(rs)} seeds: per-simulation "
                    f"wall {np.median(wall):.2f}x (spread {min(wall):.2f}..{max(wall):.2f}), "
                    f"CPU {np.median(cpu):.2f}x ({min(cpu):.2f}..{max(cpu):.2f}); mean F_g "
                    f"ours {np.mean([o.fitness for o in base]):.5f} vs "
                    f"{np.mean([r.fitness for r in rs]):.5f}; ours ≤ it in {wins}/{len(rs)}"
                )

    study_line = ""
    if args.study_runs > 0:
        n = args.study_runs
        run_all = args.study_rule == "all"
        rule = "all iterations" if run_all else "paper rule (stop at F_g < 1)"
        print(
            f"\n[3] study: {n} runs, seeds {args.seed}..{args.seed + n - 1}, {rule}, swarm "
            f"{args.swarm}, up to {args.iterations} iterations, horizon {args.horizon:g} s",
            flush=True,
        )
        settings_study = settings_all if run_all else replace(settings_all, stop_below=1.0)
        t = time.perf_counter()
        study = run_study(n, args.seed, problem, settings_study)
        verify_study(study)
        wall = time.perf_counter() - t
        checked = [r.verification for r in study.runs if r.verification is not None]
        ok = sum(v.ok for v in checked)
        fits = [r.result.fitness for r in study.runs]
        met = sum(r.result.criterion_met for r in study.runs)
        iters = [r.result.iterations for r in study.runs]
        best = study.best()
        print(
            f"    {n} runs: {wall:.1f} s (optimisation {study.wall_time:.1f} s, "
            f"{study.simulations} simulations; re-checks {study.verify_time:.1f} s)"
        )
        print(
            f"    F_g < 1 in {met}/{n} runs; F_g min {min(fits):.4f} max {max(fits):.4f}; "
            f"iterations mean {np.mean(iters):.1f} max {max(iters)}"
        )
        print(
            f"    re-check (accurate simulate, rel. tol. 1e-3): {ok}/{len(checked)} ok, max "
            f"peak error {max((v.peaks_rel_err for v in checked), default=math.nan):.2e}"
        )
        if best is not None:
            print(
                f"    min fitness run {best.run}: F_g {best.result.fitness:.4f}, K = "
                f"{_fmt_k(best.result.stiffness)}, peaks [deg, mm] "
                f"{np.round(displacement_to_paper(best.result.peaks), 2).tolist()}"
            )
        goal = 900.0 if run_all else 1800.0
        study_line = (
            f"{n}-run study ({rule}, {study.simulations} simulations), measured: {wall:.0f} s "
            f"({wall / 60:.1f} min) incl. re-checks"
            + (
                f"; goal < {goal / 60:.0f} min: {goal:.0f}/time = {goal / wall:.2f}"
                if n == 100
                else ""
            )
        )
        print(f"    {study_line}", flush=True)

    print("\nsummary (ratios > 1: ours faster / better)")
    for label, wall, _ in service:
        print(f"  one call, {label}: {wall:.1f} s (goal < 60 s: 60/wall = {60 / wall:.2f})")
    for line in ratios:
        print(f"  {line}")
    if study_line:
        print(f"  {study_line}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
