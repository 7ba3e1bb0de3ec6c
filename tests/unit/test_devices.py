"""MR dampers and locks as devices: lag, saturation, holding and slipping, conservation."""

from __future__ import annotations

import numpy as np
import pytest

from dock_common import paper_tables as P
from dock_sim.devices import (
    LOCK_ENGAGED,
    LOCK_ENGAGING,
    LOCK_RELEASED,
    LOCK_SLIPPING,
    DeviceParameters,
    DeviceSimulator,
    MRDampers,
)
from dock_sim.kane_model import invariants_many
from dock_sim.loads import LoadSchedule
from dock_sim.packed import body_of
from dock_sim.simulation import Simulator, simulate

K6 = P.STIFFNESS_TABLE6


def _invariants(dev: DeviceSimulator) -> np.ndarray:
    m = P.TABLE2
    return invariants_many(dev.sim.state[None].copy(), body_of(m), K6)[0]


def test_damper_lag_and_saturation():
    d = MRDampers(DeviceParameters(), t=0.0)
    np.testing.assert_array_equal(d.coefficient(0.0), P.MR_DAMPING_OFF)
    d.command(P.DAMPING_2, t=1.0)
    tau = P.MR_TIME_CONSTANT
    expected = P.DAMPING_2 + (P.MR_DAMPING_OFF - P.DAMPING_2) * np.exp(-1.0)
    np.testing.assert_allclose(d.coefficient(1.0 + tau), expected)
    np.testing.assert_allclose(d.coefficient(1.0 + 20 * tau), P.DAMPING_2, rtol=1e-8)
    d.command(10 * P.MR_DAMPING_MAX, t=2.0)  # saturates at the maximum
    np.testing.assert_allclose(d.coefficient(3.0), P.MR_DAMPING_MAX)
    np.testing.assert_allclose(d.current(3.0), P.MR_CURRENT_MAX)
    d.command(np.zeros(4), t=4.0)  # cannot go below the off-state
    np.testing.assert_allclose(d.coefficient(5.0), P.MR_DAMPING_OFF)
    np.testing.assert_allclose(d.current(5.0), 0.0, atol=1e-12)
    with pytest.raises(ValueError):
        d.command([1.0, np.nan, 1.0, 1.0], t=6.0)
    with pytest.raises(ValueError):
        d.command([1.0, 1.0, 1.0], t=6.0)


def test_damper_lag_is_in_the_dynamics():
    """A fast damper (τ → 0) reproduces a constant viscous damper; the 15 ms lag does not."""
    load = LoadSchedule.pulse()
    ref = simulate(K6, P.DAMPING_2, load, 2.0, sample=2.0)
    end = {}
    for tau in (1e-7, P.MR_TIME_CONSTANT):
        sim = Simulator(K6, P.MR_DAMPING_OFF)
        sim.load = load
        dev = DeviceSimulator(sim, DeviceParameters(time_constant=tau))
        dev.command(damping=P.DAMPING_2, t=0.0)
        dev.advance(2.0)
        end[tau] = sim.state[[4, 5, 6, 10]]
    np.testing.assert_allclose(end[1e-7], ref.state[-1, [4, 5, 6, 10]], atol=1e-6)
    assert np.abs(end[P.MR_TIME_CONSTANT] - ref.state[-1, [4, 5, 6, 10]]).max() > 1e-5


def _held(torque_z: float) -> DeviceSimulator:
    """Gyro-Z clutch engaged at rest, then a constant torque about Z on segment 5."""
    sim = Simulator(K6, P.DAMPING_1)
    dev = DeviceSimulator(sim)
    dev.command(lock=[False, False, True, False], t=0.0)
    dev.advance(0.1)  # full capacity after the engage time; joint at rest → stuck
    sim.load = LoadSchedule.pulse(force=[0, 0, 0], torque=[0, 0, torque_z], duration=1.0, start=0.1)
    dev.advance(0.6)
    return dev


def test_engaged_lock_holds_below_its_rating():
    dev = _held(0.6 * P.LOCK_HOLDING[2])
    assert dev.lock_state()[2] == LOCK_ENGAGED
    assert dev.sim.state[6] == 0.0 and dev.sim.state[16] == 0.0
    # the clutch carries the load (the base reacts with the rest of the body)
    assert 0.1 * P.LOCK_HOLDING[2] < abs(dev.lock_effort[2]) <= 0.6 * P.LOCK_HOLDING[2] + 1e-9


def test_lock_slips_above_its_rating_with_the_kinetic_torque():
    dev = _held(2.0 * P.LOCK_HOLDING[2])
    assert dev.lock_state()[2] == LOCK_SLIPPING
    assert abs(dev.sim.state[6]) > 1e-3
    kinetic = P.LOCK_KINETIC_RATIO * P.LOCK_HOLDING[2]
    assert abs(dev.lock_effort[2]) == pytest.approx(kinetic, rel=1e-6)
    assert dev.report()["lock_energy"] > 0


