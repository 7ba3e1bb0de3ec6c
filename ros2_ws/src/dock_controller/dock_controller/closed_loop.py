"""The closed loop in one process: simulator, sensor models and controller, no ROS graph.

The second host of :class:`dock_controller.controller_core.ControllerCore` (the first
is ``controller_node``). Each control period it does what a ``sim_node`` in
``step_mode: lockstep`` and a ``controller_node`` in ``step_mode: lockstep`` do over
the topics, in the same order and with the same objects:

1. advance the plant one sensor period, ``t_k = k / sensor_rate`` (dock_sim.devices
   DeviceSimulator over dock_sim.simulation.Simulator: the MR dampers' lag, the
   clutches and the brake);
2. measure: the 17-bit encoders and the Slide-Z sensor of dock_sim.sensors with their
   quantisation and seeded noise (the generators seeded as sim_node seeds them from
   ``noise_seed``), the base angular velocity in base_link axes, the lock states;
3. give every sample to the core and take its command for stamp ``t_k``;
4. apply the command to the devices; it acts over the next period.

So an offline run and a lock-step node run give the same command sequence (a test
checks it). Scenarios: ``pulse_6d`` (Section 5.1 pulse at t = 0, Table 6 springs, the
dampers starting at sim_node's default damping) and ``docking`` (Section 6 in mode
``damping1``, the MR dampers starting at Table 9 Damping 1).

API: :class:`PlantSettings` (the sim_node side), :func:`run` → :class:`LoopResult`
(arrays by tick), :meth:`LoopResult.run_data` → dock_tools' RunData for the
``dock evaluate`` metrics (:func:`evaluate`); :func:`run_many` runs a list of
:class:`Job` on worker processes (one per core by default), for searches and
robustness studies.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dock_common.paper_tables import DAMPING_TABLE3, STIFFNESS_TABLE6, TABLE2
from dock_common.stamps import seconds
from dock_controller.controller_core import ControllerCore
from dock_sim import layout as L
from dock_sim.attitude import to_body
from dock_sim.devices import DeviceParameters, DeviceSimulator
from dock_sim.docking_experiment import MODES as DOCKING_MODES
from dock_sim.docking_experiment import DockingScenario
from dock_sim.docking_session import DOCKING_H_MAX
from dock_sim.integrator import KIND_DOCKING
from dock_sim.loads import LoadSchedule, mean_wrench
from dock_sim.sensors import (
    COUNTS_PER_REVOLUTION_DEFAULT,
    DISPLACEMENT_RESOLUTION_DEFAULT,
    Encoder,
    LinearDisplacementSensor,
)
from dock_sim.sim_settings import tick_options
from dock_sim.simulation import IntegratorOptions, Simulator

Array = NDArray[np.float64]

SCENARIOS = ("pulse_6d", "docking")
#: sim_node's integrator defaults (method, rtol, rk4 step).
_OPT = IntegratorOptions()


@dataclass(frozen=True)
class PlantSettings:
    """The simulated side: sim_node's parameters that a closed-loop run depends on.

    Attributes:
        scenario: "pulse_6d" (Section 5.1) or "docking" (Section 6).
        docking_mode: Table 9 mode of the docking run ("damping1": the controller's
            MR dampers start at Damping 1).
        sensor_rate: control and sensor rate [Hz].
        encoder_counts_per_revolution: gyro encoder resolution (17 bit default).
        displacement_resolution: Slide-Z sensor resolution [m per count].
        encoder_noise_std: Gaussian encoder noise before quantisation [rad].
        displacement_noise_std: Gaussian slide noise before quantisation [m].
        noise_seed: seed of both noise generators (as sim_node's ``noise_seed``).
        stiffness: (4,) joint springs [N·m/rad ×3, N/m] (pulse; docking: Table 6).
        damping: (4,) dampers' coefficients before the first command (pulse).
        rtol: dopri5 relative tolerance (atol = rtol / 100), as sim_node.
        stiffness_scale: (4,) the plant's springs are these times the nominal ones
            (robustness studies: the controller still believes the nominal values).
        damper_scale: (4,) the plant's MR dampers give these times the commanded
            coefficient (their off-state and maximum scaled alike).
    """

    scenario: str = "pulse_6d"
    docking_mode: str = "damping1"
    sensor_rate: float = 100.0
    encoder_counts_per_revolution: int = COUNTS_PER_REVOLUTION_DEFAULT
    displacement_resolution: float = DISPLACEMENT_RESOLUTION_DEFAULT
    encoder_noise_std: float = 0.0
    displacement_noise_std: float = 0.0
    noise_seed: int = 0
    stiffness: tuple[float, ...] = tuple(float(v) for v in STIFFNESS_TABLE6)
    damping: tuple[float, ...] = tuple(float(v) for v in DAMPING_TABLE3)
    rtol: float = _OPT.rtol
    stiffness_scale: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    damper_scale: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    #: docking geometry and target (None: the default DockingScenario; dock campaign)
    docking_scenario: DockingScenario | None = None

    def __post_init__(self) -> None:
        if self.scenario not in SCENARIOS:
            raise ValueError(
                f"scenario: unknown {self.scenario!r}; expected one of {list(SCENARIOS)}"
            )
        if self.docking_mode not in DOCKING_MODES or self.docking_mode == "rigid":
            raise ValueError(
                f"docking_mode: must be 'damping1' or 'damping2', got {self.docking_mode!r}"
            )
        for name in ("sensor_rate", "displacement_resolution", "rtol"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be finite and > 0, got {v}")
        for name in ("encoder_noise_std", "displacement_noise_std"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: must be finite and >= 0, got {v}")
        for name in ("stiffness_scale", "damper_scale"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (4,) or not np.all(np.isfinite(v)) or np.any(v <= 0):
                raise ValueError(f"{name}: must be 4 finite values > 0, got {v.tolist()}")

    def options(self) -> IntegratorOptions:
        return tick_options(_OPT.method, self.rtol, _OPT.dt)

    def sensors(self) -> tuple[Encoder, LinearDisplacementSensor]:
        """The sensor models, seeded as sim_node seeds them."""
        seeds = np.random.SeedSequence(int(self.noise_seed)).spawn(2)
        return (
            Encoder(self.encoder_counts_per_revolution, self.encoder_noise_std, seed=seeds[0]),
            LinearDisplacementSensor(
                self.displacement_resolution, self.displacement_noise_std, seed=seeds[1]
            ),
        )


@dataclass
class LoopResult:
    """One closed-loop run, sampled at every tick k = 1..K (t_k = k / sensor_rate)."""

    t: Array  #: (K,) stamps [s]
    state: Array  #: (K, n) plant state (kane_model layout; docking: 37 values)
    damping: Array  #: (K, 4) commanded coefficients at t_k (applied from t_k on)
    lock: NDArray[np.bool_]  #: (K, 4) commanded locks at t_k
    lock_state: NDArray[np.int64]  #: (K, 4) DamperState lock codes at t_k
    dissipated: Array  #: (K,) energy dissipated since the start [J]
    lock_energy: Array  #: (K,) the locks' part [J]
    force: Array  #: (K, 3) load on segment 5 over the step ending at t_k [N]
    phases: list[tuple[float, str]] = field(default_factory=list)
    status: str = "ok"  #: the integrator's message at the end

    def run_data(self) -> Any:
        """dock_tools.evaluation.RunData of this run (what a lock-step bag holds)."""
        from dock_tools.evaluation import RunData

        s = self.state
        quat = s[:, L.QUAT].tolist()
        w = np.array(
            [to_body(q, v) for q, v in zip(quat, s[:, L.BASE_OMEGA].tolist(), strict=True)]
        ).reshape(-1, 3)
        v = np.array(
            [to_body(q, v) for q, v in zip(quat, s[:, L.BASE_VEL].tolist(), strict=True)]
        ).reshape(-1, 3)
        return RunData(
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
            phases=list(self.phases),
        )


def _plant(
    settings: PlantSettings,
) -> tuple[Simulator, DeviceSimulator, LoadSchedule, DockingScenario | None]:
    """The plant at t = 0 as sim_node has it once the scenario started at t = 0."""
    options = settings.options()
    k_scale = np.asarray(settings.stiffness_scale, dtype=float)
    c_scale = np.asarray(settings.damper_scale, dtype=float)
    devices = DeviceParameters()
    devices = DeviceParameters(
        damping_off=devices.damping_off * c_scale, damping_max=devices.damping_max * c_scale
    )
    if settings.scenario == "docking":
        stiffness, damping, _ = DOCKING_MODES[settings.docking_mode]
        stiffness, damping = np.asarray(stiffness) * k_scale, np.asarray(damping) * c_scale
        scenario = settings.docking_scenario or DockingScenario()
        state0 = scenario.initial_state(TABLE2)
        sim = Simulator(
            stiffness,
            damping,
            mechanism=TABLE2,
            options=options,
            state0=state0,
            kind=KIND_DOCKING,
            extra=scenario.extra(np.zeros(4, dtype=bool)),
            h_max=DOCKING_H_MAX,
        )
        sim.reset(state0, t=0.0)
        dev = DeviceSimulator(sim, devices, base_extra=scenario.extra(False))
        dev.dampers.set_now(damping, 0.0)
        dev.command()
        return sim, dev, LoadSchedule.none(), scenario
    damping = np.asarray(settings.damping) * c_scale
    sim = Simulator(
        np.asarray(settings.stiffness) * k_scale, damping, mechanism=TABLE2, options=options
    )
    sim.reset(t=0.0)
    dev = DeviceSimulator(sim, devices)
    dev.dampers.set_now(damping, 0.0)
    dev.command()
    load = LoadSchedule.pulse(start=0.0)
    sim.load = load
    return sim, dev, load, None


def run(
    mode: str, controller: Mapping[str, Any], duration: float, plant: PlantSettings | None = None
) -> LoopResult:
    """One closed-loop run of ``duration`` simulated seconds.

    Args:
        mode: the controller mode (overrides ``controller["mode"]``).
        controller: every controller setting by name (controller_node's parameters).
        duration: simulated time [s] after the scenario start (t = 0).
        plant: the simulated side (default :class:`PlantSettings`).
    """
    plant = plant or PlantSettings()
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration: must be finite and > 0, got {duration}")
    core = ControllerCore({**controller, "mode": mode}, now=0.0)
    sim, dev, load, docking = _plant(plant)
    encoder, slide = plant.sensors()
    c_scale = np.asarray(plant.damper_scale, dtype=float)
    enc_res = 2.0 * math.pi / encoder.counts_per_revolution
    dt = 1.0 / plant.sensor_rate
    n = int(round(duration * plant.sensor_rate))
    out_t = np.zeros(n)
    out_s = np.zeros((n, sim.n_state))
    out_c = np.zeros((n, 4))
    out_l = np.zeros((n, 4), dtype=bool)
    out_ls = np.zeros((n, 4), dtype=np.int64)
    out_e = np.zeros((n, 2))
    out_f = np.zeros((n, 3))
    phases: list[tuple[float, str]] = []
    k_done = 0
    for k in range(n):
        t_prev = k * dt
        t_sim = (k + 1) * dt
        t = seconds(round(t_sim * 1e9))  # the stamp as the node's messages carry it
        v_target = sim.state[L.TARGET_VEL].copy() if docking is not None else None
        dev.advance(t_sim)
        if not sim.ok:
            break
        s = sim.state
        # --- what sim_node publishes for stamp t
        _, angles = encoder.measure(s[L.GYRO])
        _, x = slide.measure(s[L.I_SLIDE])
        omega = to_body(s[L.QUAT].tolist(), s[L.BASE_OMEGA].tolist())
        codes = dev.lock_state()
        rep = dev.report()
        # --- what controller_node does with the samples of stamp t
        for i, a in enumerate(angles.tolist()):
            core.joint_sample(i, t, a, enc_res, t)
        core.joint_sample(3, t, float(x), slide.resolution, t)
        core.base_rate_sample(t, omega, t)
        core.lock_state_sample(codes, t)
        before = core.phase
        core.watchdog(t)
        cmd = core.tick(t) or core.failsafe_command()
        if core.phase is not before or not phases:
            phases.append((t, core.phase.value))
        # --- sim_node applies the command: it acts from t on
        dev.command(damping=(cmd.damping * c_scale).tolist(), lock=list(cmd.lock))
        out_t[k], out_s[k] = t, s
        out_c[k], out_l[k], out_ls[k] = cmd.damping, cmd.lock, codes
        out_e[k] = float(rep["dissipated_energy"]), float(rep["lock_energy"])
        if docking is not None:  # contact force on the plate: -m_t·Δv_t/dt
            out_f[k] = -docking.target_mass * (s[L.TARGET_VEL] - v_target) / dt
        else:
            w = mean_wrench(load, t_prev, t_sim)
            out_f[k] = 0.0 if w is None else w[:3]
        k_done = k + 1
    sl = slice(0, k_done)
    return LoopResult(
        t=out_t[sl],
        state=out_s[sl],
        damping=out_c[sl],
        lock=out_l[sl],
        lock_state=out_ls[sl],
        dissipated=out_e[sl, 0],
        lock_energy=out_e[sl, 1],
        force=out_f[sl],
        phases=phases,
        status=sim.message,
    )


def evaluate(result: LoopResult, duration: float) -> dict[str, Any]:
    """The ``dock evaluate`` metrics of an offline run (dock_tools.evaluation)."""
    from dock_tools import evaluation as ev

    r = ev.evaluate_run(result.run_data(), duration)
    r["paper_units"] = ev.to_paper(r)
    r["integrator_status"] = result.status
    return r


@dataclass(frozen=True)
class Job:
    """One closed-loop run for :func:`run_many`."""

    mode: str
    controller: Mapping[str, Any]
    duration: float
    plant: PlantSettings = field(default_factory=PlantSettings)
    metrics: bool = True  #: also compute the dock evaluate metrics (in the worker)


def _run_job(job: Job) -> tuple[LoopResult, dict[str, Any] | None]:
    result = run(job.mode, job.controller, job.duration, job.plant)
    return result, evaluate(result, job.duration) if job.metrics else None


def run_many(
    jobs: Sequence[Job], processes: int | None = None
) -> list[tuple[LoopResult, dict[str, Any] | None]]:
    """Run every job, in order of the list, on ``processes`` worker processes (default:
    one per core; 1: in this process). Returns (result, metrics or None) per job."""
    import os
    from concurrent.futures import ProcessPoolExecutor

    n = processes or os.cpu_count() or 1
    if n <= 1 or len(jobs) <= 1:
        return [_run_job(job) for job in jobs]
    with ProcessPoolExecutor(max_workers=min(n, len(jobs))) as pool:
        return list(pool.map(_run_job, jobs))
