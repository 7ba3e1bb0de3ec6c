"""The set-up's kernel cache pruning (dock_sim.warmup): what an edit makes stale."""

from __future__ import annotations

import importlib
import json
from pathlib import Path

import numba

from dock_sim import warmup


def _stale_after_editing(module: str) -> set[str]:
    now, _ = warmup.stale_modules({})
    previous = dict(now)
    previous[module] = "an older version"
    _, stale = warmup.stale_modules(previous)
    return stale


def test_nothing_is_stale_when_nothing_changed():
    now, _ = warmup.stale_modules({})
    assert warmup.stale_modules(now)[1] == set()


def test_an_edit_of_a_leaf_kernel_drops_only_that_kernel_and_its_importers():
    stale = _stale_after_editing("dock_sim.device_kernel")
    assert "dock_sim.device_kernel" in stale
    assert "dock_sim.devices" in stale  # imports it (no kernels of its own)
    for kept in ("dock_sim.kane_model", "dock_sim.integrator", "dock_sim.docking_model"):
        assert kept not in stale


def test_an_edit_of_the_model_drops_every_kernel_built_on_it():
    stale = _stale_after_editing("dock_sim.kane_model")
    for module in (
        "dock_sim.kane_model",
        "dock_sim.docking_model",
        "dock_sim.integrator",
        "dock_sim.device_kernel",
        "dock_sim.metrics",
    ):
        assert module in stale
    assert "dock_sim.contact" not in stale  # kane_model does not reach it


def test_constants_from_dock_common_count_as_dependencies():
    assert "dock_sim.devices" in _stale_after_editing("dock_common.paper_tables")


def test_a_new_numba_or_numpy_drops_everything():
    now, _ = warmup.stale_modules({})
    previous = dict(now, versions="numba 0.1 numpy 1.0")
    _, stale = warmup.stale_modules(previous)
    assert {"dock_sim.kane_model", "dock_sim.contact", "dock_sim.layout"} <= stale


def test_a_kernel_module_of_another_package_is_stale_when_what_it_imports_changed():
    # dock_controller's modules reach the integrator through dock_sim.plant
    stale = _stale_after_editing("dock_sim.kane_model")
    assert "dock_controller.closed_loop" in stale
    assert "dock_controller.closed_loop" not in _stale_after_editing("dock_sim.sim_node")


def test_the_marker_finds_the_kernel_modules():
    sources = warmup._sources()
    kernels = {m for m, p in sources.items() if warmup.is_kernel_module(p)}
    assert {"dock_sim.kane_model", "dock_sim.integrator", "dock_sim.device_kernel"} <= kernels
    assert "dock_sim.simulation" not in kernels
    assert "dock_sim.scenarios" in sources  # subpackages are walked too


def test_the_cache_folder_is_where_numba_caches():
    from dock_sim import kane_model

    path = Path(kane_model.__file__)
    assert warmup.cache_folder(path) == Path(kane_model.tip_positions._cache._cache_path)


def test_prune_drops_exactly_the_stale_kernel_modules_files(tmp_path, monkeypatch):
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "cache"))
    sources = warmup._sources()
    files = {}
    for m in ("dock_sim.kane_model", "dock_sim.integrator", "dock_sim.contact"):
        folder = warmup.cache_folder(sources[m])
        folder.mkdir(parents=True, exist_ok=True)
        stem = sources[m].stem
        files[m] = [folder / f"{stem}.f-1.py311.nbi", folder / f"{stem}.f-1.py311.1.nbc"]
        for f in files[m]:
            f.write_bytes(b"")
    now, _ = warmup.stale_modules({})
    warmup.stamp_path().parent.mkdir(parents=True, exist_ok=True)
    warmup.stamp_path().write_text(json.dumps(dict(now, **{"dock_sim.kane_model": "older"})))
    _, dropped = warmup.prune()
    assert "dock_sim.kane_model" in dropped and "dock_sim.integrator" in dropped
    assert "dock_sim.contact" not in dropped
    assert not any(f.exists() for f in files["dock_sim.kane_model"] + files["dock_sim.integrator"])
    assert all(f.exists() for f in files["dock_sim.contact"])


def test_the_controller_kernels_follow_their_sources_and_the_plant_kernels():
    both = {"dock_controller.controller_kernel", "dock_controller.fused_loop"}
    assert both <= _stale_after_editing("dock_controller.controller_kernel")
    # the fused loop compiles the device tick in; the controller's own kernels do not
    stale = _stale_after_editing("dock_sim.device_kernel")
    assert "dock_controller.fused_loop" in stale
    assert "dock_controller.controller_kernel" not in stale
    assert not both & _stale_after_editing("dock_controller.controller_node")


def test_the_fused_loop_is_compiled_after_every_kernel_it_calls():
    from dock_controller import warmup as controller_warmup

    stages = controller_warmup.STAGES
    jobs = [job for stage in stages for job in stage]
    plant = [job for stage in warmup.STAGES for job in stage]
    assert sorted(jobs) == sorted(
        [*plant, "dock_controller.warmup:fused", "dock_controller.warmup:controller"]
    )

    def stage_of(job: str) -> int:
        return next(k for k, stage in enumerate(stages) if job in stage)

    # each job in a stage after the jobs whose kernels it calls (the job docstrings): the
    # right-hand side's parts before the integrator, the integrator before the batch and
    # the device tick, those and the controller kernels (which call no plant kernel)
    # before the fused loop
    needs = {
        "dock_sim.warmup:integrator": ("model", "kinematics"),
        "dock_sim.warmup:batch": ("integrator",),
        "dock_sim.warmup:devices": ("integrator",),
        "dock_controller.warmup:fused": ("devices", "integrator", "controller"),
    }
    for job, earlier in needs.items():
        for name in earlier:
            needed = next(j for j in jobs if j.endswith(f":{name}"))
            assert stage_of(needed) < stage_of(job), (needed, job)
            if job in plant and needed in plant:  # dock_sim's own order says the same
                assert next(k for k, st in enumerate(warmup.STAGES) if needed in st) < next(
                    k for k, st in enumerate(warmup.STAGES) if job in st
                )


def test_every_compile_job_names_a_function():
    from dock_controller import warmup as controller_warmup

    for stage in controller_warmup.STAGES:
        for job in stage:
            module, _, name = job.partition(":")
            assert callable(getattr(importlib.import_module(module), name)), job


def test_setup_hashes_the_kernel_packages():
    text = (Path(__file__).parents[2] / "scripts" / "setup.sh").read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("KERNEL_PACKAGES="))
    assert sorted(line.split("=", 1)[1].strip('"').split()) == sorted(warmup.KERNEL_PACKAGES)
