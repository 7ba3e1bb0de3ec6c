"""``dock design CONFIG.yaml --out DIR``: choose springs, MR dampers, lock ratings and the
controller together for the probability of a capture over an approach envelope.

The config is a campaign config (the envelope, the criteria; ``cases`` and ``seed`` are
the design cases every candidate meets) plus ``design:`` (decision variables with
bounds, objectives, cost, search size, held-out set): dock_tools.design.config.
NSGA-II (optuna) searches; the front's designs and the baseline are re-run on a fresh
held-out case set and reported with Wilson intervals. Writes into ``--out`` (default
``out/designs/<config name>``): front.csv, front.png, summary.json, summary.md and
designs/<name>/ (mechanism file, node parameter YAMLs, campaign config, worst-case
replay). Killed half way, the same command resumes and gives the same front.

Exit code 0 when the design finished, 2 on a bad config or options, 130 when
interrupted (rerun to resume).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from dock_tools.commands.options import add_engine_options, count, fail


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "config",
        type=Path,
        metavar="CONFIG.yaml",
        help="design config (examples: docs/campaigns/*design*.yaml)",
    )
    p.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="design folder (default out/designs/<config name>); an existing one with the "
        "same config resumes",
    )
    add_engine_options(p)
    p.add_argument(
        "--chunk",
        type=count(1),
        default=4,
        metavar="N",
        help="(candidate, case) runs per task (default 4)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print summary.json on stdout")


def main(args: argparse.Namespace) -> int:
    from dock_tools.campaign.config import ConfigError
    from dock_tools.design.config import load_design

    try:
        design = load_design(args.config)
    except ConfigError as err:
        return fail("design", str(err))
    out = args.out or Path("out/designs") / args.config.stem

    from dock_tools.campaign.engines import make_engine
    from dock_tools.design.run import open_folder, run_design

    try:
        open_folder(design, out)
    except ConfigError as err:
        return fail("design", str(err))
    except OSError as err:
        return fail("design", f"{out}: {err.strerror}")
    try:
        engine = make_engine(args.engine, args.workers, args.scheduler)
    except (OSError, TimeoutError, ValueError) as err:
        return fail(
            "design",
            f"cannot start the {args.engine if not args.scheduler else 'dask'} engine: {err}",
        )
    n = design.population * design.generations
    print(
        f"dock design: {design.campaign.scenario}, {n} candidates × {design.campaign.cases} "
        f"design cases (seed {design.campaign.seed}), held-out {design.holdout_cases} "
        f"(seed {design.holdout_seed}), {engine.describe()} -> {out}/",
        file=sys.stderr,
    )
    try:
        summary = run_design(design, out, engine, chunk=args.chunk, progress=not args.no_progress)
    except KeyboardInterrupt:
        print(
            f"\ndock design: interrupted; finished runs are kept in {out}/; run the same "
            "command to resume",
            file=sys.stderr,
        )
        return 130
    finally:
        try:
            engine.close()
        except Exception:  # noqa: BLE001 (closing a broken cluster must not mask the result)
            pass
    if args.json:
        print(json.dumps(summary, default=str))
        return 0
    b, r = summary["baseline"], summary["recommended"]

    def pct(e):
        return (
            f"{100 * e['success_rate']:.1f} % (95 % Wilson {100 * e['wilson_low']:.1f} to "
            f"{100 * e['wilson_high']:.1f} %), limited by {e['limiting_criterion']}"
        )

    print(f"baseline:    {pct(b)}")
    if r is not None:
        print(
            f"recommended: {r['name']} {pct(r)}"
            + ("; wholly above the baseline" if r["above_baseline"] else "")
        )
        print(f"  {r['dock_up']}")
        print(f"  {r['replay_worst_case']}")
    run = summary["run"]
    print(
        f"{run['candidates']} candidates ({run['distinct_candidates']} distinct) in "
        f"{run['wall_s']:.1f} s, verification {run['verify_wall_s']:.1f} s; wrote {out}/ "
        "(front.csv, front.png, summary.json, summary.md, designs/)"
    )
    return 0
