"""The times a collision response is read by: settling, rest and capture (one definition each).

Pure numpy, no rclpy; every command that prints one of these times calls this module:
``dock report`` and ``dock evaluate`` (:mod:`dock_tools.analysis`, :mod:`dock_sim.evaluation`),
``dock simulate``'s docking summary (:mod:`dock_sim.docking_experiment`) and the base-relative
settling of :mod:`dock_sim.metrics`.

* **Settling time** (:func:`settling_time`, the paper's reading of Figs. 11 to 14): the instant
  |x − reference| falls through the band of :data:`SETTLING_FRACTION` (2 %) of its peak for
  the last time, linearly interpolated between the last sample outside the band and the next;
  ``None`` ("not settled") when the last sample is still outside the band or the signal leaves
  it again within :data:`SETTLING_HOLD_S` of the end of the record.
* **Rest time** (:func:`rest_time`): from when on every gyro joint rate stays below 1 deg/s and
  the Slide-Z rate below 1 mm/s (internal motion stopped), for runs without a capture sequence.
* **Capture time** (:func:`capture_time`): the stamp of the first ``DamperState`` from which on
  all four clutches/brake report ``LOCK_ENGAGED`` to the end of the record. That report is what
  the controller's LOCKING → CAPTURED transition waits for (dock_controller.capture_sequence),
  stamped by sim_node in simulated time. The controller enters CAPTURED when it has received
  it: one cycle later (10 ms at 100 Hz) on an idle machine, and the phase on /diagnostics can
  lag by a few tenths of a second of simulated time on a loaded one, so the lock state, not
  the diagnostics stamp, is the recorded capture.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: The paper's settling criterion: the band is this fraction of the peak.
SETTLING_FRACTION = 0.02
#: A signal that leaves the band again within this long of the end is "not settled" [s].
SETTLING_HOLD_S = 1.0
#: Joint rates below these are "at rest" [rad/s ×3, m/s] (1 deg/s, 1 mm/s).
REST_RATES = (np.deg2rad(1.0), np.deg2rad(1.0), np.deg2rad(1.0), 1e-3)
#: dock_msgs/DamperState.LOCK_ENGAGED (the message constant; this module imports no messages).
LOCK_ENGAGED = 2


def settling_time(
    t: ArrayLike,
    x: ArrayLike,
    fraction: float = SETTLING_FRACTION,
    reference: float = 0.0,
    t_from: float | None = None,
    hold: float = SETTLING_HOLD_S,
) -> float | None:
    """The last time |x − reference| falls through ``fraction`` of its peak (module docstring).

    The peak is max |x − reference| over the finite samples with t ≥ ``t_from`` (all if None).
    The answer is interpolated between the last sample outside the band and the next one.

    Args:
        t: (N,) sample times [s], increasing.
        x: (N,) the signal (any unit).
        fraction: the band as a fraction of the peak, in (0, 1).
        reference: the value the signal settles to.
        t_from: ignore samples before this time [s].
        hold: a crossing later than ``t[-1] − hold`` counts as not settled [s].

    Returns:
        That time [s]; the first sample's time if the signal never leaves the band (also for a
        signal identically ``reference``); None ("not settled") if there are no samples, the
        last sample is still outside the band, or the crossing is within ``hold`` of the end.
    """
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"fraction must be in (0, 1), got {fraction}")
    t = np.asarray(t, dtype=float).reshape(-1)
    x = np.asarray(x, dtype=float).reshape(-1)
    if t.shape != x.shape:
        raise ValueError(f"t and x must have the same length, got {t.size} and {x.size}")
    keep = np.isfinite(x) & (np.ones_like(t, dtype=bool) if t_from is None else t >= t_from)
    t, e = t[keep], np.abs(x[keep] - reference)
    if t.size == 0:
        return None
    band = fraction * float(e.max())
    outside = np.flatnonzero(e > band)
    if outside.size == 0:
        return float(t[0])
    i = int(outside[-1])
    if i == t.size - 1:
        return None
    # e[i] > band ≥ e[i + 1]: interpolate the crossing.
    ts = float(t[i] + (t[i + 1] - t[i]) * (e[i] - band) / (e[i] - e[i + 1]))
    if t[-1] - ts < hold:
        return None
    return ts


def rest_time(t: ArrayLike, rates: ArrayLike, limits: ArrayLike = REST_RATES) -> float | None:
    """First time from which every joint rate stays below its limit to the end.

    Args:
        t: (S,) sample times [s].
        rates: (S, 4) joint rates [rad/s ×3, m/s] (Gyro-X/Y/Z, Slide-Z).
        limits: (4,) the rates counted as at rest (default :data:`REST_RATES`).

    Returns:
        The first sample after the last one with a rate at or above its limit (``t[0]`` if
        none is); None if the joints still move at the last sample or there are no samples.
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    if t.size == 0:
        return None
    moving = np.any(
        np.abs(np.asarray(rates, dtype=float).reshape(t.size, -1))
        >= np.asarray(limits, dtype=float),
        axis=1,
    )
    idx = np.flatnonzero(moving)
    if idx.size == 0:
        return float(t[0])
    if idx[-1] == t.size - 1:
        return None
    return float(t[idx[-1] + 1])


def capture_time(t: ArrayLike, lock_state: ArrayLike, t_from: float | None = None) -> float | None:
    """Stamp of the first DamperState from which all locks stay ``LOCK_ENGAGED`` to the end.

    Args:
        t: (S,) DamperState stamps [s], increasing.
        lock_state: (S, J) DamperState.lock_state values (J = 4: the three clutches, the brake).
        t_from: ignore samples before this time [s] (locks engaged before a collision).

    Returns:
        That stamp [s]; None if the locks are not all engaged at the last sample (or there are
        no samples).
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    if t.size == 0:
        return None
    s = np.asarray(lock_state).reshape(t.size, -1)
    keep = np.ones_like(t, dtype=bool) if t_from is None else t >= t_from
    t, s = t[keep], s[keep]
    if t.size == 0:
        return None
    engaged = np.all(s == LOCK_ENGAGED, axis=1)
    if not engaged[-1]:
        return None
    not_engaged = np.flatnonzero(~engaged)
    return float(t[0] if not_engaged.size == 0 else t[not_engaged[-1] + 1])
