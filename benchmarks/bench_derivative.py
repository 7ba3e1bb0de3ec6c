"""Cost of one right-hand-side evaluation of the Kane model and of its parts.

Run: ``source scripts/env.sh && python benchmarks/bench_derivative.py``. One thread;
each figure is the best of 3 loops of 200,000 evaluations at a state of the Section
5.1 case at t = 5 s (CPU time of this process, so other load on the machine inflates
it less than wall time would).

The parts are timed as separate calls; inside ``derivative`` they are inlined into
one function, so the parts add up to more than the whole. ``segment_kinematics``
(the partial velocities V_k, W_k of eq. 8 and 12) is not on the right-hand side's
path; analysis code (momenta, geometry) uses it.
"""

from __future__ import annotations

import os
import time

import numpy as np
from numba import njit

from dock_common import paper_tables as P
from dock_sim.kane_model import (
    NO_LOCK,
    derivative,
    generalised_forces,
    make_workspace,
    mass_matrix_and_bias,
    segment_kinematics,
    solve_accelerations,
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
def _forces(n, state, body, k, b):
    ws = make_workspace()
    wrench = np.zeros(6)
    for _ in range(n):
        state[4] += 1e-12
        generalised_forces(state, wrench, body, k, b, ws)
    return ws.f[0]


@njit
def _solve(n, state, body, k, b):
    ws = make_workspace()
    out = np.empty(state.shape[0])
    generalised_forces(state, np.zeros(6), body, k, b, ws)
    for _ in range(n):
        ws.f[0] += 1e-12  # ws.J and ws.f are inputs only: the same system every time
        solve_accelerations(state, NO_LOCK, ws, out, 0.0, 0.0)
    return out[11]


@njit
def _kinematics(n, state, body):
    ws = make_workspace()
    for _ in range(n):
        state[4] += 1e-12
        segment_kinematics(state, body, ws)
    return ws.V[0, 0, 0]


def main() -> int:
    print(f"bench_derivative: load average {os.getloadavg()[0]:.2f} at start")
    state = simulate(P.STIFFNESS_MIN_FITNESS, P.DAMPING_TABLE3, None, 5.0).state[-1].copy()
    body = body_of(P.TABLE2)
    k, b = P.STIFFNESS_MIN_FITNESS.copy(), P.DAMPING_TABLE3.copy()
    n = 200_000
    for name, fn, args in (
        ("derivative (kinematics, J, f, solve)", _derivative, (state, body, k, b)),
        ("  generalised_forces (J, f = Q - bias)", _forces, (state, body, k, b)),
        ("    mass_matrix_and_bias (kinematics, J, bias)", _mass_matrix, (state, body)),
        ("  solve_accelerations (7x7 Schur + Cholesky)", _solve, (state, body, k, b)),
        ("segment_kinematics (analysis: + V_k, W_k)", _kinematics, (state, body)),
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
