"""``dock campaign CONFIG.yaml``: a Monte Carlo capture campaign, no ROS graph.

Draws ``cases`` cases with the config's seed over the dispersions it names, runs each
through the offline simulation (the ``dock simulate`` paths; ``scenario:`` docking,
pulse, unidirectional or wrench_csv, which cover every scenario of the registry,
docs/campaigns.md), judges it against the
config's success criteria and writes into ``--out`` (default
``out/campaigns/<config name>``): ``cases.csv`` (every case, inputs and results),
``summary.json`` / ``summary.md`` (success rate with its 95 % Wilson interval, margins,
worst cases), ``envelope_*.png``. The config is checked whole before any case runs.

Engines: a local process pool (``--workers``, default 2 = both cores), or Dask
distributed: ``--scheduler tcp://HOST:8786`` for a running cluster, ``--engine dask``
for a LocalCluster here. The table is the same whatever the engine and worker count.
Killed half way, the same command resumes: finished cases are kept (fsync'd per case)
and skipped. Any case runs alone with ``dock simulate --campaign DIR --case ID``.

Exit code 0 when the campaign finished (whatever its success rate), 2 on a bad config
or options, 130 when interrupted (rerun to resume).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from dock_tools.commands.options import add_engine_options, count, fail


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "config",
        type=Path,
        metavar="CONFIG.yaml",
        help="campaign config (examples: docs/campaigns/*.yaml)",
    )
    p.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="campaign folder (default out/campaigns/<config name>); an "
        "existing one with the same config resumes",
    )
    p.add_argument("--cases", type=count(1), metavar="N", help="override the config's cases")
    add_engine_options(p)
    p.add_argument(
        "--chunk",
        type=count(1),
        default=1,
        metavar="N",
        help="cases per task (default 1; larger cuts scheduling overhead)",
    )
    p.add_argument("--no-plots", action="store_true", help="skip the envelope PNGs")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print summary.json on stdout")
    p.add_argument(
        "--report-only",
        action="store_true",
        help="run nothing: table and report of the cases --out holds so far",
    )


def main(args: argparse.Namespace) -> int:
    from dock_tools.campaign.config import ConfigError, load_config, parse_config

    try:
        config = load_config(args.config)
        if args.cases is not None:
            config = parse_config({**config.raw, "cases": args.cases}, str(args.config))
    except ConfigError as err:
        return fail("campaign", str(err))
    out = args.out or Path("out/campaigns") / args.config.stem

    from dock_tools.campaign.engines import make_engine
    from dock_tools.campaign.run import run_campaign
    from dock_tools.campaign.store import CampaignStore

    try:
        CampaignStore(out).open(config)  # a folder of another campaign: refuse early
    except ConfigError as err:
        return fail("campaign", str(err))
    except OSError as err:
        return fail("campaign", f"{out}: {err.strerror}")
    try:
        engine = (
            None if args.report_only else make_engine(args.engine, args.workers, args.scheduler)
        )
    except (OSError, TimeoutError, ValueError) as err:
        return fail(
            "campaign",
            f"cannot start the {args.engine if not args.scheduler else 'dask'} engine: {err}",
        )
    where = engine.describe() if engine else "report only"
    print(
        f"dock campaign: {config.scenario}, {config.cases} cases, seed {config.seed}, "
        f"{where} -> {out}/",
        file=sys.stderr,
    )
    if args.report_only and not CampaignStore(out).load():
        return fail("campaign", f"{out}: no finished case to report")
    try:
        summary = run_campaign(
            config,
            out,
            engine,
            chunk=args.chunk,
            progress=not args.no_progress,
            plots=not args.no_plots,
            run=not args.report_only,
        )
    except KeyboardInterrupt:
        done = len(CampaignStore(out).load())
        print(
            f"\ndock campaign: interrupted with {done} of {config.cases} cases kept in "
            f"{out}/cases.jsonl; run the same command to resume",
            file=sys.stderr,
        )
        return 130
    finally:
        try:
            if engine is not None:
                engine.close()
        except Exception:  # noqa: BLE001 (closing a broken cluster must not mask the result)
            pass
    if args.json:
        print(json.dumps(summary))
    else:
        _print_summary(summary, config.cases, out)
    return 0


def _print_summary(summary: dict[str, Any], cases: int, out: Path) -> None:
    """The campaign's summary as text: success rate with its Wilson interval, each
    criterion's pass rate and smallest margin, the worst case and how to re-run it, the
    run's pace and the files written."""
    s = summary["success"]
    lo, hi = s["wilson95"]
    run = summary["run"]
    if summary["cases_done"] < cases:
        print(
            f"partial: {summary['cases_done']} of {cases} cases done (run "
            "without --report-only to finish)"
        )
    print(
        f"{s['passed']} of {s['cases']} cases passed: {100 * s['rate']:.1f} % "
        f"(95 % Wilson interval {100 * lo:.1f} % to {100 * hi:.1f} %); "
        f"{summary['errors']} simulation errors"
    )
    for name, c in summary["criteria"].items():
        print(
            f"  {name:14s} {c['setting']} = {c['limit']:g}: {100 * c['rate']:.1f} % "
            f"pass, smallest margin {c['margin']['min']:.4g}"
            if c["margin"]
            else f"  {name}: no finite margin"
        )
    if summary["worst_cases"]:
        w = summary["worst_cases"][0]
        print(
            f"worst case {w['case_id']} (margin {w['margin_min']:.4g}, failed: "
            f"{', '.join(w['failed']) or 'none'}): {w['rerun']}"
        )
    rate = run["cases_per_s"]
    print(
        f"ran {run['ran_cases']} cases ({run['resumed_cases']} resumed) in "
        f"{run['wall_s']:.1f} s"
        + (f", {rate:.2f} cases/s" if rate else "")
        + f"; wrote {out}/ (cases.csv, summary.json, summary.md"
        + (", envelope PNGs)" if summary["images"] else ")")
    )
