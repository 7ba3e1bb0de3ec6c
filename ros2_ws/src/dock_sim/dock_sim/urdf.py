"""URDF of the docking mechanism from a :class:`~dock_sim.description.Mechanism` (pure).

What :mod:`dock_sim.description` reads, written out: ``python -m dock_sim.urdf PATH``
generated ``description/dock_paper.urdf`` (the shipped default) from the paper's
tables once, and sim_node publishes this text when its mechanism is edited through
parameters (with ``mechanism_file`` it publishes the file itself). Numbers are written
with ``repr`` (the shortest text that reads back to the same float), so reading the
file gives the tables to the last digit.

Links are the five segments (``base_link``, ``gyro_frame_2``, ``gyro_frame_3``,
``sliding_frame_1``, ``sliding_frame_2``) plus the massless ``docking_plate`` at the
tip of segment 5; each link's frame is the segment frame k of the model, its
``<inertial>`` the Table 2 mass and principal inertias at the centroid r_k. Joints
(names as on ``/joint_states``): ``gyro_x`` revolute about X at d_1, ``gyro_y``
about Y, ``gyro_z`` about Z (d_2 = d_3 = 0: one gyro point), ``slide_z`` prismatic
along Z at d_4, the plate fixed at d_5; limits are Table 1's limited amplitudes,
``<limit effort>`` the lock's holding rating, ``<dynamics damping>`` the MR off-state
(Table 3), the springs, control amplitudes, saturated MR coefficients and the device
constants in the ``dock:`` extension (:data:`dock_sim.description.DOCK_NS`). The
free-floating base has no joint in the URDF: its pose is the TF world → base_link
that sim_node publishes (as for any mobile robot). Visuals use the sizes of :mod:`dock_sim.markers`.
"""

from __future__ import annotations

import sys
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from dock_common import topics
from dock_common.paper_tables import MechanismParameters
from dock_common.units import JOINT_NAMES
from dock_sim import markers as M
from dock_sim.description import DOCK_NS, PAPER, Mechanism
from dock_sim.geometry import FRAME_PLATE

ROBOT_NAME = "dock_mechanism"
#: URDF requires a velocity limit; the model has none (a documented placeholder) [rad/s | m/s].
VELOCITY_LIMIT = (10.0, 10.0, 10.0, 2.0)
LINKS = (topics.FRAME_BASE, *topics.JOINT_FRAMES)


def _v(values: np.ndarray | tuple[float, ...]) -> str:
    return " ".join(_f(v) for v in values)


def _f(value: float) -> str:
    """The shortest text that reads back to the same float."""
    return repr(float(value))


def _material(name: str, rgba: tuple[float, float, float, float]) -> str:
    return f'<material name="{name}"><color rgba="{_v(rgba)}"/></material>'


def _visual(geometry: str, xyz: np.ndarray, rpy: tuple[float, float, float], material: str) -> str:
    return (
        f'<visual><origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>'
        f"<geometry>{geometry}</geometry>{material}</visual>"
    )


def robot_description(
    mechanism: Mechanism | MechanismParameters = PAPER,
    plate_radius: float = M.DEFAULT_PLATE_RADIUS,
) -> str:
    """The URDF (XML text) of the mechanism (Table 2 alone: the paper's devices).

    The parts: the header, the links with their inertials and visuals (:func:`_links`,
    :func:`_visuals`), the joints (:func:`_joints`), the ``dock:`` extension
    (:func:`_extension`)."""
    full = mechanism if isinstance(mechanism, Mechanism) else Mechanism(body=mechanism)
    lines = [
        '<?xml version="1.0"?>',
        f'<robot name={quoteattr(ROBOT_NAME)} xmlns:dock="{DOCK_NS}">',
        "  <!-- the bionic docking mechanism (docs/mechanism.md); SI units, radians.",
        "       Written by dock_sim.urdf; edit a copy and name it in the mechanism option",
        "       of the dock commands or the mechanism_file parameter of the nodes. -->",
    ]
    lines += _links(full.body, plate_radius)
    lines += _joints(full)
    lines += _extension(full)
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def _visuals(mechanism: MechanismParameters) -> dict[str, list[str]]:
    """The <visual> elements of each segment link: the base box and mast, the gyro
    axes, the slide's rail and rod (dock_sim.markers' shapes)."""
    r, d = mechanism.r, mechanism.d
    grey = _material("segment", M.SEGMENT_COLOUR)
    box = M.base_box(mechanism)
    visuals: dict[str, list[str]] = {name: [] for name in LINKS}
    visuals[topics.FRAME_BASE].append(
        _visual(f'<box size="{_v(box)}"/>', r[0], (0, 0, 0), _material("base", M.BASE_COLOUR))
    )
    mast_from = r[0][2] + 0.5 * box[2]
    mast = d[0][2] - mast_from
    visuals[topics.FRAME_BASE].append(
        _visual(
            f'<cylinder radius="{M.MAST_DIAMETER / 2:.9g}" length="{mast:.9g}"/>',
            np.array([0.0, 0.0, mast_from + 0.5 * mast]),
            (0, 0, 0),
            grey,
        )
    )
    axis = f'<cylinder radius="{M.AXIS_DIAMETER / 2:.9g}" length="{M.AXIS_LENGTH:.9g}"/>'
    damper = _material("damper", (*map(float, M.DAMPER_OFF_COLOUR), 1.0))
    visuals[topics.FRAME_GYRO_2].append(_visual(axis, np.zeros(3), (0, np.pi / 2, 0), damper))
    visuals[topics.FRAME_GYRO_3].append(_visual(axis, np.zeros(3), (np.pi / 2, 0, 0), damper))
    visuals[topics.FRAME_SLIDING_1].append(_visual(axis, np.zeros(3), (0, 0, 0), damper))
    visuals[topics.FRAME_SLIDING_1].append(
        _visual(
            f'<cylinder radius="{M.RAIL_DIAMETER / 2:.9g}" length="{d[3][2]:.9g}"/>',
            0.5 * d[3],
            (0, 0, 0),
            damper,
        )
    )
    rod = d[4][2] + M.ROD_INSET
    visuals[topics.FRAME_SLIDING_2].append(
        _visual(
            f'<cylinder radius="{M.ROD_DIAMETER / 2:.9g}" length="{rod:.9g}"/>',
            np.array([0.0, 0.0, d[4][2] - 0.5 * rod]),
            (0, 0, 0),
            grey,
        )
    )
    return visuals


