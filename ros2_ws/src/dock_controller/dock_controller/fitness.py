"""The stiffness optimisation problem of paper Section 4: fitness (eq. 21), feasibility, search.

Plain numpy + the model core (dock_sim), no ROS. Joint vectors are ordered Gyro-X,
Gyro-Y, Gyro-Z, Slide-Z and are SI: stiffness [N·m/rad ×3, N/m], peaks and amplitudes
[rad ×3, m].

* Fitness, eq. (21): F_g = Σ a_i·|x_i|_C/|x_i|_p over Gyro-X, Gyro-Y, Gyro-Z, Slide-Z,
  with the control amplitudes |x_i|_C of Table 1, the vibration peaks |x_i|_p of a
  simulation of the collision (Section 5.1 pulse, Table 3 damping, 50 s horizon) and
  weights a_i ≥ 0 with Σ a_i = 1 (default 0.25 each). F_g < 1 meets the requirement.
* Feasibility, Step 2(1): a particle whose motion exceeds a limited amplitude |x_l|_L of
  Table 1 at any time of the horizon is infeasible; its fitness is +inf, so the PSO
  never keeps it as a best. The limits are applied with a small safety margin
  (default 0.1 %, ``feasibility_margin``): the optimum sits on a limit, and it must
  stay feasible when it is re-simulated at the ACCURATE tolerance.
* Integration tolerance (:data:`OPTIMISER_OPTIONS`, DOP853 rtol 1e-6, atol 1e-8): over
  128 stiffness sets (64 uniform in the default box, 64 around the min-fitness set)
  the peaks agree with DOP853 at rtol 1e-11 to 4.5e-5 relative at worst (1.5e-5 at the
  99th percentile), well inside the feasibility margin, with 554 accepted and 31
  rejected steps (7,086 right-hand-side evaluations) per 50 s simulation; DOPRI5 at
  rtol 3e-7 (the previous setting) is at 9.9e-5 with 2.4 times the evaluations.
  Reproduce with ``python benchmarks/bench_tolerance.py``.
* Evaluation (:class:`StiffnessObjective`): the whole swarm goes through
  ``dock_sim.simulation.simulate_batch`` (compiled, parallel over systems on both
  cores). The horizon is integrated in stages (default ends 2, 5, 12, 25 s and the
  horizon) and a particle that has already exceeded a limited amplitude, or whose
  integration failed, is dropped from the later stages: its result (infeasible) is
  already known, and that roughly halves the work in the part of the box next to the
  feasibility boundary, where the optimum lies. Peaks of the surviving particles are
  the maximum over all stages (the states and each system's step size are carried
  over exactly; only the PI step-size controller's error history restarts at a stage
  bound).

Default search box (SI; the paper-unit equivalent in brackets). It brackets the
stiffness reported for the paper's 100 runs (Table 4: Gyro-X 29.4 to 43.4, Gyro-Y 137
to 193, Gyro-Z 42.7 to 84.3 N·mm/deg, Slide-Z 0.850 to 0.945 N/mm; the ranges of
Fig. 10 are not printed in the text, so each range is widened by a factor of about 2
to 6 on both sides). With this project's model, whose peaks differ from Table 5, the
run-all-iterations optimum has Gyro-X near 10 N·mm/deg, which is why that lower bound
is 5 (with 10 it would sit on the wall):

    Gyro-X   0.2865 .. 5.730 N·m/rad   [5 .. 100 N·mm/deg]
    Gyro-Y   2.865  .. 22.92 N·m/rad   [50 .. 400 N·mm/deg]
    Gyro-Z   0.5730 .. 11.46 N·m/rad   [10 .. 200 N·mm/deg]
    Slide-Z  200    .. 2000  N/m       [0.2 .. 2.0 N/mm]
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dock_common import paper_tables as P
from dock_common.units import stiffness_from_paper
from dock_controller.pso import (
    IterationReport,
    ParticleSwarm,
    PSOSettings,
)
from dock_sim.description import PAPER, Mechanism
from dock_sim.loads import LoadSchedule
from dock_sim.simulation import IntegratorOptions, simulate_batch

JOINT_LABELS: tuple[str, str, str, str] = ("Gyro-X", "Gyro-Y", "Gyro-Z", "Slide-Z")
"""The paper's names of the four optimised joints, in the suite's order."""

DEFAULT_WEIGHTS: NDArray[np.float64] = np.full(4, 0.25)
"""Weights a_1..a_4 of eq. (21): equal (the paper does not print its weights)."""

DEFAULT_LOWER_BOUND: NDArray[np.float64] = stiffness_from_paper([5.0, 50.0, 10.0, 0.2])
"""Default lower stiffness bound [N·m/rad ×3, N/m] (see the module docstring)."""

DEFAULT_UPPER_BOUND: NDArray[np.float64] = stiffness_from_paper([100.0, 400.0, 200.0, 2.0])
"""Default upper stiffness bound [N·m/rad ×3, N/m] (see the module docstring)."""

DEFAULT_FEASIBILITY_MARGIN = 1e-3
"""Relative safety margin below the limited amplitudes (0.1 %)."""

DEFAULT_STAGE_ENDS: tuple[float, ...] = (2.0, 5.0, 12.0, 25.0)
"""Stage ends [s] of the staged evaluation (the horizon is always the last one)."""

OPTIMISER_OPTIONS = IntegratorOptions(method="dop853", rtol=1e-6, atol=1e-8)
"""Integrator settings of every optimiser evaluation (see the module docstring)."""

WEIGHT_SUM_TOLERANCE = 1e-6
"""|Σ a_i − 1| allowed for user weights."""

MAX_SWARM_SIZE = 1000
MAX_ITERATIONS = 10_000
MAX_PSO_COEFFICIENT = 10.0
"""Largest c1, c2, inertia_min, inertia_max a request may give (eq. 23 needs far less)."""
MAX_ESTIMATED_STEPS = 1.5e9
"""Largest estimated integrator work of one request (see :func:`estimated_steps`): 10 ×
the paper's default search (swarm 30, 100 iterations, 50 s: 1.5e8)."""
NOMINAL_STEP = 1e-3
"""Step [s] :func:`estimated_steps` assumes for smooth motion (the springs of Table 6)."""


