"""The plant: model, MR dampers and locks, sensors and their noise, built once (pure).

:class:`PlantSettings` is the typed description of the simulated side (the sim_node
parameters a run depends on, and a scenario from :mod:`dock_sim.scenarios`);
:meth:`Plant.build` turns it into the live objects at t = 0, as sim_node has them once
the scenario started at t = 0:

* the model: the mechanism-only :class:`~dock_sim.simulation.Simulator`, or for the
  docking the coupled mechanism + target model that
  :meth:`~dock_sim.docking_experiment.DockingScenario.simulator` assembles (the one
  place it is, for sim_node, the closed loop and the experiment alike);
* the MR dampers and locks (:func:`attach_devices`, dock_sim.devices), the plant's
  dampers optionally scaled (robustness studies);
* the sensor models (:func:`make_sensors`, seeded from ``noise_seed`` as sim_node
  seeds them).

:func:`dock_sim.rollout.rollout` advances a plant, open loop or with a controller.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dock_common.paper_tables import DAMPING_TABLE3
from dock_common.params import at_least, vector
from dock_sim.description import PAPER, Mechanism
from dock_sim.devices import DeviceParameters, DeviceSimulator
from dock_sim.docking_experiment import DockingScenario
from dock_sim.docking_experiment import mode_settings as docking_mode_settings
from dock_sim.loads import LoadSchedule
from dock_sim.scenarios import ScenarioError, ScenarioSpec, scenario_spec
from dock_sim.sensors import (
    COUNTS_PER_REVOLUTION_DEFAULT,
    DISPLACEMENT_RESOLUTION_DEFAULT,
    Encoder,
    LinearDisplacementSensor,
)
from dock_sim.sim_settings import PARAMETERS as SIM_PARAMETERS
from dock_sim.sim_settings import tick_options
from dock_sim.simulation import IntegratorOptions, Simulator

#: sim_node's integrator defaults (method, rtol, rk4 step).
_OPT = IntegratorOptions()

#: The :class:`PlantSettings` fields that are sim_node parameters of the same name and
#: meaning: each is checked by sim_node's rule (dock_sim.sim_settings.PARAMETERS).
SIM_NODE_FIELDS = (
    "sensor_rate",
    "encoder_counts_per_revolution",
    "displacement_resolution",
    "encoder_noise_std",
    "displacement_noise_std",
    "noise_seed",
    "stiffness",
    "damping",
    "rtol",
)
#: The rules of the fields that are the plant's own (robustness factors, lock ratings,
#: the contact refinement).
_FACTORS = vector(4, lo=0.0, strict_lo=True, labels="Gyro-X, Gyro-Y, Gyro-Z, Slide-Z")
_OWN_RULES = {
    "stiffness_scale": _FACTORS,
    "damper_scale": _FACTORS,
    "lock_holding": _FACTORS,
    "refine_dt": at_least(0.0, "off"),
}


def _ros_value(value: object) -> object:
    """A field's value in the form a parameter rule reads (numpy scalars and arrays as
    Python numbers and lists)."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray | tuple | list):
        return [v.item() if isinstance(v, np.generic) else v for v in value]
    return value


def make_sensors(
    counts_per_revolution: int,
    displacement_resolution: float,
    encoder_noise_std: float,
    displacement_noise_std: float,
    noise_seed: int,
) -> tuple[Encoder, LinearDisplacementSensor]:
    """The gyro encoder and the Slide-Z sensor models, their noise generators seeded
    from ``noise_seed`` (one SeedSequence, two children: encoders, slide). sim_node and
    every offline plant call this, so the same seed gives the same samples."""
    seeds = np.random.SeedSequence(int(noise_seed)).spawn(2)
    return (
        Encoder(counts_per_revolution, encoder_noise_std, seed=seeds[0]),
        LinearDisplacementSensor(displacement_resolution, displacement_noise_std, seed=seeds[1]),
    )


