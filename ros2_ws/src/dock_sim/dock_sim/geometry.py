"""World poses and TF of the mechanism and the docking target, from a state vector.

Pure kinematics (no rclpy): the world poses come from the model's own kinematics
(:func:`dock_sim.kane_model.segment_kinematics`, eq. 2, 3 and 9; the contact from
:func:`dock_sim.docking_model.contact_state`), so what a viewer shows is what the
model integrates. Frames (names in :mod:`dock_common.topics`, docs/design.md conventions):

=================  ===================================  ============================
frame              origin                               axes
=================  ===================================  ============================
world              the inertial frame OXYZ              —
base_link          base frame origin s_1 (x7..x9)       A_1 (segment 1, gyro frame 1)
gyro_frame_2       gyro point g = s_1 + A_1·d_1         A_2 = A_1·Rot(X, x4)
gyro_frame_3       g (d_2 = 0)                          A_3 = A_2·Rot(Y, x5)
sliding_frame_1    g (d_3 = 0)                          A_4 = A_3·Rot(Z, x6)
sliding_frame_2    g + A_4·(d_4 + x10·e_z), slide joint A_5 = A_4
docking_plate      tip of segment 5: + A_5·d_5          A_5 (plate normal = +Z)
target             target centroid (docking state)      target body axes
probe              probe centre: + R_t·probe_offset     target body axes
=================  ===================================  ============================

:func:`tf_transforms` gives the same frames as a TF tree, each relative to its
parent exactly as the URDF of :mod:`dock_sim.urdf` models the joints (Gyro-X/Y/Z
revolute about X/Y/Z, Slide-Z prismatic along Z): composing them reproduces
:func:`world_poses` (checked by the tests).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dock_common import topics
from dock_common.paper_tables import TABLE2, MechanismParameters
from dock_sim.attitude import quat_to_matrix, rot_x, rot_y, rot_z
from dock_sim.docking_model import N_STATE_DOCKING, contact_state
from dock_sim.kane_model import N_STATE, make_workspace, segment_kinematics
from dock_sim.packed import Workspace, body_of

FRAME_PLATE = "docking_plate"  # the docking plate at the tip of segment 5
FRAME_PROBE = "probe"  # the target's spherical probe
MECHANISM_FRAMES = (topics.FRAME_BASE, *topics.JOINT_FRAMES, FRAME_PLATE)
TARGET_FRAMES = (topics.FRAME_TARGET, FRAME_PROBE)


@dataclass(frozen=True)
class Pose:
    """A frame's pose: origin (3,) [m] and rotation (3, 3) (frame axes → reference axes)."""

    position: NDArray[np.float64]
    rotation: NDArray[np.float64]

    @property
    def quaternion(self) -> NDArray[np.float64]:
        """(w, x, y, z) of the rotation."""
        return matrix_to_quat(self.rotation)

    def compose(self, child: Pose) -> Pose:
        """This pose followed by ``child`` (child expressed in this frame)."""
        return Pose(self.position + self.rotation @ child.position, self.rotation @ child.rotation)


@dataclass(frozen=True)
class Transform:
    """One TF edge: ``child`` relative to ``parent``."""

    parent: str
    child: str
    pose: Pose


