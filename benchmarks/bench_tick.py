"""Benchmark: the cost of one control tick, the plant alone and the whole offline loop.

Run: ``source scripts/env.sh && python benchmarks/bench_tick.py [--repeat 3]``. Prints
simulated seconds per CPU second of this process (``time.process_time``, less
sensitive than wall time to other processes on a shared machine) and per wall second:

* the plant alone: dock_sim.devices.DeviceSimulator (MR dampers, locks) advanced in
  10 ms ticks after the Section 5.1 pulse, 5 s, the locks released or engaged;
* the offline closed loop (dock_controller.closed_loop.run, controller core included):
  lyapunov with rate locking for 5 s, skyhook with swing locking for 4 s.

To compare with another checkout, run it with ``PYTHONPATH`` pointing at that
checkout's ros2_ws/src/dock_sim and ros2_ws/src/dock_controller. Never run from tests.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Callable

from dock_common import paper_tables as P
from dock_controller import closed_loop
from dock_controller.controller_settings import PARAMETERS
from dock_sim.devices import DeviceSimulator
from dock_sim.loads import LoadSchedule
from dock_sim.simulation import Simulator


def plant(locks: bool, duration: float = 5.0) -> Callable[[], float]:
    def work() -> float:
        sim = Simulator(P.STIFFNESS_TABLE6, P.DAMPING_1)
        sim.load = LoadSchedule.pulse()
        dev = DeviceSimulator(sim)
        if locks:
            dev.command(lock=[True] * 4)
        for k in range(1, round(duration / 0.01) + 1):
            dev.advance(k * 0.01)
        return duration

    return work


def loop(mode: str, strategy: str, duration: float) -> Callable[[], float]:
    values = {p.name: p.default for p in PARAMETERS} | {"lock_strategy": strategy}

    def work() -> float:
        closed_loop.run(mode, values, duration)
        return duration

    return work


def measure(work: Callable[[], float], repeat: int) -> tuple[list[float], list[float]]:
    cpu, wall = [], []
    for _ in range(repeat):
        c, w = time.process_time(), time.perf_counter()
        simulated = work()
        cpu.append(simulated / (time.process_time() - c))
        wall.append(simulated / (time.perf_counter() - w))
    return cpu, wall


def _fmt(v: list[float]) -> str:
    return f"{statistics.median(v):8.1f} ({min(v):.1f}..{max(v):.1f})"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args()
    cases = {
        "plant alone, locks released, 5 s": plant(False),
        "plant alone, locks engaged, 5 s": plant(True),
        "offline loop, lyapunov rate, 5 s": loop("lyapunov", "rate", 5.0),
        "offline loop, skyhook swing, 4 s": loop("skyhook", "swing", 4.0),
    }
    plant(True, 0.05)()  # load the compiled kernels once
    loop("lyapunov", "rate", 0.1)()
    rows = [(name, *measure(work, a.repeat)) for name, work in cases.items()]
    print(f"load average at the end: {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} cores")
    print(f"summary: simulated s per CPU s and per wall s, median (range) of {a.repeat} runs")
    for name, cpu, wall in rows:
        print(f"{name:36s} cpu {_fmt(cpu)}   wall {_fmt(wall)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
