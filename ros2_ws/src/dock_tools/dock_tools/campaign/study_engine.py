"""The paper's 100-run PSO study (dock_controller.study) on a campaign engine.

The runs are independent searches (run i with seed s gives what one optimisation with
seed s gives, whatever runs share its lockstep batch), so groups of consecutive seeds
go to the engine's workers as tasks, each a :func:`dock_controller.study.run_study` of
its group, and the groups' runs are put back in seed order. Each worker integrates its
batch on one thread (the engine provides the parallelism).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any


def _study_task(raw: dict[str, Any], seeds: list[int]) -> list[dict[str, Any]]:
    import numba

    from dock_controller.study import run_study

    numba.set_num_threads(1)
    study = run_study(len(seeds), seeds[0], raw["problem"], raw["settings"])
    return [
        {"case_id": r.seed, "run": r, "simulations": study.simulations if i == 0 else 0}
        for i, r in enumerate(study.runs)
    ]


def run_study_on(
    engine: Any,
    runs: int,
    first_seed: int,
    problem: Any,
    settings: Any,
    progress: Callable[[int, int, float], None] | None = None,
    group: int | None = None,
) -> Any:
    """A :class:`dock_controller.study.Study` of ``runs`` runs, computed on ``engine``.

    ``group`` runs per task (default: runs spread over 4 tasks per worker).
    """
    from dataclasses import replace

    from dock_controller.study import Study

    group = group or max(1, math.ceil(runs / (4 * engine.workers)))
    seeds = list(range(first_seed, first_seed + runs))
    groups = [seeds[i : i + group] for i in range(0, runs, group)]
    started = time.monotonic()
    done: dict[int, Any] = {}
    simulations = 0
    for rows in engine.map(_study_task, {"problem": problem, "settings": settings}, groups):
        for row in rows:
            done[row["case_id"]] = row["run"]
            simulations += row["simulations"]
        if progress is not None:
            progress(len(done), runs, time.monotonic() - started)
    ordered = [replace(done[s], run=i + 1) for i, s in enumerate(seeds)]
    return Study(
        ordered,
        problem,
        replace(settings, seed=first_seed),
        time.monotonic() - started,
        simulations,
    )
