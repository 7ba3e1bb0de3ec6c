"""Compile every numba kernel of the suite into its on-disk cache (``python -m dock_sim.warmup``).

Run by scripts/setup.sh after a build, so that the first simulation a node or a
test runs does not pay the compile time.

Which modules are kernel modules: every module of :data:`KERNEL_PACKAGES` whose
source holds ``cache=True`` (an ``@njit(cache=True)`` kernel). Which kernels are
compiled: the jobs of :data:`STAGES`, each a ``"module:function"`` that calls
kernels with the argument types the suite uses. The jobs of one stage run in
parallel processes (at most :data:`WORKERS`); a stage starts when the one before it
has ended, so that its kernels find the kernels they call in the cache (loaded, with
their LLVM code for inlining, not compiled again). A new kernel module registers by
adding a job to the stage after the stages of the kernels it calls (for a module
that calls none: the first stage). Its package must be in :data:`KERNEL_PACKAGES`. A
package above dock_sim (which dock_sim may not import) adds its stages after these and
runs :func:`main` with them (``python -m dock_controller.warmup``, what scripts/setup.sh
runs).

numba checks only each cached function's own source file, not the modules whose
code and constants it compiled in (a kernel that calls ``integrate_one`` carries
a copy of it). Before compiling, this drops the cache entries of every kernel
module whose own source or any module of :data:`KERNEL_PACKAGES` it imports
(directly or not) changed since the last warm-up (the sources' hashes are kept in
:func:`stamp_path`), and of every module when the numba or numpy version changed; the
other entries are loaded, not rebuilt. So an edit of one compiled module recompiles
that module and the modules built on it.
"""

from __future__ import annotations

import argparse
import ast
import functools
import hashlib
import importlib
import importlib.util
import json
import os
import sys
import time
from pathlib import Path

import numba
import numpy as np
from numba.core.caching import UserProvidedCacheLocator

import dock_sim

#: Packages whose modules may hold cached kernels or code and constants compiled into them.
KERNEL_PACKAGES = ("dock_common", "dock_sim", "dock_controller")
#: The warm-up's compile jobs by stage (see the module docstring).
#: ``invariants`` needs none of the integrator's kernels, nor does any later job need its
#: kernels: it shares stage 2 (one job alone left a core idle), and stage 1 keeps what the
#: integrator's job calls.
STAGES: tuple[tuple[str, ...], ...] = (
    ("dock_sim.warmup:model", "dock_sim.warmup:kinematics"),
    ("dock_sim.warmup:integrator", "dock_sim.warmup:invariants"),
    ("dock_sim.warmup:batch", "dock_sim.warmup:devices"),
)
#: Processes per stage: the machine's cores (2 here), at most one per job.
WORKERS = max(1, min(2, os.cpu_count() or 1))
#: Jobs that run a parallel kernel, and so always run in a process of their own
#: (numba's workqueue threading layer, once started, is not safe to fork from).
FORK_ONLY = frozenset({"dock_sim.warmup:batch"})


def stamp_path() -> Path:
    """The sources' hashes of the last warm-up, kept with the cache it describes
    (``dock-kernels.json`` in dock_sim's cache folder, see :func:`cache_folder`)."""
    return cache_folder(Path(dock_sim.__file__)) / "dock-kernels.json"


def _package_folders() -> dict[str, Path]:
    out = {}
    for pkg in KERNEL_PACKAGES:
        spec = importlib.util.find_spec(pkg)
        if spec is not None and spec.submodule_search_locations:
            out[pkg] = Path(next(iter(spec.submodule_search_locations)))
    return out


def _sources() -> dict[str, Path]:
    """Every module of :data:`KERNEL_PACKAGES` (subpackages included) by dotted name."""
    out = {}
    for pkg, folder in _package_folders().items():
        for path in sorted(folder.rglob("*.py")):
            if "__pycache__" in path.parts:
                continue
            parts = path.relative_to(folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join((pkg, *parts))] = path
    return out


