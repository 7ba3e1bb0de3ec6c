"""The set-up's kernel cache pruning (dock_sim.warmup): what an edit makes stale."""

from __future__ import annotations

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


def _controller_stale_after_editing(module: str) -> set[str]:
    from dock_controller import warmup as controller_warmup

    now, _ = controller_warmup.stale_modules({})
    _, stale = controller_warmup.stale_modules(dict(now, **{module: "an older version"}))
    return stale


def test_the_controller_kernels_follow_their_sources_and_the_plant_kernels():
    from dock_controller import warmup as controller_warmup

    now, _ = controller_warmup.stale_modules({})
    assert controller_warmup.stale_modules(now)[1] == set()
    both = {"dock_controller.controller_kernel", "dock_controller.fused_loop"}
    assert _controller_stale_after_editing("dock_controller.controller_kernel") == both
    # the fused loop compiles the device kernel in: an edit of it drops the fused loop only
    assert _controller_stale_after_editing("dock_sim.device_kernel") == {
        "dock_controller.fused_loop"
    }
    assert _controller_stale_after_editing("dock_controller.controller_node") == set()
