"""Where the numba compile time goes: every kernel compiled from scratch, with numba's timers.

Run: ``source scripts/env.sh && NUMBA_CACHE_DIR=$(mktemp -d) python
benchmarks/compile_times.py`` (an empty cache folder, so that nothing is loaded;
several minutes). Prints the CPU and wall time of ``dock_sim.warmup.compile_all``
and, per compiled function, numba's ``compiler_lock`` and ``llvm_lock`` timers (wall
seconds; a function's figure includes the functions compiled for it). Not a
``bench_*`` script: ``make bench`` does not run it.
"""

from __future__ import annotations

import importlib
import os
import sys
import time

KERNEL_MODULES = (
    "contact",
    "device_kernel",
    "docking_experiment",
    "docking_model",
    "integrator",
    "kane_model",
    "layout",
    "metrics",
)


def main() -> int:
    if not os.environ.get("NUMBA_CACHE_DIR"):
        print("compile_times: set NUMBA_CACHE_DIR to an empty folder", file=sys.stderr)
        return 2
    from numba.core.registry import CPUDispatcher

    from dock_controller import warmup as controller_warmup
    from dock_sim import warmup

    cpu, wall = time.process_time(), time.perf_counter()
    warmup.compile_all()
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    print(f"compile_all: {cpu:.1f} s CPU, {wall:.1f} s wall, load {os.getloadavg()[0]:.1f}")
    cpu, wall = time.process_time(), time.perf_counter()
    controller_warmup.compile_all()  # the controller's kernels and the fused loop
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    print(
        f"dock_controller.warmup.compile_all: {cpu:.1f} s CPU, {wall:.1f} s wall, "
        f"load {os.getloadavg()[0]:.1f}"
    )
    rows = []
    modules = [f"dock_sim.{name}" for name in KERNEL_MODULES] + [
        f"dock_controller.{name}" for name in controller_warmup.KERNEL_MODULES
    ]
    for qualified in modules:
        name = qualified.split(".", 1)[1]
        mod = importlib.import_module(qualified)
        for attr, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.__module__ == mod.__name__:
                for cres in obj.overloads.values():
                    timers = (cres.metadata or {}).get("timers", {})
                    rows.append(
                        (timers.get("compiler_lock", 0.0), timers.get("llvm_lock", 0.0), attr, name)
                    )
    print(f"{'compile [s]':>12} {'LLVM [s]':>9}  function")
    for total, llvm, attr, name in sorted(rows, reverse=True):
        print(f"{total:12.2f} {llvm:9.2f}  {name}.{attr}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
