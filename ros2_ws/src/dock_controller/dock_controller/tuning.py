"""Tuning the capture: scenarios, objectives and a Pareto search over the closed loop.

Pure (no rclpy). Every evaluation is a run of :mod:`dock_controller.closed_loop` (the
controller core of controller_node against the simulator and the quantised, seeded,
noisy sensors), judged with the ``dock evaluate`` metrics (dock_sim.evaluation).

Cases: the Section 5.1 pulse (Table 6 springs, MR dampers starting at Table 9
Damping 1) and the Section 6 docking (mode ``damping1``), each with sensor noise and
17-bit quantisation, seeded (:func:`cases`).

Goal (issue 9): captured (every joint rate below 1 deg/s and 1 mm/s and every lock
engaged, both for good) within 2 s on the pulse and 1 s on the docking, held offsets
at most 2 deg and 1 mm. Objectives of one setting, each the worst over the cases
(:func:`objectives`, all minimised):

* ``capture``: capture time / the case's goal time (≤ 1 meets the goal; a run that is
  not captured counts as its duration / goal + 1);
* ``offset``: the largest held offset / its goal (2 deg, 1 mm) (:data:`NOT_CAPTURED`
  when a case is not captured);
* ``base_rate``: peak |ω_base| [rad/s];
* ``jolt``: the lock jolt against the collision's peak before the first lock
  (``jolt_ratio_before_lock``; :data:`NOT_CAPTURED` when a case is not captured).

Search (:func:`search`): optuna's NSGA-II sampler, seeded, one generation
(``population`` settings) asked at a time and all its cases run on one process
pool kept for the whole search (closed_loop.Workers), then told; trial 0 is the
starting setting; a point the sampler repeats is not run again. The Pareto front
is optuna's (``study.best_trials``). Search spaces per locking strategy:
:data:`SPACES`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dock_controller import closed_loop
from dock_controller.controller_settings import PARAMETERS, read_mechanism
from dock_sim import layout as L
from dock_sim.plant import PlantSettings
from dock_sim.scenarios import ScenarioSpec, spec_from_text

#: Goal times [s] and durations of the runs [s] per scenario.
GOAL_TIME = {"pulse_6d": 2.0, "docking": 1.0}
DURATION = {"pulse_6d": 4.0, "docking": 3.0}
#: Held-offset goal: 2 deg on the gyros, 1 mm on Slide-Z [rad ×3, m].
OFFSET_GOAL = np.array([math.radians(2.0)] * 3 + [1e-3])
#: Sensor noise of the cases: about one count rms on each sensor [rad], [m].
ENCODER_NOISE_STD = 5e-5
DISPLACEMENT_NOISE_STD = 1e-6
OBJECTIVES = ("capture", "offset", "base_rate", "jolt")
#: The offset and jolt objectives of a case left uncaptured (no lock, or not for
#: good): such a setting holds nothing and has no lock jolt, but is no choice either.
NOT_CAPTURED = 1000.0


@dataclass(frozen=True)
class Case:
    """One scenario run: the plant and its duration [s]."""

    name: str
    plant: closed_loop.PlantSettings
    duration: float

    @property
    def goal_time(self) -> float:
        return GOAL_TIME[_kind(self.name)]


def _kind(scenario: str) -> str:
    """ "docking" or "pulse_6d": whose goal time and duration a scenario takes."""
    return "docking" if scenario.partition(":")[0] == "docking" else "pulse_6d"


def check_scenario(scenario: str) -> str | None:
    """Why ``scenario`` (a name of the registry, 'unidirectional:<axis>',
    'wrench_csv:<file>', 'docking:<mode>') cannot be a tuning case, or None."""
    try:
        PlantSettings(scenario=_scenario(scenario))
    except ValueError as err:
        return str(err)
    return None


def _scenario(scenario: str) -> str | ScenarioSpec:
    # the two named cases as names (the plant's own defaults), any other as a spec
    return scenario if scenario in GOAL_TIME else spec_from_text(scenario)


def cases(
    noise_seed: int = 0, scenarios: Sequence[str] = ("pulse_6d", "docking"), **plant: Any
) -> list[Case]:
    """The tuning cases: each scenario with noise, quantisation and ``noise_seed``
    (any scenario of the registry: a pulse takes the pulse's goal time and duration,
    a docking the docking's)."""
    out = []
    for sc in scenarios:
        kw = {
            "encoder_noise_std": ENCODER_NOISE_STD,
            "displacement_noise_std": DISPLACEMENT_NOISE_STD,
            **plant,
        }
        out.append(
            Case(
                sc,
                closed_loop.PlantSettings(scenario=_scenario(sc), noise_seed=noise_seed, **kw),
                DURATION[_kind(sc)],
            )
        )
    return out


# ------------------------------------------------------------------ one evaluation
@dataclass(frozen=True)
class Outcome:
    """The metrics of one case that the goal and the objectives need (SI)."""

    case: str
    captured: bool
    capture_s: float | None  #: max(locks engaged for good, rates at rest for good)
    offsets: tuple[float, ...]  #: held offsets (or the last positions) [rad ×3, m]
    peaks_over_limited: bool  #: any joint past Table 1's limited amplitude
    peaks: tuple[float, ...]
    base_peak_rate: float  #: [rad/s]
    jolt_ratio: float | None  #: dock_sim.evaluation's jolt_ratio
    jolt_ratio_before_lock: float | None
    energy_j: float | None
    first_lock_s: float | None
    status: str
    metrics: dict[str, Any] = field(default_factory=dict, compare=False)


def outcome(case: Case, metrics: Mapping[str, Any], last_q: Sequence[float]) -> Outcome:
    """The :class:`Outcome` of ``dock evaluate`` metrics of a run of ``case``."""
    cap, rest = metrics["capture_s"], metrics["rest_s"]
    captured = cap is not None and rest is not None
    offsets = metrics["capture_offsets"] if metrics["capture_offsets"] is not None else last_q
    return Outcome(
        case=case.name,
        captured=captured,
        capture_s=max(cap, rest) if captured else None,
        offsets=tuple(float(v) for v in offsets),
        peaks_over_limited=bool(any(metrics["above_limited_amplitude"])),
        peaks=tuple(metrics["peaks"]),
        base_peak_rate=float(metrics["base_peak_rate"]),
        jolt_ratio=metrics["jolt_ratio"],
        jolt_ratio_before_lock=metrics["jolt_ratio_before_lock"],
        energy_j=metrics["energy_total_j"],
        first_lock_s=metrics["first_lock_s"],
        status=metrics["integrator_status"],
        metrics=dict(metrics),
    )


def run_all(
    jobs: Sequence[tuple[str, Mapping[str, Any], Case]],
    processes: int | None = None,
    workers: closed_loop.Workers | None = None,
) -> list[Outcome]:
    """Every job (mode, settings, case), in order, on ``workers`` (else ``processes``
    workers started for this call; default one per core):
    :func:`dock_controller.closed_loop.run_many`."""
    runs = closed_loop.run_many(
        [closed_loop.Job(mode, settings, c.duration, c.plant) for mode, settings, c in jobs],
        processes,
        workers,
    )
    out = []
    for (_, _, case), (result, metrics) in zip(jobs, runs, strict=True):
        last = result.state[-1, L.JOINT_X] if len(result.t) else np.zeros(4)
        out.append(outcome(case, metrics, last.tolist()))
    return out


def objectives(outcomes: Sequence[Outcome], case_list: Sequence[Case]) -> tuple[float, ...]:
    """(capture, offset, base_rate, jolt) of one setting: worst over the cases."""
    cap, off, rate, jolt = [], [], [], []
    for o, c in zip(outcomes, case_list, strict=True):
        t = o.capture_s if o.captured else c.duration + c.goal_time
        cap.append(t / c.goal_time)
        off.append(float(np.max(np.abs(o.offsets) / OFFSET_GOAL)) if o.captured else NOT_CAPTURED)
        rate.append(o.base_peak_rate)
        jolt.append((o.jolt_ratio_before_lock or 0.0) if o.captured else NOT_CAPTURED)
    return max(cap), max(off), max(rate), max(jolt)


# ------------------------------------------------------------------ search spaces
@dataclass(frozen=True)
class Dimension:
    """One searched quantity: its range and how it sets the controller's parameters."""

    name: str
    low: float
    high: float
    unit: str
    apply: Callable[[float, dict[str, Any]], None]
    current: Callable[[Mapping[str, Any]], float]  #: the value a setting has
    log: bool = False


def _mr_range(v: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """The MR range (off-state, maximum) of the settings' mechanism_file (the paper's)."""
    mech = read_mechanism(str(v.get("mechanism_file", "") or ""))
    return mech.damping_off, mech.damping_max


def _brake_scale(s: float, v: dict[str, Any]) -> None:
    off, top = _mr_range(v)
    v["swing_brake_damping"] = (off + s * (top - off)).tolist()


def _brake_scale_of(v: Mapping[str, Any]) -> float:
    c = np.asarray(v["swing_brake_damping"], dtype=float)
    off, top = _mr_range(v)
    return float(np.mean((c - off) / (top - off)))


def _set(name: str) -> Callable[[float, dict[str, Any]], None]:
    def apply(x: float, v: dict[str, Any]) -> None:
        v[name] = float(x)

    return apply


def _get(name: str) -> Callable[[Mapping[str, Any]], float]:
    return lambda v: float(v[name])


def _lock_rate_scale_of(v: Mapping[str, Any]) -> float:
    default = np.asarray(PARAMETERS.by_name["lock_rate_threshold"].default, dtype=float)
    return float(np.mean(np.asarray(v["lock_rate_threshold"], dtype=float) / default))


def _lock_rate_scale(s: float, v: dict[str, Any]) -> None:
    v["lock_rate_threshold"] = [
        s * float(x) for x in PARAMETERS.by_name["lock_rate_threshold"].default
    ]


SPACES: dict[str, tuple[Dimension, ...]] = {
    "swing": (
        Dimension("swing_brake_scale", 0.05, 1.0, "of the MR range", _brake_scale, _brake_scale_of),
        Dimension(
            "swing_lead_time", 0.0, 0.08, "s", _set("swing_lead_time"), _get("swing_lead_time")
        ),
        Dimension("buffer_time", 0.0, 0.2, "s", _set("buffer_time"), _get("buffer_time")),
    ),
    "rate": (
        Dimension(
            "lock_rate_scale",
            0.25,
            1.0,
            "of the default threshold",
            _lock_rate_scale,
            _lock_rate_scale_of,
            log=True,
        ),
        Dimension("hold_time", 0.0, 0.5, "s", _set("hold_time"), _get("hold_time")),
        Dimension("buffer_time", 0.0, 0.3, "s", _set("buffer_time"), _get("buffer_time")),
    ),
}
"""Searched dimensions per ``lock_strategy``. swing_brake_scale sets
swing_brake_damping = off + s·(max − off) on every joint (the MR range of the
settings' mechanism_file); lock_rate_scale multiplies
the default lock_rate_threshold (which must stay below collision_rate_threshold)."""


def settings_of(base: Mapping[str, Any], strategy: str, x: Mapping[str, float]) -> dict[str, Any]:
    """The controller settings of point ``x`` of ``SPACES[strategy]``, validated."""
    v = {**base, "lock_strategy": strategy}
    changed: dict[str, Any] = {"lock_strategy": strategy}
    for d in SPACES[strategy]:
        before = dict(v)
        d.apply(float(x[d.name]), v)
        changed.update({k: v[k] for k in v if before.get(k) != v[k]})
    problem = PARAMETERS.validate(changed, PARAMETERS.settings(base))
    if problem is not None:
        raise ValueError(problem)
    return v


# ------------------------------------------------------------------ the search
@dataclass
class Trial:
    """One searched setting, its outcomes per case and objectives."""

    number: int
    x: dict[str, float]
    outcomes: list[Outcome]
    values: tuple[float, ...]
    front: bool = False


def search(
    mode: str,
    base: Mapping[str, Any],
    strategy: str,
    trials: int,
    population: int,
    seed: int,
    case_list: Sequence[Case],
    processes: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[Trial]:
    """NSGA-II over ``SPACES[strategy]``: ``trials`` settings (``population`` per
    generation), every case of each; returns all trials, the front marked."""
    import optuna

    if strategy not in SPACES:
        raise ValueError(f"strategy: unknown {strategy!r}; expected one of {list(SPACES)}")
    if trials < 1 or population < 2:
        raise ValueError("trials must be >= 1 and population >= 2")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.NSGAIISampler(population_size=population, seed=seed)
    study = optuna.create_study(directions=["minimize"] * len(OBJECTIVES), sampler=sampler)
    dims = {
        d.name: optuna.distributions.FloatDistribution(d.low, d.high, log=d.log)
        for d in SPACES[strategy]
    }
    # trial 0 is the setting the search starts from (``base``), inside the bounds
    study.enqueue_trial(
        {d.name: min(max(d.current(base), d.low), d.high) for d in SPACES[strategy]}
    )
    out: list[Trial] = []
    seen: dict[tuple[float, ...], list[Outcome]] = {}  # NSGA-II repeats points
    with closed_loop.Workers(processes) as workers:  # one pool for every generation
        _generations(
            study,
            dims,
            mode,
            base,
            strategy,
            trials,
            population,
            case_list,
            workers,
            progress,
            out,
            seen,
        )
    best = {t.number for t in study.best_trials}
    for t in out:
        t.front = t.number in best
    return out


def _generations(
    study: Any,
    dims: Mapping[str, Any],
    mode: str,
    base: Mapping[str, Any],
    strategy: str,
    trials: int,
    population: int,
    case_list: Sequence[Case],
    workers: closed_loop.Workers,
    progress: Callable[[int, int], None] | None,
    out: list[Trial],
    seen: dict[tuple[float, ...], list[Outcome]],
) -> None:
    """Ask, run and tell one generation at a time until ``trials`` are in ``out``."""
    n = len(case_list)
    while len(out) < trials:
        batch = [study.ask(dims) for _ in range(min(population, trials - len(out)))]
        points = [{d: float(t.params[d]) for d in dims} for t in batch]
        new = list(
            dict.fromkeys(tuple(p.values()) for p in points if tuple(p.values()) not in seen)
        )
        jobs = [
            (mode, settings_of(base, strategy, dict(zip(dims, key, strict=True))), c)
            for key in new
            for c in case_list
        ]
        res = run_all(jobs, workers=workers)
        for i, key in enumerate(new):
            seen[key] = res[i * n : (i + 1) * n]
        for ot, p in zip(batch, points, strict=True):
            outs = seen[tuple(p.values())]
            values = objectives(outs, case_list)
            study.tell(ot, list(values))
            out.append(Trial(ot.number, p, outs, values))
        if progress is not None:
            progress(len(out), trials)
