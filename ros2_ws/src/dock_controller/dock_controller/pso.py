"""Particle swarm optimisation with a decreasing inertia weight (paper Section 4.3).

Plain numpy, no ROS. The swarm is a (P, d) array of positions ``z`` and velocities
``v``; one iteration evaluates the whole swarm with one call of the objective
``f(z: (P, d)) -> (P,)``, so an objective backed by a batch simulation runs every
particle of the iteration at once.

Update rule, eq. (22), per particle i and dimension j::

    v_ij(t+1) = ω·v_ij(t) + c1·rand1·[p_ij(t) − z_ij(t)] + c2·rand2·[p_gj(t) − z_ij(t)]
    z_ij(t+1) = z_ij(t) + v_ij(t+1)
    ω         = ω2 − c·(ω2 − ω1)

Reading of "c" (the paper only calls it "the coefficient"): the paper wants ω to
decrease during the search ("search quickly at the initial moment, ... slow down
... when close to the best position") and ω ∈ [ω1, ω2], so c is the progress of the
search, c = (t − 1)/(T − 1) for iteration t = 1..T of at most T iterations: ω = ω2
on the first update and ω1 on the last (Shi & Eberhart's linearly decreasing inertia
weight). rand1, rand2 are drawn per particle and dimension from U[0, 1).

Additions the paper does not specify, all documented and all deterministic given the
seed: positions start uniform in the box [lower, upper] and velocities uniform in
±v_max; every velocity component is clamped to ±v_max = velocity_clamp·(upper − lower)
(default 0.2); a particle that leaves the box is put back on the wall and that
velocity component is set to zero. An objective value that is not finite (inf, nan)
marks an infeasible particle (paper Step 2(1): it goes on to the next iteration without
becoming a personal or global best), so an infeasible position is never returned as
the optimum. While no feasible position has been seen at all, the whole swarm is
re-drawn uniformly in the box (there is no best to fly towards).

Stopping (Step 2(3)): with ``stop_below`` (default 1.0, the paper's F_g < 1) the
search ends after the first iteration whose global best is below it; with
``stop_below=None`` every iteration runs and the best is returned.

Convergence condition, eq. (23), with φ = c1·rand1 + c2·rand2::

    ω − φ − 1 < 0,    (1 − ω + φ)² − 4φ ≥ 0

:func:`check_convergence` explains how it is evaluated for random φ.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

Objective = Callable[[NDArray[np.float64]], NDArray[np.float64]]
"""f(z) with z of shape (P, d) → values of shape (P,); non-finite = infeasible."""

DEFAULT_SWARM_SIZE = 30
DEFAULT_MAX_ITERATIONS = 100
DEFAULT_C1 = 2.0
DEFAULT_C2 = 2.0
DEFAULT_INERTIA_MIN = 0.4
DEFAULT_INERTIA_MAX = 0.9
DEFAULT_VELOCITY_CLAMP = 0.2
DEFAULT_STOP_BELOW = 1.0


@dataclass(frozen=True)
class ConvergenceReport:
    """Outcome of :func:`check_convergence`.

    Attributes:
        ok: every condition holds.
        reasons: one human-readable line per violated condition (empty when ok).
        phi_max: largest φ = c1 + c2 (rand1 = rand2 = 1).
        phi_mean: expected φ = (c1 + c2)/2.
    """

    ok: bool
    reasons: tuple[str, ...]
    phi_max: float
    phi_mean: float

    def __str__(self) -> str:
        if self.ok:
            return "eq. (23) holds"
        return "; ".join(self.reasons)


def check_convergence(
    c1: float, c2: float, inertia_min: float, inertia_max: float
) -> ConvergenceReport:
    """Check the PSO parameters against the convergence condition (23).

    φ = c1·rand1 + c2·rand2 is random, φ ∈ [0, φ_max] with φ_max = c1 + c2, and ω
    sweeps [ω1, ω2] (eq. 22), so the printed conditions are read as follows:

    * (23a) ω − φ − 1 < 0 must hold for every φ ≥ 0 and every ω of the schedule,
      i.e. ω2 < 1 (the worst case is φ = 0, ω = ω2).
    * (23b) (1 − ω + φ)² − 4φ ≥ 0 is the real-eigenvalue (non-oscillating) condition
      of the particle recurrence (it equals (1 + ω − φ)² − 4ω ≥ 0). It cannot hold for
      every random φ unless c1 + c2 is tiny, so it is evaluated at the strongest
      attraction the swarm can draw, φ = φ_max, for every ω ∈ [ω1, ω2]; the left side
      decreases with ω, so ω = ω2 is the binding case. The standard settings
      (ω 0.9 → 0.4, c1 = c2 = 2) satisfy it.
    * (23) alone does not bound φ from above, so the classical stability bound of the
      mean recurrence is checked as well: φ_mean = (c1 + c2)/2 < 2·(1 + ω1).

    Plus the premises of eq. (22): 0 < ω1 ≤ ω2 ("ω positive definite"), c1, c2 ≥ 0,
    c1 + c2 > 0, all finite.
    """
    reasons: list[str] = []
    values = {"c1": c1, "c2": c2, "inertia_min": inertia_min, "inertia_max": inertia_max}
    for name, value in values.items():
        if not math.isfinite(value):
            reasons.append(f"{name} must be finite, got {value}")
    if reasons:
        return ConvergenceReport(False, tuple(reasons), math.nan, math.nan)
    if c1 < 0 or c2 < 0:
        reasons.append(f"c1 and c2 must be non-negative, got c1={c1}, c2={c2}")
    if c1 + c2 <= 0:
        reasons.append("c1 + c2 must be positive (no attraction: the swarm never converges)")
    if inertia_min <= 0:
        reasons.append(f"inertia_min (ω1) must be positive, got {inertia_min}")
    if inertia_min > inertia_max:
        reasons.append(
            f"inertia_min (ω1 = {inertia_min}) is above inertia_max (ω2 = {inertia_max})"
        )
    phi_max = c1 + c2
    phi_mean = 0.5 * phi_max
    if not inertia_max - 1.0 < 0.0:
        reasons.append(
            f"eq. (23a) ω − φ − 1 < 0 fails at φ = 0 for ω2 = {inertia_max}: needs ω2 < 1"
        )
    lhs = (1.0 - inertia_max + phi_max) ** 2 - 4.0 * phi_max
    if lhs < 0.0:
        reasons.append(
            f"eq. (23b) (1 − ω + φ)² − 4φ ≥ 0 fails at ω = ω2 = {inertia_max}, "
            f"φ = c1 + c2 = {phi_max}: {lhs:.4g} < 0 (needs c1 + c2 ≥ (1 + √ω2)² = "
            f"{(1.0 + math.sqrt(max(inertia_max, 0.0))) ** 2:.4g})"
        )
    if not phi_mean < 2.0 * (1.0 + inertia_min):
        reasons.append(
            f"mean recurrence diverges: (c1 + c2)/2 = {phi_mean} ≥ 2·(1 + ω1) = "
            f"{2.0 * (1.0 + inertia_min):.4g}"
        )
    return ConvergenceReport(not reasons, tuple(reasons), phi_max, phi_mean)


def inertia_weight(
    iteration: int, max_iterations: int, inertia_min: float, inertia_max: float
) -> float:
    """ω of eq. (22) for the update after iteration ``iteration`` (1-based).

    ω = ω2 − c·(ω2 − ω1) with c = (t − 1)/(T − 1) ∈ [0, 1] (c = 0 when T = 1).
    """
    c = 0.0 if max_iterations <= 1 else (iteration - 1) / (max_iterations - 1)
    c = min(max(c, 0.0), 1.0)
    return inertia_max - c * (inertia_max - inertia_min)


@dataclass(frozen=True)
class PSOSettings:
    """Settings of one search (defaults: swarm 30, 100 iterations, ω 0.9 → 0.4, c1 = c2 = 2).

    Attributes:
        swarm_size: particles m (Step 2(1)).
        max_iterations: T, swarm evaluations at most (the first one is the initial swarm).
        c1, c2: cognitive and social learning coefficients of eq. (22).
        inertia_min, inertia_max: ω1, ω2 of eq. (22).
        velocity_clamp: v_max as a fraction of (upper − lower); must be in (0, 1].
        stop_below: stop after the first iteration whose best value is below this
            (the paper's F_g < 1); None runs all iterations.
        seed: seed of the ``np.random.Generator`` (None: fresh entropy, not reproducible).
    """

    swarm_size: int = DEFAULT_SWARM_SIZE
    max_iterations: int = DEFAULT_MAX_ITERATIONS
    c1: float = DEFAULT_C1
    c2: float = DEFAULT_C2
    inertia_min: float = DEFAULT_INERTIA_MIN
    inertia_max: float = DEFAULT_INERTIA_MAX
    velocity_clamp: float = DEFAULT_VELOCITY_CLAMP
    stop_below: float | None = DEFAULT_STOP_BELOW
    seed: int | None = 0

    def validate(self, require_convergence: bool = True) -> ConvergenceReport:
        """Raise ValueError naming the field when a setting is unusable.

        With ``require_convergence`` a violation of eq. (23) raises as well; otherwise
        the report is returned for the caller to warn with.
        """
        if int(self.swarm_size) != self.swarm_size or self.swarm_size < 1:
            raise ValueError(f"swarm_size must be a positive integer, got {self.swarm_size}")
        if int(self.max_iterations) != self.max_iterations or self.max_iterations < 1:
            raise ValueError(
                f"max_iterations must be a positive integer, got {self.max_iterations}"
            )
        if not (math.isfinite(self.velocity_clamp) and 0.0 < self.velocity_clamp <= 1.0):
            raise ValueError(f"velocity_clamp must be in (0, 1], got {self.velocity_clamp}")
        if self.stop_below is not None and math.isnan(self.stop_below):
            raise ValueError("stop_below must be a number or None")
        report = check_convergence(self.c1, self.c2, self.inertia_min, self.inertia_max)
        if require_convergence and not report.ok:
            raise ValueError(f"PSO parameters violate the convergence condition: {report}")
        return report


@dataclass(frozen=True)
class IterationReport:
    """State after one iteration, handed to the callback.

    Attributes:
        iteration: 1-based iteration just evaluated; max_iterations: T.
        evaluations: objective evaluations so far (particles × iterations).
        best_value: best feasible value so far (inf if none yet).
        best_position: (d,) its position (None if none yet).
        feasible_fraction: share of this iteration's particles with a finite value.
        inertia: ω used for the update that produced this iteration's positions.
        values: (P,) this iteration's values.
    """

    iteration: int
    max_iterations: int
    evaluations: int
    best_value: float
    best_position: NDArray[np.float64] | None
    feasible_fraction: float
    inertia: float
    values: NDArray[np.float64] = field(repr=False)


@dataclass
class PSOResult:
    """Outcome of a search.

    Attributes:
        best_position: (d,) best feasible position, or None when none was found.
        best_value: its objective value (inf when none).
        iterations: iterations evaluated; evaluations: objective evaluations.
        criterion_met: best_value < stop_below (the paper's F_g < 1).
        stop_reason: "criterion", "max_iterations" or "cancelled".
        history: (iterations,) best value after each iteration.
    """

    best_position: NDArray[np.float64] | None
    best_value: float
    iterations: int
    evaluations: int
    criterion_met: bool
    stop_reason: str
    history: NDArray[np.float64]

    @property
    def found(self) -> bool:
        return self.best_position is not None


def _as_bounds(lower: ArrayLike, upper: ArrayLike) -> tuple[NDArray, NDArray]:
    lo = np.asarray(lower, dtype=float).reshape(-1)
    hi = np.asarray(upper, dtype=float).reshape(-1)
    if lo.shape != hi.shape or lo.size == 0:
        raise ValueError(f"lower and upper bounds must have the same length, got {lo} {hi}")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError("bounds must be finite")
    if np.any(lo > hi):
        raise ValueError(f"lower bound above upper bound: {lo} > {hi}")
    return lo, hi


class ParticleSwarm:
    """One PSO search as an ask/tell stepper (several swarms can share one batch).

    ``ask()`` returns the (P, d) positions to evaluate, ``tell(values)`` takes their
    (P,) values, updates the bests, applies the stopping rule and moves the swarm
    (eq. 22) for the next ``ask()``. :func:`minimize` is the plain loop around it.
    """

    def __init__(
        self,
        lower: ArrayLike,
        upper: ArrayLike,
        settings: PSOSettings = PSOSettings(),  # noqa: B008 (frozen dataclass)
        *,
        require_convergence: bool = True,
    ) -> None:
        settings.validate(require_convergence)
        self.settings = settings
        self.lower, self.upper = _as_bounds(lower, upper)
        self.dim = self.lower.size
        self.rng = np.random.default_rng(settings.seed)
        self.v_max = settings.velocity_clamp * (self.upper - self.lower)  # (d,)
        shape = (settings.swarm_size, self.dim)
        self.z = self._uniform(shape)  # (P, d) positions
        self.v = self.rng.uniform(-1.0, 1.0, shape) * self.v_max  # (P, d) velocities
        self.p = self.z.copy()  # (P, d) personal best positions
        self.p_value = np.full(settings.swarm_size, np.inf)  # (P,)
        self.g: NDArray[np.float64] | None = None  # (d,) global best position
        self.g_value = math.inf
        self.iteration = 0
        self.evaluations = 0
        self.inertia = settings.inertia_max
        self.history: list[float] = []
        self.done = False
        self.stop_reason = ""

    def _uniform(self, shape: tuple[int, int]) -> NDArray[np.float64]:
        return self.lower + self.rng.random(shape) * (self.upper - self.lower)

    def ask(self) -> NDArray[np.float64]:
        """(P, d) positions of the current iteration (a copy)."""
        if self.done:
            raise RuntimeError("the search has finished")
        return self.z.copy()

    def tell(self, values: ArrayLike) -> IterationReport:
        """Record the (P,) values of the positions from :meth:`ask` and advance."""
        if self.done:
            raise RuntimeError("the search has finished")
        f = np.asarray(values, dtype=float).reshape(-1)
        if f.shape != (self.settings.swarm_size,):
            raise ValueError(
                f"objective returned shape {f.shape}, expected ({self.settings.swarm_size},)"
            )
        feasible = np.isfinite(f)
        self.iteration += 1
        self.evaluations += f.size
        improved = feasible & (f < self.p_value)
        self.p[improved] = self.z[improved]
        self.p_value[improved] = f[improved]
        if np.isfinite(self.p_value).any():
            i = int(np.argmin(self.p_value))
            if self.p_value[i] < self.g_value:
                self.g_value = float(self.p_value[i])
                self.g = self.p[i].copy()
        self.history.append(self.g_value)
        report = IterationReport(
            iteration=self.iteration,
            max_iterations=self.settings.max_iterations,
            evaluations=self.evaluations,
            best_value=self.g_value,
            best_position=None if self.g is None else self.g.copy(),
            feasible_fraction=float(feasible.mean()),
            inertia=self.inertia,
            values=f.copy(),
        )
        stop = self.settings.stop_below
        if stop is not None and self.g_value < stop:
            self._finish("criterion")
        elif self.iteration >= self.settings.max_iterations:
            self._finish("max_iterations")
        else:
            self._move()
        return report

    def cancel(self) -> None:
        """End the search now; :meth:`result` returns the best so far."""
        self._finish("cancelled")

    def _finish(self, reason: str) -> None:
        self.done = True
        self.stop_reason = reason

    def _move(self) -> None:
        """Eq. (22) with the clamps described in the module docstring."""
        s = self.settings
        shape = self.z.shape
        if self.g is None:
            # No feasible position yet: nothing to fly towards, draw a fresh swarm.
            self.z = self._uniform(shape)
            self.p = self.z.copy()
            return
        self.inertia = inertia_weight(
            self.iteration, s.max_iterations, s.inertia_min, s.inertia_max
        )
        r1 = self.rng.random(shape)
        r2 = self.rng.random(shape)
        v = (
            self.inertia * self.v
            + s.c1 * r1 * (self.p - self.z)
            + s.c2 * r2 * (self.g[None, :] - self.z)
        )
        v = np.clip(v, -self.v_max, self.v_max)
        z = self.z + v
        outside = (z < self.lower) | (z > self.upper)
        z = np.clip(z, self.lower, self.upper)
        v[outside] = 0.0
        self.z, self.v = z, v

    def result(self) -> PSOResult:
        stop = self.settings.stop_below
        return PSOResult(
            best_position=None if self.g is None else self.g.copy(),
            best_value=self.g_value,
            iterations=self.iteration,
            evaluations=self.evaluations,
            criterion_met=stop is not None and self.g_value < stop,
            stop_reason=self.stop_reason or "running",
            history=np.asarray(self.history, dtype=float),
        )


def minimize(
    objective: Objective,
    lower: ArrayLike,
    upper: ArrayLike,
    settings: PSOSettings = PSOSettings(),  # noqa: B008 (frozen dataclass)
    callback: Callable[[IterationReport], bool | None] | None = None,
    *,
    require_convergence: bool = True,
) -> PSOResult:
    """Minimise ``objective`` over the box [lower, upper] by PSO (eq. 22).

    ``callback(report)`` runs after every iteration; returning False cancels the search
    (the best so far is returned with stop_reason "cancelled").
    """
    swarm = ParticleSwarm(lower, upper, settings, require_convergence=require_convergence)
    while not swarm.done:
        z = swarm.ask()
        values = np.asarray(objective(z), dtype=float)
        report = swarm.tell(values)
        if callback is not None and callback(report) is False and not swarm.done:
            swarm.cancel()
    return swarm.result()
