"""Compile every numba kernel of dock_sim into its on-disk cache (``python -m dock_sim.warmup``).

Run by scripts/setup.sh after a build, so that the first simulation a node or a
test runs does not pay the compile time.

numba checks only each cached function's own source file, not the modules whose
code and constants it compiled in (a kernel that calls ``integrate_one`` carries
a copy of it). Before compiling, this drops the cache entries of every module
whose own source or any dock_sim / dock_common module it imports (directly or
not) changed since the last warm-up (the sources' hashes are kept in
``__pycache__/dock-kernels.json`` beside the cache), and of every module when the
numba or numpy version changed; the other entries are loaded, not rebuilt. So an
edit of one compiled module recompiles that module and the modules built on it.
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import json
import time
from pathlib import Path

import numba
import numpy as np

import dock_common
import dock_sim

PACKAGES = {
    "dock_sim": Path(dock_sim.__file__).parent,
    "dock_common": Path(dock_common.__file__).parent,
}
CACHE = Path(dock_sim.__file__).parent / "__pycache__"
STAMP = CACHE / "dock-kernels.json"


def _sources() -> dict[str, Path]:
    """Every module of dock_sim and dock_common by dotted name."""
    out = {}
    for pkg, folder in PACKAGES.items():
        for path in sorted(folder.glob("*.py")):
            out[f"{pkg}.{path.stem}"] = path
    return out


def _imports(path: Path, known: dict[str, Path]) -> set[str]:
    """The known modules a source file imports (``import a.b``, ``from a.b import c``,
    ``from a import b``)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        found.update(n for n in names if n in known)
    return found


def stale_modules(previous: dict[str, str]) -> tuple[dict[str, str], set[str]]:
    """(hashes now, dock_sim modules whose cached kernels may be out of date)."""
    sources = _sources()
    hashes = {m: hashlib.sha256(p.read_bytes()).hexdigest() for m, p in sources.items()}
    hashes["versions"] = f"numba {numba.__version__} numpy {np.__version__}"
    if previous.get("versions") != hashes["versions"]:
        return hashes, {m for m in sources if m.startswith("dock_sim.")}
    changed = {m for m in sources if previous.get(m) != hashes[m]}
    graph = {m: _imports(p, sources) for m, p in sources.items()}
    stale = set()
    for m in sources:
        if not m.startswith("dock_sim."):
            continue
        seen, todo = {m}, [m]
        while todo:
            for dep in graph[todo.pop()] - seen:
                seen.add(dep)
                todo.append(dep)
        if seen & changed:
            stale.add(m)
    return hashes, stale


def prune() -> tuple[dict[str, str], list[str]]:
    """Drop the stale cache entries; (hashes to stamp after compiling, modules dropped)."""
    try:
        previous = json.loads(STAMP.read_text())
    except (OSError, ValueError):
        previous = {}
    hashes, stale = stale_modules(previous)
    dropped = []
    for m in sorted(stale):
        stem = m.split(".", 1)[1]
        files = [*CACHE.glob(f"{stem}.*.nbi"), *CACHE.glob(f"{stem}.*.nbc")]
        for f in files:
            f.unlink(missing_ok=True)
        if files:
            dropped.append(stem)
    return hashes, dropped


def compile_all() -> None:
    """Run every kernel once with the argument types the suite uses."""
    from dock_common import paper_tables as P
    from dock_sim.devices import DeviceSimulator
    from dock_sim.docking_experiment import simulate_docking
    from dock_sim.integrator import STATUS_OK
    from dock_sim.loads import LoadSchedule
    from dock_sim.simulation import IntegratorOptions, Simulator, simulate, simulate_batch

    for method in ("dop853", "dopri5", "rk4"):
        tr = simulate(
            P.STIFFNESS_TABLE6,
            P.DAMPING_TABLE3,
            None,
            0.05,
            options=IntegratorOptions(method=method),
        )
        assert tr.ok, tr.message
        tr.invariants()
        tr.tip()
    res = simulate_batch(np.tile(P.STIFFNESS_TABLE6, (2, 1)), P.DAMPING_TABLE3, None, 0.05)
    assert np.all(res.status == STATUS_OK)
    res = simulate_batch(
        np.tile(P.STIFFNESS_TABLE6, (2, 1)),
        P.DAMPING_TABLE3,
        None,
        0.05,
        options=IntegratorOptions(method="dopri5"),
    )
    assert np.all(res.status == STATUS_OK)
    run = simulate_docking("rigid", 0.31, fine_until=0.0, sample=0.01)
    assert run.status == STATUS_OK, run.message
    run.momentum()
    sim = Simulator(P.STIFFNESS_TABLE6, P.DAMPING_1)
    sim.load = LoadSchedule.pulse()
    dev = DeviceSimulator(sim)
    dev.command(damping=P.DAMPING_2, lock=[True] * 4)
    dev.advance(0.05)
    assert sim.ok, sim.message
    from dock_sim.sensors import Encoder, LinearDisplacementSensor

    dev.measure(Encoder(noise_std=1e-5, seed=0), LinearDisplacementSensor(noise_std=1e-6, seed=1))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.parse_args(argv)
    t0 = time.perf_counter()
    hashes, dropped = prune()
    print(f"dropped the cached kernels of: {', '.join(dropped) or 'none'}")
    compile_all()
    CACHE.mkdir(exist_ok=True)
    STAMP.write_text(json.dumps(hashes, indent=1, sort_keys=True))
    print(f"dock_sim kernels compiled and cached in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
