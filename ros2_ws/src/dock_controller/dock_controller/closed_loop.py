"""The closed loop in one process: plant, sensor models and controller, no ROS graph.

The second host of :class:`dock_controller.controller_core.ControllerCore` (the first
is ``controller_node``). :class:`CoreController` feeds it the samples of each control
period in the order controller_node's callbacks do; :func:`dock_sim.rollout.rollout`
drives the plant (:class:`dock_sim.plant.Plant`, built once from
:class:`~dock_sim.plant.PlantSettings`) exactly as a ``sim_node`` in
``step_mode: lockstep`` does, so an offline run and a lock-step node run give the same
command sequence (a test checks it).

Scenarios: every one of the registry (dock_sim.scenarios): ``pulse_6d``, ``custom``
and ``unidirectional`` pulses with any load, duration and start, a ``wrench_csv``
series (Table 6 springs, the dampers starting at sim_node's default damping), and
``docking`` with any target (the MR dampers starting at Table 9 Damping 1).

API: :func:`run` → :class:`dock_sim.rollout.Run` (arrays by tick; ``LoopResult`` is
its old name), :meth:`~dock_sim.rollout.Run.run_data` → dock_sim.evaluation's RunData
for the ``dock evaluate`` metrics (:func:`evaluate`); :func:`run_many` runs a list of
:class:`Job` on workers (one thread per core by default; :class:`Workers` keeps them
across calls), for searches, campaigns and robustness studies.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dock_controller import controller_kernel as K
from dock_controller import fused_loop
from dock_controller.controller_core import ControllerCore
from dock_controller.controller_settings import PARAMETERS, ControllerSettings
from dock_sim import evaluation as ev
from dock_sim.description import PAPER, Mechanism, read_mechanism
from dock_sim.plant import Plant, PlantSettings
from dock_sim.rollout import Run, Sample, rollout
from dock_sim.scenarios import SCENARIOS

__all__ = [
    "SCENARIOS",
    "CoreController",
    "Job",
    "LoopResult",
    "PlantSettings",
    "Workers",
    "controller_settings",
    "run",
    "run_many",
]

#: The result of :func:`run` (one type for every run: dock_sim.rollout.Run).
LoopResult = Run

#: What a closed loop is given as its controller: the typed settings, or the parameter
#: values by name (validated by :func:`controller_settings`).
Controller = ControllerSettings | Mapping[str, Any]


def controller_settings(controller: Controller, mode: str | None = None) -> ControllerSettings:
    """The typed controller settings of ``controller`` with ``mode`` (if given): values by
    name are checked by controller_node's rules (controller_settings.PARAMETERS; the
    defaults for those not given). ValueError "name: reason" for a refused value."""
    changes: dict[str, Any] = {} if mode is None else {"mode": mode}
    if isinstance(controller, ControllerSettings):
        base = controller
    else:
        base = PARAMETERS.settings()
        changes = {**controller, **changes}
    problem = PARAMETERS.validate(changes, base)
    if problem is not None:
        raise ValueError(problem)
    return PARAMETERS.replace(base, changes)


class CoreController:
    """controller_node's side of a rollout: the samples of one stamp into
    :class:`~dock_controller.controller_core.ControllerCore`, its command out, in the
    order the node's callbacks run (dock_sim.rollout.Controller)."""

    def __init__(self, mode: str, controller: Controller, mechanism: Mechanism = PAPER) -> None:
        settings = controller_settings(controller, mode)
        self.core = ControllerCore(settings, now=0.0, mechanism=mechanism)
        # the phase it starts in, at the run's start (t = 0), as controller_node reports
        # it in its first diagnostics (the node pair's phase list starts there too)
        self.phases: list[tuple[float, str]] = [(0.0, self.core.phase.value)]

    def step(self, sample: Sample) -> tuple[np.ndarray, np.ndarray]:
        core, t = self.core, sample.t
        K.controller_inputs(  # the samples, as joint_sample x4, base_rate_sample, lock_state
            core.st,
            core.par,
            t,
            np.ascontiguousarray(sample.angles, dtype=float),
            float(sample.displacement),
            float(sample.encoder_resolution),
            float(sample.slide_resolution),
            np.asarray(sample.base_rate, dtype=float),
            np.asarray(sample.lock_state, dtype=np.int64),
        )
        before = core.phase
        core.watchdog(t)
        cmd = core.tick(t) or core.failsafe_command()
        if core.phase is not before:
            self.phases.append((t, core.phase.value))
        return cmd.damping, cmd.lock

    def fused_rollout(self, plant: Plant, duration: float) -> Run:
        """The whole rollout in one compiled call (dock_controller.fused_loop): what
        dock_sim.rollout.rollout calls for this controller instead of :meth:`step`
        per period."""
        run, codes = fused_loop.fused_rollout(plant, self.core, duration)
        new = fused_loop.phase_list(run.t, codes)
        if self.phases and new and new[0][1] == self.phases[-1][1]:
            new = new[1:]
        self.phases.extend(new)
        run.phases = self.phases
        return run


