"""External collision loads on segment 5: pulses and arbitrary time functions.

A load is a force at the tip of segment 5 and a torque on segment 5, both in the
inertial frame (paper Section 5.1, Fig. 8), given as a list of segments on which
the 6-vector wrench [Fx, Fy, Fz, Mx, My, Mz] varies linearly in time; outside every
segment it is zero. A rectangular pulse is one constant segment; any time function
is sampled into contiguous linear segments. The integrator stops at every segment
bound, so discontinuities (a pulse's start and end) are resolved exactly.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dock_common.paper_tables import (
    PULSE_DURATION,
    PULSE_FORCE,
    PULSE_TORQUE,
    UNIDIRECTIONAL_MAGNITUDE,
)

#: The six unidirectional collisions of Section 5.2 (Fig. 15), by wrench component.
AXES: dict[str, int] = {"fx": 0, "fy": 1, "fz": 2, "mx": 3, "my": 4, "mz": 5}


@dataclass(frozen=True)
class LoadSchedule:
    """Piecewise-linear wrench history.

    Attributes:
        t0, t1: (L,) start and end time of each segment [s], t0 < t1, sorted, disjoint.
        w0, w1: (L, 6) wrench at the start and the end of each segment [N, N·m].
    """

    t0: NDArray[np.float64]
    t1: NDArray[np.float64]
    w0: NDArray[np.float64]
    w1: NDArray[np.float64]

    def __post_init__(self) -> None:
        t0 = np.atleast_1d(np.asarray(self.t0, dtype=float))
        t1 = np.atleast_1d(np.asarray(self.t1, dtype=float))
        w0 = np.asarray(self.w0, dtype=float).reshape(-1, 6)
        w1 = np.asarray(self.w1, dtype=float).reshape(-1, 6)
        if not (t0.shape == t1.shape and w0.shape == w1.shape == (t0.shape[0], 6)):
            raise ValueError("load segments: t0, t1 (L,) and w0, w1 (L, 6) must agree")
        for name, arr in (("t0", t0), ("t1", t1), ("w0", w0), ("w1", w1)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"load segments: {name} must be finite")
        if np.any(t1 <= t0):
            raise ValueError("load segments: every segment needs t1 > t0")
        if t0.size > 1 and np.any(t0[1:] < t1[:-1]):
            raise ValueError("load segments must be sorted and must not overlap")
        for name, arr in (("t0", t0), ("t1", t1), ("w0", w0), ("w1", w1)):
            object.__setattr__(self, name, np.ascontiguousarray(arr))

    @classmethod
    def none(cls) -> LoadSchedule:
        """No external load."""
        return cls(np.empty(0), np.empty(0), np.empty((0, 6)), np.empty((0, 6)))

    @classmethod
    def pulse(
        cls,
        force: ArrayLike = PULSE_FORCE,
        torque: ArrayLike = PULSE_TORQUE,
        duration: float = PULSE_DURATION,
        start: float = 0.0,
    ) -> LoadSchedule:
        """Rectangular pulse (Section 5.1 defaults: 100 N and 100 N·m per axis, 0.01 s)."""
        if not (np.isfinite(duration) and duration > 0.0):
            raise ValueError(f"pulse duration must be positive and finite, got {duration}")
        w = np.concatenate([np.asarray(force, dtype=float), np.asarray(torque, dtype=float)])
        if w.shape != (6,):
            raise ValueError("force and torque must have three components each")
        return cls(np.array([start]), np.array([start + duration]), w[None], w[None])

    @classmethod
    def unidirectional(
        cls,
        axis: str,
        magnitude: float = UNIDIRECTIONAL_MAGNITUDE,
        duration: float = PULSE_DURATION,
        start: float = 0.0,
    ) -> LoadSchedule:
        """Single-axis pulse of Section 5.2: axis one of fx, fy, fz, mx, my, mz."""
        if axis not in AXES:
            raise ValueError(f"axis must be one of {sorted(AXES)}, got {axis!r}")
        w = np.zeros(6)
        w[AXES[axis]] = magnitude
        return cls.pulse(w[:3], w[3:], duration, start)

    @classmethod
    def from_function(
        cls,
        wrench: Callable[[float], ArrayLike],
        t_end: float,
        dt: float = 1e-3,
        start: float = 0.0,
    ) -> LoadSchedule:
        """Sample any wrench(t) → (6,) on [start, t_end] into linear segments of dt."""
        n = max(1, int(np.ceil((t_end - start) / dt - 1e-9)))
        ts = np.linspace(start, t_end, n + 1)
        ws = np.array([np.asarray(wrench(float(t)), dtype=float).reshape(6) for t in ts])
        return cls(ts[:-1], ts[1:], ws[:-1], ws[1:])

    def shifted(self, offset: float) -> LoadSchedule:
        """The same load started ``offset`` seconds later."""
        return LoadSchedule(self.t0 + offset, self.t1 + offset, self.w0, self.w1)

    @property
    def end_time(self) -> float:
        return float(self.t1[-1]) if self.t1.size else 0.0

    def at(self, t: float) -> NDArray[np.float64]:
        """Wrench (6,) at time t (segments are half-open [t0, t1))."""
        i = np.nonzero((self.t0 <= t) & (t < self.t1))[0]
        if i.size == 0:
            return np.zeros(6)
        k = int(i[0])
        a = (t - self.t0[k]) / (self.t1[k] - self.t0[k])
        return self.w0[k] + a * (self.w1[k] - self.w0[k])

    def impulse(self) -> NDArray[np.float64]:
        """∫ wrench dt over all segments (6,): linear impulse [N·s] and ∫M dt [N·m·s]."""
        dt = (self.t1 - self.t0)[:, None]
        return np.sum(0.5 * (self.w0 + self.w1) * dt, axis=0)


def mean_wrench(load: LoadSchedule, a: float, b: float) -> NDArray[np.float64] | None:
    """Mean of the piecewise-linear load over [a, b] (6,), or None where it is zero.

    Overlaps shorter than 1e-9 of the interval are ignored: they come from rounding
    (a pulse that ends at start + duration, one ulp past the tick k·dt).
    """
    if load.t0.size == 0 or b <= load.t0[0] or a >= load.t1[-1] or b <= a:
        return None
    lo = np.maximum(load.t0, a)
    hi = np.minimum(load.t1, b)
    keep = hi - lo > 1e-9 * (b - a)
    if not keep.any():
        return None
    t0, span = load.t0[keep], (load.t1 - load.t0)[keep]
    lo, hi = lo[keep], hi[keep]
    slope = (load.w1 - load.w0)[keep] / span[:, None]
    w_lo = load.w0[keep] + slope * (lo - t0)[:, None]
    w_hi = load.w0[keep] + slope * (hi - t0)[:, None]
    return np.sum(0.5 * (w_lo + w_hi) * (hi - lo)[:, None], axis=0) / (b - a)
