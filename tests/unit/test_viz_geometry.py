"""Markers, TF and URDF against the model's kinematics (pure: no rclpy, no graph)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from dock_common import topics
from dock_common.paper_tables import LIMITED_AMPLITUDE, TABLE2
from dock_common.units import JOINT_NAMES
from dock_sim import geometry as G
from dock_sim import markers as M
from dock_sim.attitude import quat_to_matrix, rot_x, rot_y, rot_z
from dock_sim.docking_experiment import DockingScenario, simulate_docking
from dock_sim.kane_model import tip_positions
from dock_sim.packed import body_of
from dock_sim.urdf import robot_description


@pytest.fixture(scope="module")
def docking_run():
    """0.45 s of the Section 6 docking run (damping2): approach and first contacts."""
    return simulate_docking("damping2", 0.4, refine_dt=0.0)


def _random_states(n: int, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    s = np.tile(DockingScenario().initial_state(), (n, 1))
    q = rng.normal(size=(n, 4))
    s[:, 0:4] = q / np.linalg.norm(q, axis=1, keepdims=True)
    s[:, 4:7] = rng.uniform(-1.5, 1.5, size=(n, 3))
    s[:, 7:10] = rng.normal(scale=2.0, size=(n, 3))
    s[:, 10] = rng.uniform(-0.03, 0.03, size=n)
    qt = rng.normal(size=(n, 4))
    s[:, 26:30] = qt / np.linalg.norm(qt, axis=1, keepdims=True)
    return s


def _marker(markers: list[M.MarkerSpec], ns: str, id_: int) -> M.MarkerSpec:
    found = [m for m in markers if m.ns == ns and m.id == id_]
    assert len(found) == 1, f"marker {ns}/{id_}"
    return found[0]


def test_plate_and_target_markers_sit_on_the_model_tip_and_target_centroid(docking_run):
    states = docking_run.state
    tips = tip_positions(np.ascontiguousarray(states[:, :23]), body_of(TABLE2))
    for i in range(0, len(states), 97):
        ms = M.scene_markers(states[i])
        plate = _marker(ms, "plate", 0)
        np.testing.assert_allclose(plate.position, tips[i], atol=1e-9, rtol=0)
        target = _marker(ms, "target", 0)
        np.testing.assert_allclose(target.position, states[i, 23:26], atol=1e-9, rtol=0)
        # plate normal (cylinder axis) = +Z of segment 5 = the model's A_5 third column
        R = quat_to_matrix(plate.orientation)
        A5 = G.world_poses(states[i])[G.FRAME_PLATE].rotation
        np.testing.assert_allclose(R[:, 2], A5[:, 2], atol=1e-12)


def test_world_poses_follow_eq_2_3_and_9_independently():
    """Rotations by eq. (2), (3) composed here from rot_x/y/z; positions by eq. (9)."""
    d = TABLE2.d
    for s in _random_states(20):
        poses = G.world_poses(s)
        A1 = quat_to_matrix(s[0:4])
        A2 = A1 @ rot_x(s[4])
        A3 = A2 @ rot_y(s[5])
        A4 = A3 @ rot_z(s[6])
        g = s[7:10] + A1 @ d[0]
        expect = {
            topics.FRAME_BASE: (s[7:10], A1),
            topics.FRAME_GYRO_2: (g, A2),
            topics.FRAME_GYRO_3: (g, A3),
            topics.FRAME_SLIDING_1: (g, A4),
            topics.FRAME_SLIDING_2: (g + A4 @ (d[3] + [0, 0, s[10]]), A4),
            G.FRAME_PLATE: (g + A4 @ (d[3] + d[4] + [0, 0, s[10]]), A4),
            topics.FRAME_TARGET: (s[23:26], quat_to_matrix(s[26:30])),
        }
        for name, (p, R) in expect.items():
            np.testing.assert_allclose(poses[name].position, p, atol=1e-9, rtol=0)
            np.testing.assert_allclose(poses[name].rotation, R, atol=1e-12, rtol=0)


def test_tf_tree_composes_to_the_model_poses():
    for s in _random_states(10, seed=5):
        tree = G.compose_tree(G.tf_transforms(s) + G.static_transforms())
        for name, pose in G.world_poses(s).items():
            np.testing.assert_allclose(tree[name].position, pose.position, atol=1e-9, rtol=0)
            np.testing.assert_allclose(tree[name].rotation, pose.rotation, atol=1e-12, rtol=0)


def test_matrix_to_quat_round_trips():
    for s in _random_states(50, seed=7):
        R = quat_to_matrix(s[0:4])
        np.testing.assert_allclose(quat_to_matrix(G.matrix_to_quat(R)), R, atol=1e-12)


def test_base_box_has_the_table2_inertia():
    a, b, c = M.base_box(TABLE2)
    m = TABLE2.mass[0]
    np.testing.assert_allclose(
        [m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12],
        TABLE2.inertia[0],
        rtol=1e-12,
    )


def test_contact_marker_shows_the_model_force(docking_run):
    run = docking_run
    extra = run.scenario.extra(False)
    i = int(np.argmax(np.linalg.norm(run.force, axis=1)))
    assert np.linalg.norm(run.force[i]) > 100.0
    c = G.contact(run.state[i], extra)
    np.testing.assert_allclose(c.force_on_plate, -run.force[i], rtol=1e-12, atol=1e-9)
    ms = M.scene_markers(run.state[i], contact=c)
    arrow = _marker(ms, "contact", 1)
    np.testing.assert_allclose(
        arrow.points[1] - arrow.points[0], M.FORCE_SCALE * c.force_on_plate, atol=1e-12
    )
    apart = G.contact(run.state[0], extra)
    assert not apart.active
    assert not [m for m in M.scene_markers(run.state[0], contact=apart) if m.ns == "contact"]


def test_lock_and_damper_colours():
    s = DockingScenario().initial_state()
    ms = M.scene_markers(s, damping=M.MR_DAMPING_MAX, lock_state=[0, 1, 2, 3])
    for j, state in enumerate((0, 1, 2, 3)):
        assert _marker(ms, "locks", j).color == M.LOCK_COLOURS[state]
        assert _marker(ms, "joints", j).color == M.damper_colour(1.0)
    assert len({M.LOCK_COLOURS[k] for k in range(4)}) == 4


def _urdf_forward(root: ET.Element, x: dict[str, float]) -> dict[str, tuple]:
    """Forward kinematics read from the URDF text alone (joint origins, axes, types)."""
    poses = {"base_link": (np.zeros(3), np.eye(3))}
    joints = root.findall("joint")
    while len(poses) < len(joints) + 1:
        for j in joints:
            parent = j.find("parent").get("link")
            child = j.find("child").get("link")
            if parent not in poses or child in poses:
                continue
            p, R = poses[parent]
            xyz = np.array([float(v) for v in j.find("origin").get("xyz").split()])
            axis_el = j.find("axis")
            axis = (
                np.array([float(v) for v in axis_el.get("xyz").split()])
                if axis_el is not None
                else np.zeros(3)
            )
            q = x.get(j.get("name"), 0.0)
            if j.get("type") == "revolute":
                k = np.array(
                    [[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]]
                )
                Rj = np.eye(3) + np.sin(q) * k + (1 - np.cos(q)) * k @ k  # Rodrigues
                poses[child] = (p + R @ xyz, R @ Rj)
            elif j.get("type") == "prismatic":
                poses[child] = (p + R @ (xyz + q * axis), R)
            else:
                poses[child] = (p + R @ xyz, R)
    return poses


def test_urdf_reproduces_the_model_kinematics():
    root = ET.fromstring(robot_description())
    names = [j.get("name") for j in root.findall("joint")]
    assert names[:4] == list(JOINT_NAMES)
    for j, name in enumerate(JOINT_NAMES):
        limit = root.find(f"joint[@name='{name}']/limit")
        assert float(limit.get("upper")) == pytest.approx(LIMITED_AMPLITUDE[j])
    masses = [
        float(link.find("inertial/mass").get("value"))
        for link in root.findall("link")
        if link.find("inertial") is not None
    ]
    np.testing.assert_allclose(masses, TABLE2.mass)
    for s in _random_states(10, seed=11):
        fk = _urdf_forward(root, dict(zip(JOINT_NAMES, s[[4, 5, 6, 10]], strict=True)))
        poses = G.world_poses(s)
        base = poses[topics.FRAME_BASE]
        for name, (p, R) in fk.items():
            world = base.compose(G.Pose(p, R))
            np.testing.assert_allclose(world.position, poses[name].position, atol=1e-9)
            np.testing.assert_allclose(world.rotation, poses[name].rotation, atol=1e-12)