def _imports(path: Path, known: dict[str, Path], digest: str = "") -> set[str]:
    """The known modules a source file imports (``import a.b``, ``from a.b import c``,
    ``from a import b``). ``digest`` (the source's hash) lets a parse be reused."""
    return set(_imported_names(str(path), digest)) & set(known)


@functools.lru_cache(maxsize=1024)
def _imported_names(path: str, digest: str) -> frozenset[str]:
    """Every dotted name a source file imports; parsed once per (path, source hash)
    (the prune's tests ask for the same graph many times)."""
    found = set()
    for node in ast.walk(ast.parse(Path(path).read_text(), path)):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)
    return frozenset(found)


def is_kernel_module(path: Path) -> bool:
    """Whether a module has numba-cached kernels (the marker: ``cache=True`` in its source)."""
    return "cache=True" in path.read_text()


def stale_modules(previous: dict[str, str]) -> tuple[dict[str, str], set[str]]:
    """(hashes now, modules whose cached kernels may be out of date).

    A module is stale when it, or a module it imports directly or not, changed; only
    kernel modules (:func:`is_kernel_module`) have cache entries to drop, but every
    stale module is returned.
    """
    sources = _sources()
    hashes = {m: hashlib.sha256(p.read_bytes()).hexdigest() for m, p in sources.items()}
    hashes["versions"] = f"numba {numba.__version__} numpy {np.__version__}"
    if previous.get("versions") != hashes["versions"]:
        return hashes, set(sources)
    changed = {m for m in sources if previous.get(m) != hashes[m]}
    graph = {m: _imports(p, sources, hashes[m]) for m, p in sources.items()}
    stale = set()
    for m in sources:
        seen, todo = {m}, [m]
        while todo:
            for dep in graph[todo.pop()] - seen:
                seen.add(dep)
                todo.append(dep)
        if seen & changed:
            stale.add(m)
    return hashes, stale


def cache_folder(path: Path) -> Path:
    """Where numba caches the kernels of a source file: NUMBA_CACHE_DIR's subfolder for
    it when set, else ``__pycache__`` beside it (numba's user-provided and in-tree
    locators)."""
    if numba.config.CACHE_DIR:
        sub = UserProvidedCacheLocator.get_suitable_cache_subpath(str(path))
        return Path(numba.config.CACHE_DIR) / sub
    return path.parent / "__pycache__"


def prune() -> tuple[dict[str, str], list[str]]:
    """Drop the stale cache entries; (hashes to stamp after compiling, modules dropped)."""
    try:
        previous = json.loads(stamp_path().read_text())
    except (OSError, ValueError):
        previous = {}
    hashes, stale = stale_modules(previous)
    sources = _sources()
    dropped = []
    for m in sorted(stale):
        path = sources[m]
        if path.name == "__init__.py" or not is_kernel_module(path):
            continue
        folder = cache_folder(path)
        files = [*folder.glob(f"{path.stem}.*.nbi"), *folder.glob(f"{path.stem}.*.nbc")]
        for f in files:
            f.unlink(missing_ok=True)
        if files:
            dropped.append(m)
    return hashes, dropped


# ---- the compile jobs ---------------------------------------------------------------


def integrator() -> None:
    """integrate_one (the three methods, mechanism and docking models)."""
    from dock_common import paper_tables as P
    from dock_sim.docking_experiment import simulate_docking
    from dock_sim.integrator import STATUS_OK
    from dock_sim.simulation import IntegratorOptions, simulate

    for method in ("dop853", "dopri5", "rk4"):
        tr = simulate(
            P.STIFFNESS_TABLE6,
            P.DAMPING_TABLE3,
            None,
            0.05,
            options=IntegratorOptions(method=method),
        )
        assert tr.ok, tr.message
    run = simulate_docking("rigid", 0.31, fine_until=0.0, sample=0.01)
    assert run.status == STATUS_OK, run.message


