"""dock_sim.tick_wrench: what /dock/load carries per tick, without rclpy.

mean_wrench keeps the applied impulse (checked against LoadSchedule.impulse and hand
values); contact_wrench is checked against the momentum balance written out here for
a target with identity attitude: force = −m·Δv/dt, torque = −(I·Δω + (c − Q) × m·Δv)/dt.
"""

from __future__ import annotations

import numpy as np

from dock_common.paper_tables import TABLE2
from dock_sim import layout as L
from dock_sim.docking_experiment import DockingScenario
from dock_sim.kane_model import tip_positions
from dock_sim.loads import LoadSchedule
from dock_sim.packed import body_of
from dock_sim.tick_wrench import contact_wrench, mean_wrench


def test_mean_wrench_keeps_the_impulse() -> None:
    load = LoadSchedule.pulse(duration=0.013, start=0.004)
    edges = np.arange(0.0, 0.05, 0.01)
    means = [mean_wrench(load, a, a + 0.01) for a in edges]
    total = sum(0.01 * m for m in means if m is not None)
    np.testing.assert_allclose(total, load.impulse(), rtol=1e-12)
    np.testing.assert_allclose(means[0], np.full(6, 60.0), rtol=1e-12)  # 0.006 s of 0.01
    assert means[3] is None and means[4] is None
    # a pulse ending one rounding error past a tick does not leak into the next step
    start = 5 * 0.01
    pulse = LoadSchedule.pulse(start=start)
    assert pulse.t1[0] > 6 * 0.01  # start + 0.01 rounds above the tick 6·0.01
    assert mean_wrench(pulse, 6 * 0.01, 7 * 0.01) is None
    np.testing.assert_allclose(mean_wrench(pulse, start, 6 * 0.01), 100.0, rtol=1e-12)


def test_contact_wrench_is_the_targets_momentum_change() -> None:
    scenario = DockingScenario()
    s0 = scenario.initial_state(TABLE2)
    assert contact_wrench(s0, s0.copy(), 1e-3, scenario, TABLE2) is None  # no contact
    dv, dw, dt = np.array([0.02, -0.01, 0.05]), np.array([0.001, 0.002, -0.003]), 1e-3
    s1 = s0.copy()
    s1[L.TARGET_VEL] += dv
    s1[L.TARGET_OMEGA] += dw
    w = contact_wrench(s0, s1, dt, scenario, TABLE2)
    assert w is not None
    m, inertia = scenario.target_mass, scenario.target_inertia
    q = tip_positions(np.ascontiguousarray(s0[None, L.MECHANISM]), body_of(TABLE2))[0]
    c = s0[L.TARGET_POS]
    np.testing.assert_allclose(w[:3], -m * dv / dt, rtol=1e-12)
    expected = -(inertia * dw + np.cross(c - q, m * dv)) / dt
    np.testing.assert_allclose(w[3:], expected, rtol=1e-9, atol=1e-9)
