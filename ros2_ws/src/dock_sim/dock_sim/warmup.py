"""Compile every numba kernel of dock_sim into its on-disk cache (``python -m dock_sim.warmup``).

Run by scripts/setup.sh after a build, so that the first simulation a node or a
test runs does not pay the compile time (about a minute on this machine).
"""

from __future__ import annotations

import time

import numpy as np

from dock_common import paper_tables as P
from dock_sim.devices import DeviceSimulator
from dock_sim.docking_experiment import simulate_docking
from dock_sim.integrator import STATUS_OK
from dock_sim.loads import LoadSchedule
from dock_sim.simulation import IntegratorOptions, Simulator, simulate, simulate_batch


def main() -> int:
    t0 = time.perf_counter()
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
    print(f"dock_sim kernels compiled and cached in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
