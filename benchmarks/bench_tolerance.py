"""Accuracy of the optimiser's integrator setting (dock_controller.fitness.OPTIMISER_OPTIONS).

Run: ``source scripts/env.sh && python benchmarks/bench_tolerance.py``. Joint peaks of
128 stiffness sets (seed 3: 64 uniform in the default search box, 64 within ×0.8..1.25
of the min-fitness set; Section 5.1 case, 50 s) at each candidate setting against
DOP853 at rtol 1e-11: the largest and the 99th-percentile relative error, the CPU
time per simulation (both cores), and the mean accepted and rejected steps and
right-hand-side evaluations per simulation.
"""

from __future__ import annotations

import os
import time

import numpy as np

from dock_common import paper_tables as P
from dock_controller.fitness import DEFAULT_LOWER_BOUND, DEFAULT_UPPER_BOUND
from dock_sim.simulation import IntegratorOptions, simulate_batch


def main() -> int:
    print(f"bench_tolerance: load average {os.getloadavg()[0]:.2f} at start")
    rng = np.random.default_rng(3)
    lo, hi = DEFAULT_LOWER_BOUND, DEFAULT_UPPER_BOUND
    ks = np.vstack(
        [
            lo + rng.uniform(size=(64, 4)) * (hi - lo),
            P.STIFFNESS_MIN_FITNESS * rng.uniform(0.8, 1.25, size=(64, 4)),
        ]
    )
    ref = simulate_batch(
        ks,
        P.DAMPING_TABLE3,
        None,
        50.0,
        options=IntegratorOptions(method="dop853", rtol=1e-11, atol=1e-13),
    )
    for method, rtol in (("dopri5", 3e-7), ("dop853", 1e-5), ("dop853", 3e-6), ("dop853", 1e-6)):
        opt = IntegratorOptions(method=method, rtol=rtol, atol=rtol * 1e-2)
        simulate_batch(ks[:2], P.DAMPING_TABLE3, None, 0.1, options=opt)  # compile/load
        t = time.process_time()
        r = simulate_batch(ks, P.DAMPING_TABLE3, None, 50.0, options=opt)
        cpu = time.process_time() - t
        rel = np.abs(r.peaks / ref.peaks - 1.0)
        print(
            f"{method} rtol {rtol:g} atol {rtol * 1e-2:g}: peak error max {rel.max():.2e} "
            f"relative, 99th percentile {np.quantile(rel, 0.99):.2e}; "
            f"{1e3 * cpu / len(ks):.1f} ms CPU per simulation, {r.steps.mean():.0f} steps "
            f"+ {r.rejected.mean():.0f} rejected, {r.evaluations.mean():.0f} evaluations"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
