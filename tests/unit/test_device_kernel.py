"""The compiled tick (dock_sim.device_kernel) against the Python lock steps it replaced.

tests/reference/python_devices.py keeps the lock steps as dock_sim.devices ran them in
Python before issue 20 (numpy, one ``Simulator.advance`` per 1 ms step); the compiled
kernel with one integration per lock step (``steady_spans=False``) must give the same
run: states, lock states, efforts and energies. With steady spans (the default: a
span in which no lock slips integrated at once) the lock decisions must be the same
and the states within the integrator's tolerance of it (:data:`STEADY_ATOL`: the step
sequence differs). The sensors' compiled read-out must give numpy's noise draws and
counts.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from dock_common import paper_tables as P
from dock_sim.device_kernel import NEAR_LIMIT
from dock_sim.devices import DeviceParameters, DeviceSimulator
from dock_sim.docking_experiment import DockingScenario
from dock_sim.integrator import KIND_DOCKING
from dock_sim.loads import LoadSchedule
from dock_sim.sensors import Encoder, LinearDisplacementSensor
from dock_sim.simulation import Simulator

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from reference.python_devices import PythonDeviceSimulator  # noqa: E402

TICK = 0.01
#: Steady spans against one integration per lock step: states [rad, m, rad/s, m/s, J]
#: with dopri5 at rtol 1e-8, atol 1e-10: the pulse's 1.2 s (measured: below 1e-8) and
#: the docking's 0.8 s (the contact's onset falls between other steps; measured: 4.4e-8
#: in the target's velocity, 7e-7 relative).
STEADY_ATOL = 1e-8
STEADY_ATOL_DOCKING = 1e-7


def _pulse(
    cls: type[DeviceSimulator], steady: bool = False, holding: float = 1.0
) -> DeviceSimulator:
    sim = Simulator(P.STIFFNESS_TABLE6, P.DAMPING_1)
    sim.load = LoadSchedule.pulse()
    return cls(sim, DeviceParameters(steady_spans=steady, holding=holding * P.LOCK_HOLDING))


def _docking(
    cls: type[DeviceSimulator], steady: bool = False, holding: float = 1.0
) -> DeviceSimulator:
    scenario = DockingScenario()
    state0 = scenario.initial_state(P.TABLE2)
    sim = Simulator(
        P.STIFFNESS_TABLE6,
        P.DAMPING_1,
        state0=state0,
        kind=KIND_DOCKING,
        extra=scenario.extra(np.zeros(4, dtype=bool)),
        h_max=0.002,
    )
    params = DeviceParameters(steady_spans=steady, holding=holding * P.LOCK_HOLDING)
    dev = cls(sim, params, base_extra=scenario.extra(False))
    dev.dampers.set_now(P.DAMPING_1, 0.0)
    dev.command()
    return dev


def _run(dev: DeviceSimulator, duration: float) -> dict[str, np.ndarray]:
    """Ticks of 10 ms with a command schedule that engages, slips, sticks and releases."""
    rows: dict[str, list] = {k: [] for k in ("state", "lock_state", "lock_effort", "energy")}
    for k in range(round(duration / TICK)):
        t = k * TICK
        if k == 5:
            dev.command(damping=P.MR_DAMPING_MAX, t=t)
        if k == 12:  # the joints still move: the locks slip, then stick
            dev.command(lock=[True, True, False, True], t=t)
        if k == 40:
            dev.command(damping=P.DAMPING_2, lock=[True, False, True, True], t=t)
        if k == 70:
            dev.command(lock=[True] * 4, t=t)
        dev.advance((k + 1) * TICK)
        assert dev.sim.ok, dev.sim.message
        rep = dev.report()
        rows["state"].append(dev.sim.state.copy())
        rows["lock_state"].append(dev.lock_state())
        rows["lock_effort"].append(np.asarray(rep["lock_effort"]))
        rows["energy"].append([rep["dissipated_energy"], rep["lock_energy"]])
    return {k: np.array(v) for k, v in rows.items()}


@pytest.mark.parametrize(
    ("plant", "duration", "codes", "steady_atol"),
    [(_pulse, 1.2, {1, 2, 3}, STEADY_ATOL), (_docking, 0.8, {1, 2}, STEADY_ATOL_DOCKING)],
)
def test_compiled_tick_is_the_python_lock_steps(plant, duration, codes, steady_atol):
    compiled = _run(plant(DeviceSimulator), duration)
    python = _run(plant(PythonDeviceSimulator), duration)
    # the lock states the run goes through: engaging, engaged (stuck), slipping
    assert codes <= set(np.unique(python["lock_state"]).tolist())
    np.testing.assert_array_equal(compiled["lock_state"], python["lock_state"])
    for key in ("state", "lock_effort", "energy"):
        np.testing.assert_allclose(compiled[key], python[key], rtol=0, atol=1e-12, err_msg=key)
    steady = _run(plant(DeviceSimulator, steady=True), duration)
    np.testing.assert_array_equal(steady["lock_state"], python["lock_state"])
    for key in ("state", "energy"):
        np.testing.assert_allclose(steady[key], python[key], rtol=0, atol=steady_atol, err_msg=key)
    # the efforts of stuck locks are reactions, accelerations over states: looser
    np.testing.assert_allclose(steady["lock_effort"], python["lock_effort"], rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize(("steady", "atol"), [(False, 1e-15), (True, STEADY_ATOL)])
def test_samples_inside_a_tick_are_each_taken_once(steady, atol):
    dev = _pulse(DeviceSimulator, steady)
    ts = np.arange(0.0, 0.0205, 0.001)  # every lock-step bound, both ends included
    got = dev.advance(0.02, sample_times=ts)
    ref = _pulse(PythonDeviceSimulator)
    for i, t in enumerate(ts[1:], start=1):
        ref.advance(t)
        np.testing.assert_allclose(got[i], ref.sim.state, rtol=0, atol=atol)
    if steady:  # one integration for the tick: fewer steps than its 20 lock steps
        assert dev.sim.steps < ref.sim.steps


def test_a_steady_span_with_stuck_locks_takes_the_callers_samples_too():
    """Locks engaged and stuck after the pulse: each tick is one steady span whose
    dense-output samples hold the lock-step bounds (where the reactions are checked)
    and the caller's own samples. Asking for samples changes nothing of the run, and
    the samples are those of one integration per lock step within STEADY_ATOL."""
    runs = {}
    for steady in (True, False):
        for with_samples in (True, False):
            dev = _pulse(DeviceSimulator, steady)
            dev.advance(0.05)
            dev.command(lock=[True] * 4, t=0.05)
            rows = []
            for k in range(5, 60):
                t = k * TICK
                ts = np.array([t + 0.0033, t + 0.005, t + TICK]) if with_samples else None
                rows.append(dev.advance(t + TICK, sample_times=ts))
            assert dev.lock_state().tolist() == [2, 2, 2, 2]  # engaged and stuck
            runs[steady, with_samples] = dev.sim.state.copy(), np.concatenate(rows), dev.sim.steps
    np.testing.assert_array_equal(runs[True, True][0], runs[True, False][0])
    assert runs[True, True][2] < runs[False, True][2]
    for i in (0, 1):
        np.testing.assert_allclose(
            runs[True, True][i], runs[False, True][i], rtol=0, atol=STEADY_ATOL
        )


def test_compiled_sensors_draw_numpys_noise_and_counts():
    """DeviceSimulator.measure == Encoder.measure(x4..x6) then Slide.measure(x10), the
    noise streams included (they stay in step afterwards)."""
    mine = Encoder(noise_std=3e-4, seed=7), LinearDisplacementSensor(noise_std=2e-6, seed=8)
    ref = Encoder(noise_std=3e-4, seed=7), LinearDisplacementSensor(noise_std=2e-6, seed=8)
    dev = _pulse(DeviceSimulator)
    rng = np.random.default_rng(3)
    for _ in range(200):
        dev.sim.state[[4, 5, 6]] = rng.uniform(-4.0, 4.0, 3)  # past ±π: the encoder wraps
        dev.sim.state[10] = rng.uniform(-0.05, 0.05)
        counts, values = dev.measure(*mine)
        c_enc, a_enc = ref[0].measure(dev.sim.state[[4, 5, 6]])
        c_sl, x_sl = ref[1].measure(dev.sim.state[10])
        np.testing.assert_array_equal(counts, [*c_enc, int(c_sl)])
        np.testing.assert_array_equal(values, [*a_enc, float(x_sl)])
    assert np.all(np.abs(counts[:3]) <= Encoder().counts_per_revolution // 2)
    assert mine[0].rng.normal() == ref[0].rng.normal()
    assert mine[1].rng.normal() == ref[1].rng.normal()
    quiet = Encoder(), LinearDisplacementSensor()
    dev.sim.state[[4, 5, 6, 10]] = [0.1, -0.2, math.pi + 0.1, 0.0123]
    counts, _ = dev.measure(*quiet)
    assert counts.tolist() == [
        round(0.1 * 2**17 / (2 * math.pi)),
        round(-0.2 * 2**17 / (2 * math.pi)),
        round((0.1 - math.pi) * 2**17 / (2 * math.pi)),
        12300,
    ]


def test_capture_case_agrees_with_the_python_lock_steps(monkeypatch):
    """docs/capture_goal.py's docking row (lyapunov, swing locking, seed 0) with the
    compiled tick and with the Python lock steps: the same capture time and held offsets
    to 1e-9. They are not bit-identical: the sticking impulse's solves go through
    scipy's LAPACK in numba and numpy's in Python (about 1e-11 in the states); the jolt
    ratio, a finite difference of the base rate over one tick, shows them most."""
    from dock_controller import tuning
    from dock_sim import plant
    from dock_tools.commands.simulate_loop import controller_settings

    values, _ = controller_settings("lyapunov", ["lock_strategy=swing"])
    case = tuning.cases(noise_seed=0, scenarios=("docking",))[0]
    compiled = tuning.run_all([("lyapunov", values, case)], processes=1)[0]
    monkeypatch.setattr(plant, "DeviceSimulator", PythonDeviceSimulator)  # every plant builds
    python = tuning.run_all([("lyapunov", values, case)], processes=1)[0]
    assert compiled.captured and python.captured
    assert compiled.capture_s == python.capture_s
    assert compiled.first_lock_s == python.first_lock_s
    np.testing.assert_allclose(compiled.offsets, python.offsets, rtol=0, atol=1e-9)
    np.testing.assert_allclose(compiled.peaks, python.peaks, rtol=0, atol=1e-9)
    assert compiled.energy_j == pytest.approx(python.energy_j, abs=1e-9)
    assert compiled.jolt_ratio == pytest.approx(python.jolt_ratio, rel=1e-6)


class LockStepDevices(DeviceSimulator):
    """A DeviceSimulator with one integration per lock step (no steady spans)."""

    def _devices(self):  # type: ignore[no-untyped-def]
        return super()._devices()._replace(steady_spans=False)


def test_steady_spans_move_the_capture_table_within_the_integrators_error(monkeypatch):
    """The goal table's row that steady spans move most (docs/capture_goal.py: lyapunov,
    rate locking, the docking, seed 0; measured 7.6e-8 rad in a held offset, every
    pulse row within 1e-9): the same capture and first-lock times, and its offsets as
    close to a run at rtol 1e-11 as the lock steps' own (about 3e-8 and 5e-8 rad): the
    difference is the integrator's error at sim_node's rtol 1e-8, not a new one."""
    from dataclasses import replace

    from dock_controller import tuning
    from dock_sim import plant
    from dock_tools.commands.simulate_loop import controller_settings

    values, _ = controller_settings("lyapunov", ["lock_strategy=rate"])
    case = tuning.cases(noise_seed=0, scenarios=("docking",))[0]
    tight = replace(case, plant=replace(case.plant, rtol=1e-11))
    steady = tuning.run_all([("lyapunov", values, case)], processes=1)[0]
    monkeypatch.setattr(plant, "DeviceSimulator", LockStepDevices)
    lock_steps, ref = tuning.run_all(
        [("lyapunov", values, case), ("lyapunov", values, tight)], processes=1
    )
    assert steady.captured and lock_steps.captured and ref.captured
    assert steady.offsets != lock_steps.offsets  # the two paths were taken
    assert steady.capture_s == lock_steps.capture_s == ref.capture_s
    assert steady.first_lock_s == lock_steps.first_lock_s
    for run in (steady, lock_steps):
        np.testing.assert_allclose(run.offsets, ref.offsets, rtol=0, atol=1e-7)
        np.testing.assert_allclose(run.peaks, ref.peaks, rtol=0, atol=1e-8)
    np.testing.assert_allclose(steady.offsets, lock_steps.offsets, rtol=0, atol=1e-7)


class GridTestDevices(DeviceSimulator):
    """A DeviceSimulator whose steady spans test the stuck locks on the lock steps' 1 ms
    grid only (``near_limit`` 0), as they did before the step-end tests."""

    def _devices(self):  # type: ignore[no-untyped-def]
        return super()._devices()._replace(near_limit=0.0)


@pytest.mark.parametrize(
    ("plant", "holding", "expect"),
    [
        (_pulse, 1.0, "far"),  # held reactions up to 0.35 of the capacity
        (_pulse, 0.2, "near"),  # up to 0.71: the grid's tests
        (_pulse, 0.05, "slip"),  # a stuck lock lets go inside a span
        (_docking, 1.0, "far"),
        (_docking, 5e-5, "near"),
    ],
)
def test_step_end_reaction_tests_give_the_grids_run(plant, holding, expect):
    """A steady span tests its stuck locks' reactions at the integrator's points (the
    FSAL stage of each step: free) and stands while they stay within NEAR_LIMIT (0.5) of
    the capacity; nearer, it is tested on the 1 ms grid as before. The bound: a lock is
    missed only if its reaction more than doubles between two step ends. With the
    locks' holding scaled so that the held reactions stay far from it, come near it, or
    exceed it inside a span, the run is the grid-only run bit for bit (the same
    integrations; only the tests' points differ) and its lock decisions are the lock
    steps' (steady_spans False)."""
    duration = 1.2 if plant is _pulse else 0.8
    fast = _run(plant(DeviceSimulator, True, holding), duration)
    grid = _run(plant(GridTestDevices, True, holding), duration)
    steps = _run(plant(DeviceSimulator, False, holding), duration)
    for key in fast:
        np.testing.assert_array_equal(fast[key], grid[key], err_msg=key)
    np.testing.assert_array_equal(fast["lock_state"], steps["lock_state"])
    codes = fast["lock_state"]
    held = codes == 2
    ratio = np.abs(fast["lock_effort"][held]) / (holding * P.LOCK_HOLDING[np.nonzero(held)[1]])
    slips = np.sum((codes[:-1] == 2) & (codes[1:] == 3))
    assert (ratio.max() > NEAR_LIMIT) == (expect != "far"), ratio.max()
    assert (slips > 0) == (expect == "slip")


def test_rk4_steady_spans_test_on_the_grid():
    """RK4 keeps no step-end reactions (Scratch.lam_max stays zero), so its steady spans
    are tested on the 1 ms grid: with the holding that lets a stuck lock go under the
    pulse, the lock decisions are the lock steps' and the run the grid-only run's."""
    from dataclasses import replace

    from dock_sim.simulation import LIVE

    def rk4(cls, steady):
        dev = _pulse(cls, steady, 0.05)
        dev.sim.options = replace(LIVE, method="rk4", dt=5e-4)
        return _run(dev, 1.2)

    fast, grid = rk4(DeviceSimulator, True), rk4(GridTestDevices, True)
    for key in fast:
        np.testing.assert_array_equal(fast[key], grid[key], err_msg=key)
    codes = fast["lock_state"]
    assert np.sum((codes[:-1] == 2) & (codes[1:] == 3)) > 0  # a stuck lock let go
    np.testing.assert_array_equal(codes, rk4(DeviceSimulator, False)["lock_state"])