def _links(mechanism: MechanismParameters, plate_radius: float) -> list[str]:
    """The segment links (Table 2 inertials, visuals) and the docking plate's link."""
    m, inertia, r = mechanism.mass, mechanism.inertia, mechanism.r
    visuals = _visuals(mechanism)
    lines = []
    for k, name in enumerate(LINKS):
        ixx, iyy, izz = inertia[k]
        lines.append(f'  <link name="{name}">')
        lines.append(
            f'    <inertial><origin xyz="{_v(r[k])}" rpy="0 0 0"/>'
            f'<mass value="{_f(m[k])}"/>'
            f'<inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" '
            f'izz="{_f(izz)}"/></inertial>'
        )
        lines += [f"    {v}" for v in visuals[name]]
        lines.append("  </link>")
    lines.append(f'  <link name="{FRAME_PLATE}">')
    lines.append(
        "    "
        + _visual(
            f'<cylinder radius="{plate_radius:.9g}" length="{M.PLATE_THICKNESS:.9g}"/>',
            np.zeros(3),
            (0, 0, 0),
            _material("plate", M.PLATE_COLOUR),
        )
    )
    lines.append("  </link>")
    return lines


def _joints(full: Mechanism) -> list[str]:
    """The four joints (origin d_k, axis, Table 1 limit, lock holding, MR off-state)
    and the fixed plate joint."""
    d = full.body.d
    kinds = ("revolute", "revolute", "revolute", "prismatic")
    axes = ("1 0 0", "0 1 0", "0 0 1", "0 0 1")
    lines = []
    for j, name in enumerate(JOINT_NAMES):
        lim = float(full.limited_amplitude[j])
        lines.append(f'  <joint name="{name}" type="{kinds[j]}">')
        lines.append(f'    <parent link="{LINKS[j]}"/><child link="{LINKS[j + 1]}"/>')
        lines.append(f'    <origin xyz="{_v(d[j])}" rpy="0 0 0"/><axis xyz="{axes[j]}"/>')
        lines.append(
            f'    <limit lower="{_f(-lim)}" upper="{_f(lim)}" '
            f'effort="{_f(full.lock_holding[j])}" velocity="{_f(VELOCITY_LIMIT[j])}"/>'
        )
        lines.append(f'    <dynamics damping="{_f(full.damping_off[j])}"/>')
        lines.append("  </joint>")
    lines.append(
        f'  <joint name="plate" type="fixed"><parent link="{LINKS[-1]}"/>'
        f'<child link="{FRAME_PLATE}"/><origin xyz="{_v(d[4])}" rpy="0 0 0"/></joint>'
    )
    return lines


def _extension(full: Mechanism) -> list[str]:
    """The ``dock:`` joints (springs, control amplitude, MR maximum) and devices."""
    lines = [
        "  <!-- dock: extension: the spring fitted [N*m/rad | N/m], Table 1's control"
        " amplitude [rad | m], the saturated MR coefficient [N*m*s/rad | N*s/m] -->"
    ]
    for j, name in enumerate(JOINT_NAMES):
        lines.append(
            f'  <dock:joint name="{name}" stiffness="{_f(full.stiffness[j])}" '
            f'control_amplitude="{_f(full.control_amplitude[j])}" '
            f'damping_max="{_f(full.damping_max[j])}"/>'
        )
    lines.append(
        f'  <dock:devices mr_time_constant="{_f(full.mr_time_constant)}" '
        f'mr_current_max="{_f(full.mr_current_max)}" '
        f'lock_kinetic_ratio="{_f(full.lock_kinetic_ratio)}" '
        f'lock_engage_time="{_f(full.lock_engage_time)}"/>'
    )
    return lines


def main(argv: list[str] | None = None) -> int:
    """``python -m dock_sim.urdf PATH``: write the paper's mechanism to PATH."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m dock_sim.urdf PATH", file=sys.stderr)
        return 2
    Path(args[0]).write_text(robot_description(PAPER), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
