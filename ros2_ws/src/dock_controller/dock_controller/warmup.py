"""Compile every numba kernel of the suite into its cache (``python -m dock_controller.warmup``).

Runs :mod:`dock_sim.warmup` (the model, integrator, device and docking kernels), then
the controller's: :mod:`dock_controller.controller_kernel` (rate estimator, laws,
capture sequence) and :mod:`dock_controller.fused_loop` (the closed loop in one
call). dock_sim may not import dock_controller (tests/unit/test_import_direction.py),
so the controller's kernels are registered here, one layer up; scripts/setup.sh runs
this module.

Stale entries: as dock_sim.warmup does for its own modules, the cache entries of a
controller kernel module are dropped when its source or the source of any dock_common,
dock_sim or dock_controller module it imports (directly or not) changed since the last
run (hashes in dock_controller/__pycache__/dock-kernels.json).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import time
from pathlib import Path

import numba
import numpy as np

import dock_common
import dock_controller
import dock_sim
from dock_sim import warmup as sim_warmup

#: The dock_controller modules with numba kernels.
KERNEL_MODULES = ("controller_kernel", "fused_loop")
PACKAGES = {
    "dock_common": Path(dock_common.__file__).parent,
    "dock_sim": Path(dock_sim.__file__).parent,
    "dock_controller": Path(dock_controller.__file__).parent,
}
CACHE = PACKAGES["dock_controller"] / "__pycache__"
STAMP = CACHE / "dock-kernels.json"


def _sources() -> dict[str, Path]:
    return {
        f"{pkg}.{path.stem}": path
        for pkg, folder in PACKAGES.items()
        for path in sorted(folder.glob("*.py"))
    }


def stale_modules(previous: dict[str, str]) -> tuple[dict[str, str], set[str]]:
    """(hashes now, the controller kernel modules whose cached kernels may be out of
    date): those whose own source or that of any module they import, directly or not,
    differs from ``previous`` (all of them when the numba or numpy version changed)."""
    sources = _sources()
    hashes = {m: hashlib.sha256(p.read_bytes()).hexdigest() for m, p in sources.items()}
    hashes["versions"] = f"numba {numba.__version__} numpy {np.__version__}"
    changed = {m for m in hashes if previous.get(m) != hashes[m]}
    graph = {m: sim_warmup._imports(p, sources) for m, p in sources.items()}
    stale = set()
    for stem in KERNEL_MODULES:
        module = f"dock_controller.{stem}"
        seen, todo = {module}, [module]
        while todo:
            for dep in graph[todo.pop()] - seen:
                seen.add(dep)
                todo.append(dep)
        if "versions" in changed or seen & changed:
            stale.add(module)
    return hashes, stale


def prune() -> tuple[dict[str, str], list[str]]:
    """Drop the stale controller kernel caches; (hashes to stamp, modules dropped)."""
    try:
        previous = json.loads(STAMP.read_text())
    except (OSError, ValueError):
        previous = {}
    hashes, stale = stale_modules(previous)
    dropped = []
    for module in sorted(stale):
        stem = module.split(".", 1)[1]
        files = [*CACHE.glob(f"{stem}.*.nbi"), *CACHE.glob(f"{stem}.*.nbc")]
        for f in files:
            f.unlink(missing_ok=True)
        if files:
            dropped.append(stem)
    return hashes, dropped


def compile_all() -> None:
    """Run the controller's kernels once with the argument types the suite uses: a
    closed-loop run (fused) and a ControllerCore fed by hand (as controller_node)."""
    from dock_controller import closed_loop
    from dock_controller.controller_core import ControllerCore
    from dock_controller.controller_settings import PARAMETERS

    values = {p.name: p.default for p in PARAMETERS}
    for strategy in ("rate", "swing"):
        run = closed_loop.run("lyapunov", values | {"lock_strategy": strategy}, 0.05)
        assert run.status == "ok" or run.t.size, run.status
    core = ControllerCore(values | {"mode": "skyhook"})
    for j in range(4):
        core.joint_sample(j, 0.01, 0.0, 1e-6, 0.01)
    core.base_rate_sample(0.01, (0.0, 0.0, 0.0), 0.01)
    core.lock_state_sample([0, 0, 0, 0], 0.01)
    core.watchdog(0.01)
    core.tick(0.01) or core.failsafe_command()
    core.base_rate(0.01)
    core.law_now(0.01)
    core.release(0.01)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.parse_args(argv)
    sim_warmup.main([])
    t0 = time.perf_counter()
    hashes, dropped = prune()
    print(f"dropped the cached controller kernels of: {', '.join(dropped) or 'none'}")
    compile_all()
    CACHE.mkdir(exist_ok=True)
    STAMP.write_text(json.dumps(hashes, indent=1, sort_keys=True))
    print(f"dock_controller kernels compiled and cached in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