def _rhs_arguments():
    """A state, wrench, body, joint vectors and workspace of the types the integrator's
    right-hand side passes to the model's functions."""
    from dock_common import paper_tables as P
    from dock_sim.kane_model import make_workspace
    from dock_sim.packed import body_of
    from dock_sim.simulation import zero_state

    return zero_state(), np.zeros(6), body_of(P.TABLE2), np.zeros(4), np.zeros(4), make_workspace()


def model() -> None:
    """generalised_forces (J and f: the largest part of the compile, numba's typing of
    the inlined assembly), for the right-hand side compiled in the next stage."""
    from dock_sim.kane_model import generalised_forces

    x, wrench, body, stiffness, damping, ws = _rhs_arguments()
    generalised_forces(x, wrench, body, stiffness, damping, ws)


def invariants() -> None:
    """The kernels that neither integrate nor assemble J and that no other job calls: the
    invariants and the rigid-body rate (with the argument types of Trajectory and
    DockingRun). Their segment kinematics come from :func:`kinematics`'s tip positions."""
    from dock_common import paper_tables as P
    from dock_sim.kane_model import invariants_many
    from dock_sim.metrics import rigid_body_rate
    from dock_sim.packed import body_of
    from dock_sim.simulation import zero_state

    states = zero_state(2)
    invariants_many(states, body_of(P.TABLE2), np.array(P.STIFFNESS_TABLE6, dtype=float))
    rigid_body_rate(states)


def kinematics() -> None:
    """The tip positions (which simulate_docking calls, so the integrator's job needs
    them) and the right-hand side's parts besides J and f: the solve, the contact, the
    target."""
    from dock_common import paper_tables as P
    from dock_sim.docking_model import contact_forces, target_derivative
    from dock_sim.kane_model import solve_accelerations, tip_positions
    from dock_sim.layout import N_EXTRA, N_STATE_DOCKING
    from dock_sim.packed import body_of
    from dock_sim.simulation import zero_state

    tip_positions(zero_state(2), body_of(P.TABLE2))

    x, _, _, _, _, ws = _rhs_arguments()
    out = np.zeros(x.shape[0])
    solve_accelerations(x, np.zeros(4, dtype=np.bool_), ws, out, 0.0, 0.0)
    docking, extra = np.zeros(N_STATE_DOCKING), np.zeros(N_EXTRA)
    force, point = np.zeros(3), np.zeros(3)
    depth, _ = contact_forces(docking, extra, ws, force, point)
    target_derivative(docking, extra, force, point, depth, np.zeros(N_STATE_DOCKING))


def batch() -> None:
    """integrate_batch (numba's parallel loop over the systems)."""
    from dock_common import paper_tables as P
    from dock_sim.integrator import STATUS_OK
    from dock_sim.simulation import IntegratorOptions, simulate_batch

    for method in ("dop853", "dopri5"):
        res = simulate_batch(
            np.tile(P.STIFFNESS_TABLE6, (2, 1)),
            P.DAMPING_TABLE3,
            None,
            0.05,
            options=IntegratorOptions(method=method),
        )
        assert np.all(res.status == STATUS_OK)


def devices() -> None:
    """advance_devices and measure_joints (the compiled tick and its sensors), the
    mass matrix (as dock_sim.limits calls it) and the model's derivative."""
    from dock_common import paper_tables as P
    from dock_sim.devices import DeviceSimulator
    from dock_sim.kane_model import derivative, mass_matrix
    from dock_sim.loads import LoadSchedule
    from dock_sim.packed import body_of
    from dock_sim.sensors import Encoder, LinearDisplacementSensor
    from dock_sim.simulation import Simulator, zero_state

    mass_matrix(zero_state(), body_of(P.TABLE2))
    x, wrench, body, stiffness, damping, ws = _rhs_arguments()
    derivative(x, wrench, body, stiffness, damping, np.zeros(x.shape[0]), ws)

    sim = Simulator(P.STIFFNESS_TABLE6, P.DAMPING_1)
    sim.load = LoadSchedule.pulse()
    dev = DeviceSimulator(sim)
    dev.command(damping=P.DAMPING_2, lock=[True] * 4)
    dev.advance(0.05)
    assert sim.ok, sim.message
    dev.measure(Encoder(noise_std=1e-5, seed=0), LinearDisplacementSensor(noise_std=1e-6, seed=1))


