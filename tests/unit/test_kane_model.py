"""Physics checks of the Kane model against laws it must obey (no ROS involved).

Independent expectations only: the impulse the load delivers (Newton), the angular
impulse about the inertial origin computed from the tip's path, energy balance,
the paper's Fig. 16 decoupling, the Euler-angle kinematics of eq. (4)/(5), and
convergence of the integrator.
"""

from __future__ import annotations

import numpy as np
import pytest

from dock_common import paper_tables as P
from dock_sim.attitude import (
    euler_rates_to_omega,
    euler_xyz,
    euler_xyz_to_quat,
    omega_to_euler_rates,
    quat_to_matrix,
    rot_x,
    rot_y,
    rot_z,
)
from dock_sim.integrator import STATUS_OK
from dock_sim.kane_model import N_STATE
from dock_sim.loads import LoadSchedule
from dock_sim.simulation import (
    ACCURATE,
    IntegratorOptions,
    Simulator,
    simulate,
    simulate_batch,
    zero_state,
)

K6 = P.STIFFNESS_TABLE6
B3 = P.DAMPING_TABLE3
TAU = P.PULSE_DURATION


@pytest.fixture(scope="module")
def pulse_run():
    """Section 5.1 pulse, Table 6 stiffness, Table 3 damping, 20 s, fine sampling in the pulse."""
    sim = Simulator(K6, B3)
    sim.load = LoadSchedule.pulse()
    fine = np.linspace(0.0, TAU, 201)
    during = sim.advance(TAU, sample_times=fine)
    coarse = np.arange(TAU, 20.0 + 1e-9, 0.01)
    after = sim.advance(20.0, sample_times=coarse)
    assert sim.ok, sim.message
    return fine, during, coarse, after


def _invariants(states, stiffness=K6):
    from dock_sim.kane_model import invariants_many
    from dock_sim.packed import body_of

    m = P.TABLE2
    inv = invariants_many(np.ascontiguousarray(states), body_of(m), stiffness)
    return inv[:, 0:3], inv[:, 3:6], inv[:, 6] + inv[:, 7]


def test_linear_momentum_equals_impulse_and_is_conserved(pulse_run):
    _, _, _, after = pulse_run
    p, _, _ = _invariants(after)
    expected = P.PULSE_FORCE * TAU  # Newton: total impulse of the only external force
    np.testing.assert_allclose(p, np.broadcast_to(expected, p.shape), rtol=0, atol=1e-7)


def test_angular_momentum_equals_angular_impulse_about_origin(pulse_run):
    fine, during, _, after = pulse_run
    from dock_sim.kane_model import tip_positions
    from dock_sim.packed import body_of

    tip = tip_positions(np.ascontiguousarray(during), body_of(P.TABLE2))
    moment = np.cross(tip, P.PULSE_FORCE) + P.PULSE_TORQUE  # (S, 3) about the origin
    # Simpson's rule over the 200 sub-intervals of the pulse
    h = fine[1] - fine[0]
    w = np.ones(fine.size)
    w[1:-1:2] = 4
    w[2:-1:2] = 2
    expected = h / 3 * (w[:, None] * moment).sum(axis=0)
    _, angular, _ = _invariants(after)
    np.testing.assert_allclose(angular, np.broadcast_to(expected, angular.shape), atol=1e-7)
    assert np.ptp(angular, axis=0).max() < 1e-7  # constant after the pulse


def test_energy_is_conserved_without_damping():
    sim = Simulator(K6, np.zeros(4))
    sim.load = LoadSchedule.pulse()
    sim.advance(TAU)
    after = sim.advance(50.0, sample_times=np.arange(TAU, 50.0, 0.05))
    _, _, energy = _invariants(after)
    assert energy[0] > 1.0  # the pulse put a few joules in
    assert np.abs(energy - energy[0]).max() / energy[0] < 1e-6


def test_energy_balance_with_damping(pulse_run):
    """E(t) + dissipated(t) = work of the load, with E from the state and the
    dissipation integrated separately (Σ B·y² dt)."""
    _, during, _, after = pulse_run
    states = np.concatenate([during, after])
    _, _, energy = _invariants(states)
    dissipated, work = states[:, 21], states[:, 22]
    assert dissipated[-1] > 0.05 * work[-1]  # damping really removed energy
    np.testing.assert_allclose(energy + dissipated, work, atol=1e-7 * work[-1] + 1e-12)


@pytest.mark.parametrize(
    ("axis", "moved"),
    [("fx", 1), ("my", 1), ("fy", 0), ("mx", 0), ("mz", 2), ("fz", 3)],
)
def test_fig16_unidirectional_pulses_move_only_the_named_joint(axis, moved):
    """Section 5.2 / Fig. 16: X-line force and Y-angle torque move only Gyro-Y; Y-line
    force and X-angle torque only Gyro-X; Z-angle torque only Gyro-Z; Z-line force
    only Slide-Z (gyro joints exactly; Slide-Z sees second-order coupling)."""
    tr = simulate(K6, B3, LoadSchedule.unidirectional(axis), P.HORIZON_SECTION_52)
    peaks = tr.peaks
    assert peaks[moved] > (1e-3 if moved == 3 else np.deg2rad(1.0))
    others = [i for i in range(3) if i != moved]
    assert np.all(peaks[others] < 1e-9), peaks  # the other gyro joints stay at rest


