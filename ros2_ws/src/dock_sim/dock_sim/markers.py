"""3-D marker description of the mechanism and the docking target (pure dataclasses).

What ``/dock/markers`` (visualization_msgs/MarkerArray, frame ``world``) shows, and
what the report's animation draws, built from :func:`dock_sim.geometry.world_poses`
(the model's own kinematics) — no rclpy here; :mod:`dock_sim.viz_publisher` turns
each :class:`MarkerSpec` into a ``visualization_msgs/Marker``.

Sizes (visual choices, documented here once; the physics has no geometry but Table 2):

* base: a box with the base's Table 2 mass and principal inertias, i.e. sides
  a_i = √(6·(I_j + I_k − I_i)/m_1) (1.22 × 1.22 × 1.34 m), centred on the base
  centroid r_1, and a mast (cylinder, 0.06 m) from the box up to the gyro point;
* Gyro-X/Y/Z axes: cylinders 0.16 m long along X of frame 1, Y of frame 2 and Z of
  frame 3 at the gyro point, coloured by the damper level of the joint (light blue
  at the MR off-state, dark violet at the maximum coefficient); the Slide-Z axis:
  the rail of segment 4 (gyro point to d_4), coloured the same way;
* locks: a collar on each joint axis coloured by its state: grey released, yellow
  engaging, red engaged, orange slipping (DamperState.LOCK_*);
* segment 5: a rod from 0.05 m inside the rail to the tip, the docking plate a disc
  of the scenario's plate radius centred on the tip with the plate normal (+Z of
  frame 5);
* target: a cube (0.05 m) at its centroid with its attitude, the probe a
  translucent sphere of the probe radius at the probe centre;
* contact (while the probe touches the plate): a sphere at the contact point and an
  arrow of the force on the plate, ``FORCE_SCALE`` m per N.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dock_common import topics
from dock_common.paper_tables import MR_DAMPING_MAX, MR_DAMPING_OFF, TABLE2, MechanismParameters
from dock_sim.devices import LOCK_ENGAGED, LOCK_ENGAGING, LOCK_RELEASED, LOCK_SLIPPING
from dock_sim.geometry import (
    FRAME_PLATE,
    FRAME_PROBE,
    Contact,
    Pose,
    matrix_to_quat,
    world_poses,
)

Rgba = tuple[float, float, float, float]

#: Marker kinds, with the visualization_msgs/Marker type constants.
ARROW, CUBE, SPHERE, CYLINDER, TEXT = "arrow", "cube", "sphere", "cylinder", "text"
MARKER_TYPE = {ARROW: 0, CUBE: 1, SPHERE: 2, CYLINDER: 3, TEXT: 9}

MARKER_RATE_DEFAULT = 30.0  # [Hz] of simulated time (sim_node's marker_rate)
FORCE_SCALE = 1e-4  # [m/N]: 3 kN is a 0.3 m arrow
AXIS_LENGTH = 0.16  # [m]
AXIS_DIAMETER = 0.025
COLLAR_LENGTH = 0.03
COLLAR_DIAMETER = 0.05
MAST_DIAMETER = 0.06
RAIL_DIAMETER = 0.04
ROD_DIAMETER = 0.022
ROD_INSET = 0.05  # [m] of the rod inside the rail
PLATE_THICKNESS = 0.006
TARGET_CUBE = 0.05
DEFAULT_PLATE_RADIUS = 0.15
DEFAULT_PROBE_RADIUS = 0.05

LOCK_COLOURS: dict[int, Rgba] = {
    LOCK_RELEASED: (0.6, 0.6, 0.6, 1.0),
    LOCK_ENGAGING: (1.0, 0.85, 0.0, 1.0),
    LOCK_ENGAGED: (0.85, 0.1, 0.1, 1.0),
    LOCK_SLIPPING: (1.0, 0.5, 0.0, 1.0),
}
LOCK_NAMES = {
    LOCK_RELEASED: "released",
    LOCK_ENGAGING: "engaging",
    LOCK_ENGAGED: "engaged",
    LOCK_SLIPPING: "slipping",
}
DAMPER_OFF_COLOUR = np.array([0.55, 0.75, 1.0])
DAMPER_MAX_COLOUR = np.array([0.35, 0.0, 0.55])
BASE_COLOUR: Rgba = (0.75, 0.72, 0.6, 1.0)
SEGMENT_COLOUR: Rgba = (0.8, 0.8, 0.85, 1.0)
PLATE_COLOUR: Rgba = (0.2, 0.6, 0.3, 0.9)
TARGET_COLOUR: Rgba = (0.95, 0.55, 0.1, 1.0)
PROBE_COLOUR: Rgba = (0.95, 0.55, 0.1, 0.35)
CONTACT_COLOUR: Rgba = (0.9, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class MarkerSpec:
    """One marker in ``world``: RViz conventions (cylinder along its local Z, scale =
    diameters x, y and height z; arrow from ``points[0]`` to ``points[1]`` with scale =
    shaft diameter, head diameter, head length)."""

    ns: str
    id: int
    kind: str
    position: NDArray[np.float64]
    orientation: NDArray[np.float64]  # quaternion (w, x, y, z)
    scale: tuple[float, float, float]
    color: Rgba
    points: tuple[NDArray[np.float64], ...] = field(default_factory=tuple)
    text: str = ""


def base_box(mechanism: MechanismParameters = TABLE2) -> NDArray[np.float64]:
    """Sides (3,) [m] of the uniform box with the base's mass and principal inertias."""
    i = mechanism.inertia[0]
    m = mechanism.mass[0]
    sq = 6.0 * (i.sum() - 2.0 * i) / m
    return np.sqrt(np.clip(sq, 1e-6, None))


