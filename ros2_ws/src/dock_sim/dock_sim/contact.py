"""Adams-style contact: the IMPACT normal force and the Coulomb friction law (Section 6, Table 8).

Definitions implemented (MSC Adams/Solver function reference, ``STEP``, ``IMPACT``
and the ``CONTACT`` statement's friction model):

* ``STEP(x, x0, h0, x1, h1)``: h0 for x ≤ x0, h1 for x ≥ x1, and in between the
  cubic h0 + (h1 − h0)·Δ²·(3 − 2Δ) with Δ = (x − x0)/(x1 − x0).
* ``IMPACT(x, ẋ, x1, k, e, c_max, d)``: with the distance x and its free length x1,
  F = max(0, k·(x1 − x)^e − STEP(x, x1 − d, c_max, x1, 0)·ẋ) for x < x1 and F = 0
  for x ≥ x1. Written with the penetration δ = x1 − x > 0 and its rate δ̇ = −ẋ the
  same force is F = max(0, k·δ^e + STEP(δ, 0, 0, d, c_max)·δ̇): the cubic STEP is
  symmetric, STEP(x1 − δ, x1 − d, c_max, x1, 0) = STEP(δ, 0, 0, d, c_max). The
  damping is zero at first touch (the force is continuous there), reaches c_max at
  penetration d, and the max(0, ·) of Adams' definition means the damping term never
  pulls while the bodies separate. δ̇ is the rate of penetration along the plate
  normal: the relative velocity of the two contact points projected on the normal,
  which equals −d/dt[(c − p)·n] exactly for a sphere on a plane (the rotation of n
  is included because the plate point is taken at the foot of the probe centre).
* The normal force is F above; the friction force is tangential, so the magnitude
  of the whole contact force is F·√(1 + μ²) (:func:`normal_component` recovers F
  from the force vector).
* Friction coefficient against the slip speed v = |v_t| (stiction transition
  velocity v_s, friction transition velocity v_t):
  μ = STEP(v, −v_s, −μ_s, v_s, μ_s) for v ≤ v_s (zero at v = 0, μ_s at v_s),
  μ = STEP(v, v_s, μ_s, v_t, μ_d) for v_s < v < v_t, μ = μ_d beyond;
  the friction force is −μ·F·v_t/|v_t|.

Table 8 in SI: k = 1e5 N/mm^2.2 = 1e5·1000^2.2 N/m^2.2, e = 2.2, c_max =
10 N·s/mm = 1e4 N·s/m over d = 0.1 mm, μ_s = 0.3, μ_d = 0.1, v_s = 0.1 m/s,
v_t = 1 m/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from dock_common.units import MM


@dataclass(frozen=True)
class ContactParameters:
    """Table 8 contact model parameters, SI."""

    stiffness: float = 1e5 * (1.0 / MM) ** 2.2  # N/m^e  (1e5 N/mm^2.2)
    exponent: float = 2.2
    max_damping: float = 10.0 * 1e3  # N·s/m  (10 N·s/mm)
    penetration: float = 0.1 * MM  # m, depth at which c_max is reached
    mu_static: float = 0.3
    mu_dynamic: float = 0.1
    stiction_velocity: float = 100.0 * MM  # m/s
    friction_velocity: float = 1000.0 * MM  # m/s

    def __post_init__(self) -> None:
        for name in ("stiffness", "exponent", "penetration", "stiction_velocity"):
            if not getattr(self, name) > 0:
                raise ValueError(f"contact {name} must be positive")
        for name in ("max_damping", "mu_static", "mu_dynamic"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"contact {name} must be non-negative")
        if not self.friction_velocity > self.stiction_velocity:
            raise ValueError("friction transition velocity must exceed the stiction velocity")

    def as_array(self) -> np.ndarray:
        return np.array(
            [
                self.stiffness,
                self.exponent,
                self.max_damping,
                self.penetration,
                self.mu_static,
                self.mu_dynamic,
                self.stiction_velocity,
                self.friction_velocity,
            ]
        )


TABLE8 = ContactParameters()


@njit(cache=True)
def step(x: float, x0: float, h0: float, x1: float, h1: float) -> float:
    """Adams STEP: cubic blend from h0 at x0 to h1 at x1."""
    if x <= x0:
        return h0
    if x >= x1:
        return h1
    a = (x - x0) / (x1 - x0)
    return h0 + (h1 - h0) * a * a * (3.0 - 2.0 * a)


@njit(cache=True)
def impact_force(depth: float, rate: float, k: float, e: float, cmax: float, dpen: float) -> float:
    """IMPACT normal force [N] (≥ 0) for penetration depth δ [m] and its rate δ̇ [m/s]."""
    if depth <= 0.0:
        return 0.0
    f = k * depth**e + step(depth, 0.0, 0.0, dpen, cmax) * rate
    return f if f > 0.0 else 0.0


@njit(cache=True)
def friction_coefficient(speed: float, mu_s: float, mu_d: float, v_s: float, v_t: float) -> float:
    """Adams contact friction coefficient at slip speed |v_t| [m/s]."""
    if speed <= v_s:
        return step(speed, -v_s, -mu_s, v_s, mu_s)
    if speed < v_t:
        return step(speed, v_s, mu_s, v_t, mu_d)
    return mu_d


@njit(cache=True)
def sphere_plate_contact(
    centre: np.ndarray,
    radius: float,
    plate_origin: np.ndarray,
    normal: np.ndarray,
    plate_radius: float,
    v_sphere_at: np.ndarray,
    v_plate_at: np.ndarray,
    params: np.ndarray,
    force_on_sphere: np.ndarray,
    point: np.ndarray,
) -> float:
    """Contact of a spherical probe with a circular plate (the docking interface).

    Args:
        centre: (3,) probe centre; radius: probe radius [m].
        plate_origin, normal: (3,) plate centre and unit normal (pointing at the probe side).
        plate_radius: [m]; contact only while the probe's foot lies on the plate.
        v_sphere_at, v_plate_at: (3,) velocities of the two bodies at the contact
            point (caller evaluates them at ``point``, see the two-pass use in
            :mod:`dock_sim.docking_experiment`).
        params: ContactParameters.as_array().
        force_on_sphere: (3,) out, contact force on the probe [N] (the plate gets −).
        point: (3,) out, the contact point (foot of the probe centre on the plate).

    Returns:
        The penetration depth δ [m] (≤ 0: no contact, force zero).
    """
    h = 0.0
    for i in range(3):
        h += (centre[i] - plate_origin[i]) * normal[i]
    lateral2 = 0.0
    for i in range(3):
        point[i] = centre[i] - h * normal[i]
        lateral2 += (point[i] - plate_origin[i]) ** 2
    depth = radius - h
    force_on_sphere[:] = 0.0
    if depth <= 0.0 or h <= 0.0 or lateral2 > plate_radius * plate_radius:
        return depth if depth <= 0.0 else -1.0
    vrel = v_sphere_at - v_plate_at
    vn = vrel[0] * normal[0] + vrel[1] * normal[1] + vrel[2] * normal[2]
    fn = impact_force(depth, -vn, params[0], params[1], params[2], params[3])
    vt = vrel - vn * normal
    speed = np.sqrt(vt[0] * vt[0] + vt[1] * vt[1] + vt[2] * vt[2])
    mu = 0.0
    if speed > 0.0:
        mu = friction_coefficient(speed, params[4], params[5], params[6], params[7])
    for i in range(3):
        force_on_sphere[i] = fn * normal[i]
        if speed > 0.0:
            force_on_sphere[i] -= mu * fn * vt[i] / speed
    return depth


def normal_component(
    force_on_sphere: np.ndarray, centre: np.ndarray, point: np.ndarray
) -> np.ndarray:
    """IMPACT normal force F [N] of contact forces on the probe, shape (..., 3) → (...).

    The plate normal at a contact is the unit vector from the contact point (the
    foot of the probe centre on the plate) to the probe centre, so F = force · n.
    Where there is no contact (zero force) the result is 0.
    """
    force_on_sphere = np.asarray(force_on_sphere, dtype=float)
    arm = np.asarray(centre, dtype=float) - np.asarray(point, dtype=float)
    length = np.linalg.norm(arm, axis=-1)
    fn = np.einsum("...i,...i->...", force_on_sphere, arm)
    return np.divide(fn, length, out=np.zeros_like(fn), where=length > 0)
