"""Contact metrics of a docking run from refined samples (pure; paper Section 6).

One definition for every path: the passive docking experiment
(:func:`dock_sim.docking_experiment.simulate_docking`, each episode re-integrated with
1 µs samples) and the closed loop (:func:`dock_sim.rollout.rollout`: every control
period with contact replayed from its start with the same samples) compute the
contact force, its moment about the tip and its normal (IMPACT) part with
:func:`contact_samples`, and summarise episodes with :func:`summary`. The 10 ms means
on ``/dock/load`` (what a bag holds) are a different, coarser quantity and are not
used for these metrics.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit
from numpy.typing import NDArray

from dock_common import paper_tables as P
from dock_sim.attitude import quat_to_matrix
from dock_sim.contact import normal_component
from dock_sim.docking_model import contact_state
from dock_sim.kane_model import generalised_forces, make_workspace, tip_positions
from dock_sim.packed import body_of

Array = NDArray[np.float64]
#: One episode: (start [s], end [s], peak |force| [N], peak |torque| [N·m], peak normal [N]).
Episode = tuple[float, float, float, float, float]


@njit(cache=True)
def contact_history(states, extra, body, stiffness, damping):
    """(depth (S,), force on the target (S, 3), contact point (S, 3)) of docking states."""
    ws = make_workspace()
    n = states.shape[0]
    depth = np.empty(n)
    force = np.empty((n, 3))
    point = np.empty((n, 3))
    wrench = np.zeros(6)
    for i in range(n):
        generalised_forces(states[i], wrench, body, stiffness, damping, ws)
        depth[i] = contact_state(states[i], extra, ws, force[i], point[i])
        if depth[i] <= 0.0:
            force[i, :] = 0.0
    return depth, force, point


def normal_force(states: Array, force: Array, point: Array, probe_offset: Array) -> Array:
    """(S,) normal (IMPACT) part of the contact force on the target [N]."""
    centre = states[:, 23:26] + quat_to_matrix(states[:, 26:30]) @ probe_offset
    return normal_component(force, centre, point)


def contact_samples(
    states: Array,
    extra: Array,
    probe_offset: Array,
    mechanism: P.MechanismParameters,
    stiffness: Array,
    damping: Array,
) -> tuple[Array, Array, Array, Array]:
    """(depth (S,), force (S, 3) on the target, torque (S, 3) of the force on the plate
    about the tip of segment 5, normal part (S,)) of docking states (S, 37)."""
    body = body_of(mechanism)
    depth, force, point = contact_history(states, extra, body, stiffness, damping)
    tip = tip_positions(np.ascontiguousarray(states[:, :23]), body)
    torque = np.cross(point - tip, -force)
    return depth, force, torque, normal_force(states, force, point, probe_offset)


def episodes(
    t: Array, force: Array, torque: Array, normal: Array, dt: float, merge_gap: float = 1e-4
) -> list[Episode]:
    """The contact episodes of samples ``dt`` apart: runs of non-zero force, runs
    separated by less than ``merge_gap`` [s] joined (the docking experiment's 0.1 ms
    detection grid), each from its first sample with contact to its last + dt."""
    f = np.linalg.norm(force, axis=1)
    on = np.nonzero(f > 0.0)[0]
    if on.size == 0:
        return []
    breaks = np.nonzero(np.diff(t[on]) > merge_gap + 0.5 * dt)[0]
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [on.size - 1]])
    tn = np.linalg.norm(torque, axis=1)
    out: list[Episode] = []
    for a, b in zip(starts, ends, strict=True):
        sel = slice(int(on[a]), int(on[b]) + 1)
        out.append(
            (
                float(t[on[a]]),
                float(t[on[b]] + dt),
                float(f[sel].max()),
                float(tn[sel].max()),
                float(normal[sel].max()),
            )
        )
    return out


def summary(refined: Sequence[Episode]) -> dict[str, float | int | None]:
    """The contact metrics of a run's episodes (SI), as ``dock simulate`` prints them."""
    eps = list(refined)
    return {
        "contact_duration_s": float(sum(e[1] - e[0] for e in eps)),
        "contact_episodes": len(eps),
        "first_contact_s": float(eps[0][0]) if eps else None,
        "contact_span_s": float(eps[-1][1] - eps[0][0]) if eps else 0.0,
        "peak_contact_force_n": float(max((e[2] for e in eps), default=0.0)),
        "peak_normal_force_n": float(max((e[4] for e in eps), default=0.0)),
        "peak_contact_torque_nm": float(max((e[3] for e in eps), default=0.0)),
    }
