"""Signals of a run: peaks, sample gaps, odometry rotation, lock events (pure numpy).

Settling, rest and capture times are defined once, in :mod:`dock_sim.response_times`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dock_common.rotation import rotate
from dock_common.units import JOINT_NAMES

FloatArray = NDArray[np.float64]

#: DamperState.LOCK_* values by code (released 0 .. slipping 3).
LOCK_NAMES = ("released", "engaging", "engaged", "slipping")

#: A spacing of more than this many nominal sample periods is a gap (messages lost).
GAP_FACTOR = 3.0


@dataclass(frozen=True)
class Peak:
    """The largest |x| of a signal: its magnitude, when, and the signed value there."""

    value: float
    time: float
    signed: float


def _as_series(t: ArrayLike, x: ArrayLike) -> tuple[FloatArray, FloatArray]:
    t = np.asarray(t, dtype=float).reshape(-1)
    x = np.asarray(x, dtype=float).reshape(-1)
    if t.shape != x.shape:
        raise ValueError(f"t and x must have the same length, got {t.size} and {x.size}")
    return t, x


def peak(t: ArrayLike, x: ArrayLike, t_from: float | None = None) -> Peak | None:
    """Largest |x| over the samples with t ≥ ``t_from`` (all if None); None if there are none.

    NaN samples are ignored; on ties the earliest sample wins.
    """
    t, x = _as_series(t, x)
    keep = np.isfinite(x) & (np.ones_like(t, dtype=bool) if t_from is None else t >= t_from)
    if not keep.any():
        return None
    t, x = t[keep], x[keep]
    i = int(np.argmax(np.abs(x)))
    return Peak(float(abs(x[i])), float(t[i]), float(x[i]))


def nominal_period(t: ArrayLike) -> float:
    """The median sample spacing of ``t`` [s] (0 for fewer than two samples)."""
    t = np.asarray(t, dtype=float).reshape(-1)
    if t.size < 2:
        return 0.0
    d = np.diff(t)
    d = d[d > 0]
    return float(np.median(d)) if d.size else 0.0


def find_gaps(
    t: ArrayLike, factor: float = GAP_FACTOR, period: float | None = None
) -> list[tuple[float, float]]:
    """Stretches without samples: (last time before, first time after) for every spacing
    longer than ``factor`` × ``period`` (default: the median spacing of ``t``)."""
    t = np.asarray(t, dtype=float).reshape(-1)
    dt = nominal_period(t) if period is None else float(period)
    if t.size < 2 or dt <= 0:
        return []
    idx = np.flatnonzero(np.diff(t) > factor * dt)
    return [(float(t[i]), float(t[i + 1])) for i in idx]


def break_gaps(
    t: ArrayLike, y: ArrayLike, factor: float = GAP_FACTOR
) -> tuple[FloatArray, FloatArray]:
    """``t``, ``y`` with a NaN row inserted in every gap of :func:`find_gaps`, so that a
    line plot shows missing data as a break rather than a straight line across it."""
    t = np.asarray(t, dtype=float).reshape(-1)
    y = np.asarray(y, dtype=float)
    dt = nominal_period(t)
    if t.size < 2 or dt <= 0:
        return t, y
    idx = np.flatnonzero(np.diff(t) > factor * dt) + 1
    if idx.size == 0:
        return t, y
    nan_row = np.full((idx.size, *y.shape[1:]), np.nan)
    return (np.insert(t, idx, 0.5 * (t[idx - 1] + t[idx])), np.insert(y, idx, nan_row, axis=0))


#: R(q)·v for unit quaternions q = (w, x, y, z) (..., 4) and vectors v (..., 3): with q the
#: base orientation of the odometry, a twist in base_link axes in inertial axes (the
#: inverse of sim_node's A_1ᵀ). The one implementation is dock_common.rotation.rotate.
quat_rotate = rotate


@dataclass(frozen=True)
class LockEvent:
    """A clutch/brake state change of one joint at ``time`` [s]."""

    time: float
    joint: str
    before: str
    after: str


def lock_name(value: float) -> str:
    """The name of a DamperState.LOCK_* value ("unknown" for NaN)."""
    if not np.isfinite(value):
        return "unknown"
    k = int(value)
    return LOCK_NAMES[k] if 0 <= k < len(LOCK_NAMES) else f"state {k}"


def lock_events(
    t: ArrayLike, states: ArrayLike, joints: Sequence[str] = JOINT_NAMES
) -> list[LockEvent]:
    """Every change of the lock state (DamperState.LOCK_* values) of each joint, in time order.

    Args:
        t: (N,) sample times [s].
        states: (N, J) lock states; NaN = unknown (never an event by itself).
        joints: the J joint names.
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    if t.size == 0:
        return []
    s = np.asarray(states, dtype=float).reshape(t.size, -1)
    events: list[LockEvent] = []
    for j in range(s.shape[1]):
        col = s[:, j]
        known = np.flatnonzero(np.isfinite(col))
        for a, b in zip(known[:-1], known[1:], strict=True):
            if col[b] != col[a]:
                events.append(
                    LockEvent(float(t[b]), joints[j], lock_name(col[a]), lock_name(col[b]))
                )
    events.sort(key=lambda e: (e.time, joints.index(e.joint) if e.joint in joints else 0))
    return events
