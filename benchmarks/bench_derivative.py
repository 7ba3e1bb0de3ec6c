"""Cost of one right-hand-side evaluation of the Kane model and of its parts.

Run: ``source scripts/env.sh && python benchmarks/bench_derivative.py``. One thread;
each figure is the best of 3 loops of 200,000 evaluations at a state of the Section
5.1 case at t = 5 s (CPU time of this process, so other load on the machine inflates
it less than wall time would).
"""

from __future__ import annotations

import os
import time

import numpy as np
from numba import njit

from dock_sim import parameters as P
from dock_sim.kane_model import (
    _cholesky_solve,
    derivative,
    make_workspace,
    mass_matrix_and_bias,
    segment_kinematics,
)
from dock_sim.packed import body_of
from dock_sim.simulation import simulate


@njit
def _derivative(n, state, body, k, b):
    ws = make_workspace()
    out = np.empty(state.shape[0])
    wrench = np.zeros(6)
    for _ in range(n):
        state[4] += 1e-12
        derivative(state, wrench, body, k, b, out, ws)
    return out[11]


@njit
def _mass_matrix(n, state, body):
    ws = make_workspace()
    for _ in range(n):
        state[4] += 1e-12
        mass_matrix_and_bias(state, body, ws)
    return ws.J[0, 0]


@njit
def _kinematics(n, state, body):
    ws = make_workspace()
    for _ in range(n):
        state[4] += 1e-12
        segment_kinematics(state, body, ws)
    return ws.V[0, 0, 0]


@njit
def _cholesky(n, state, body):
    ws = make_workspace()
    mass_matrix_and_bias(state, body, ws)
    J0, f0 = ws.J.copy(), ws.f.copy()
    acc = 0.0
    for _ in range(n):
        ws.J[:] = J0
        ws.f[:] = f0
        _cholesky_solve(ws.J, ws.f)
        acc += ws.f[0]
    return acc


def main() -> int:
    print(f"bench_derivative: load average {os.getloadavg()[0]:.2f} at start")
    state = simulate(P.STIFFNESS_MIN_FITNESS, P.DAMPING_TABLE3, None, 5.0).state[-1].copy()
    body = body_of(P.TABLE2)
    k, b = P.STIFFNESS_MIN_FITNESS.copy(), P.DAMPING_TABLE3.copy()
    n = 200_000
    for name, fn, args in (
        ("derivative (J, f, Cholesky solve, kinematics)", _derivative, (state, body, k, b)),
        ("  mass_matrix_and_bias (J and bias)", _mass_matrix, (state, body)),
        ("    segment_kinematics (eq. 2-12)", _kinematics, (state, body)),
        ("  10x10 Cholesky solve (+ copy of J, f)", _cholesky, (state, body)),
    ):
        fn(10, *args)
        best = np.inf
        for _ in range(3):
            t = time.process_time()
            fn(n, *args)
            best = min(best, time.process_time() - t)
        print(f"{name:48s} {best / n * 1e6:6.3f} µs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
