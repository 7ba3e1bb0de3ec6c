"""The base's motion relative to the whole mechanism after a collision.

Settling, rest and capture times are defined once, in :mod:`dock_sim.response_times`;
the settling of the base's relative motion below uses that definition.

* base relative motion: after a collision the system keeps its angular momentum, so
  the base never stops; what settles is the difference between the base's angular
  velocity and ω_rigid = I_sys⁻¹·H, the angular velocity the whole system would have
  as one rigid body (I_sys its inertia about the common centroid, H its angular
  momentum about that centroid).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from dock_common.paper_tables import TABLE2, MechanismParameters
from dock_sim.kane_model import make_workspace, segment_kinematics
from dock_sim.packed import body_of
from dock_sim.response_times import SETTLING_FRACTION, SETTLING_HOLD_S, settling_time


@njit(cache=True)
def _rigid_rates(states, body):
    n = states.shape[0]
    out = np.empty((n, 3))
    mass, inertia = body.mass, body.inertia
    ws = make_workspace()
    rot, V, pos, omega = ws.rot, ws.V, ws.pos, ws.omega
    for s in range(n):
        st = states[s]
        segment_kinematics(st, body, ws)
        y = st[11:21]
        total = mass.sum()
        cm = np.zeros(3)
        vcm = np.zeros(3)
        vel = np.zeros((5, 3))
        for k in range(5):
            for i in range(3):
                acc = 0.0
                for c in range(10):
                    acc += V[k, i, c] * y[c]
                vel[k, i] = acc
                cm[i] += mass[k] * pos[k, i] / total
                vcm[i] += mass[k] * acc / total
        Isys = np.zeros((3, 3))
        H = np.zeros(3)
        for k in range(5):
            rk = pos[k] - cm
            vk = vel[k] - vcm
            Rk = rot[k]
            for i in range(3):
                for j in range(3):
                    acc = 0.0
                    for m in range(3):
                        acc += Rk[i, m] * inertia[k, m] * Rk[j, m]
                    Isys[i, j] += acc - mass[k] * rk[i] * rk[j]
                Isys[i, i] += mass[k] * (rk[0] ** 2 + rk[1] ** 2 + rk[2] ** 2)
            Ik = np.zeros((3, 3))
            for i in range(3):
                for j in range(3):
                    for m in range(3):
                        Ik[i, j] += Rk[i, m] * inertia[k, m] * Rk[j, m]
            for i in range(3):
                for j in range(3):
                    H[i] += Ik[i, j] * omega[k, j]
            H[0] += mass[k] * (rk[1] * vk[2] - rk[2] * vk[1])
            H[1] += mass[k] * (rk[2] * vk[0] - rk[0] * vk[2])
            H[2] += mass[k] * (rk[0] * vk[1] - rk[1] * vk[0])
        out[s] = np.linalg.solve(Isys, H)
    return out


def rigid_body_rate(
    states: NDArray[np.float64], mechanism: MechanismParameters = TABLE2
) -> NDArray[np.float64]:
    """ω_rigid = I_sys⁻¹·H (S, 3) for mechanism states (S, ≥23) [rad/s, inertial]."""
    m = mechanism
    s = np.ascontiguousarray(np.asarray(states, dtype=float)[:, :23])
    return _rigid_rates(s, body_of(m))


def base_relative_settling(
    t: NDArray[np.float64],
    states: NDArray[np.float64],
    fraction: float = SETTLING_FRACTION,
    mechanism: MechanismParameters = TABLE2,
    hold: float = SETTLING_HOLD_S,
) -> tuple[float | None, NDArray[np.float64]]:
    """The settling time (:func:`dock_sim.response_times.settling_time`) of
    |ω_base − ω_rigid|, None if not settled, and that difference (S,) [rad/s]."""
    diff = np.linalg.norm(np.asarray(states)[:, 11:14] - rigid_body_rate(states, mechanism), axis=1)
    return settling_time(t, diff, fraction, hold=hold), diff
