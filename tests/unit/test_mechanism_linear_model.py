"""The controller's linearised model of a mechanism file against MuJoCo's mass matrix.

dock_controller.linear_model builds the zero-pose mass matrix of the five segments from a
mechanism's Table 2 body (off-axis offsets included) and takes the free-floating joint
inertias ``1/(M⁻¹)_ii`` from it. The independent computation: MuJoCo compiles the same
URDF with its own reader (tests/reference/mujoco_dock.py) and ``mj_fullM`` gives its mass
matrix at the zero pose; its free joint's coordinates (origin velocity in world axes,
angular velocity in body axes) are ours at the identity attitude.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from dock_common import paper_tables as P
from dock_controller import linear_model as L
from dock_controller.control_laws import JOINT_INERTIA, critical_damping
from dock_controller.controller_settings import mechanism_defaults
from dock_sim.description import default_file, read_mechanism

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from mechanism_files import non_paper_body, non_paper_file  # noqa: E402  (tests/unit)
from reference import mujoco_dock  # noqa: E402  (the test folder is not a package)

mujoco = pytest.importorskip("mujoco")


def _mujoco_mass_matrix(urdf: str) -> np.ndarray:
    model = mujoco_dock.build_model(P.STIFFNESS_TABLE6, P.DAMPING_TABLE3, 1e-3, urdf=urdf)
    data = mujoco.MjData(model)  # qpos0: the base at the origin, identity attitude, joints 0
    np.testing.assert_array_equal(data.qpos[7:], 0.0)
    np.testing.assert_array_equal(data.qpos[3:7], [1.0, 0.0, 0.0, 0.0])
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    return full


def _off_axis_file(tmp_path: Path) -> Path:
    """A non-paper mechanism (mechanism_files.non_paper_body) with offsets off the Z axis
    as well: segment 4's centroid 100 mm along X and segment 5's 60 mm along Y."""
    r = [[0, 0, 1.51], [0, 0, 0], [0, 0, 0], [0.1, 0.0, 0.21], [0.0, 0.06, 0.13]]
    return non_paper_file(tmp_path / "chaser_off_axis.urdf", non_paper_body(r))


def _free_floating_inertia(mass_matrix: np.ndarray) -> np.ndarray:
    return 1.0 / np.diag(np.linalg.inv(mass_matrix))[6:]


def test_paper_mass_matrix_is_mujocos_and_the_inertias_keep_their_digits():
    ours = L.zero_pose_mass_matrix(P.TABLE2)
    theirs = _mujoco_mass_matrix(default_file().read_text())
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9 * np.abs(theirs).max())
    # the on-axis closed form is the full matrix's answer (to an ulp) and the values the
    # controller has always had (Table 2 at 3 digits, control_laws' table)
    np.testing.assert_allclose(L.linearised_inertia(), _free_floating_inertia(ours), rtol=1e-14)
    np.testing.assert_allclose(L.linearised_inertia(), _free_floating_inertia(theirs), rtol=1e-9)
    np.testing.assert_allclose(JOINT_INERTIA, [0.876, 0.844, 0.253, 7.700], atol=6e-4)
    assert L.on_axis(P.TABLE2) and L.on_axis(read_mechanism().body)


def test_off_axis_offsets_enter_the_linearised_model_as_in_mujoco(tmp_path):
    path = _off_axis_file(tmp_path)
    mech = read_mechanism(path)
    assert not L.on_axis(mech.body)
    theirs = _mujoco_mass_matrix(path.read_text())
    ours = L.zero_pose_mass_matrix(mech.body)
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9 * np.abs(theirs).max())
    # the off-axis terms couple joints that Table 2's geometry keeps apart
    assert abs(theirs[6 + 2, 6 + 0]) > 1e-3  # Gyro-Z with Gyro-X (segment 4 off the axis)
    expected = _free_floating_inertia(theirs)
    got = L.linearised_inertia(mech.body)
    np.testing.assert_allclose(got, expected, rtol=1e-9)
    # and they matter: the on-axis model of the same file (offsets' Z parts only) is off
    z_only = P.MechanismParameters(
        mass=mech.body.mass,
        inertia=mech.body.inertia,
        d=mech.body.d * [0.0, 0.0, 1.0],
        r=mech.body.r * [0.0, 0.0, 1.0],
    )
    assert abs(L.linearised_inertia(z_only)[2] / expected[2] - 1.0) > 0.04  # Gyro-Z: 4.9 %


def test_controller_defaults_of_an_off_axis_file_use_mujocos_inertias(tmp_path):
    """controller_node's mechanism-following defaults (critical damping) come from the
    inertias MuJoCo's mass matrix gives for the same file."""
    path = _off_axis_file(tmp_path)
    mech = read_mechanism(path)
    inertia = _free_floating_inertia(_mujoco_mass_matrix(path.read_text()))
    want = np.clip(critical_damping(mech.stiffness, inertia), mech.damping_off, mech.damping_max)
    got = np.array(mechanism_defaults(mech)["passive_damping"])
    np.testing.assert_allclose(got, want, rtol=1e-9)