def damper_colour(level: float) -> Rgba:
    """Colour of a damper level in [0, 1] (0: MR off-state, 1: maximum)."""
    f = float(np.clip(level, 0.0, 1.0))
    c = (1.0 - f) * DAMPER_OFF_COLOUR + f * DAMPER_MAX_COLOUR
    return (float(c[0]), float(c[1]), float(c[2]), 1.0)


def damper_levels(damping: NDArray[np.float64]) -> NDArray[np.float64]:
    """(4,) coefficients → levels in [0, 1] between the MR off-state and maximum."""
    span = np.maximum(MR_DAMPING_MAX - MR_DAMPING_OFF, 1e-12)
    return np.clip((np.asarray(damping, dtype=float) - MR_DAMPING_OFF) / span, 0.0, 1.0)


def _quat_z_to(R: NDArray[np.float64], axis: int) -> NDArray[np.float64]:
    """Orientation whose local Z is column ``axis`` of R (a cylinder along that axis)."""
    cols = [(axis + 1) % 3, (axis + 2) % 3, axis]
    return matrix_to_quat(R[:, cols])


def _along(
    p: NDArray[np.float64], q: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """Centre, orientation (local Z along q − p) and length of a cylinder from p to q."""
    v = q - p
    n = float(np.linalg.norm(v))
    z = v / n if n > 0 else np.array([0.0, 0.0, 1.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return 0.5 * (p + q), matrix_to_quat(np.column_stack([x, y, z])), n


def scene_markers(
    state: NDArray[np.float64],
    mechanism: MechanismParameters = TABLE2,
    *,
    damping: NDArray[np.float64] | None = None,
    lock_state: NDArray[np.int64] | list[int] | None = None,
    contact: Contact | None = None,
    plate_radius: float = DEFAULT_PLATE_RADIUS,
    probe_radius: float = DEFAULT_PROBE_RADIUS,
    probe_offset: NDArray[np.float64] | None = None,
) -> list[MarkerSpec]:
    """Every marker of one instant (a docking state (37,) adds the target).

    Args:
        state: mechanism (23,) or docking (37,) state.
        damping: (4,) reached damper coefficients (default: the MR off-state).
        lock_state: (4,) DamperState.LOCK_* of Gyro-X, Gyro-Y, Gyro-Z, Slide-Z.
        contact: the docking contact (:func:`dock_sim.geometry.contact`); drawn when active.
    """
    poses = world_poses(state, mechanism, probe_offset)
    levels = damper_levels(MR_DAMPING_OFF if damping is None else damping)
    locks = [LOCK_RELEASED] * 4 if lock_state is None else [int(v) for v in lock_state]
    out = _base_markers(poses, mechanism)
    out += _joint_markers(poses, mechanism, levels, locks)
    out += _plate_markers(poses, plate_radius)
    if topics.FRAME_TARGET in poses:
        out += _target_markers(poses, probe_radius)
    if contact is not None and contact.active:
        out += _contact_markers(contact)
    return out


def _base_markers(poses: dict[str, Pose], mechanism: MechanismParameters) -> list[MarkerSpec]:
    """The base box and the mast from its top to the gyro joints."""
    base = poses[topics.FRAME_BASE]
    out: list[MarkerSpec] = []
    box = base_box(mechanism)
    centroid = base.position + base.rotation @ mechanism.r[0]
    out.append(MarkerSpec("base", 0, CUBE, centroid, base.quaternion, tuple(box), BASE_COLOUR))
    gyro = poses[topics.FRAME_GYRO_2].position
    top = centroid + base.rotation @ np.array([0.0, 0.0, 0.5 * box[2]])
    c, q, n = _along(top, gyro)
    out.append(
        MarkerSpec("base", 1, CYLINDER, c, q, (MAST_DIAMETER, MAST_DIAMETER, n), SEGMENT_COLOUR)
    )
    return out


def _joint_markers(
    poses: dict[str, Pose],
    mechanism: MechanismParameters,
    levels: NDArray[np.float64],
    locks: list[int],
) -> list[MarkerSpec]:
    """The four joints coloured by damper level, and their lock collars."""
    base = poses[topics.FRAME_BASE]
    gyro = poses[topics.FRAME_GYRO_2].position
    out: list[MarkerSpec] = []
    # Gyro-X: X of frame 1; Gyro-Y: Y of frame 2; Gyro-Z: Z of frame 3; Slide-Z: Z of frame 4.
    axes = [(base, 0), (poses[topics.FRAME_GYRO_2], 1), (poses[topics.FRAME_GYRO_3], 2)]
    for j, (pose, axis) in enumerate(axes):
        q = _quat_z_to(pose.rotation, axis)
        out.append(
            MarkerSpec(
                "joints",
                j,
                CYLINDER,
                gyro.copy(),
                q,
                (AXIS_DIAMETER, AXIS_DIAMETER, AXIS_LENGTH),
                damper_colour(levels[j]),
            )
        )
        tip = gyro + 0.5 * (AXIS_LENGTH - COLLAR_LENGTH) * pose.rotation[:, axis]
        out.append(
            MarkerSpec(
                "locks",
                j,
                CYLINDER,
                tip,
                q,
                (COLLAR_DIAMETER, COLLAR_DIAMETER, COLLAR_LENGTH),
                LOCK_COLOURS.get(locks[j], LOCK_COLOURS[LOCK_RELEASED]),
            )
        )
    s1 = poses[topics.FRAME_SLIDING_1]
    rail_end = gyro + s1.rotation @ mechanism.d[3]
    c, q, n = _along(gyro, rail_end)
    out.append(
        MarkerSpec(
            "joints", 3, CYLINDER, c, q, (RAIL_DIAMETER, RAIL_DIAMETER, n), damper_colour(levels[3])
        )
    )
    collar = rail_end - 0.5 * COLLAR_LENGTH * s1.rotation[:, 2]
    out.append(
        MarkerSpec(
            "locks",
            3,
            CYLINDER,
            collar,
            q,
            (COLLAR_DIAMETER * 1.3, COLLAR_DIAMETER * 1.3, COLLAR_LENGTH),
            LOCK_COLOURS.get(locks[3], LOCK_COLOURS[LOCK_RELEASED]),
        )
    )
    return out


def _plate_markers(poses: dict[str, Pose], plate_radius: float) -> list[MarkerSpec]:
    """The rod from the slide to the plate, and the plate."""
    out: list[MarkerSpec] = []
    plate = poses[FRAME_PLATE]
    s2 = poses[topics.FRAME_SLIDING_2]
    c, q, n = _along(s2.position - ROD_INSET * s2.rotation[:, 2], plate.position)
    out.append(
        MarkerSpec("segments", 5, CYLINDER, c, q, (ROD_DIAMETER, ROD_DIAMETER, n), SEGMENT_COLOUR)
    )
    out.append(
        MarkerSpec(
            "plate",
            0,
            CYLINDER,
            plate.position.copy(),
            plate.quaternion,
            (2 * plate_radius, 2 * plate_radius, PLATE_THICKNESS),
            PLATE_COLOUR,
        )
    )
    return out


def _target_markers(poses: dict[str, Pose], probe_radius: float) -> list[MarkerSpec]:
    """The target cube and its probe (docking states only)."""
    out: list[MarkerSpec] = []
    target: Pose = poses[topics.FRAME_TARGET]
    probe = poses[FRAME_PROBE]
    out.append(
        MarkerSpec(
            "target",
            0,
            CUBE,
            target.position.copy(),
            target.quaternion,
            (TARGET_CUBE,) * 3,
            TARGET_COLOUR,
        )
    )
    out.append(
        MarkerSpec(
            "target",
            1,
            SPHERE,
            probe.position.copy(),
            np.array([1.0, 0.0, 0.0, 0.0]),
            (2 * probe_radius,) * 3,
            PROBE_COLOUR,
        )
    )
    return out


def _contact_markers(contact: Contact) -> list[MarkerSpec]:
    """The contact point and the force on the plate (an active contact only)."""
    out: list[MarkerSpec] = []
    ident = np.array([1.0, 0.0, 0.0, 0.0])
    out.append(
        MarkerSpec("contact", 0, SPHERE, contact.point.copy(), ident, (0.02,) * 3, CONTACT_COLOUR)
    )
    end = contact.point + FORCE_SCALE * contact.force_on_plate
    out.append(
        MarkerSpec(
            "contact",
            1,
            ARROW,
            np.zeros(3),
            ident,
            (0.01, 0.025, 0.03),
            CONTACT_COLOUR,
            points=(contact.point.copy(), end),
        )
    )
    return out
