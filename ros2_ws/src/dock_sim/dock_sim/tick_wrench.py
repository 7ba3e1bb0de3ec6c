"""The wrench sim_node publishes on /dock/load for one tick [a, b] (pure, no rclpy).

Both are means over the tick that ends at the message's stamp, so that Σ wrench·dt over
the messages equals the impulse applied (a 0.01 s pulse and 0.01 s ticks would
otherwise fall between two samples):

* :func:`mean_wrench` (dock_sim.loads's, re-exported): the mean of the piecewise-linear
  external load (Sections 5.1, 5.2);
* :func:`contact_wrench`: during a Section 6 docking run, the contact wrench on the
  docking plate from the target's momentum change over the step (the contact is the
  only load on the target): force = −m_t·Δv_t/dt; torque = −ΔH_Q/dt about Q, the tip
  of segment 5 at mid-step (the mean of its positions at both ends).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dock_common.paper_tables import MechanismParameters
from dock_common.rotation import to_body, to_world
from dock_sim import layout as L
from dock_sim.docking_experiment import DockingScenario
from dock_sim.kane_model import tip_positions
from dock_sim.loads import mean_wrench as mean_wrench
from dock_sim.packed import body_of


def target_momenta(
    state: NDArray[np.float64], scenario: DockingScenario, about: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Linear momentum (3,) and angular momentum about the fixed point ``about`` (3,) of
    the docking target in a (37,) state (layout of dock_sim.docking_model), inertial."""
    q = state[L.TARGET_QUAT].tolist()
    w_body = to_body(q, state[L.TARGET_OMEGA].tolist())
    h_c = np.array(to_world(q, (scenario.target_inertia * w_body).tolist()))
    p = scenario.target_mass * state[L.TARGET_VEL]
    return p, h_c + np.cross(state[L.TARGET_POS] - about, p)


def contact_wrench(
    s0: NDArray[np.float64],
    s1: NDArray[np.float64],
    dt: float,
    scenario: DockingScenario,
    mechanism: MechanismParameters,
) -> NDArray[np.float64] | None:
    """Mean contact wrench on the docking plate over a step from state s0 to s1 (37,).

    (6,) force [N] and torque [N·m] about Q, the tip of segment 5 at mid-step (mean of
    its positions at both ends), inertial; None when there was no contact in the step
    (the target's velocity did not change). From the target's momentum change: the
    contact is the only load on the target, so force·dt is the contact impulse on the
    plate exactly and torque·dt the angular impulse about Q.
    """
    if np.array_equal(s0[L.TARGET_VEL], s1[L.TARGET_VEL]):
        return None
    pair = np.ascontiguousarray(np.stack((s0[L.MECHANISM], s1[L.MECHANISM])))
    tips = tip_positions(pair, body_of(mechanism))
    q = 0.5 * (tips[0] + tips[1])
    p0, h0 = target_momenta(s0, scenario, q)
    p1, h1 = target_momenta(s1, scenario, q)
    return np.concatenate((-(p1 - p0) / dt, -(h1 - h0) / dt))
