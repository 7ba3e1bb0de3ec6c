"""dock_sim.sim_core: sim_node's simulation without rclpy: the tick clock, the wrench of
each tick, commands, resets and the Section 6 docking run (model switch and back)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dock_common import paper_tables as P
from dock_sim import layout as L
from dock_sim.docking_session import DockingSession
from dock_sim.scenarios import scenario_spec
from dock_sim.sim_core import SimCore
from dock_sim.sim_settings import SimSettings, integrator_options, mechanism
from dock_sim.simulation import zero_state

SETTINGS = SimSettings()
SETTINGS_OPTS = integrator_options(SETTINGS)


def _core(rate: float = 100.0) -> SimCore:
    p = SETTINGS
    return SimCore(p.stiffness, p.damping, mechanism(p), integrator_options(p), rate)


def _run(core: SimCore, n: int) -> list:
    ticks = [core.step() for _ in range(n)]
    assert all(t is not None for t in ticks)
    return ticks


def test_tick_k_ends_at_k_periods_without_accumulated_rounding_and_a_new_rate_restarts() -> None:
    core = _core(rate=300.0)
    ticks = _run(core, 30)
    dt = 1.0 / 300.0
    assert [t.t for t in ticks] == [k * dt for k in range(1, 31)]  # k·dt, not Σ dt
    assert all(a.t == b.t_prev for a, b in zip(ticks, ticks[1:], strict=False))
    core.set_rate(40.0)
    t0 = core.t
    assert [tick.t for tick in _run(core, 3)] == [t0 + k * (1.0 / 40.0) for k in (1, 2, 3)]


def test_the_ticks_wrenches_carry_the_pulses_impulse_and_are_none_without_load() -> None:
    """A 15 ms pulse over 10 ms ticks: Σ wrench·dt is force·duration (rectangular pulse,
    Section 5.1), split over the two ticks it overlaps; no load: exact zeros (None)."""
    core = _core(rate=100.0)
    assert all(t.wrench is None for t in _run(core, 3))
    spec = scenario_spec(
        "custom", force=(10.0, -20.0, 30.0), torque=(1.0, 2.0, 3.0), duration=0.015
    )
    assert core.start(spec) == pytest.approx(0.03)
    ticks = _run(core, 5)
    loaded = [t for t in ticks if t.wrench is not None]
    assert len(loaded) == 2
    impulse = sum(t.wrench * (t.t - t.t_prev) for t in loaded)
    np.testing.assert_allclose(impulse, 0.015 * np.array([10, -20, 30, 1, 2, 3]), rtol=1e-12)
    np.testing.assert_allclose(loaded[0].wrench[:3], [10, -20, 30])  # the full first tick
    assert core.sim.state[L.I_DISSIPATED] > 0.0  # the pulse moved the damped joints


def test_commands_reach_the_dampers_and_reset_returns_to_rest_keeping_the_command() -> None:
    core = _core()
    _run(core, 2)
    assert core.command([5.0, 6.0, 7.0, 8.0], [True, False, False, False])
    np.testing.assert_array_equal(core.dev.dampers.commanded, [5.0, 6.0, 7.0, 8.0])
    assert core.dev.engaged.tolist() == [True, False, False, False]
    core.start(scenario_spec("pulse_6d"))
    _run(core, 10)
    t = core.t
    core.reset(SETTINGS.damping)
    assert core.t == t and core.sim.t == t and core.energy_offset == 0.0
    np.testing.assert_array_equal(core.sim.state, zero_state())
    assert not core.dev.engaged.any()  # locks released
    np.testing.assert_array_equal(core.dev.dampers.commanded, [5.0, 6.0, 7.0, 8.0])
    assert all(tick.wrench is None for tick in _run(core, 3))  # the pulse is gone


def test_docking_run_contact_starts_when_the_probe_reaches_the_plate() -> None:
    """Section 6 geometry, independent of the model: the probe (radius 50 mm) starts
    200 mm above the plate and closes at 0.5 m/s, so it touches at t = 0.3 s; the
    contact pushes the plate down (−Z, the target's approach), and before it the
    wrench is exact zeros. The mechanism and its dampers run (not "rigid")."""
    core = _core(rate=100.0)
    _run(core, 5)  # the run starts at 0.05 s of simulated time
    run = DockingSession.begin(
        "damping2", {"stiffness": SETTINGS.stiffness, "damping": SETTINGS.damping}
    )
    start = core.start_docking(run, mechanism(SETTINGS), integrator_options(SETTINGS))
    assert start == pytest.approx(0.05) and core.docking is run and core.dev is not None
    assert core.sim.state.shape == (L.N_STATE_DOCKING,)
    ticks = _run(core, 35)
    first = next(i for i, t in enumerate(ticks) if t.wrench is not None)
    assert ticks[first].t - start == pytest.approx(0.30, abs=0.0101)
    assert all(t.wrench is None for t in ticks[:first])
    assert ticks[first].wrench[2] < 0.0  # the plate is pushed down
    assert core.command(list(P.DAMPING_2), None)  # free joints: MR commands apply


def test_rigid_docking_holds_the_joints_ignores_commands_and_leaving_restores_the_model() -> None:
    core = _core()
    before = {"stiffness": list(SETTINGS.stiffness), "damping": list(SETTINGS.damping)}
    run = DockingSession.begin("rigid", before)
    core.start_docking(run, mechanism(SETTINGS), integrator_options(SETTINGS))
    assert core.dev is None and not core.command([1.0] * 4, None)
    _run(core, 40)
    gyro = core.sim.state[L.GYRO]
    np.testing.assert_allclose(gyro, 0.0, atol=1e-9)  # ideal locks, through the contact
    t = core.t
    ended, restore = core.leave_docking(
        run.applied["stiffness"],
        run.applied["damping"],
        mechanism(SETTINGS),
        integrator_options(SETTINGS),
    )
    assert ended is run and core.docking is None and restore == before
    core.reset(before["damping"])
    assert core.t == t and core.sim.state.shape == (L.N_STATE,) and core.dev is not None


def test_a_stopped_integrator_freezes_the_run_refuses_scenarios_and_reset_recovers() -> None:
    """An integrator that runs out of steps (max_steps 2 for a 0.1 s tick of a pulse):
    the tick reports None, the time stays, a scenario without reset is refused naming
    the remedy, and a reset brings back a model that ticks."""
    p = SETTINGS
    starved = dataclasses.replace(integrator_options(p), max_steps=2)
    core = SimCore(p.stiffness, p.damping, mechanism(p), starved, 10.0)
    assert core.refusal(scenario_spec("pulse_6d")) is None
    core.start(scenario_spec("pulse_6d"))
    assert core.step() is None and core.t == 0.0 and not core.sim.ok
    problem = core.refusal(scenario_spec("pulse_6d"))
    assert problem is not None and "send reset = true" in problem
    core.sim.options = integrator_options(p)
    core.reset(p.damping)
    assert core.sim.ok and core.refusal(None) is None
    assert core.step() is not None and core.t == pytest.approx(0.1)


def test_a_pulse_is_refused_during_a_docking_run_until_a_reset() -> None:
    core = _core()
    now = {"stiffness": SETTINGS.stiffness, "damping": SETTINGS.damping}
    core.start_docking(DockingSession.begin("damping1", now), mechanism(SETTINGS), SETTINGS_OPTS)
    problem = core.refusal(scenario_spec("pulse_6d"))
    assert problem is not None and "docking run (damping1)" in problem and "reset = true" in problem
    assert core.refusal(None) is None  # a plain reset is always served
