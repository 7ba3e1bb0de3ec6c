"""The packed model the numba kernel takes: a few named tuples instead of long argument lists.

numba compiles ``typing.NamedTuple`` classes as records with named, typed fields, so
the kernel reads ``body.mass`` or ``opts.rtol`` and its signatures stay short:

* :class:`Body` — Table 2 rigid-body parameters (from :class:`MechanismParameters`);
* :class:`Joints` — joint stiffness K and damping B, (4,) for one system or (B, 4)
  with the batch axis first;
* :class:`Load` — the piecewise-linear external wrench (:class:`dock_sim.loads.LoadSchedule`);
* :class:`Model` — body, model kind (mechanism or docking) and the ``extra``
  parameter vector (layout in :mod:`dock_sim.layout`);
* :class:`Options` — integrator settings;
* :class:`Record` — what an integration writes besides the state: samples, joint
  peaks and step statistics;
* :class:`Workspace` — the scratch arrays of one right-hand-side evaluation.

Adding a model field means adding it to one of these tuples and to the function
that builds it here; every kernel signature stays as it is. Keep the field types
stable (float64 arrays, ``int`` and ``float`` scalars): each distinct type
combination is a separate numba compilation.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from dock_common.paper_tables import MechanismParameters


class Body(NamedTuple):
    """Paper Table 2, SI: mass (5,), inertia (5, 3), d (5, 3), r (5, 3)."""

    mass: np.ndarray
    inertia: np.ndarray
    d: np.ndarray
    r: np.ndarray


class Joints(NamedTuple):
    """Joint springs and dampers (eq. 13): stiffness and damping, (4,) or (B, 4)."""

    stiffness: np.ndarray
    damping: np.ndarray


class Load(NamedTuple):
    """Load segments: t0, t1 (L,) [s]; w0, w1 (L, 6) wrench at each end [N, N·m]."""

    t0: np.ndarray
    t1: np.ndarray
    w0: np.ndarray
    w1: np.ndarray


class Model(NamedTuple):
    """What is integrated: the body, KIND_MECHANISM or KIND_DOCKING, and ``extra``."""

    body: Body
    kind: int
    extra: np.ndarray


class Options(NamedTuple):
    """Integrator settings (see :class:`dock_sim.simulation.IntegratorOptions`).

    h_init ≤ 0 selects the first step automatically; h_max bounds every step.
    """

    method: int
    rtol: float
    atol: float
    dt: float
    h_init: float
    max_steps: int
    h_max: float


class Record(NamedTuple):
    """Outputs of one system: sample_times (S,), samples (S, n) out, peaks and
    peak_times (4,) in/out running joint peaks, info (INFO_SIZE = 6,) out
    (dock_sim.integrator.INFO_*: accepted and rejected steps, last step size, time
    reached, right-hand-side evaluations, steps that used the dense output; for a batch
    info[:, INFO_STEP] is also in: each system's first step). With a batch axis first
    for a batch (sample_times shared)."""

    sample_times: np.ndarray
    samples: np.ndarray
    peaks: np.ndarray
    peak_times: np.ndarray
    info: np.ndarray


class Workspace(NamedTuple):
    """Scratch of one derivative evaluation (built by ``kane_model.make_workspace``)."""

    J: np.ndarray  # (10, 10) mass matrix J(x) of eq. (17)
    f: np.ndarray  # (10,) generalised forces minus bias, f of eq. (17)
    Jr: np.ndarray  # (7, 7) J with the base translation eliminated, then its Cholesky factor
    fr: np.ndarray  # (7,) its right-hand side, then ẏ1..ẏ6, ẏ10
    rot: np.ndarray  # (5, 3, 3) A_k
    omega: np.ndarray  # (5, 3) angular velocities
    pos: np.ndarray  # (6, 3) centroids and tip relative to the base origin
    gyro: np.ndarray  # (3,) the gyro point A_1 d_1 relative to the base origin
    W: np.ndarray  # (5, 3, 10) partial angular velocities (eq. 8; segment_kinematics only)
    V: np.ndarray  # (5, 3, 10) partial linear velocities of the centroids (eq. 12; idem)
    Vtip: np.ndarray  # (3, 10) partial linear velocity of the tip of segment 5 (idem)
    lam: np.ndarray  # (4,) lock reactions (see kane_model.solve_accelerations)


def body_of(mechanism: MechanismParameters) -> Body:
    """The :class:`Body` of a :class:`MechanismParameters` (contiguous float64 arrays)."""
    c = np.ascontiguousarray
    return Body(
        c(mechanism.mass, dtype=float),
        c(mechanism.inertia, dtype=float),
        c(mechanism.d, dtype=float),
        c(mechanism.r, dtype=float),
    )


def load_of(schedule: object) -> Load:
    """The :class:`Load` of a :class:`dock_sim.loads.LoadSchedule`."""
    c = np.ascontiguousarray
    return Load(
        c(schedule.t0, dtype=float),
        c(schedule.t1, dtype=float),  # type: ignore[attr-defined]
        c(schedule.w0, dtype=float),
        c(schedule.w1, dtype=float),
    )  # type: ignore[attr-defined]


def options(
    method: int,
    rtol: float,
    atol: float,
    dt: float,
    max_steps: int,
    h_init: float = -1.0,
    h_max: float = np.inf,
) -> Options:
    """An :class:`Options` with the field types fixed (one numba compilation)."""
    return Options(
        int(method),
        float(rtol),
        float(atol),
        float(dt),
        float(h_init),
        int(max_steps),
        float(h_max),
    )
