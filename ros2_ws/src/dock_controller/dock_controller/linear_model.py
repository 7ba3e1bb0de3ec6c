"""The controller's linearised joint model: effective joint inertias at the zero pose (no rclpy).

Near the zero configuration the controller treats each joint as an oscillator
``I_i·q̈ + c_i·q̇ + K_i·q = 0`` (control_laws, paper Fig. 16). ``I_i`` is the
*free-floating* effective inertia of joint i: ``1/(M⁻¹)_ii`` of the linearised mass
matrix ``M`` of the whole system at the zero pose, over the ten velocity coordinates
(base origin velocity v, base angular velocity ω, the four joint rates), i.e. the
inertia the joint's spring sees when the base floats free (zero momentum) and the other
joints are free too.

``M`` is built from the Table 2 body of a mechanism (masses, principal inertias and the
3-vector offsets d_k and r_k of eq. 9, off-axis components included): at the zero pose
every frame is parallel to the base frame, frame k+1's origin is ``o_k + d_k`` and
segment k's centroid is ``o_k + r_k``. Gyro-X (axis X through o_2) moves segments 2..5,
Gyro-Y (Y through o_3) 3..5, Gyro-Z (Z through o_4) 4..5 and Slide-Z (along Z) segment 5.

With every offset on the common Z axis (the paper's Table 2) ``M`` splits into four
blocks, one per joint (its joint, the base translation across it and the base rotation
about it; Slide-Z: the axial translation), and :func:`linearised_inertia` evaluates
those blocks in closed form, so the paper's values (and every default derived from them)
are unchanged to the last digit. An offset off the axis couples the blocks: then the
full 10×10 matrix is inverted. ``tests/unit/test_mechanism_linear_model.py`` checks both
against MuJoCo's mass matrix (``mj_fullM``) of the same URDF.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dock_common.paper_tables import TABLE2, MechanismParameters

Vec = NDArray[np.float64]

#: Segments (0-based) each joint moves, order Gyro-X, Gyro-Y, Gyro-Z, Slide-Z.
MOVED_SEGMENTS: tuple[tuple[int, ...], ...] = ((1, 2, 3, 4), (2, 3, 4), (3, 4), (4,))
#: The frame (0-based) whose origin each joint passes through (its child segment's frame).
JOINT_FRAME: tuple[int, ...] = (1, 2, 3, 4)
#: Unit axes of the joints in base axes at the zero pose.
JOINT_AXES: Vec = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])


def _skew(p: Vec) -> Vec:
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


def frame_origins(body: MechanismParameters) -> Vec:
    """Origins o_k of the five segment frames at the zero pose, in base axes (5, 3) [m]."""
    origins = np.zeros((5, 3))
    for k in range(1, 5):
        origins[k] = origins[k - 1] + body.d[k - 1]
    return origins


def zero_pose_mass_matrix(body: MechanismParameters = TABLE2) -> Vec:
    """Linearised mass matrix at the zero pose (10, 10), SI.

    Coordinates: base origin velocity v (3) [m/s], base angular velocity ω (3) [rad/s]
    (both in base axes), joint rates y4, y5, y6 [rad/s] and y10 [m/s]. ``M = Σ_k m_k
    J_vkᵀJ_vk + J_ωkᵀ diag(I_k) J_ωk`` over the five segments, J_vk and J_ωk the Jacobians
    of segment k's centroid velocity and angular velocity.
    """
    origins = frame_origins(body)
    centroids = origins + body.r
    out = np.zeros((10, 10))
    for k in range(5):
        jv = np.zeros((3, 10))
        jw = np.zeros((3, 10))
        jv[:, 0:3] = np.eye(3)
        jv[:, 3:6] = -_skew(centroids[k])  # ω × c_k
        jw[:, 3:6] = np.eye(3)
        for j, moved in enumerate(MOVED_SEGMENTS):
            if k not in moved:
                continue
            axis = JOINT_AXES[j]
            if j < 3:  # revolute, through the origin of its child frame
                jv[:, 6 + j] = np.cross(axis, centroids[k] - origins[JOINT_FRAME[j]])
                jw[:, 6 + j] = axis
            else:  # prismatic
                jv[:, 6 + j] = axis
        out += body.mass[k] * (jv.T @ jv) + jw.T @ (body.inertia[k][:, None] * jw)
    return out


def on_axis(body: MechanismParameters) -> bool:
    """Every d_k and r_k on the common Z axis (the paper's Table 2)."""
    return not (np.any(body.d[:, :2]) or np.any(body.r[:, :2]))


def _on_axis_inertia(body: MechanismParameters) -> Vec:
    """The four decoupled blocks of :func:`zero_pose_mass_matrix` for an on-axis body, in
    closed form (the values the controller has always used for Table 2)."""
    m, inertia = body.mass, body.inertia
    d, r = body.d[:, 2], body.r[:, 2]
    z = np.array([r[0], d[0] + r[1], d[0] + r[2], d[0] + r[3], d[0] + d[3] + r[4]])
    h = z - d[0]  # height of each centroid above O
    out = np.zeros(4)
    for axis in range(3):  # rotations about X, Y, Z
        mat = np.zeros((3, 3))
        for k in range(5):
            child = k in MOVED_SEGMENTS[axis]
            lever = 0.0 if axis == 2 else 1.0  # a Z rotation moves no centroid sideways
            jv = np.array([1.0, -lever * z[k], -lever * h[k] if child else 0.0])
            jw = np.array([0.0, 1.0, 1.0 if child else 0.0])
            mat += m[k] * np.outer(jv, jv) + inertia[k, axis] * np.outer(jw, jw)
        out[axis] = 1.0 / np.linalg.inv(mat)[2, 2]
    m5, rest = m[4], m[:4].sum()
    out[3] = m5 * rest / (m5 + rest)  # Slide-Z: segment 5 against the rest, axially
    return out


def linearised_inertia(body: MechanismParameters = TABLE2) -> Vec:
    """Free-floating effective inertia of each joint at the zero pose (4,) [kg·m² ×3, kg].

    ``1/(M⁻¹)_ii`` of :func:`zero_pose_mass_matrix` (module doc); for an on-axis body
    through its decoupled blocks in closed form (the same value, the paper's digits).
    """
    if on_axis(body):
        return _on_axis_inertia(body)
    return 1.0 / np.diag(np.linalg.inv(zero_pose_mass_matrix(body)))[6:]
