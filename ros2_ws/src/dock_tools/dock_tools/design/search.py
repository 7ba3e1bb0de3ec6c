"""The design search: NSGA-II (optuna) over candidates, each over the same design cases.

One generation at a time: ``population`` candidates are asked of the sampler, every
(candidate, design case) pair not yet run goes to the engine (local pool or Dask) in
chunks, the candidates' objectives are told. Trial 0 is the baseline when it lies
inside the bounds.

Resume and reproducibility. Every finished case row is appended (fsync'd) to
``DIR/evaluations.jsonl`` as its chunk arrives. A resumed run replays the search from
the start with the same seed and takes every row it finds there instead of running
it, so an interrupted search continues exactly where the uninterrupted one would be:
the same candidates, the same front. The study itself is written to
``DIR/study.journal`` (optuna's JournalStorage) for inspection (optuna-dashboard);
it is rewritten by every run rather than resumed from, because the sampler's random
state is not in optuna's storage: a sampler re-created on a loaded study draws other
children than the run that was killed would have, and the front would depend on when
the kill came.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dock_tools.design.candidate import campaign_raw, evaluate, key_of, objectives_of, values_of
from dock_tools.design.config import OBJECTIVES, DesignConfig

EVALUATIONS = "evaluations.jsonl"
STUDY = "study.journal"


@dataclass
class Trial:
    """One candidate of the search: its params (searched), values (used), objectives."""

    number: int
    generation: int
    params: dict[str, Any]
    values: dict[str, Any]
    objectives: dict[str, float]
    front: bool = False
    rows: list[dict[str, Any]] = field(default_factory=list, repr=False)

    @property
    def key(self) -> str:
        return key_of(self.values)


class RowStore:
    """Append-only rows of (candidate, case) runs, one JSON line each, fsync'd; a line
    cut short by a kill is dropped on load and its case runs again."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.rows: dict[tuple[str, int], dict[str, Any]] = {}

    def load(self) -> int:
        if not self.path.exists():
            return 0
        with open(self.path, "rb+") as fh:
            data = fh.read()
            good = data.rfind(b"\n") + 1
            if good < len(data):
                fh.truncate(good)
        for line in data[:good].splitlines():
            try:
                row = json.loads(line)
                self.rows[(row["candidate"], int(row["case_id"]))] = row
            except (ValueError, KeyError, TypeError):
                continue  # a damaged line: that case runs again
        return len(self.rows)

    def append(self, rows: list[dict[str, Any]]) -> None:
        with open(self.path, "ab") as fh:
            for r in rows:
                fh.write(json.dumps(r).encode() + b"\n")
            fh.flush()
            os.fsync(fh.fileno())
        for r in rows:
            # the stored (JSON round-tripped) row is the one every run reads
            self.rows[(r["candidate"], int(r["case_id"]))] = json.loads(json.dumps(r))


def run_pairs(
    store: RowStore,
    configs: dict[str, dict[str, Any]],
    pairs: list[tuple[str, int]],
    engine: Any,
    chunk: int,
    on_rows: Callable[[int], None] | None = None,
) -> float:
    """Run every (candidate key, case id) not in ``store`` on ``engine``; the wall
    seconds the cases took (summed over workers)."""
    todo = [p for p in pairs if p not in store.rows]
    if not todo:
        return 0.0
    needed = {k for k, _ in todo}
    payload = {"configs": {k: configs[k] for k in needed}}
    chunks = [[list(p) for p in todo[i : i + chunk]] for i in range(0, len(todo), chunk)]
    wall = 0.0
    for rows in engine.map(evaluate, payload, chunks):
        store.append(rows)
        wall += sum(float(r.get("wall_s", 0.0)) for r in rows)
        if on_rows is not None:
            on_rows(len(rows))
    return wall


def _distributions(design: DesignConfig) -> dict[str, Any]:
    import optuna

    out: dict[str, Any] = {}
    for name, v in design.searched.items():
        if v.kind == "choice":
            out[name] = optuna.distributions.CategoricalDistribution(list(v.choices))
        else:
            out[name] = optuna.distributions.FloatDistribution(v.low, v.high)
    return out