def attach_devices(
    sim: Simulator,
    damping: ArrayLike,
    params: DeviceParameters | None = None,
    base_extra: NDArray[np.float64] | None = None,
) -> DeviceSimulator:
    """Fresh MR dampers at ``damping`` (reached already, no transient) and released
    locks on ``sim`` (dock_sim.devices)."""
    dev = DeviceSimulator(sim, params, base_extra=base_extra)
    dev.dampers.set_now(damping, sim.t)
    dev.command()
    return dev


@dataclass(frozen=True)
class PlantSettings:
    """The simulated side: sim_node's parameters that a run depends on.

    The fields of :data:`SIM_NODE_FIELDS` are sim_node parameters and are checked by
    sim_node's rules (one rule each, dock_sim.sim_settings.PARAMETERS: a value a
    sim_node refuses is refused here with the same reason); ValueError "name: reason".

    Attributes:
        scenario: a registered scenario's name with its defaults ("pulse_6d",
            "docking", ...) or a :class:`~dock_sim.scenarios.ScenarioSpec` (any
            force, torque, duration, start, axis, CSV file or docking target).
        docking_mode: Table 9 mode whose springs and dampers the docking plant starts
            with ("damping1" or "damping2"; the controller then commands the dampers)
            when ``scenario`` is the name "docking" (a spec carries its ``mode``).
        sensor_rate: control and sensor rate [Hz].
        encoder_counts_per_revolution: gyro encoder resolution (17 bit default).
        displacement_resolution: Slide-Z sensor resolution [m per count].
        encoder_noise_std: Gaussian encoder noise before quantisation [rad].
        displacement_noise_std: Gaussian slide noise before quantisation [m].
        noise_seed: seed of both noise generators (as sim_node's ``noise_seed``).
        stiffness: (4,) joint springs [N·m/rad ×3, N/m] (pulse; None: the mechanism's,
            Table 6 for the paper's; docking: the mode's on the mechanism, as sim_node,
            dock_sim.docking_experiment.mode_settings).
        damping: (4,) dampers' coefficients before the first command (pulse).
        rtol: dopri5 relative tolerance (atol = rtol / 100), as sim_node.
        stiffness_scale: (4,) the plant's springs are these times the nominal ones
            (robustness studies: the controller still believes the nominal values).
        damper_scale: (4,) the plant's MR dampers give these times the commanded
            coefficient (their off-state and maximum scaled alike).
        docking_scenario: docking geometry and target when ``scenario`` is the name
            "docking" (None: the Section 6 one; a spec carries its own target).
        refine_dt: docking: each contact is re-integrated with samples this far apart
            [s] for the contact metrics (dock_sim.contact_metrics; 0: off).
        mechanism: the mechanism simulated (dock_sim.description; a robot description
            file's, as sim_node's ``mechanism_file``): its Table 2 body, its MR dampers
            and locks, and its springs when ``stiffness`` is None.
        lock_holding: (4,) rated holding torque of the clutches [N·m ×3] and force of
            the brake slide [N] (None: the mechanism's).
    """

    scenario: str | ScenarioSpec = "pulse_6d"
    docking_mode: str = "damping1"
    sensor_rate: float = 100.0
    encoder_counts_per_revolution: int = COUNTS_PER_REVOLUTION_DEFAULT
    displacement_resolution: float = DISPLACEMENT_RESOLUTION_DEFAULT
    encoder_noise_std: float = 0.0
    displacement_noise_std: float = 0.0
    noise_seed: int = 0
    stiffness: tuple[float, ...] | None = None
    damping: tuple[float, ...] = tuple(float(v) for v in DAMPING_TABLE3)
    rtol: float = _OPT.rtol
    stiffness_scale: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    damper_scale: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    docking_scenario: DockingScenario | None = None
    refine_dt: float = 0.0
    mechanism: Mechanism = PAPER
    lock_holding: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        try:
            spec = self.spec()
        except ScenarioError as err:
            raise ValueError(str(err)) from None
        if spec.docking and spec.mode not in ("damping1", "damping2"):
            raise ValueError(f"docking_mode: must be 'damping1' or 'damping2', got {spec.mode!r}")
        rules = {name: SIM_PARAMETERS.by_name[name].check for name in SIM_NODE_FIELDS}
        for name, check in {**rules, **_OWN_RULES}.items():
            value = getattr(self, name)
            if value is None:  # stiffness, lock_holding: the mechanism's
                continue
            problem = check(_ros_value(value))
            if problem is not None:
                raise ValueError(f"{name}: {problem}")

    def spec(self) -> ScenarioSpec:
        """The scenario as a spec (a name: the registered scenario with its defaults;
        "docking": in ``docking_mode`` with ``docking_scenario``)."""
        if isinstance(self.scenario, ScenarioSpec):
            return self.scenario
        if self.scenario == "docking":
            return scenario_spec("docking", mode=self.docking_mode, target=self.docking_scenario)
        return scenario_spec(self.scenario)

    def options(self) -> IntegratorOptions:
        return tick_options(_OPT.method, self.rtol, _OPT.dt)

    def sensors(self) -> tuple[Encoder, LinearDisplacementSensor]:
        """The sensor models, seeded as sim_node seeds them (:func:`make_sensors`)."""
        return make_sensors(
            self.encoder_counts_per_revolution,
            self.displacement_resolution,
            self.encoder_noise_std,
            self.displacement_noise_std,
            self.noise_seed,
        )


