"""The Kane model against an independent formulation of the same system (MuJoCo).

tests/reference/mujoco_dock.py builds the mechanism from the paper and docs/design.md
alone (hinge and slide joints with stiffness and damping, free base, the pulse as
an applied wrench) and integrates it with MuJoCo's RK4; here both run the paper's
Section 5.1 case for the full 50 s horizon and must agree sample by sample.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from dock_common import paper_tables as P
from dock_sim.loads import LoadSchedule
from dock_sim.simulation import simulate

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from reference import mujoco_dock  # noqa: E402  (the test folder is not a package)

# Largest differences measured over 50 s (ACCURATE = DOP853 rtol 1e-9 against MuJoCo
# RK4 at 1 ms, min/max-fitness sets): 1.3e-6 deg, 2.2e-9 m, 6.7e-8 in the speeds. The
# bounds keep a margin of about 8x over that (MuJoCo's 1 ms step dominates the error).
TOL_ANGLE = np.deg2rad(1e-5)  # rad
TOL_LENGTH = 2e-8  # m
TOL_SPEED = 5e-7  # rad/s | m/s


@pytest.mark.parametrize("name", ["min_fitness", "max_fitness"])
def test_section51_trajectories_agree_over_50s(name):
    k = P.STIFFNESS_MIN_FITNESS if name == "min_fitness" else P.STIFFNESS_MAX_FITNESS
    ref = mujoco_dock.simulate(k, P.DAMPING_TABLE3, duration=50.0, timestep=1e-3, sample=0.01)
    ours = simulate(k, P.DAMPING_TABLE3, None, 50.0, sample=0.01)
    n = min(len(ref["t"]), len(ours.t))
    np.testing.assert_allclose(ours.t[:n], ref["t"][:n], atol=1e-9)
    dx = np.abs(ours.x[:n] - ref["x"][:n])
    assert dx[:, [0, 1, 2, 3, 4, 5]].max() < TOL_ANGLE, np.degrees(dx[:, :6].max(axis=0))
    assert dx[:, [6, 7, 8, 9]].max() < TOL_LENGTH, dx[:, 6:].max(axis=0)
    dy = np.abs(ours.y[:n] - ref["y"][:n])
    assert dy.max() < TOL_SPEED


@pytest.mark.parametrize("axis", ["fx", "mz"])
def test_unidirectional_pulses_agree(axis):
    load = LoadSchedule.unidirectional(axis)
    w = load.w0[0]
    ref = mujoco_dock.simulate(
        P.STIFFNESS_TABLE6,
        P.DAMPING_TABLE3,
        force=w[:3],
        torque=w[3:],
        duration=10.0,
        timestep=1e-3,
        sample=0.01,
    )
    ours = simulate(P.STIFFNESS_TABLE6, P.DAMPING_TABLE3, load, 10.0, sample=0.01)
    n = min(len(ref["t"]), len(ours.t))
    assert np.abs(ours.x[:n] - ref["x"][:n]).max() < TOL_ANGLE
