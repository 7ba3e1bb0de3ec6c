"""Benchmark: dock campaign throughput on 1 and 2 workers, and each engine's overhead.

Run: ``source scripts/env.sh && python benchmarks/bench_campaign.py [--cases 24]``.

1. Per-case cost: the same ``--cases`` docking cases of ``docs/campaigns/docking.yaml``
   (ids 0 .. N−1) run serially in this process (no engine), CPU and wall time per case.
2. Throughput: the same cases through the local process pool and a Dask LocalCluster,
   each with 1 and 2 workers, after a warm-up (kernels loaded in every worker), cases
   per wall second; the result rows are checked equal to the serial ones.
3. Overhead: ``--tasks`` tasks that do nothing (``engines.echo``) through each engine
   with 2 workers: the CPU time all its processes spend per task (what the engine adds
   per case at chunk 1, independent of the machine's load), and the wall time per task.
4. Sizing on paper for a C-core cluster: N × cost / C + (N / chunk) × overhead (one
   scheduler pays the per-task overhead for all cores).

Every timing is the best of ``--repeat`` runs. Prints the load average before and
after (the machine is shared; throughput scales with the cores actually free).

``--config FILE`` takes another campaign config (default docking.yaml). ``--split``
measures only where a case's CPU time goes: ``--cases`` cases of the config through
the campaign's worker entry point (cases.run_cases, as a worker runs them, after one
warm-up case), with process-time counters around the parts it calls (restored after):
the compiled closed loop (fused_loop.closed_loop_kernel), the contact refinement
(fused_loop._replay), the rest of fused_loop.fused_rollout (Python), building the
controller core and the plant, the case's inputs (draw_case), controller settings and
plant settings, the metrics (dock_sim.evaluation.evaluate_run) and the row; "other"
is the remainder (a case's open-loop simulation in a passive mode). Example:
``python benchmarks/bench_campaign.py --split --cases 100 --config
docs/campaigns/pulse-controller.yaml``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

from dock_tools.campaign.cases import run_case, run_cases
from dock_tools.campaign.config import load_config, parse_config
from dock_tools.campaign.engines import DaskEngine, LocalEngine, echo
from dock_tools.campaign.run import chunks
from dock_tools.campaign.store import same_row, table_row

CONFIG = Path(__file__).resolve().parents[1] / "docs" / "campaigns" / "docking.yaml"


def _cpu_tree() -> float:
    """CPU seconds used so far by this process and every process under it (the Dask
    scheduler runs in this one, the workers and the pool below it)."""
    import psutil

    me = psutil.Process()
    total = 0.0
    for p in [me, *me.children(recursive=True)]:
        try:
            t = p.cpu_times()
            total += t.user + t.system
        except psutil.Error:
            pass
    return total


#: (module, function, part) timed by --split; a part timed inside another is taken
#: out of it (kernel and refine out of fused_rollout)
SPLIT = (
    ("dock_controller.fused_loop", "closed_loop_kernel", "closed-loop kernel"),
    ("dock_controller.fused_loop", "_replay", "contact refinement"),
    ("dock_controller.fused_loop", "fused_rollout", "fused_rollout Python"),
    ("dock_controller.closed_loop", "CoreController", "controller core build"),
    ("dock_sim.evaluation", "evaluate_run", "metrics (evaluate_run)"),
    ("dock_tools.campaign.cases", "draw_case", "inputs (draw_case)"),
    ("dock_tools.campaign.cases", "controller_values", "controller settings"),
    ("dock_tools.campaign.cases", "controller_plant", "plant settings"),
    ("dock_tools.campaign.cases", "_controller_row", "row"),
)


def split(config, n: int) -> None:
    """Print the per-case CPU split of ``n`` cases (module docstring, ``--split``)."""
    import importlib
    from collections import defaultdict

    from dock_sim.plant import Plant

    spent: dict[str, float] = defaultdict(float)
    saved = []

    def timed(fn, part):
        def wrapper(*a, **k):
            c0 = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                spent[part] += time.process_time() - c0

        return wrapper

    run_cases(config.raw, [0])  # compile / load the kernels here
    for mod, name, part in SPLIT:
        m = importlib.import_module(mod)
        saved.append((m, name, getattr(m, name)))
        setattr(m, name, timed(getattr(m, name), part))
    build = Plant.__dict__["build"]
    Plant.build = classmethod(timed(build.__func__, "plant build"))
    try:
        c0 = time.process_time()
        run_cases(config.raw, list(range(n)))
        total = time.process_time() - c0
    finally:
        Plant.build = build
        for m, name, fn in saved:
            setattr(m, name, fn)
    python = "fused_rollout Python"
    if python in spent:
        spent[python] -= spent["closed-loop kernel"] + spent.get("contact refinement", 0.0)
    spent["other"] = total - sum(spent.values())
    print(f"CPU {1e3 * total / n:.1f} ms per case over {n} cases ({total:.2f} s):")
    for part, t in sorted(spent.items(), key=lambda kv: -kv[1]):
        print(f"  {part:24s} {1e3 * t / n:8.2f} ms/case {100 * t / total:5.1f} %")


def _through(engine, raw, ids: list[int], fn=run_cases) -> tuple[float, list]:
    t = time.perf_counter()
    rows = [r for batch in engine.map(fn, raw, chunks(ids, 1)) for r in batch]
    return time.perf_counter() - t, rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=24)
    ap.add_argument("--tasks", type=int, default=400)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--cores", type=int, default=100, help="cluster size of the sizing")
    ap.add_argument(
        "--overhead-only",
        action="store_true",
        help="measure the engines' per-task overhead only (part 3)",
    )
    ap.add_argument("--config", type=Path, default=CONFIG, help="campaign config")
    ap.add_argument("--split", action="store_true", help="only the per-case CPU split (docstring)")
    args = ap.parse_args()
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    config = load_config(args.config)
    config = parse_config({**config.raw, "cases": max(args.cases, 1)})
    if args.split:
        split(config, args.cases)
        print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        return 0
    ids = list(range(args.cases))
    run_case(config, 0)  # compile / load the kernels here
    cpu, wall, serial = [], [], []
    for cid in ids:
        c0, w0 = time.process_time(), time.perf_counter()
        serial.append(table_row(config, run_case(config, cid)))
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    cost = statistics.mean(cpu)
    print(
        f"{config.scenario} case ({config.settings['duration_s']:g} s simulated, rtol "
        f"{config.settings['rtol']:g}, refine {config.settings.get('refine_dt_s', 0.0):g} s), "
        f"serial in-process over {args.cases} cases: CPU {cost:.3f} s/case (min "
        f"{min(cpu):.3f}, max {max(cpu):.3f}), wall {statistics.mean(wall):.3f} s/case"
    )

    overhead = {}
    for name, make in (
        ("local pool", LocalEngine),
        ("dask LocalCluster", lambda n: DaskEngine(None, n)),
    ):
        for workers in (1, 2):
            engine = make(workers)
            try:
                if args.overhead_only and workers == 1:
                    continue
                _through(engine, config.raw, ids[: 2 * workers])  # warm every worker
                best, rows = min(
                    (
                        _through(
                            engine, config.raw, ids[: 2 * workers] if args.overhead_only else ids
                        )
                        for _ in range(args.repeat)
                    ),
                    key=lambda x: x[0],
                )
                rows = sorted(rows, key=lambda r: r["case_id"])
                same = all(
                    same_row(table_row(config, r), s) for r, s in zip(rows, serial, strict=False)
                )
                if not args.overhead_only:
                    print(
                        f"{name}, {workers} worker(s): {args.cases / best:.3f} cases/s "
                        f"(best of {args.repeat}, {best:.1f} s; rows equal to serial: "
                        f"{same})"
                    )
                if workers == 2:
                    _through(engine, config.raw, list(range(50)), echo)
                    walls, cpus = [], []
                    for _ in range(args.repeat):
                        c0 = _cpu_tree()
                        walls.append(_through(engine, config.raw, list(range(args.tasks)), echo)[0])
                        cpus.append(_cpu_tree() - c0)
                    overhead[name] = min(cpus) / args.tasks
                    print(
                        f"{name}, 2 workers: overhead {1e3 * overhead[name]:.2f} ms CPU per "
                        f"task (client, scheduler and workers together; wall "
                        f"{1e3 * min(walls) / args.tasks:.2f} ms per task at this load; "
                        f"{args.tasks} empty tasks, best of {args.repeat})"
                    )
            finally:
                engine.close()
    # The engine's per-task cost is paid by one scheduler, not shared by the cores
    # (taken whole, as measured with 2 workers: conservative); chunking divides it.
    for name, o in overhead.items():
        for chunk in (1, 20):
            for n in (10**5, 10**6):
                hours = (n * cost / args.cores + n / chunk * o) / 3600
                print(
                    f"sizing ({name} overhead, chunk {chunk}): {n:.0e} cases on "
                    f"{args.cores} cores = {n:.0e} x {cost:.3f} s / {args.cores} + "
                    f"{n // chunk:.0e} tasks x {o * 1e3:.2f} ms = {hours:.2f} h"
                )
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
