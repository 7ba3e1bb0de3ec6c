"""Input limits of the suite: the loads, springs and dampers a run may be given (SI).

One place for the bounds that StartScenario, the sim_node parameters, OptimizeStiffness
and ``dock simulate`` check before they start work, so that a request which cannot be
simulated in reasonable time is refused with a reason naming the field instead of
blocking a node or running for hours.

* Loads: every force component within ``MAX_FORCE`` (10 kN, 100 × the paper's Section 5.1
  pulse), every torque component within ``MAX_TORQUE`` (10 kN·m), a pulse lasting from
  ``MIN_PULSE_DURATION`` (10 µs; the shortest step the integrator is asked to resolve,
  ten times rk4's smallest allowed step) to ``MAX_PULSE_DURATION`` (1 h).
* Runs: from ``MIN_RUN_DURATION`` (10 µs) to ``MAX_RUN_DURATION`` (1 h) of simulated
  time, at most ``MAX_RUN_SAMPLES`` (10⁶) output samples (:func:`check_run_length`).
* Springs and dampers: finite, non-negative, and slow enough to integrate: the
  fastest joint time scale, min over the joints of the natural period 2π·sqrt(I/K) and
  the damping time I/B, with I the joint's effective inertia 1/(J⁻¹)_ii at the initial
  state (eq. 17: the other coordinates free, the smallest inertia the joint can show),
  must be at least ``MIN_TIME_SCALE`` (10 µs). The paper's springs and dampers
  (Tables 3, 6) have time scales of about 0.1 s to a few s; 10 µs asks dopri5 for
  more than 10⁵ steps per simulated second.
* Mechanism (Table 2 parameters): lengths |d_k|, |r_k| within ``MAX_LENGTH`` (100 m; the
  paper's longest is d_1 = 6.71 m), masses and inertias positive and at most ``MAX_MASS``
  (10⁶ kg) and ``MAX_INERTIA`` (10⁷ kg·m²), and a mass matrix J at the initial state
  (eq. 17) that is finite, positive definite and conditioned well enough to solve
  (condition number at most ``MAX_MASS_MATRIX_CONDITION``, 10¹²; the paper's is about
  5·10³): otherwise every step fails with "mass matrix not positive definite".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dock_common.paper_tables import TABLE2, MechanismParameters
from dock_sim import layout as L

MAX_FORCE = 1.0e4
"""Largest |force component| of a collision load [N] (100 × Section 5.1's 100 N)."""
MAX_TORQUE = 1.0e4
"""Largest |torque component| of a collision load [N·m] (100 × Section 5.1's 100 N·m)."""
MIN_PULSE_DURATION = 1.0e-5
"""Shortest pulse [s]."""
MAX_PULSE_DURATION = 3600.0
"""Longest pulse [s]."""
MIN_TIME_SCALE = 1.0e-5
"""Shortest joint natural period or damping time [s] a spring/damper set may give."""

MAX_LENGTH = 100.0
"""Largest |d_k|, |r_k| of a mechanism [m]."""
MAX_MASS = 1.0e6
"""Largest segment mass [kg]."""
MAX_INERTIA = 1.0e7
"""Largest principal inertia of a segment [kg·m²]."""
MAX_MASS_MATRIX_CONDITION = 1.0e12
"""Largest condition number of the mass matrix J at the initial state: beyond it a
float64 solve of J·ẏ = f keeps fewer than 4 significant digits."""

JOINT_NAMES = ("Gyro-X", "Gyro-Y", "Gyro-Z", "Slide-Z")
_JOINT_SPEEDS = (
    L.I_GYRO_RATE - L.I_Y,
    L.I_GYRO_RATE - L.I_Y + 1,
    L.I_GYRO_RATE - L.I_Y + 2,
    L.I_SLIDE_RATE - L.I_Y,
)


def check_load(force: Sequence[float], torque: Sequence[float], duration: float) -> str | None:
    """Why a pulse of ``force`` [N], ``torque`` [N·m] for ``duration`` [s] is refused,
    as "<field>: <reason>", or None."""
    for name, values, limit, unit in (
        ("force", force, MAX_FORCE, "N"),
        ("torque", torque, MAX_TORQUE, "N*m"),
    ):
        v = [float(x) for x in values]
        if not all(math.isfinite(x) for x in v):
            return f"{name}: must be finite, got {v}"
        if any(abs(x) > limit for x in v):
            return f"{name}: each component must be within +-{limit:g} {unit}, got {v}"
    d = float(duration)
    if not (math.isfinite(d) and MIN_PULSE_DURATION <= d <= MAX_PULSE_DURATION):
        return f"duration: must be in [{MIN_PULSE_DURATION:g}, {MAX_PULSE_DURATION:g}] s, got {d:g}"
    return None


MIN_RUN_DURATION = MIN_PULSE_DURATION
"""Shortest simulated run [s] (the shortest pulse: nothing shorter is resolved)."""
MAX_RUN_DURATION = 3600.0
"""Longest simulated run [s] (1 h)."""
MAX_RUN_SAMPLES = 1_000_000
"""Most output samples of one run (duration / sample interval)."""


def check_run_length(
    duration: float, sample: float, names: tuple[str, str] = ("duration", "sample")
) -> str | None:
    """Why a run of ``duration`` [s] sampled every ``sample`` [s] is refused, as
    "<field>: <reason>" with the field names ``names``, or None.

    The duration lies in [MIN_RUN_DURATION, MAX_RUN_DURATION], the sample interval is
    positive, at most the duration, and gives at most MAX_RUN_SAMPLES samples.
    """
    dname, sname = names
    d, s = float(duration), float(sample)
    if not (math.isfinite(d) and MIN_RUN_DURATION <= d <= MAX_RUN_DURATION):
        return f"{dname}: must be in [{MIN_RUN_DURATION:g}, {MAX_RUN_DURATION:g}] s, got {d:g}"
    if not (math.isfinite(s) and s > 0.0):
        return f"{sname}: must be > 0 s, got {s:g}"
    if s > d:
        return f"{sname}: {s:g} s is longer than the {dname} {d:g} s"
    if d / s > MAX_RUN_SAMPLES:
        return (
            f"{sname}: {s:g} s over {d:g} s is {d / s:.3g} samples, above the limit "
            f"{MAX_RUN_SAMPLES:g}; use {d / MAX_RUN_SAMPLES:.3g} s or more"
        )
    return None


@lru_cache(maxsize=8)
def _joint_inertias(mass: tuple, inertia: tuple, d: tuple, r: tuple) -> tuple[float, ...]:
    from dock_sim.kane_model import mass_matrix
    from dock_sim.packed import Body
    from dock_sim.simulation import zero_state

    def arr(v: tuple, shape: tuple[int, ...]) -> NDArray[np.float64]:
        return np.ascontiguousarray(np.array(v, dtype=float).reshape(shape))

    body = Body(arr(mass, (5,)), arr(inertia, (5, 3)), arr(d, (5, 3)), arr(r, (5, 3)))
    inv = np.linalg.inv(mass_matrix(zero_state(), body))
    return tuple(1.0 / float(inv[i, i]) for i in _JOINT_SPEEDS)


def check_mass_matrix(mechanism: MechanismParameters) -> str | None:
    """Why the model cannot integrate ``mechanism``, or None: its mass matrix J at the
    initial state (eq. 17) must be finite, positive definite and have a condition number
    of at most MAX_MASS_MATRIX_CONDITION."""
    from dock_sim.kane_model import mass_matrix
    from dock_sim.packed import Body
    from dock_sim.simulation import zero_state

    def arr(a: ArrayLike) -> NDArray[np.float64]:
        return np.ascontiguousarray(np.asarray(a, dtype=float))

    body = Body(arr(mechanism.mass), arr(mechanism.inertia), arr(mechanism.d), arr(mechanism.r))
    with np.errstate(all="ignore"):
        j = mass_matrix(zero_state(), body)
        if not np.all(np.isfinite(j)):
            return "the mass matrix J at the initial state is not finite"
        eig = np.linalg.eigvalsh(0.5 * (j + j.T))
    if eig[0] <= 0.0:
        return "the mass matrix J at the initial state is not positive definite"
    condition = float(eig[-1] / eig[0])
    if condition > MAX_MASS_MATRIX_CONDITION:
        return (
            f"the mass matrix J at the initial state has condition number {condition:.3g}, "
            f"above {MAX_MASS_MATRIX_CONDITION:g} (too ill-conditioned to integrate)"
        )
    return None


def joint_inertias(mechanism: MechanismParameters = TABLE2) -> NDArray[np.float64]:
    """Effective inertia of each joint, 1/(J⁻¹)_ii at the initial state [kg·m² ×3, kg]."""

    def key(a: ArrayLike) -> tuple:
        return tuple(np.asarray(a, dtype=float).reshape(-1).tolist())

    return np.array(
        _joint_inertias(
            key(mechanism.mass), key(mechanism.inertia), key(mechanism.d), key(mechanism.r)
        )
    )


def joint_time_scales(
    stiffness: ArrayLike, damping: ArrayLike, mechanism: MechanismParameters = TABLE2
) -> NDArray[np.float64]:
    """(4,) min(2π·sqrt(I/K), I/B) per joint [s] (inf for K = B = 0)."""
    k = np.asarray(stiffness, dtype=float).reshape(4)
    b = np.asarray(damping, dtype=float).reshape(4)
    inertia = joint_inertias(mechanism)
    with np.errstate(divide="ignore"):
        period = np.where(k > 0, 2.0 * np.pi * np.sqrt(inertia / np.where(k > 0, k, 1.0)), np.inf)
        decay = np.where(b > 0, inertia / np.where(b > 0, b, 1.0), np.inf)
    return np.minimum(period, decay)


def check_joints(
    name: str,
    values: Sequence[float],
    *,
    stiffness: Sequence[float] | None = None,
    damping: Sequence[float] | None = None,
    mechanism: MechanismParameters = TABLE2,
) -> str | None:
    """Why spring or damper ``values`` (field ``name``) are refused, or None.

    ``values`` are checked for 4 finite non-negative entries, then, with the other
    of stiffness/damping (the one not given is taken as ``values``), for the joint
    time scale limit ``MIN_TIME_SCALE``.
    """
    v = [float(x) for x in values]
    if len(v) != 4:
        return f"{name}: needs 4 values ({', '.join(JOINT_NAMES)}), got {len(v)}"
    if not all(math.isfinite(x) for x in v):
        return f"{name}: values must be finite, got {v}"
    if any(x < 0 for x in v):
        return f"{name}: values must be >= 0, got {v}"
    k = v if stiffness is None else [float(x) for x in stiffness]
    b = v if damping is None else [float(x) for x in damping]
    scales = joint_time_scales(k, b, mechanism)
    i = int(np.argmin(scales))
    if scales[i] < MIN_TIME_SCALE:
        return (
            f"{name}: {JOINT_NAMES[i]} {v[i]:.6g} gives a joint time scale of "
            f"{scales[i]:.3g} s, below the limit {MIN_TIME_SCALE:g} s "
            "(natural period 2*pi*sqrt(I/K) or damping time I/B)"
        )
    return None


def fastest_time_scale(
    stiffness: ArrayLike, damping: ArrayLike, mechanism: MechanismParameters = TABLE2
) -> float:
    """The smallest joint time scale [s] (see :func:`joint_time_scales`)."""
    return float(np.min(joint_time_scales(stiffness, damping, mechanism)))