class Cancelled(Exception):
    """Raised by :meth:`StiffnessObjective.evaluate` when its ``cancel`` event is set."""


def estimated_steps(
    swarm_size: int, max_iterations: int, horizon: float, time_scale: float
) -> float:
    """Integrator steps a search may take, at most: swarm × iterations × horizon divided
    by the step, NOMINAL_STEP or the fastest joint time scale when that is shorter
    (stiff springs or dampers, :func:`dock_sim.limits.fastest_time_scale`)."""
    return swarm_size * max_iterations * horizon / min(NOMINAL_STEP, time_scale)


MAX_HORIZON = 600.0
"""Request limits: larger values are refused (they would tie the optimiser up for hours)."""


def fitness_from_peaks(
    peaks: ArrayLike,
    weights: ArrayLike = DEFAULT_WEIGHTS,
    control: ArrayLike = P.CONTROL_AMPLITUDE,
) -> NDArray[np.float64]:
    """Eq. (21) for (..., 4) peaks [rad ×3, m] → (...,) F_g; a zero peak gives +inf."""
    p = np.asarray(peaks, dtype=float)
    a = np.asarray(weights, dtype=float)
    c = np.asarray(control, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(p > 0.0, c / np.where(p > 0.0, p, 1.0), np.inf)
        terms = np.where(a > 0.0, a * ratio, 0.0)
    return terms.sum(axis=-1)


def is_feasible(
    peaks: ArrayLike,
    limited: ArrayLike = P.LIMITED_AMPLITUDE,
    margin: float = 0.0,
) -> NDArray[np.bool_]:
    """Step 2(1): (..., 4) peaks → (...,) True when every |x_l| ≤ |x_l|_L·(1 − margin)."""
    p = np.asarray(peaks, dtype=float)
    limit = np.asarray(limited, dtype=float) * (1.0 - margin)
    return np.all(np.isfinite(p) & (p <= limit), axis=-1)


def _vector(name: str, value: ArrayLike, n: int) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (n,):
        raise ValueError(f"{name}: must have {n} values, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: values must be finite, got {arr.tolist()}")
    return arr


def check_weights(weights: ArrayLike) -> NDArray[np.float64]:
    """Weights of eq. (21): 4 finite values ≥ 0 summing to 1 (ValueError names 'weights')."""
    a = _vector("weights", weights, 4)
    if np.any(a < 0):
        raise ValueError(f"weights: must be non-negative, got {a.tolist()}")
    if abs(a.sum() - 1.0) > WEIGHT_SUM_TOLERANCE:
        raise ValueError(f"weights: must sum to 1 (eq. 21), got sum {a.sum():.9g}")
    return a


@dataclass(frozen=True)
class CollisionCase:
    """The simulated collision of Section 5.1 (SI).

    Attributes:
        damping: (4,) [N·m·s/rad ×3, N·s/m] (default Table 3).
        force: (3,) pulse force at the tip [N], inertial frame.
        torque: (3,) pulse torque on segment 5 [N·m], inertial frame.
        pulse: pulse duration [s].
        horizon: simulated time of every evaluation [s].
    """

    damping: NDArray[np.float64] = field(default_factory=lambda: P.DAMPING_TABLE3.copy())
    force: NDArray[np.float64] = field(default_factory=lambda: P.PULSE_FORCE.copy())
    torque: NDArray[np.float64] = field(default_factory=lambda: P.PULSE_TORQUE.copy())
    pulse: float = P.PULSE_DURATION
    horizon: float = P.HORIZON_SECTION_51

    def __post_init__(self) -> None:
        damping = _vector("damping", self.damping, 4)
        if np.any(damping < 0):
            raise ValueError(f"damping: must be non-negative, got {damping.tolist()}")
        object.__setattr__(self, "damping", damping)
        object.__setattr__(self, "force", _vector("force", self.force, 3))
        object.__setattr__(self, "torque", _vector("torque", self.torque, 3))
        if not (math.isfinite(self.horizon) and self.horizon > 0.0):
            raise ValueError(f"horizon: must be positive and finite, got {self.horizon} s")
        if not (math.isfinite(self.pulse) and self.pulse > 0.0):
            raise ValueError(f"pulse: must be positive and finite, got {self.pulse} s")
        if self.pulse > self.horizon:  # the field that is off is the short horizon
            raise ValueError(
                f"horizon: must be at least the pulse duration ({self.pulse:g} s), "
                f"got {self.horizon:g} s"
            )

    def load(self) -> LoadSchedule:
        return LoadSchedule.pulse(self.force, self.torque, self.pulse)


@dataclass(frozen=True)
class Evaluation:
    """Results of evaluating P stiffness sets.

    Attributes:
        peaks: (P, 4) max |x4|, |x5|, |x6| [rad], |x10| [m]; for a particle dropped
            early (``complete`` False) the max up to the stage where it was dropped.
        fitness: (P,) eq. (21); +inf when infeasible.
        feasible: (P,) every limit held over the whole horizon and the integration ran.
        complete: (P,) peaks cover the whole horizon.
        status: (P,) integrator status (0 ok).
    """

    peaks: NDArray[np.float64]
    fitness: NDArray[np.float64]
    feasible: NDArray[np.bool_]
    complete: NDArray[np.bool_]
    status: NDArray[np.int64]

    def take(self, rows: slice | NDArray[np.intp]) -> Evaluation:
        return Evaluation(
            self.peaks[rows],
            self.fitness[rows],
            self.feasible[rows],
            self.complete[rows],
            self.status[rows],
        )


class StiffnessObjective:
    """F_g of eq. (21) as a batch objective: (P, 4) stiffness → (P,), inf if infeasible.

    Counts the simulations it ran (``simulations``) and the simulated seconds
    (``simulated_time``, less than simulations × horizon thanks to the early drop).
    """

    def __init__(
        self,
        case: CollisionCase | None = None,
        weights: ArrayLike = DEFAULT_WEIGHTS,
        *,
        mechanism: Mechanism = PAPER,
        control: ArrayLike | None = None,
        limited: ArrayLike | None = None,
        feasibility_margin: float = DEFAULT_FEASIBILITY_MARGIN,
        options: IntegratorOptions = OPTIMISER_OPTIONS,
        stage_ends: Sequence[float] | None = DEFAULT_STAGE_ENDS,
    ) -> None:
        """``control``/``limited`` default to the mechanism's Table 1 amplitudes."""
        self.case = CollisionCase() if case is None else case
        self.weights = check_weights(weights)
        self.mechanism = mechanism
        control = mechanism.control_amplitude if control is None else control
        limited = mechanism.limited_amplitude if limited is None else limited
        self.control = _vector("control amplitude", control, 4)
        self.limited = _vector("limited amplitude", limited, 4)
        if not (math.isfinite(feasibility_margin) and 0.0 <= feasibility_margin < 1.0):
            raise ValueError(f"feasibility_margin: must be in [0, 1), got {feasibility_margin}")
        self.feasibility_margin = float(feasibility_margin)
        self.options = options
        horizon = self.case.horizon
        ends = (
            []
            if stage_ends is None
            else sorted({float(t) for t in stage_ends if self.case.pulse < t < horizon})
        )
        self.stage_ends: tuple[float, ...] = (*ends, horizon)
        self._load = self.case.load()
        self.simulations = 0
        self.simulated_time = 0.0

    def __call__(self, stiffness: ArrayLike) -> NDArray[np.float64]:
        return self.evaluate(stiffness).fitness

    def evaluate(
        self, stiffness: ArrayLike, cancel: threading.Event | None = None, chunk: int = 4
    ) -> Evaluation:
        """Simulate every row of (P, 4) stiffness [N·m/rad ×3, N/m] over the horizon.

        With ``cancel``, the particles of each stage are integrated ``chunk`` at a time
        (each particle's integration is independent, so the results are the same) and
        :class:`Cancelled` is raised as soon as the event is set between two chunks.
        """
        k = np.array(stiffness, dtype=float, ndmin=2)
        if k.ndim != 2 or k.shape[1] != 4:
            raise ValueError(f"stiffness must have shape (P, 4), got {k.shape}")
        if not np.all(np.isfinite(k)) or np.any(k < 0):
            raise ValueError("stiffness must be finite and non-negative")
        n = k.shape[0]
        peaks = np.zeros((n, 4))
        status = np.zeros(n, dtype=np.int64)
        complete = np.zeros(n, dtype=bool)
        limit = self.limited * (1.0 - self.feasibility_margin)
        alive = np.arange(n)
        state: NDArray[np.float64] | None = None
        step: NDArray[np.float64] | None = None  # each survivor's next step size [s]
        t = 0.0
        for stage, t_end in enumerate(self.stage_ends):
            if alive.size == 0:
                break
            m = alive.size
            chunk_size = m if cancel is None else max(1, int(chunk))
            parts = []
            for lo in range(0, m, chunk_size):
                if cancel is not None and cancel.is_set():
                    raise Cancelled
                rows = alive[lo : lo + chunk_size]
                # Per-system (m, 4) arrays: a fresh writable array keeps simulate_batch on
                # its already compiled signature even for m = 1.
                parts.append(
                    simulate_batch(
                        k[rows],
                        np.tile(self.case.damping, (rows.size, 1)),
                        load=self._load if stage == 0 else LoadSchedule.none(),
                        duration=t_end - t,
                        options=self.options,
                        state0=None if state is None else state[lo : lo + chunk_size],
                        step0=None if step is None else step[lo : lo + chunk_size],
                        mechanism=self.mechanism.body,
                    )
                )
            self.simulated_time += m * (t_end - t)
            result_peaks = np.concatenate([r.peaks for r in parts])
            result_status = np.concatenate([r.status for r in parts])
            final_state = np.concatenate([r.final_state for r in parts])
            last_step = np.concatenate([r.last_step for r in parts])
            peaks[alive] = np.maximum(peaks[alive], result_peaks)
            ok = result_status == 0
            status[alive[~ok]] = result_status[~ok]
            keep = ok & np.all(result_peaks <= limit, axis=1)
            alive = alive[keep]
            state = final_state[keep]
            step = last_step[keep]
            t = t_end
        complete[alive] = True
        self.simulations += n
        feasible = complete & is_feasible(peaks, self.limited, self.feasibility_margin)
        fitness = np.where(feasible, fitness_from_peaks(peaks, self.weights, self.control), np.inf)
        return Evaluation(peaks, fitness, feasible, complete, status)


@dataclass(frozen=True)
class StiffnessProblem:
    """What to optimise: the collision, the box and eq. (21)'s weights (SI).

    Attributes:
        case: the simulated collision.
        lower, upper: (4,) stiffness bounds [N·m/rad ×3, N/m], 0 < lower ≤ upper.
        weights: (4,) a_i of eq. (21).
        feasibility_margin: relative margin below the limited amplitudes.
        mechanism: the mechanism simulated (its file: ``mechanism_file``), whose
            Table 1 amplitudes eq. (21) and the feasibility test use.
    """

    case: CollisionCase = field(default_factory=CollisionCase)
    lower: NDArray[np.float64] = field(default_factory=lambda: DEFAULT_LOWER_BOUND.copy())
    upper: NDArray[np.float64] = field(default_factory=lambda: DEFAULT_UPPER_BOUND.copy())
    weights: NDArray[np.float64] = field(default_factory=lambda: DEFAULT_WEIGHTS.copy())
    feasibility_margin: float = DEFAULT_FEASIBILITY_MARGIN
    mechanism: Mechanism = PAPER

    def __post_init__(self) -> None:
        lower = _vector("lower_bound", self.lower, 4)
        upper = _vector("upper_bound", self.upper, 4)
        if np.any(lower <= 0):
            raise ValueError(f"lower_bound: must be positive, got {lower.tolist()}")
        if np.any(upper <= 0):
            raise ValueError(f"upper_bound: must be positive, got {upper.tolist()}")
        bad = np.flatnonzero(lower > upper)
        if bad.size:
            i = int(bad[0])
            raise ValueError(
                f"lower_bound: {JOINT_LABELS[i]} lower bound {lower[i]:.6g} is above the "
                f"upper bound {upper[i]:.6g}"
            )
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(self, "weights", check_weights(self.weights))

    def objective(self, **kwargs: object) -> StiffnessObjective:
        return StiffnessObjective(
            self.case,
            self.weights,
            mechanism=self.mechanism,
            feasibility_margin=self.feasibility_margin,
            **kwargs,  # type: ignore[arg-type]
        )


@dataclass
class StiffnessResult:
    """Outcome of one optimisation (the service response, SI).

    Attributes:
        success: a feasible optimum was found and the search was not cancelled.
        message: human-readable summary.
        stiffness: (4,) best stiffness [N·m/rad ×3, N/m] (NaN when none was found).
        fitness: its F_g (inf when none).
        peaks: (4,) its peaks [rad ×3, m] as evaluated by the optimiser.
        iterations, simulations: iterations run and simulations evaluated.
        criterion_met: fitness < 1.
        wall_time: seconds.
        stop_reason: "criterion", "max_iterations" or "cancelled".
        history: (iterations,) best fitness after each iteration.
        seed: the seed used.
    """

    success: bool
    message: str
    stiffness: NDArray[np.float64]
    fitness: float
    peaks: NDArray[np.float64]
    iterations: int
    simulations: int
    criterion_met: bool
    wall_time: float
    stop_reason: str
    history: NDArray[np.float64]
    seed: int | None

    def to_json(self) -> dict[str, object]:
        """The ``dock optimize --json`` keys (SI)."""

        def num(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {
            "success": self.success,
            "message": self.message,
            "stiffness": [num(x) for x in self.stiffness],
            "fitness": num(self.fitness),
            "peaks": [num(x) for x in self.peaks],
            "iterations": int(self.iterations),
            "simulations": int(self.simulations),
            "criterion_met": bool(self.criterion_met),
            "wall_s": float(self.wall_time),
        }


class StiffnessSearch:
    """One PSO search over a :class:`StiffnessProblem`, fed by :class:`Evaluation` batches.

    Keeps, next to the swarm, the peaks of the global best as the optimiser evaluated
    them. Several searches can share one batch evaluation (see dock_controller.study).
    """

    def __init__(
        self, problem: StiffnessProblem, settings: PSOSettings, *, require_convergence: bool = True
    ) -> None:
        self.problem = problem
        self.settings = settings
        self.swarm = ParticleSwarm(
            problem.lower, problem.upper, settings, require_convergence=require_convergence
        )
        self.best_peaks = np.full(4, np.nan)
        self.started = time.monotonic()
        self.finished: float | None = None
        self.cancelled = False

    @property
    def done(self) -> bool:
        return self.swarm.done

    def ask(self) -> NDArray[np.float64]:
        return self.swarm.ask()

    def tell(self, positions: NDArray[np.float64], evaluation: Evaluation) -> IterationReport:
        before = self.swarm.g_value
        report = self.swarm.tell(evaluation.fitness)
        if self.swarm.g is not None and self.swarm.g_value < before:
            rows = np.flatnonzero(np.all(positions == self.swarm.g[None, :], axis=1))
            self.best_peaks = evaluation.peaks[int(rows[0])].copy()
        if self.swarm.done and self.finished is None:
            self.finished = time.monotonic()
        return report

    def cancel(self) -> None:
        self.cancelled = True
        if not self.swarm.done:
            self.swarm.cancel()
            self.finished = time.monotonic()

    def result(self) -> StiffnessResult:
        r = self.swarm.result()
        wall = (time.monotonic() if self.finished is None else self.finished) - self.started
        found = r.best_position is not None
        stiffness = r.best_position if found else np.full(4, np.nan)
        if not found and r.stop_reason == "cancelled":
            message = (
                f"{r.evaluations} simulations, before any feasible stiffness was found (no result)"
            )
        elif not found:
            message = (
                f"no feasible stiffness found in {r.iterations} iterations "
                f"({r.evaluations} simulations): every particle exceeded a "
                "limited amplitude (Table 1); widen the bounds towards stiffer "
                "springs"
            )
        else:
            met = "F_g < 1 met" if r.best_value < 1.0 else "F_g < 1 not met"
            message = (
                f"best F_g = {r.best_value:.6g} ({met}) after {r.iterations} "
                f"iterations, {r.evaluations} simulations, {wall:.1f} s"
            )
        if r.stop_reason == "cancelled":
            message = f"cancelled after {r.iterations} iterations; {message}"
        return StiffnessResult(
            success=found and r.stop_reason != "cancelled",
            message=message,
            stiffness=np.asarray(stiffness, dtype=float),
            fitness=float(r.best_value),
            peaks=self.best_peaks.copy(),
            iterations=r.iterations,
            simulations=r.evaluations,
            criterion_met=found and r.best_value < 1.0,
            wall_time=wall,
            stop_reason=r.stop_reason,
            history=r.history,
            seed=self.settings.seed,
        )


def optimize_stiffness(
    problem: StiffnessProblem | None = None,
    settings: PSOSettings | None = None,
    callback: Callable[[IterationReport], bool | None] | None = None,
    *,
    cancel: threading.Event | None = None,
    objective: StiffnessObjective | None = None,
    require_convergence: bool = True,
) -> StiffnessResult:
    """Run the PSO of Section 4.3 on ``problem`` (default: Section 5.1, default box).

    ``callback(report)`` runs after every iteration (return False to cancel); setting
    ``cancel`` stops the search within one chunk of particles (the iteration under way
    is dropped; see :meth:`StiffnessObjective.evaluate`). Both return the best so far
    with success False.
    """
    problem = StiffnessProblem() if problem is None else problem
    settings = PSOSettings() if settings is None else settings
    objective = problem.objective() if objective is None else objective
    search = StiffnessSearch(problem, settings, require_convergence=require_convergence)
    while not search.done:
        z = search.ask()
        try:
            evaluation = objective.evaluate(z, cancel=cancel)
        except Cancelled:
            search.cancel()
            break
        report = search.tell(z, evaluation)
        stop = callback is not None and callback(report) is False
        if stop or (cancel is not None and cancel.is_set()):
            search.cancel()
    return search.result()
