"""Benchmark: closed-loop simulated seconds per wall second, offline and through the nodes.

Run: ``source scripts/env.sh && python benchmarks/bench_closed_loop.py`` (or ``make
bench``). The same work on both sides: the Section 5.1 pulse, controller mode
``lyapunov`` with its defaults, 100 Hz sensors and control, 17-bit encoders, dopri5
at sim_node's tolerance, ``--duration`` simulated seconds (default 5).

1. The offline loop (dock_controller.closed_loop.run: controller core, simulator,
   sensor models in one process).
2. The lock-step node pair: sim_node (step_mode lockstep, real_time_factor 0) and
   controller_node (step_mode lockstep, use_sim_time) as real processes over Fast DDS,
   timed from the scenario start until /clock passes the duration (what
   ``dock evaluate`` does, with its recorder).

Both give the same commands (tests/graph/test_lockstep_nodes.py); this prints the pace of
each, median and range over ``--repeat`` runs, the ratio, and where the node pair's time
goes: the CPU milliseconds per tick of sim_node, controller_node, the recorder and the
runner (this process, which follows /clock), from the scenario start to its end. Never
run from tests.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from dock_controller import closed_loop
from dock_controller.controller_settings import PARAMETERS


def offline(duration: float) -> float:
    values = {p.name: p.default for p in PARAMETERS}
    t = time.perf_counter()
    result = closed_loop.run("lyapunov", values, duration)
    wall = time.perf_counter() - t
    assert result.t.size == round(duration * 100)
    return duration / wall


def nodes(duration: float, out: Path, cpu: dict[str, list[float]]) -> float:
    import rclpy

    from dock_tools.commands import evaluate

    args = argparse.Namespace(
        scenario="pulse_6d",
        duration=duration,
        real_time_factor=0.0,
        step_mode="lockstep",
        sim_set=[],
        timeout=300.0,
    )
    rclpy.init()
    node = rclpy.create_node("bench_closed_loop")
    spent: dict[str, float] = {}
    try:
        _, _, sim_wall = evaluate.run_once(node, "bench", "lyapunov", [], args, out, cpu=spent)
        for name, seconds in spent.items():
            cpu.setdefault(name, []).append(seconds / round(duration * 100) * 1e3)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return duration / sim_wall


def _fmt(values: list[float]) -> str:
    return (
        f"{statistics.median(values):8.2f} (range {min(values):.2f} to "
        f"{max(values):.2f}, {len(values)} runs)"
    )


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=5.0)
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", str(120 + os.getpid() % 100))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    offline(0.2)  # load the compiled kernels once
    off = [offline(a.duration) for _ in range(a.repeat)]
    with tempfile.TemporaryDirectory() as tmp:
        cpu: dict[str, list[float]] = {}
        pair = [nodes(a.duration, Path(tmp), cpu) for _ in range(a.repeat)]
    print(f"load average at the end: {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} cores")
    print(f"closed loop, Section 5.1 pulse, lyapunov, {a.duration:g} s simulated, 100 Hz")
    print(f"offline loop (one process)      {_fmt(off)} simulated s per wall s")
    print(f"lock-step sim_node + controller {_fmt(pair)} simulated s per wall s")
    print("CPU per 10 ms tick of the node pair's processes (user + system, psutil), ms:")
    for name, values in cpu.items():
        print(f"  {name:<16} {_fmt(values)}")
    ratios = [o / n for o in off for n in pair]
    print(
        f"offline / node pair: {statistics.median(ratios):.1f}x (range {min(ratios):.1f} "
        f"to {max(ratios):.1f} over all pairs of runs)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