@dataclass
class Plant:
    """The live plant at its start, built once by :meth:`build`.

    Attributes:
        settings: what it was built from; spec: its scenario.
        sim: the model; dev: the MR dampers and locks over it.
        load: the external load (none in a docking run).
        target: the docking geometry and target (None: no docking).
        encoder, slide: the sensor models.
        damper_scale: (4,) the plant's dampers' factor on a commanded coefficient.
    """

    settings: PlantSettings
    spec: ScenarioSpec
    sim: Simulator
    dev: DeviceSimulator
    load: LoadSchedule
    target: DockingScenario | None
    encoder: Encoder
    slide: LinearDisplacementSensor
    damper_scale: NDArray[np.float64]

    @classmethod
    def build(cls, settings: PlantSettings) -> Plant:
        """The plant at t = 0 as sim_node has it once the scenario started at t = 0."""
        spec = settings.spec()
        options = settings.options()
        k_scale = np.asarray(settings.stiffness_scale, dtype=float)
        c_scale = np.asarray(settings.damper_scale, dtype=float)
        mech = settings.mechanism
        nominal: DeviceParameters = mech.devices()
        devices = replace(
            nominal,
            damping_off=nominal.damping_off * c_scale,
            damping_max=nominal.damping_max * c_scale,
            holding=nominal.holding if settings.lock_holding is None else settings.lock_holding,
        )
        if spec.docking:
            stiffness, damping, _ = docking_mode_settings(spec.mode, mech)
            stiffness, damping = np.asarray(stiffness) * k_scale, np.asarray(damping) * c_scale
            target = spec.target or settings.docking_scenario or DockingScenario()
            sim = target.simulator(stiffness, damping, mechanism=mech.body, options=options)
            dev = attach_devices(sim, damping, devices, base_extra=target.extra(False))
            load = LoadSchedule.none()
        else:
            target = None
            damping = np.asarray(settings.damping) * c_scale
            k = mech.stiffness if settings.stiffness is None else settings.stiffness
            sim = Simulator(
                np.asarray(k, dtype=float) * k_scale,
                damping,
                mechanism=mech.body,
                options=options,
            )
            sim.reset(t=0.0)
            dev = attach_devices(sim, damping, devices)
            load = spec.schedule(0.0)
            sim.load = load
        encoder, slide = settings.sensors()
        return cls(settings, spec, sim, dev, load, target, encoder, slide, c_scale)

    def command(self, damping: Sequence[float] | NDArray[np.float64], lock: Sequence[bool]) -> None:
        """A controller's command (coefficients as commanded; the plant's dampers give
        ``damper_scale`` times them); it acts from now on."""
        self.dev.command(
            damping=(np.asarray(damping, dtype=float) * self.damper_scale).tolist(),
            lock=list(lock),
        )