def run(
    mode: str, controller: Controller, duration: float, plant: PlantSettings | None = None
) -> Run:
    """One closed-loop run of ``duration`` simulated seconds.

    Args:
        mode: the controller mode (overrides ``controller["mode"]``).
        controller: the controller settings (typed, or controller_node's parameter
            values by name: :func:`controller_settings`).
        duration: simulated time [s] after the scenario start (t = 0).
        plant: the simulated side (default :class:`PlantSettings`: the Section 5.1 pulse).
            The controller controls the plant's mechanism (``plant.mechanism``), as a
            controller_node and a sim_node given the same ``mechanism_file``; a
            ``mechanism_file`` among the settings must name that mechanism.
    """
    plant = plant or PlantSettings()
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration: must be finite and > 0, got {duration}")
    settings = controller_settings(controller, mode)
    named = settings.mechanism_file
    if named and read_mechanism(named) != plant.mechanism:
        raise ValueError(
            f"mechanism_file: {named} is not the plant's mechanism "
            f"({plant.mechanism.source or 'the paper'}'s); the closed loop controls the plant's"
        )
    core = CoreController(mode, settings, plant.mechanism)
    return rollout(Plant.build(plant), core, duration)


def evaluate(result: Run, duration: float) -> dict[str, Any]:
    """The ``dock evaluate`` metrics of an offline run (dock_sim.evaluation); a docking
    run with refined contact (PlantSettings.refine_dt) adds its contact metrics
    (dock_sim.contact_metrics, as the passive docking experiment has them)."""
    r = ev.evaluate_run(result.run_data(), duration)
    contact = result.contact_summary()
    if contact is not None:
        r["contact"] = contact
    r["paper_units"] = ev.to_paper(r)
    r["integrator_status"] = result.status
    # "peaks" are the 10 ms samples' (what a bag holds, dock evaluate's); these are
    # tracked inside the integrator's steps (dock simulate's open loop and campaigns')
    if result.peaks is not None:
        r["integrator_peaks"] = [float(v) for v in result.peaks]
    return r


@dataclass(frozen=True)
class Job:
    """One closed-loop run for :func:`run_many`."""

    mode: str
    controller: Controller
    duration: float
    plant: PlantSettings = field(default_factory=PlantSettings)
    metrics: bool = True  #: also compute the dock evaluate metrics (in the worker)


def _run_job(job: Job) -> tuple[Run, dict[str, Any] | None]:
    result = run(job.mode, job.controller, job.duration, job.plant)
    return result, evaluate(result, job.duration) if job.metrics else None


#: The kinds of worker pool :class:`Workers` runs the jobs on.
POOLS = ("threads", "processes")


class Workers:
    """Workers for :func:`run_many`, started on first use and kept until :meth:`close`
    (a ``with`` block): a search that runs many batches (``dock tune``'s generations)
    pays their start once, not once per batch.

    Threads by default: the fused loop's compiled call (the plant, devices, sensors
    and controller of a whole run, about four fifths of a job's CPU) releases the
    GIL, so two threads run two cases at once on two cores, with no process to start,
    no kernels to load again and no result to pickle; the jobs' Python (the plant's
    and controller's construction, the metrics) takes turns. ``pool="processes"``:
    worker processes, for jobs whose Python part dominates.

    Args:
        processes: workers (default: one per core; 1: every job in this process, no
            pool).
        pool: ``"threads"`` or ``"processes"`` (:data:`POOLS`).
    """

    def __init__(self, processes: int | None = None, pool: str = "threads") -> None:
        import os

        if pool not in POOLS:
            raise ValueError(f"pool: must be one of {', '.join(POOLS)}, got {pool!r}")
        self.processes = processes or os.cpu_count() or 1
        self.pool = pool
        self._pool: Any = None

    def __enter__(self) -> Workers:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the workers (they finish the jobs they hold)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def run(self, jobs: Sequence[Job]) -> list[tuple[Run, dict[str, Any] | None]]:
        """Every job, in order of the list: (result, metrics or None) per job. The jobs
        go to the workers in chunks (about four per worker), so that a batch costs a
        handful of round trips, not one per case."""
        if self.processes <= 1 or len(jobs) <= 1:
            return [_run_job(job) for job in jobs]
        if self._pool is None:
            from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

            kind = ThreadPoolExecutor if self.pool == "threads" else ProcessPoolExecutor
            self._pool = kind(max_workers=self.processes)
        if self.pool == "threads":
            return list(self._pool.map(_run_job, jobs))
        chunk = max(1, len(jobs) // (4 * min(self.processes, len(jobs))))
        return list(self._pool.map(_run_job, jobs, chunksize=chunk))


def run_many(
    jobs: Sequence[Job],
    processes: int | None = None,
    workers: Workers | None = None,
    pool: str = "threads",
) -> list[tuple[Run, dict[str, Any] | None]]:
    """Run every job, in order of the list, on ``workers`` (kept by the caller across
    batches), else on ``processes`` workers of kind ``pool`` started for this call
    (default: one thread per core; 1: in this process; :class:`Workers`). Returns
    (result, metrics or None) per job.

    Each run is one compiled call (the fused loop, which releases the GIL; a docking
    with refined contact one per contact period). A pool of workers rather than one
    numba ``prange`` call: each case carries its own plant, devices and sensor
    generators, which the compiled loop takes as objects, not as rows of one packed
    batch."""
    if workers is not None:
        return workers.run(jobs)
    with Workers(processes, pool) as own:
        return own.run(jobs)