def _baseline_params(design: DesignConfig) -> dict[str, Any] | None:
    """The baseline as a point of the search space, or None when it lies outside."""
    p = {}
    for name, v in design.searched.items():
        b = design.baseline[name]
        if v.kind == "choice":
            if b not in v.choices:
                return None
        elif not v.low <= float(b) <= v.high:
            return None
        p[name] = b
    return p


def search(
    design: DesignConfig,
    out_dir: Path,
    engine: Any,
    *,
    chunk: int = 4,
    progress: bool = True,
) -> tuple[list[Trial], dict[str, Any]]:
    """The whole NSGA-II search (resuming from ``out_dir``); (trials, run info)."""
    import optuna

    from dock_tools.campaign.run import case_bar

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    store = RowStore(out_dir / EVALUATIONS)
    resumed = store.load()
    journal = out_dir / STUDY
    if journal.exists():
        journal.unlink()
    storage = optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(journal))
    )
    sampler = optuna.samplers.NSGAIISampler(population_size=design.population, seed=design.seed)
    directions = [OBJECTIVES[o][0] for o in design.objectives]
    study = optuna.create_study(
        directions=directions, sampler=sampler, storage=storage, study_name="dock-design"
    )
    base = _baseline_params(design)
    if base is not None:
        study.enqueue_trial(base)
    dists = _distributions(design)
    n = design.campaign.cases
    total = design.population * design.generations * n
    bar = case_bar(total, "dock design", progress)
    started = time.monotonic()
    wall = 0.0
    ran_before = len(store.rows)
    trials: list[Trial] = []
    try:
        for g in range(design.generations):
            asked = [study.ask(dists) for _ in range(design.population)]
            gen: list[Trial] = []
            configs: dict[str, dict[str, Any]] = {}
            for t in asked:
                params = {k: t.params[k] for k in dists}
                values = values_of(design, params)
                tr = Trial(t.number, g, params, values, {})
                configs.setdefault(tr.key, campaign_raw(design, values))
                gen.append(tr)
            pairs = list(dict.fromkeys((tr.key, c) for tr in gen for c in range(n)))
            done = sum(1 for p in pairs if p in store.rows)
            bar.update(done + (len(gen) * n - len(pairs)))
            wall += run_pairs(store, configs, pairs, engine, chunk, bar.update)
            for t, tr in zip(asked, gen, strict=True):
                tr.rows = [store.rows[(tr.key, c)] for c in range(n)]
                tr.objectives = objectives_of(design, tr.values, tr.rows)
                study.tell(t, [_told(tr.objectives[o]) for o in design.objectives])
                trials.append(tr)
    finally:
        bar.close()
    best = {t.number for t in study.best_trials}
    for tr in trials:
        tr.front = tr.number in best
    elapsed = time.monotonic() - started
    ran = len(store.rows) - ran_before
    info = {
        "engine": engine.describe(),
        "candidates": len(trials),
        "distinct_candidates": len({t.key for t in trials}),
        "design_cases": n,
        "resumed_rows": resumed,
        "ran_rows": ran,
        "wall_s": elapsed,
        "mean_case_wall_s": wall / ran if ran else None,
    }
    return trials, info


def _told(x: float) -> float:
    # optuna refuses inf/NaN objective values; a finite stand-in keeps the order
    if math.isnan(x):
        return 1e300
    return max(min(x, 1e300), -1e300)


def front(trials: list[Trial]) -> list[Trial]:
    """The front's distinct designs (first trial of each), best success rate first,
    then the lowest cost."""
    seen: dict[str, Trial] = {}
    for t in trials:
        if t.front and t.key not in seen:
            seen[t.key] = t
    return sorted(
        seen.values(),
        key=lambda t: (-t.objectives["success_rate"], t.objectives["cost"], t.number),
    )


def iter_chunks(ids: list[Any], size: int) -> Iterator[list[Any]]:
    for i in range(0, len(ids), size):
        yield ids[i : i + size]