def matrix_to_quat(R: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit quaternion (w, x, y, z), w ≥ 0, of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = 2.0 * np.sqrt(1.0 + tr)
        q = np.array(
            [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
        )
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = np.array(
            [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
        )
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = np.array(
            [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
        )
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = np.array(
            [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
        )
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def _mechanism_state(state: NDArray[np.float64]) -> NDArray[np.float64]:
    s = np.ascontiguousarray(np.asarray(state, dtype=float)[:N_STATE])
    if s.shape != (N_STATE,):
        raise ValueError(f"state needs at least {N_STATE} values, got {np.size(state)}")
    return s


def _kinematics(state: NDArray[np.float64], mechanism: MechanismParameters) -> Workspace:
    """The model's workspace after :func:`segment_kinematics` (ws.rot: A_k; ws.pos:
    centroids and tip relative to the base frame origin)."""
    ws = make_workspace()
    segment_kinematics(state, body_of(mechanism), ws)
    return ws


def world_poses(
    state: NDArray[np.float64],
    mechanism: MechanismParameters = TABLE2,
    probe_offset: NDArray[np.float64] | None = None,
) -> dict[str, Pose]:
    """World pose of every frame of the table above.

    Args:
        state: the mechanism state (23,) or a docking state (37,, with the target).
        mechanism: Table 2 parameters the state was integrated with.
        probe_offset: probe centre in the target frame [m] (DockingScenario.probe_offset;
            default zero, the probe at the centroid).

    Returns:
        frame name → :class:`Pose`; ``target`` and ``probe`` only for a docking state.
    """
    full = np.asarray(state, dtype=float)
    s = _mechanism_state(full)
    ws = _kinematics(s, mechanism)
    rot, pos = ws.rot, ws.pos
    origin = s[7:10]
    g = origin + rot[0] @ mechanism.d[0]
    slide = mechanism.d[3].copy()
    slide[2] += s[10]
    out = {
        topics.FRAME_BASE: Pose(origin.copy(), rot[0].copy()),
        topics.FRAME_GYRO_2: Pose(g, rot[1].copy()),
        topics.FRAME_GYRO_3: Pose(g, rot[2].copy()),
        topics.FRAME_SLIDING_1: Pose(g, rot[3].copy()),
        topics.FRAME_SLIDING_2: Pose(g + rot[3] @ slide, rot[4].copy()),
        FRAME_PLATE: Pose(origin + pos[5], rot[4].copy()),
    }
    if full.shape[0] >= N_STATE_DOCKING:
        Rt = quat_to_matrix(full[26:30])
        c = full[23:26].copy()
        off = np.zeros(3) if probe_offset is None else np.asarray(probe_offset, dtype=float)
        out[topics.FRAME_TARGET] = Pose(c, Rt)
        out[FRAME_PROBE] = Pose(c + Rt @ off, Rt)
    return out


def centroids(
    state: NDArray[np.float64], mechanism: MechanismParameters = TABLE2
) -> NDArray[np.float64]:
    """(5, 3) world positions of the five segment centroids (eq. 9) [m]."""
    s = _mechanism_state(state)
    ws = _kinematics(s, mechanism)
    return s[7:10] + ws.pos[:5]


@dataclass(frozen=True)
class Contact:
    """A load on the plate: depth [m] (≤ 0: apart; NaN: not from the contact model),
    point of application and force on the plate (zero: none)."""

    depth: float
    point: NDArray[np.float64]  # inertial [m]
    force_on_plate: NDArray[np.float64]  # [N], the reaction of the force on the target

    @property
    def active(self) -> bool:
        return bool(np.any(self.force_on_plate != 0.0))


def contact(
    state: NDArray[np.float64], extra: NDArray[np.float64], mechanism: MechanismParameters = TABLE2
) -> Contact:
    """The model's contact (dock_sim.docking_model.contact_state) of a docking state.

    ``extra``: DockingScenario.extra(...), the target/probe/plate/contact parameters.
    """
    full = np.ascontiguousarray(np.asarray(state, dtype=float))
    if full.shape[0] < N_STATE_DOCKING:
        raise ValueError(f"a docking state has {N_STATE_DOCKING} values, got {full.shape[0]}")
    ws = _kinematics(_mechanism_state(full), mechanism)
    force = np.zeros(3)
    point = np.zeros(3)
    depth = float(
        contact_state(full[:N_STATE_DOCKING], np.ascontiguousarray(extra), ws, force, point)
    )
    if depth <= 0.0:
        force[:] = 0.0
    return Contact(depth, point, -force)


def joint_transforms(
    x: NDArray[np.float64], mechanism: MechanismParameters = TABLE2
) -> list[Transform]:
    """The moving mechanism edges of the TF tree from the joints x4, x5, x6, x10.

    base_link → gyro_frame_2: d_1, Rot(X, x4); → gyro_frame_3: d_2, Rot(Y, x5);
    → sliding_frame_1: d_3, Rot(Z, x6); → sliding_frame_2: d_4 + x10·e_z (eq. 2, 3, 9).
    """
    x4, x5, x6, x10 = (float(v) for v in x)
    d = mechanism.d
    slide = d[3].copy()
    slide[2] += x10
    return [
        Transform(topics.FRAME_BASE, topics.FRAME_GYRO_2, Pose(d[0].copy(), rot_x(x4))),
        Transform(topics.FRAME_GYRO_2, topics.FRAME_GYRO_3, Pose(d[1].copy(), rot_y(x5))),
        Transform(topics.FRAME_GYRO_3, topics.FRAME_SLIDING_1, Pose(d[2].copy(), rot_z(x6))),
        Transform(topics.FRAME_SLIDING_1, topics.FRAME_SLIDING_2, Pose(slide, np.eye(3))),
    ]


def static_transforms(
    mechanism: MechanismParameters = TABLE2, probe_offset: NDArray[np.float64] | None = None
) -> list[Transform]:
    """Fixed edges (``/tf_static``): the plate on segment 5 (d_5) and the probe on the target."""
    off = np.zeros(3) if probe_offset is None else np.asarray(probe_offset, dtype=float)
    return [
        Transform(topics.FRAME_SLIDING_2, FRAME_PLATE, Pose(mechanism.d[4].copy(), np.eye(3))),
        Transform(topics.FRAME_TARGET, FRAME_PROBE, Pose(off.copy(), np.eye(3))),
    ]


def tf_transforms(
    state: NDArray[np.float64], mechanism: MechanismParameters = TABLE2
) -> list[Transform]:
    """The moving edges (``/tf``): world → base_link, the joints, world → target (docking)."""
    full = np.asarray(state, dtype=float)
    s = _mechanism_state(full)
    out = [
        Transform(
            topics.FRAME_INERTIAL, topics.FRAME_BASE, Pose(s[7:10].copy(), quat_to_matrix(s[0:4]))
        )
    ]
    out += joint_transforms(s[[4, 5, 6, 10]], mechanism)
    if full.shape[0] >= N_STATE_DOCKING:
        out.append(
            Transform(
                topics.FRAME_INERTIAL,
                topics.FRAME_TARGET,
                Pose(full[23:26].copy(), quat_to_matrix(full[26:30])),
            )
        )
    return out


def compose_tree(transforms: list[Transform], root: str = topics.FRAME_INERTIAL) -> dict[str, Pose]:
    """World pose of every frame reachable from ``root`` through ``transforms``."""
    poses = {root: Pose(np.zeros(3), np.eye(3))}
    pending = list(transforms)
    while pending:
        ready = [t for t in pending if t.parent in poses]
        if not ready:
            break
        for t in ready:
            poses[t.child] = poses[t.parent].compose(t.pose)
            pending.remove(t)
    return poses