def test_capture_by_the_locks_conserves_momentum_and_stops_the_joints():
    sim = Simulator(K6, P.DAMPING_1)
    sim.load = LoadSchedule.pulse()
    dev = DeviceSimulator(sim)
    dev.advance(0.5)
    before = _invariants(dev)
    dissipated_before = dev.report()["dissipated_energy"]
    assert dev.lock_state().tolist() == [LOCK_RELEASED] * 4
    dev.command(damping=P.MR_DAMPING_MAX, lock=[True] * 4)
    assert dev.lock_state().tolist() == [LOCK_ENGAGING] * 4
    dev.advance(3.0)
    after = _invariants(dev)
    np.testing.assert_allclose(after[:6], before[:6], atol=1e-7)  # P and H of the whole system
    assert dev.lock_state().tolist() == [LOCK_ENGAGED] * 4
    assert np.all(dev.sim.state[[14, 15, 16, 20]] == 0.0)
    # the energy the joints lost went into the dampers and the locks
    lost = (before[6] + before[7]) - (after[6] + after[7])
    assert lost > 0.1  # joules: the internal motion's energy, not the base's tumble
    assert dev.report()["dissipated_energy"] - dissipated_before == pytest.approx(lost, rel=1e-4)


def test_release_frees_the_joints():
    dev = _held(0.6 * P.LOCK_HOLDING[2])
    dev.command(lock=[False] * 4)
    dev.advance(dev.sim.t + 0.2)
    assert dev.lock_state()[2] == LOCK_RELEASED
    assert abs(dev.sim.state[6]) > 1e-4


def test_device_parameters_are_checked():
    with pytest.raises(ValueError, match="damping_max"):
        DeviceParameters(damping_max=np.zeros(4))
    with pytest.raises(ValueError, match="kinetic_ratio"):
        DeviceParameters(kinetic_ratio=1.5)


def test_rigid_body_rate_is_the_base_rate_once_the_joints_are_locked():
    """After capture (all joints held) base and mechanism move as one body, so the base's
    angular velocity equals I_sys⁻¹·H; before it, it differs."""
    from dock_sim.metrics import rigid_body_rate

    sim = Simulator(K6, P.DAMPING_1)
    sim.load = LoadSchedule.pulse()
    dev = DeviceSimulator(sim)
    dev.advance(0.5)
    moving = sim.state.copy()
    dev.command(damping=P.MR_DAMPING_MAX, lock=[True] * 4)
    dev.advance(3.0)
    assert dev.lock_state().tolist() == [LOCK_ENGAGED] * 4
    states = np.stack([moving, sim.state])
    rigid = rigid_body_rate(states)
    np.testing.assert_allclose(rigid[1], sim.state[11:14], atol=1e-9)
    assert np.linalg.norm(rigid[0] - moving[11:14]) > 1e-3


def test_damper_block_follows_every_change_of_the_lag_law():
    """The kernel's c0, c_target, τ, t0 block (kept between commands) is the law now:
    after a command, after set_now, and after a law stored into the attributes (as
    dock_controller.fused_loop stores a kernel's)."""
    d = MRDampers(DeviceParameters(), t=0.0)

    def law() -> np.ndarray:
        return np.concatenate([d._start, d._target, np.full(4, P.MR_TIME_CONSTANT), [d._t]])

    np.testing.assert_array_equal(d.block(), law())
    d.command(P.DAMPING_2, t=0.25)
    np.testing.assert_array_equal(d.block(), law())
    assert d.block()[12] == 0.25 and d.block()[4:8].tolist() == P.DAMPING_2.tolist()
    d.set_now(P.DAMPING_1, t=0.5)
    np.testing.assert_array_equal(d.block(), law())
    d._start, d._target, d._t = P.DAMPING_2.copy(), P.DAMPING_1.copy(), 0.75
    np.testing.assert_array_equal(d.block(), law())


@pytest.mark.parametrize("bad", [[1.0, 2.0, np.nan, 1.0], [1.0, -1e-9, 0.0, 1.0], [np.inf] * 4])
def test_damper_command_refuses_nan_negative_and_infinite_values(bad):
    d = MRDampers(DeviceParameters(), t=0.0)
    with pytest.raises(ValueError, match="finite non-negative"):
        d.command(bad, t=0.1)
    np.testing.assert_array_equal(d.commanded, P.MR_DAMPING_OFF)  # unchanged


def test_locks_without_engage_time_hold_at_once_and_released_locks_hold_nothing():
    sim = Simulator(K6, P.DAMPING_1)
    dev = DeviceSimulator(sim, DeviceParameters(engage_time=0.0))
    dev.command(lock=[True, False, True, False])
    np.testing.assert_array_equal(dev.capacity(), [P.LOCK_HOLDING[0], 0.0, P.LOCK_HOLDING[2], 0.0])
    assert dev.lock_state().tolist()[1::2] == [LOCK_RELEASED] * 2
    assert set(dev.lock_state().tolist()[0::2]) <= {LOCK_ENGAGED, LOCK_SLIPPING}