@pytest.mark.parametrize("axis", ["fx", "fy"])
def test_slide_coupling_is_second_order(axis):
    """The centrifugal coupling into Slide-Z grows with the square of the load."""
    small = simulate(K6, B3, LoadSchedule.unidirectional(axis, 50.0), 10.0).peaks[3]
    large = simulate(K6, B3, LoadSchedule.unidirectional(axis, 100.0), 10.0).peaks[3]
    assert 3.6 < large / small < 4.2


def test_eq5_matches_attitude_history():
    """Euler rates from eq. (5) applied to y1..y3 equal the time derivative of the
    x1..x3 derived from the integrated quaternion."""
    tr = simulate(K6, B3, None, 5.0, sample=1e-3)
    x, singular = tr.euler
    assert not singular.any()
    after = tr.t > 2 * TAU
    rates = np.array([omega_to_euler_rates(x[i], tr.y[i, 0:3]) for i in np.nonzero(after)[0]])
    numeric = np.gradient(x, tr.t, axis=0)[after]
    scale = np.abs(rates).max()
    assert scale > 1e-3
    np.testing.assert_allclose(numeric[1:-1], rates[1:-1], atol=1e-4 * scale)


def test_attitude_conventions():
    rng = np.random.default_rng(1)
    for _ in range(20):
        a = rng.uniform(-1.2, 1.2, 3)
        q = euler_xyz_to_quat(*a)
        np.testing.assert_allclose(
            quat_to_matrix(q), rot_x(a[0]) @ rot_y(a[1]) @ rot_z(a[2]), atol=1e-12
        )
        back, flag = euler_xyz(q[None], unwrap=False)
        np.testing.assert_allclose(back[0], a, atol=1e-12)
        assert not flag[0]
        rates = rng.normal(size=3)
        w = euler_rates_to_omega(a, rates)
        np.testing.assert_allclose(omega_to_euler_rates(a, w), rates, atol=1e-12)


def test_tumbling_through_the_euler_singularity_is_flagged_not_garbage():
    """A base spinning about Y passes x2 = 90°: the quaternion integration carries on
    (momentum conserved), the samples near the singularity are flagged."""
    s0 = zero_state()
    s0[12] = 0.5  # y2: base angular velocity about the inertial Y axis [rad/s]
    tr = simulate(K6, B3, LoadSchedule.none(), 8.0, state0=s0)
    assert tr.ok
    x, singular = tr.euler
    assert singular.any() and not singular.all()
    assert np.all(np.isfinite(x))
    assert np.abs(x[:, 1]).max() <= np.pi / 2 + 1e-12
    p, h, _ = _invariants(tr.state)
    assert np.ptp(h, axis=0).max() < 1e-7 and np.ptp(p, axis=0).max() < 1e-9
    assert tr.summary()["euler_singular"] is True


def test_non_finite_state_is_reported():
    s0 = zero_state()
    s0[14] = np.nan
    tr = simulate(K6, B3, None, 1.0, state0=s0)
    assert not tr.ok
    assert tr.message in ("non-finite state", "mass matrix J(x) not positive definite")


def test_pulse_boundary_is_resolved_exactly():
    """A pulse whose end falls between any natural step: the impulse is still exact."""
    for duration in (0.0105, 0.0033):
        res = simulate_batch(
            K6[None], B3, LoadSchedule.pulse(duration=duration), 0.5, options=ACCURATE
        )
        p, _, _ = _invariants(res.final_state)
        np.testing.assert_allclose(p[0], P.PULSE_FORCE * duration, rtol=1e-8)


def test_integrators_converge_to_the_same_peaks():
    ref = simulate(K6, B3, None, 20.0, options=IntegratorOptions(rtol=1e-11, atol=1e-13))
    acc = simulate(K6, B3, None, 20.0)
    rk4 = simulate(K6, B3, None, 20.0, options=IntegratorOptions(method="rk4", dt=1e-3))
    fast = simulate_batch(K6[None], B3, None, 20.0)
    np.testing.assert_allclose(acc.peaks, ref.peaks, rtol=5e-7)
    np.testing.assert_allclose(rk4.peaks, ref.peaks, rtol=1e-7)
    np.testing.assert_allclose(fast.peaks[0], ref.peaks, rtol=1e-4)
    np.testing.assert_allclose(acc.state[-1, 4:11], ref.state[-1, 4:11], atol=1e-6)


def test_batch_equals_individual_runs():
    rng = np.random.default_rng(7)
    k = K6 * rng.uniform(0.5, 2.0, size=(5, 4))
    res = simulate_batch(k, B3, None, 10.0)
    assert np.all(res.status == STATUS_OK)
    for i in range(5):
        single = simulate_batch(k[i : i + 1], B3, None, 10.0)
        np.testing.assert_array_equal(res.peaks[i], single.peaks[0])
    # different stiffness → different motion
    assert np.unique(res.peaks[:, 0]).size == 5


def test_invalid_inputs_raise_clear_errors():
    with pytest.raises(ValueError, match="stiffness"):
        simulate([1.0, 2.0, 3.0], B3, None, 1.0)
    with pytest.raises(ValueError, match="damping"):
        simulate(K6, [0.1, np.nan, 0.1, 0.1], None, 1.0)
    with pytest.raises(ValueError, match="duration"):
        simulate(K6, B3, None, -1.0)
    with pytest.raises(ValueError, match="pulse duration"):
        LoadSchedule.pulse(duration=0.0)
    with pytest.raises(ValueError, match="axis"):
        LoadSchedule.unidirectional("fw")
    assert zero_state().shape == (N_STATE,)
