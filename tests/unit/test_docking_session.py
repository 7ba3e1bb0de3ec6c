"""dock_sim.docking_session: what a docking run saves, applies and restores."""

from __future__ import annotations

import numpy as np

from dock_common import paper_tables as P
from dock_sim.docking_session import DockingSession

BEFORE = {"stiffness": [1.0, 2.0, 3.0, 4.0], "damping": [0.5, 0.5, 0.5, 0.5]}


def test_a_run_applies_the_modes_values_and_restores_the_earlier_ones() -> None:
    run = DockingSession.begin("damping2", BEFORE)
    assert run.applied["stiffness"] == P.STIFFNESS_TABLE6.tolist()  # Table 6
    assert run.applied["damping"] == P.DAMPING_2.tolist()  # Table 9 Damping 2
    assert run.saved == BEFORE and not run.rigid and run.locks == (False,) * 4
    # nothing changed during the run: both come back
    assert run.to_restore(run.applied) == BEFORE
    # the damping was changed during the run: only the stiffness comes back
    changed = {"stiffness": run.applied["stiffness"], "damping": [9.0] * 4}
    assert run.to_restore(changed) == {"stiffness": BEFORE["stiffness"]}


def test_rigid_mode_holds_every_joint_and_a_second_run_keeps_the_first_saved_values() -> None:
    first = DockingSession.begin("damping1", BEFORE)
    rigid = DockingSession.begin("rigid", first.applied, previous=first)
    assert rigid.rigid and rigid.locks == (True,) * 4
    assert rigid.saved == BEFORE
    np.testing.assert_array_equal(rigid.applied["damping"], P.DAMPING_1)
    text = rigid.describe(1.5)
    assert "docking (rigid, Section 6)" in text and "Table 9 Damping 1" in text
    assert "from t = 1.5 s" in text and "dock/target/odom" in text
