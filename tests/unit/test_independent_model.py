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
from mechanism_files import non_paper_file  # noqa: E402  (tests/unit)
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


# ---- the same robot description read by both engines (docs/mechanism.md) -------------
# A non-paper mechanism: a 500 kg base with the inertia of the same box at that mass
# (Table 2's x 2.5), segment 5's inertia doubled, the Slide-Z joint 50 mm further out and
# the gyro point 40 mm off the base's Z axis. The file is written once; dock_sim reads it
# with dock_sim.description (urdf_parser_py), MuJoCo compiles it with its own URDF reader.
TOL_LENGTH_FILE = 1e-8  # m (1e-5 mm)


def _non_paper_file(tmp_path):
    return non_paper_file(tmp_path / "chaser_500kg.urdf")


def test_non_paper_mechanism_from_one_file_agrees_over_50s(tmp_path):
    from dock_sim.description import read_mechanism

    path = _non_paper_file(tmp_path)
    mech = read_mechanism(path)
    assert mech.body.mass[0] == 500.0 and mech.body.d[0, 0] == 0.04
    k = P.STIFFNESS_MIN_FITNESS
    text = path.read_text()
    model = mujoco_dock.build_model(k, P.DAMPING_TABLE3, 1e-3, urdf=text)
    # MuJoCo's reading of the file: the masses and the base inertia as written
    np.testing.assert_allclose(model.body_mass[1:6], mech.body.mass, rtol=1e-12)
    np.testing.assert_allclose(_tensor(model, 1), np.diag([137.5, 137.5, 125.0]), atol=1e-12)
    np.testing.assert_allclose(_tensor(model, 5), np.diag([1.0, 1.0, 0.5]), atol=1e-15)
    ref = mujoco_dock.simulate(
        k, P.DAMPING_TABLE3, duration=50.0, timestep=1e-3, sample=0.01, urdf=text
    )
    ours = simulate(k, P.DAMPING_TABLE3, None, 50.0, sample=0.01, mechanism=mech.body)
    n = min(len(ref["t"]), len(ours.t))
    dx = np.abs(ours.x[:n] - ref["x"][:n])
    assert dx[:, :6].max() < TOL_ANGLE, np.degrees(dx[:, :6].max(axis=0))
    assert dx[:, 6:].max() < TOL_LENGTH_FILE, dx[:, 6:].max(axis=0)
    # and it is not the paper's motion: the edits matter
    paper = simulate(k, P.DAMPING_TABLE3, None, 50.0, sample=0.01)
    assert np.abs(paper.x[:n, 3:6] - ours.x[:n, 3:6]).max() > np.radians(1.0)


def test_shipped_file_in_mujoco_is_the_table2_reference():
    """MuJoCo compiling dock_paper.urdf gives the model the reference builds from its own
    Table 2 copy (masses, inertias, body and joint placement)."""
    from dock_sim.description import default_file

    k = P.STIFFNESS_TABLE6
    from_file = mujoco_dock.build_model(k, P.DAMPING_TABLE3, 1e-3, urdf=default_file().read_text())
    own = mujoco_dock.build_model(k, P.DAMPING_TABLE3, 1e-3)
    assert (from_file.nq, from_file.nv, from_file.nbody) == (own.nq, own.nv, own.nbody)
    for name in ("body_mass", "body_pos", "body_ipos", "jnt_axis", "jnt_pos", "jnt_limited"):
        np.testing.assert_allclose(getattr(from_file, name), getattr(own, name), atol=1e-15)
    np.testing.assert_allclose(from_file.site("tip").pos, own.site("tip").pos, atol=1e-15)
    assert from_file.site_bodyid[from_file.site("tip").id] == own.body("seg5").id
    # MuJoCo diagonalises a URDF inertia itself (axes may be reordered): compare tensors
    for i in range(own.nbody):
        np.testing.assert_allclose(_tensor(from_file, i), _tensor(own, i), atol=1e-15)


def _tensor(model, i):
    import mujoco

    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.body_iquat[i])
    rot = rot.reshape(3, 3)
    return rot @ np.diag(model.body_inertia[i]) @ rot.T
