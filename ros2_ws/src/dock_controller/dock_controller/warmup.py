"""Compile every numba kernel of the suite into its cache (``python -m dock_controller.warmup``).

:mod:`dock_sim.warmup` with the controller's kernels:
:mod:`dock_controller.controller_kernel` (rate estimator, laws, capture sequence, as
controller_node calls them), which calls no kernel of dock_sim's and so joins dock_sim's
second stage (beside the integrator), and :mod:`dock_controller.fused_loop` (the closed
loop in one compiled call, which calls the device tick, the integrator and the controller
kernels), a stage after dock_sim's, so that every kernel it calls is in the cache and
none is compiled twice (beside the fused loop before: both compiled the controller
kernels). dock_sim may not import dock_controller
(tests/unit/test_import_direction.py), so the stage is registered here, one layer up;
scripts/setup.sh runs this module. Stale entries: dock_sim.warmup's rule, over every
package of its ``KERNEL_PACKAGES`` (dock_controller included).
"""

from __future__ import annotations

import sys

from dock_sim import warmup as sim_warmup

#: dock_sim's stages, the controller kernels in the second (beside the integrator) and
#: dock_sim's ``invariants`` moved beside the fused loop in a last stage (jobs
#: ``"module:function"``). The CPU seconds of each job in a fresh cache, one per process
#: (at load 13 on 2 cores): model 20.8 | kinematics 11.9; integrator 26.4 | controller
#: 15.4; batch 17.6 | devices 27.7; fused | invariants 17.7. The longest job of each stage
#: is on the chain model → integrator → devices → fused; the rest fill the other core.
STAGES: tuple[tuple[str, ...], ...] = (
    sim_warmup.STAGES[0],
    ("dock_sim.warmup:integrator", "dock_controller.warmup:controller"),
    *sim_warmup.STAGES[2:],
    ("dock_controller.warmup:fused", "dock_sim.warmup:invariants"),
)


def fused() -> None:
    """The fused closed loop (dock_controller.fused_loop) with both lock strategies."""
    from dock_controller import closed_loop
    from dock_controller.controller_settings import PARAMETERS

    for strategy in ("rate", "swing"):
        settings = PARAMETERS.settings({"lock_strategy": strategy})
        run = closed_loop.run("lyapunov", settings, 0.05)
        assert run.status == "ok" or run.t.size, run.status


def controller() -> None:
    """The controller kernels as controller_node calls them: a ControllerCore fed by hand."""
    from dock_controller.controller_core import ControllerCore
    from dock_controller.controller_settings import PARAMETERS

    core = ControllerCore(PARAMETERS.settings({"mode": "skyhook"}))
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
    return sim_warmup.main(argv, STAGES)


if __name__ == "__main__":
    sys.exit(main())
