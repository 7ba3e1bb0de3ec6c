"""Run a campaign into its folder: resume, dispatch to an engine, record, report."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

from dock_tools.campaign.cases import run_cases
from dock_tools.campaign.config import CampaignConfig
from dock_tools.campaign.store import CampaignStore, table_columns


def case_bar(total: int, desc: str, progress: bool, initial: int = 0, **options: Any) -> Any:
    """The cases' progress bar on stderr of dock campaign and dock design (tqdm; off
    with ``progress`` False; redrawn every 10 s when stderr is not a terminal)."""
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=initial,
        unit="case",
        desc=desc,
        file=sys.stderr,
        disable=not progress,
        dynamic_ncols=True,
        mininterval=0.5 if sys.stderr.isatty() else 10.0,
        **options,
    )


def chunks(ids: list[int], size: int) -> list[list[int]]:
    return [ids[i : i + size] for i in range(0, len(ids), size)]


def dispersed_columns(config: CampaignConfig) -> list[str]:
    """Plotted inputs first, then the other dispersed ones (summary.md's worst cases)."""
    cols = [c for pair in config.plots for c in pair]
    cols += [c for inp in config.inputs if inp.name in config.dispersions for c in inp.columns()]
    return list(dict.fromkeys(cols))


def run_campaign(
    config: CampaignConfig,
    out_dir: str | Path,
    engine: Any,
    *,
    chunk: int = 1,
    progress: bool = True,
    plots: bool = True,
    run: bool = True,
) -> dict[str, Any]:
    """Run every case of ``config`` not yet in ``out_dir``; write table and report.

    Finished cases are appended (fsync'd) to ``out_dir/cases.jsonl`` as they arrive; a
    second call with the same folder and config skips them (resume). ``run=False``
    (``engine`` may be None) writes table and report of the cases done so far.
    """

    from dock_tools.campaign.report import write_report

    store = CampaignStore(out_dir)
    store.open(config)
    rows = store.load()
    resumed = len(rows)
    todo = [i for i in range(config.cases) if i not in rows] if run else []
    started = time.monotonic()
    bar = case_bar(config.cases, "dock campaign", progress, initial=resumed, smoothing=0.1)
    wall = 0.0
    try:
        for batch in engine.map(run_cases, config.raw, chunks(todo, chunk)) if todo else []:
            store.append(batch)
            for r in batch:
                rows[int(r["case_id"])] = r
                wall += float(r.get("wall_s", 0.0))
            bar.update(len(batch))
    finally:
        bar.close()
    elapsed = time.monotonic() - started
    ran = len(todo)
    info = {
        "engine": engine.describe() if engine else None,
        "resumed_cases": resumed,
        "ran_cases": ran,
        "wall_s": elapsed,
        "cases_per_s": ran / elapsed if ran and elapsed > 0 else None,
        "mean_case_wall_s": wall / ran if ran else None,
        "chunk": chunk,
    }
    store.write_table(config, rows)
    return write_report(
        config,
        rows,
        store.dir,
        dispersed_columns(config) or table_columns(config)[1:],
        plots=plots,
        run_info=info,
    )
