"""The set-up's numba compile: a fresh warm-up, then an edit of one kernel module at a time.

Run: ``source scripts/env.sh && python benchmarks/compile_times.py [--per-function]
[--edit MODULE ...]`` (several minutes). Works on a copy of the kernel packages
(dock_sim.warmup.KERNEL_PACKAGES) in a temporary folder with an empty
NUMBA_CACHE_DIR, so neither the tree's sources nor its cache are touched. Prints:

1. the fresh warm-up, ``python -m dock_controller.warmup`` as scripts/setup.sh phase 5 runs
   it (its compile jobs in parallel processes): wall seconds and CPU seconds of all
   its processes;
2. for each ``--edit`` module (default: contact, kane_model, integrator,
   device_kernel): a comment appended to the copy's source, then the warm-up again
   (wall, CPU, and which modules it dropped);
3. with ``--per-function``, a third, serial compile in this process (another empty
   cache) with numba's compile events: per compiled function its specialisations and
   the seconds spent compiling it, not counting the functions it calls that were
   compiled for it (exclusive), and of those the seconds under the LLVM lock.

Not a ``bench_*`` script: ``make bench`` does not run it. The load average is
printed with each figure: on a loaded machine the wall times stretch, the CPU times
much less.
"""

from __future__ import annotations

import argparse
import collections
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DEFAULT_EDITS = ("contact", "kane_model", "integrator", "device_kernel")


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _copy_packages(dest: Path) -> Path:
    """Copy the kernel packages' sources (no caches) into dest; the folder to put on
    PYTHONPATH."""
    from dock_sim import warmup

    for pkg, folder in warmup._package_folders().items():
        shutil.copytree(folder, dest / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    return dest


def _warm_up(env: dict[str, str]) -> tuple[float, float, str]:
    """(wall s, CPU s of the warm-up and its jobs, what it printed)."""
    cpu0, t0 = _children_cpu(), time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-m", "dock_controller.warmup"],
        env=env,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return time.perf_counter() - t0, _children_cpu() - cpu0, out


def _load() -> str:
    return f"load {os.getloadavg()[0]:.1f}"


def per_function() -> None:
    """A serial compile in this process with numba's compile events (exclusive times)."""
    from numba.core import event

    from dock_controller import warmup as controller_warmup
    from dock_sim import warmup

    stack: list[list] = []
    rows = []

    class Listener(event.Listener):
        def on_start(self, ev):
            if ev.kind == "numba:compile":
                stack.append([ev, time.perf_counter(), 0.0, 0.0])
            else:
                self.t_llvm = time.perf_counter()

        def on_end(self, ev):
            if ev.kind == "numba:compile":
                e, t0, child, llvm = stack.pop()
                dt = time.perf_counter() - t0
                f = e.data["dispatcher"].py_func
                rows.append((f"{f.__module__}.{f.__qualname__}", dt - child, llvm))
                if stack:
                    stack[-1][2] += dt
            elif stack:
                stack[-1][3] += time.perf_counter() - self.t_llvm

    listener = Listener()
    event.register("numba:compile", listener)
    event.register("numba:llvm_lock", listener)
    cpu, wall = time.process_time(), time.perf_counter()
    warmup.compile_all(workers=1, stages=controller_warmup.STAGES)
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    print(f"serial compile in one process: {wall:.1f} s wall, {cpu:.1f} s CPU ({_load()})")
    agg: dict[str, list] = collections.defaultdict(lambda: [0, 0.0, 0.0])
    for name, excl, llvm in rows:
        a = agg[name]
        a[0] += 1
        a[1] += excl
        a[2] += llvm
    print(f"{'exclusive [s]':>13} {'LLVM [s]':>9} {'specialisations':>15}  function")
    for name, (n, excl, llvm) in sorted(agg.items(), key=lambda kv: -kv[1][1]):
        if excl >= 0.05:
            print(f"{excl:13.2f} {llvm:9.2f} {n:15d}  {name}")
    small = [a for a in agg.values() if a[1] < 0.05]
    print(f"{sum(a[1] for a in small):13.2f} {'':9} {len(small):15d}  {len(small)} others")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--edit", nargs="*", default=list(DEFAULT_EDITS), metavar="MODULE")
    p.add_argument("--per-function", action="store_true")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="dock-compile-") as tmp:
        tmp_path = Path(tmp)
        src = _copy_packages(tmp_path / "src")
        env = dict(os.environ)
        env["PYTHONPATH"] = f"{src}{os.pathsep}{env.get('PYTHONPATH', '')}"
        env["NUMBA_CACHE_DIR"] = str(tmp_path / "cache")
        print(f"compile_times: {os.cpu_count()} cores, {_load()} at start")
        wall, cpu, _ = _warm_up(env)
        print(
            f"fresh warm-up (python -m dock_controller.warmup): {wall:.1f} s wall, {cpu:.1f} s CPU "
            f"({_load()})"
        )
        for module in args.edit:
            path = src / "dock_sim" / f"{module}.py"
            if not path.exists():
                p.error(f"--edit: no module dock_sim.{module}")
            with path.open("a") as f:
                f.write("# compile_times: an edit\n")
            wall, cpu, out = _warm_up(env)
            dropped = next(
                (
                    ln.split(":", 1)[1].strip()
                    for ln in out.splitlines()
                    if ln.startswith("dropped")
                ),
                "?",
            )
            print(
                f"after an edit of {module}.py: {wall:.1f} s wall, {cpu:.1f} s CPU ({_load()}); "
                f"recompiled: {dropped}"
            )
        if args.per_function:
            # the tree's own modules (imported above), compiled into another empty cache
            os.environ["NUMBA_CACHE_DIR"] = str(tmp_path / "cache-serial")
            import numba

            numba.config.reload_config()
            per_function()
    return 0


if __name__ == "__main__":
    sys.exit(main())