def run_job(job: str) -> None:
    """Run one ``"module:function"`` job in this process."""
    module, _, name = job.partition(":")
    getattr(importlib.import_module(module), name)()


def _timed_job(job: str) -> None:
    """Run one job and print its wall and CPU seconds (the set-up log's per-job account)."""
    wall, cpu = time.perf_counter(), time.process_time()
    run_job(job)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    print(f"  {job}: {wall:.1f} s wall, {cpu:.1f} s CPU", flush=True)


def preload() -> None:
    """Import numba's compiler and every kernel module (none is compiled by importing it),
    so that the job processes forked from this one start warm: each used to spend a few
    seconds of CPU importing the same modules again (:func:`compile_all`)."""
    import numba.core.typed_passes  # noqa: F401  (the compiler pipeline, imported lazily)

    for module, path in _sources().items():
        if path.name != "__init__.py" and is_kernel_module(path):
            importlib.import_module(module)


def _forked(job: str) -> None:
    """The body of a job's process: exit status 0 when the job succeeded."""
    try:
        _timed_job(job)
    except BaseException:
        import traceback

        traceback.print_exc()
        sys.stdout.flush()
        os._exit(1)
    sys.stdout.flush()
    os._exit(0)


def compile_all(workers: int = WORKERS, stages: tuple[tuple[str, ...], ...] = STAGES) -> None:
    """Every job of every stage, a stage's jobs in parallel processes when workers > 1.

    The processes are forked from this warm interpreter (:func:`preload`), not started
    afresh. A stage of one job runs in this process, so that its kernels are in the
    memory of the processes forked after it, not only in the cache. Only the jobs that
    run a parallel kernel (``batch``: numba's threading layer is not safe to fork from)
    must not be single: such a stage runs in a forked process too.
    """
    fork = workers > 1 and hasattr(os, "fork")
    if fork:
        preload()
    for stage in stages:
        if not fork or (len(stage) == 1 and not any(job in FORK_ONLY for job in stage)):
            for job in stage:
                _timed_job(job)
            continue
        todo = list(stage)
        running: dict[int, str] = {}
        failed = []
        while todo or running:
            while todo and len(running) < workers:
                job = todo.pop(0)
                sys.stdout.flush()
                pid = os.fork()
                if pid == 0:
                    _forked(job)
                running[pid] = job
            pid, status = os.wait()
            job = running.pop(pid, None)
            if job is not None and os.waitstatus_to_exitcode(status) != 0:
                failed.append(job)
        if failed:
            raise RuntimeError(f"warm-up job(s) failed: {', '.join(failed)}")


def main(argv: list[str] | None = None, stages: tuple[tuple[str, ...], ...] = STAGES) -> int:
    """The warm-up: drop the stale entries, run the jobs of ``stages`` (default
    :data:`STAGES`; a package above dock_sim passes these plus its own stages, as
    ``dock_controller.warmup`` does), then stamp the sources' hashes."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--job", help="run one compile job ('module:function') and exit")
    p.add_argument(
        "--workers", type=int, default=WORKERS, help=f"parallel processes (default {WORKERS})"
    )
    args = p.parse_args(argv)
    if args.job:
        run_job(args.job)
        return 0
    if args.workers < 1:
        p.error("--workers must be at least 1")
    t0 = time.perf_counter()
    hashes, dropped = prune()
    print(f"dropped the cached kernels of: {', '.join(dropped) or 'none'}")
    compile_all(args.workers, stages)
    stamp = stamp_path()
    stamp.parent.mkdir(parents=True, exist_ok=True)
    stamp.write_text(json.dumps(hashes, indent=1, sort_keys=True))
    print(f"kernels compiled and cached in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
