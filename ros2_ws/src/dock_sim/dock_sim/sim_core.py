"""sim_node's simulation: the model, its devices and the tick clock (pure, no rclpy).

:class:`SimCore` is what sim_node advances and resets; the node only converts its
state into messages and ROS parameters. It holds:

* the model: the mechanism-only :class:`~dock_sim.simulation.Simulator` (paper
  Section 3), or during a Section 6 docking run the coupled mechanism + target model
  (dock_sim.docking_model, largest step DOCKING_H_MAX) with the run's state
  (:class:`~dock_sim.docking_session.DockingSession`);
* the MR dampers and locks (dock_sim.devices), or None while the rigid docking mode's
  ideal locks hold every joint (commands do not apply);
* the tick clock: tick k of the current ``sensor_rate`` ends at epoch + k·dt, so that
  rounding never accumulates, and a change of rate restarts the count at the current
  time;
* the wrench of each tick (dock_sim.tick_wrench): the mean external load, or in a
  docking run the mean contact wrench on the plate from the target's momentum change.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dock_common.paper_tables import MechanismParameters
from dock_sim import layout as L
from dock_sim.devices import DeviceParameters, DeviceSimulator
from dock_sim.docking_session import DockingSession
from dock_sim.kane_model import tip_positions
from dock_sim.loads import LoadSchedule
from dock_sim.packed import body_of
from dock_sim.plant import attach_devices
from dock_sim.scenarios import ScenarioSpec
from dock_sim.simulation import IntegratorOptions, Simulator
from dock_sim.tick_wrench import contact_wrench, mean_wrench


@dataclass(frozen=True)
class Tick:
    """One tick that went through: from t_prev to t [s] and its mean wrench (6,) on
    /dock/load, None for exact zeros (no load, no contact)."""

    t_prev: float
    t: float
    wrench: NDArray[np.float64] | None


def warm_up(sim: Simulator) -> None:
    """Load the compiled integrator (numba cache) before the first paced tick."""
    probe = Simulator(sim.stiffness, sim.damping, mechanism=sim.mechanism, options=sim.options)
    probe.load = LoadSchedule.pulse(duration=1e-3)
    probe.advance(2e-3)
    tip_positions(np.ascontiguousarray(probe.state[None]), body_of(sim.mechanism))


class SimCore:
    """The simulation sim_node runs, advanced one sensor period at a time.

    Args:
        stiffness, damping: the joint parameters K, B (4,) (Gyro-X/Y/Z, Slide-Z).
        mechanism: Table 2 parameters; options: the integrator's.
        sensor_rate: ticks per simulated second [Hz].
        devices: the MR dampers' and locks' parameters (None: the paper's); a new value
            of the attribute applies from the next :meth:`attach_devices`.
    """

    def __init__(
        self,
        stiffness: Sequence[float],
        damping: Sequence[float],
        mechanism: MechanismParameters,
        options: IntegratorOptions,
        sensor_rate: float,
        devices: DeviceParameters | None = None,
    ) -> None:
        self.devices = devices
        self.sim = Simulator(stiffness, damping, mechanism=mechanism, options=options)
        warm_up(self.sim)
        self.dev: DeviceSimulator | None = None  #: None: ideal locks (rigid docking)
        self.attach_devices(damping)
        self.docking: DockingSession | None = None  #: set while the docking model runs
        self.t = 0.0  #: simulated time of the last tick [s]
        self.energy_offset = 0.0  #: dissipated energy [J] when the scenario started
        self._epoch = 0.0  # simulated time of tick 0 at the current sensor_rate
        self._tick = 0
        self.dt = 1.0 / sensor_rate

    # ------------------------------------------------------------------ ticking
    def set_rate(self, sensor_rate: float) -> None:
        """A new sensor_rate from the next tick on: tick 0 is now."""
        self._epoch, self._tick, self.dt = self.t, 0, 1.0 / sensor_rate

    def step(self) -> Tick | None:
        """Advance one tick; None when the integrator stopped (the state stays frozen
        at the failure until :meth:`reset`)."""
        t_prev = self.t
        t_next = self._epoch + (self._tick + 1) * self.dt
        s_prev = self.sim.state.copy() if self.docking is not None else None
        (self.dev or self.sim).advance(t_next)
        if not self.sim.ok:
            return None
        self._tick += 1
        self.t = t_next
        if self.docking is not None and s_prev is not None:
            w = contact_wrench(
                s_prev, self.sim.state, t_next - t_prev, self.docking.scenario, self.sim.mechanism
            )
        else:
            w = mean_wrench(self.sim.load, t_prev, t_next)
        return Tick(t_prev, t_next, w)

    # ------------------------------------------------------------------ commands
    def command(self, damping: Sequence[float], lock: Sequence[bool] | None) -> bool:
        """A DamperCommand (already validated): False when the rigid docking mode's
        ideal locks hold every joint and it does not apply."""
        if self.dev is None:
            return False
        self.dev.command(damping=damping, lock=lock)
        return True

    def set_stiffness(self, stiffness: Sequence[float]) -> None:
        """The ``stiffness`` parameter changed: K from the next step."""
        self.sim.set_stiffness(stiffness)

    def set_damping(self, damping: Sequence[float]) -> None:
        """The ``damping`` parameter changed: a new MR command (reached with the
        damper's lag), or B at once when no MR devices are attached."""
        if self.dev is not None:
            self.dev.command(damping=damping)
        else:
            self.sim.set_damping(damping)

    # ------------------------------------------------------------------ scenarios
    def attach_devices(
        self, damping: Sequence[float], base_extra: NDArray[np.float64] | None = None
    ) -> None:
        """Fresh MR dampers (at ``damping``, no transient) and released locks on the
        current Simulator (dock_sim.devices)."""
        self.dev = attach_devices(self.sim, damping, self.devices, base_extra=base_extra)

    def start(self, spec: ScenarioSpec) -> float:
        """Apply a scenario's load from the current tick boundary on (the next step; it
        replaces any load still pending), delayed by its ``start``; returns the time
        the load begins."""
        self.sim.load = spec.schedule(self.t)
        self.energy_offset = float(self.sim.state[L.I_DISSIPATED])
        return self.t + spec.start

    def refusal(self, spec: ScenarioSpec | None) -> str | None:
        """Why a StartScenario request without reset cannot be served now (``spec``
        None: reset only), naming what to send instead; None when it can."""
        if not self.sim.ok:
            return (
                f"simulation stopped at t = {self.sim.t:.6g} s ({self.sim.message}); "
                "send reset = true to recover"
            )
        if spec is not None and self.docking is not None:
            return (
                f"reset: a docking run ({self.docking.mode}) is in progress; {spec.name!r} "
                "needs reset = true (back to the mechanism-only model)"
            )
        return None

    def reset(self, damping: Sequence[float]) -> None:
        """The zero state at the current simulated time; clears an integrator failure.
        The locks are released; the dampers keep their last command (no transient),
        ``damping`` when there were none (call :meth:`leave_docking` first in a run)."""
        self.sim.reset(t=self.t)
        self.sim.load = LoadSchedule.none()
        self.attach_devices(self.dev.dampers.commanded if self.dev is not None else damping)
        self.energy_offset = 0.0

    def start_docking(
        self,
        run: DockingSession,
        mechanism: MechanismParameters,
        options: IntegratorOptions,
    ) -> float:
        """Switch to the coupled mechanism + target model in the Section 6 initial state
        at the current simulated time, with the run's stiffness, damping and locks
        ("rigid": ideal locks, no MR devices); returns the start time."""
        scenario, applied = run.scenario, run.applied
        self.sim = scenario.simulator(
            applied["stiffness"],
            applied["damping"],
            locks=np.array(run.locks),
            mechanism=mechanism,
            options=options,
            t=self.t,
        )
        if run.rigid:
            self.dev = None
        else:
            self.attach_devices(applied["damping"], base_extra=scenario.extra(False))
        self.docking = run
        self.energy_offset = 0.0
        return self.t

    def leave_docking(
        self,
        stiffness: Sequence[float],
        damping: Sequence[float],
        mechanism: MechanismParameters,
        options: IntegratorOptions,
    ) -> tuple[DockingSession, dict[str, list[float]]]:
        """Back to the mechanism-only model with the parameters now (``stiffness``,
        ``damping``); returns the run that ended and the parameters to restore (those
        the run set and nobody changed meanwhile, dock_sim.docking_session)."""
        run, self.docking = self.docking, None
        assert run is not None, "no docking run in progress"
        restore = run.to_restore({"stiffness": stiffness, "damping": damping})
        self.sim = Simulator(stiffness, damping, mechanism=mechanism, options=options)
        self.attach_devices(damping)
        return run, restore
