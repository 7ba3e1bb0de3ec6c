"""One rollout: a plant advanced for a duration, open loop or with a controller (pure).

The shape of ``mujoco.rollout(model, data, ...)``: a plant built once
(:class:`dock_sim.plant.Plant`), one call that advances it, one result type
(:class:`Run`). Each control period k = 1..K (t_k = k / sensor_rate) it does what a
``sim_node`` and a ``controller_node`` in ``step_mode: lockstep`` do over the topics,
in the same order and with the same objects:

1. advance the plant one sensor period (the MR dampers' lag, the clutches and the
   brake: dock_sim.devices);
2. measure: the quantised, seeded encoders and Slide-Z sensor, the base angular
   velocity in base_link axes, the lock states (:class:`Sample`);
3. give the sample to the controller, if any, and take its command for stamp t_k;
4. apply the command; it acts over the next period (open loop: the dampers keep the
   coefficients they started with, the locks stay released).

A controller with a compiled path (:class:`FusedController`, the one
dock_controller.closed_loop builds) runs these four steps for the whole run in one
compiled call instead (dock_controller.fused_loop; a docking run with ``refine_dt``
> 0 in one call up to each period with contact, replayed with :func:`refine_period`).

In a docking run with ``refine_dt`` > 0 each period with contact is replayed from its
start with samples ``refine_dt`` apart, so that the contact metrics are those of the
passive experiment (dock_sim.contact_metrics), not the 10 ms means.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from dock_common.rotation import to_body_rows
from dock_common.stamps import seconds
from dock_sim import contact_metrics
from dock_sim import evaluation as ev
from dock_sim import layout as L
from dock_sim.attitude import to_body
from dock_sim.loads import mean_wrench
from dock_sim.plant import Plant

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Sample:
    """What sim_node publishes for stamp ``t`` (the controller's inputs)."""

    t: float  #: stamp [s] (as the messages carry it, whole nanoseconds)
    angles: Array  #: (3,) measured Gyro-X/Y/Z angles [rad]
    displacement: float  #: measured Slide-Z displacement [m]
    encoder_resolution: float  #: [rad per count]
    slide_resolution: float  #: [m per count]
    base_rate: list[float]  #: (3,) base angular velocity, base_link axes [rad/s]
    lock_state: NDArray[np.int64]  #: (4,) DamperState lock codes


class Controller(Protocol):
    """A controller a rollout can drive (dock_controller.closed_loop.CoreController)."""

    phases: list[tuple[float, str]]

    def step(self, sample: Sample) -> tuple[Array, NDArray[np.bool_]]:
        """The command for the sample's stamp: (damping (4,), lock (4,))."""
        ...


class FusedController(Controller, Protocol):
    """A controller with a compiled path: :func:`rollout` hands it the whole run
    (dock_controller.closed_loop.CoreController runs plant and controller in one
    compiled loop, dock_controller.fused_loop; it must give what :meth:`step` per
    period gives)."""

    def fused_rollout(self, plant: Plant, duration: float) -> Run:
        """The rollout of ``plant`` for ``duration`` with this controller."""
        ...


@dataclass
class Run:
    """One run, sampled at every control period k = 1..K (t_k = k / sensor_rate).

    The one result type of a rollout (open or closed loop, any scenario): what
    ``dock evaluate``'s metrics (:meth:`run_data`), the campaign criteria and the
    figures read.
    """

    t: Array  #: (K,) stamps [s]
    state: Array  #: (K, n) plant state (kane_model layout; docking: 37 values)
    samples: Array  #: (K, 4) measured x4, x5, x6 [rad], x10 [m] (the sensors)
    damping: Array  #: (K, 4) commanded coefficients at t_k (applied from t_k on)
    lock: NDArray[np.bool_]  #: (K, 4) commanded locks at t_k
    lock_state: NDArray[np.int64]  #: (K, 4) DamperState lock codes at t_k
    dissipated: Array  #: (K,) energy dissipated since the start [J]
    lock_energy: Array  #: (K,) the locks' part [J]
    force: Array  #: (K, 3) load on segment 5, mean over the period ending at t_k [N]
    torque: Array  #: (K, 3) external torque, the same mean [N·m] (docking: zero)
    phases: list[tuple[float, str]] = field(default_factory=list)  #: controller events
    status: str = "ok"  #: the integrator's message at the end
    scenario: str = ""  #: the scenario's registered name
    #: refined contact episodes (docking with refine_dt > 0), else None
    contact: list[contact_metrics.Episode] | None = None
    #: (4,) max |x4|, |x5|, |x6| [rad], |x10| [m] tracked inside the integrator's steps
    #: (its dense output, as the open loop's Trajectory.peaks); the sampled peaks of
    #: :meth:`run_data` are those of the 10 ms samples a bag holds
    peaks: Array | None = None

    def run_data(self) -> ev.RunData:
        """dock_sim.evaluation.RunData of this run (what a lock-step bag holds)."""
        s = self.state
        w = to_body_rows(s[:, L.QUAT], s[:, L.BASE_OMEGA])  # to_body per row, vectorised
        v = to_body_rows(s[:, L.QUAT], s[:, L.BASE_VEL])
        return ev.RunData(
            start_time=0.0,
            js_t=self.t,
            q=s[:, L.JOINT_X],
            qd=s[:, L.JOINT_Y],
            odom_t=self.t,
            quat=s[:, L.QUAT],
            pos=s[:, L.BASE_POS],
            v_body=v,
            w_body=w,
            ds_t=self.t,
            lock_state=self.lock_state,
            dissipated=self.dissipated,
            lock_energy=self.lock_energy,
            load_t=self.t,
            force=self.force,
            torque=self.torque,
            phases=list(self.phases),
        )

    def contact_summary(self) -> dict[str, float | int | None] | None:
        """The refined contact metrics (dock_sim.contact_metrics.summary), or None."""
        return None if self.contact is None else contact_metrics.summary(self.contact)


def _measure(plant: Plant, t: float) -> Sample:
    s = plant.sim.state
    _, angles = plant.encoder.measure(s[L.GYRO])
    _, x = plant.slide.measure(s[L.I_SLIDE])
    return Sample(
        t=t,
        angles=angles,
        displacement=float(x),
        encoder_resolution=2.0 * math.pi / plant.encoder.counts_per_revolution,
        slide_resolution=plant.slide.resolution,
        base_rate=to_body(s[L.QUAT].tolist(), s[L.BASE_OMEGA].tolist()),
        lock_state=plant.dev.lock_state(),
    )


def refine_period(plant: Plant, before, t_prev: float, t_end: float, dt: float):
    """Replay one period from its start (a copy of the devices and model) with samples
    dt apart: (t, force, torque, normal) of the contact, a sample at t standing for
    [t, t + dt] as in the docking experiment. The samples are taken at the middle of
    each dt (t + dt/2), never on the devices' 1 ms step bounds (DeviceSimulator.advance
    returns a sample on a bound twice)."""
    n = max(int(round((t_end - t_prev) / dt)), 1)
    ts = t_prev + dt * (np.arange(n) + 0.5)
    states = before.advance(t_end, sample_times=ts)[:n]
    target = plant.target
    _, force, torque, normal = contact_metrics.contact_samples(
        states,
        np.ascontiguousarray(before.sim.extra),
        target.probe_offset,
        plant.sim.mechanism,
        plant.sim.stiffness,
        plant.sim.damping,
    )
    return ts[: states.shape[0]] - 0.5 * dt, force, torque, normal


class _Record:
    """The outputs of :func:`rollout`'s periods, preallocated for ``n`` (the fields of
    :class:`Run` up to ``torque``)."""

    def __init__(self, n: int, n_state: int) -> None:
        self.t = np.zeros(n)
        self.state = np.zeros((n, n_state))
        self.samples = np.zeros((n, 4))
        self.damping = np.zeros((n, 4))
        self.lock = np.zeros((n, 4), dtype=bool)
        self.lock_state = np.zeros((n, 4), dtype=np.int64)
        self.energy = np.zeros((n, 2))  # dissipated, lock energy
        self.force = np.zeros((n, 3))
        self.torque = np.zeros((n, 3))

    def put(
        self,
        k: int,
        sample: Sample,
        state: Array,
        damping: Array,
        lock: NDArray[np.bool_],
        report: dict[str, Any],
    ) -> None:
        """Period k: the plant state and sample of stamp ``sample.t``, the command, the
        devices' energies."""
        self.t[k], self.state[k] = sample.t, state
        self.samples[k, :3], self.samples[k, 3] = sample.angles, sample.displacement
        self.damping[k], self.lock[k], self.lock_state[k] = damping, lock, sample.lock_state
        self.energy[k] = float(report["dissipated_energy"]), float(report["lock_energy"])

    def run(
        self,
        k_done: int,
        plant: Plant,
        phases: list[tuple[float, str]],
        contact: list[contact_metrics.Episode] | None,
    ) -> Run:
        """The :class:`Run` of the first ``k_done`` periods."""
        sl = slice(0, k_done)
        return Run(
            t=self.t[sl],
            state=self.state[sl],
            samples=self.samples[sl],
            damping=self.damping[sl],
            lock=self.lock[sl],
            lock_state=self.lock_state[sl],
            dissipated=self.energy[sl, 0],
            lock_energy=self.energy[sl, 1],
            force=self.force[sl],
            torque=self.torque[sl],
            phases=phases,
            status=plant.sim.message,
            scenario=plant.spec.name,
            contact=contact,
            peaks=np.asarray(plant.sim.peaks, dtype=float).copy(),
        )


def _periods(
    plant: Plant, controller: Controller | None, n: int, refine: float, rec: _Record
) -> tuple[int, list[tuple[Array, Array, Array, Array]]]:
    """Steps 1-4 of the module docstring for periods k = 0..n-1 into ``rec``: (the
    periods done (fewer if the integrator stopped), the refined contact pieces)."""
    sim, dev, docking = plant.sim, plant.dev, plant.target
    dt = 1.0 / plant.settings.sensor_rate
    pieces: list[tuple[Array, Array, Array, Array]] = []
    damping0 = dev.dampers.commanded.copy() / plant.damper_scale
    no_lock = np.zeros(4, dtype=bool)
    for k in range(n):
        t_prev = k * dt
        t_sim = (k + 1) * dt
        t = seconds(round(t_sim * 1e9))  # the stamp as the node's messages carry it
        v_target = sim.state[L.TARGET_VEL].copy() if docking is not None else None
        before = copy.deepcopy(dev) if refine > 0 else None
        dev.advance(t_sim)
        if not sim.ok:
            return k, pieces
        s = sim.state
        # --- what sim_node publishes for stamp t
        sample = _measure(plant, t)
        rep = dev.report()
        # --- the controller's command for stamp t; it acts from t on
        if controller is not None:
            damping, lock = controller.step(sample)
            plant.command(damping, lock)
        else:
            damping, lock = damping0, no_lock
        rec.put(k, sample, s, damping, lock, rep)
        if docking is not None:  # contact force on the plate: -m_t·Δv_t/dt
            rec.force[k] = -docking.target_mass * (s[L.TARGET_VEL] - v_target) / dt
            if before is not None and np.any(rec.force[k] != 0.0):
                pieces.append(refine_period(plant, before, t_prev, t_sim, refine))
        else:
            w = mean_wrench(plant.load, t_prev, t_sim)
            if w is not None:
                rec.force[k], rec.torque[k] = w[:3], w[3:]
    return n, pieces


def rollout(plant: Plant, controller: Controller | None, duration: float) -> Run:
    """Advance ``plant`` for ``duration`` simulated seconds after the scenario start.

    Args:
        plant: built by :meth:`dock_sim.plant.Plant.build` (it is advanced in place).
        controller: None for open loop, else its command each control period.
        duration: simulated time [s], finite and > 0.
    """
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration: must be finite and > 0, got {duration}")
    refine = plant.settings.refine_dt if plant.target is not None else 0.0
    fused = getattr(controller, "fused_rollout", None)
    if fused is not None:  # the compiled loop (FusedController)
        return fused(plant, duration)
    n = int(round(duration * plant.settings.sensor_rate))
    rec = _Record(n, plant.sim.n_state)
    phases = controller.phases if controller is not None else []
    k_done, pieces = _periods(plant, controller, n, refine, rec)
    contact = None
    if refine > 0:
        if pieces:
            cat = [np.concatenate([p[i] for p in pieces]) for i in range(4)]
            contact = contact_metrics.episodes(*cat, dt=refine)
        else:
            contact = []
    return rec.run(k_done, plant, phases, contact)
