"""The docking target (paper Table 7) from a description file: a one-link URDF (pure).

The same conventions as the mechanism file (:mod:`dock_sim.description`, SI units,
docs/mechanism.md "The docking target"):

* ``<link name="target">`` with an ``<inertial>`` whose origin is the link frame (the
  target's body frame is at its centroid): ``<mass>`` = Table 7's mass, a diagonal
  ``<inertia>`` = its principal inertias;
* ``<link name="probe">`` on a fixed ``<joint name="probe">`` (parent ``target``): the
  joint origin xyz is the probe's offset from the target centroid (0 0 0 in Section 6);
* in the ``dock:`` namespace, ``<dock:probe radius=".."/>`` (the spherical probe [m])
  and ``<dock:approach offset="x y z" velocity="x y z" angular_velocity="x y z"/>``:
  the target centroid's start position relative to the docking plate [m], its
  velocity [m/s] and angular velocity [rad/s] (inertial frame, Table 7).

:func:`read_target` gives the :class:`dock_sim.docking_experiment.DockingScenario` of
the file (the plate radius and the contact law, Table 8, keep their defaults);
:func:`target_description` writes one (``description/dock_target.urdf`` is Table 7).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from dock_common import paper_tables as P
from dock_sim.description import (
    DOCK_NS,
    MechanismError,
    element_check_attributes,
    element_fail,
    element_link_parameters,
    element_number,
    element_xyz,
    read_robot,
)

if TYPE_CHECKING:
    from dock_sim.docking_experiment import DockingScenario

TARGET_LINK = "target"
PROBE = "probe"
DEFAULT_TARGET_FILE_NAME = "dock_target.urdf"
PROBE_RADIUS = 0.05
"""Section 6's probe radius [m] (DockingScenario's default)."""


def default_target_file() -> Path:
    """The shipped description of Table 7's target, beside the mechanism's."""
    from dock_sim.description import default_file

    return default_file().with_name(DEFAULT_TARGET_FILE_NAME)


def _f(value: float) -> str:
    return repr(float(value))


def _v(values: np.ndarray) -> str:
    return " ".join(_f(v) for v in values)


def target_description(
    mass: float = P.TARGET_MASS,
    inertia: np.ndarray = P.TARGET_INERTIA,
    offset: np.ndarray = P.TARGET_OFFSET,
    velocity: np.ndarray = -P.TARGET_SPEED,
    angular_velocity: np.ndarray = P.TARGET_ANGULAR_SPEED,
    probe_radius: float = PROBE_RADIUS,
    probe_offset: np.ndarray | None = None,
) -> str:
    """The URDF text of a target (defaults: Table 7 and Section 6's probe)."""
    ixx, iyy, izz = (float(v) for v in inertia)
    probe_at = np.zeros(3) if probe_offset is None else np.asarray(probe_offset, dtype=float)
    return "\n".join(
        [
            '<?xml version="1.0"?>',
            f'<robot name="space_target" xmlns:dock="{DOCK_NS}">',
            "  <!-- the docking target of Section 6 (docs/mechanism.md); SI units, radians -->",
            f'  <link name="{TARGET_LINK}">',
            f'    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="{_f(mass)}"/>'
            f'<inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" izz="{_f(izz)}"/>'
            "</inertial>",
            "  </link>",
            f'  <link name="{PROBE}">',
            f'    <visual><geometry><sphere radius="{_f(probe_radius)}"/></geometry></visual>',
            "  </link>",
            f'  <joint name="{PROBE}" type="fixed"><parent link="{TARGET_LINK}"/>'
            f'<child link="{PROBE}"/><origin xyz="{_v(probe_at)}" rpy="0 0 0"/></joint>',
            f'  <dock:probe radius="{_f(probe_radius)}"/>',
            f'  <dock:approach offset="{_v(offset)}" velocity="{_v(velocity)}" '
            f'angular_velocity="{_v(angular_velocity)}"/>',
            "</robot>",
            "",
        ]
    )


def parse_target(text: str, source: str = "<string>") -> DockingScenario:
    """The DockingScenario of target URDF ``text``; MechanismError (one line) otherwise.

    The steps: the target's links and joint (:func:`_check_topology`), its body
    (:func:`_body`), the probe joint's frame (:func:`_probe_offset`), the ``dock:``
    probe and approach (:func:`_extension`)."""
    root, links, joints = read_robot(text, source)
    _check_topology(links, joints, source)
    mass, inertia = _body(links, source)
    probe_offset = _probe_offset(joints[PROBE], source)
    radius, values = _extension(root, source)

    from dock_sim.docking_experiment import DockingScenario

    try:
        return DockingScenario(
            target_mass=mass,
            target_inertia=inertia,
            target_offset=values["offset"],
            target_velocity=values["velocity"],
            target_angular_velocity=values["angular_velocity"],
            probe_radius=radius,
            probe_offset=probe_offset,
        )
    except ValueError as err:
        raise element_fail(source, str(err)) from None


def _check_topology(
    links: dict[str, ET.Element], joints: dict[str, ET.Element], source: str
) -> None:
    """One rigid body and its probe, joined by the probe joint."""
    for name in links:
        if name not in (TARGET_LINK, PROBE):
            raise element_fail(
                f'{source} <link name="{name}">', "the target is one rigid body and its probe"
            )
    for name in joints:
        if name != PROBE:
            raise element_fail(
                f'{source} <joint name="{name}">', "the target has only the fixed probe joint"
            )
    for name in (TARGET_LINK, PROBE):
        if name not in links:
            raise element_fail(source, f'<link name="{name}"> is missing')
    if PROBE not in joints:
        raise element_fail(source, f'<joint name="{PROBE}"> is missing')


def _body(links: dict[str, ET.Element], source: str) -> tuple[float, NDArray[np.float64]]:
    """The target's mass and principal inertias (its frame at its centroid); the probe
    massless."""
    mass, inertia, centroid = element_link_parameters(
        links[TARGET_LINK], f'{source} <link name="{TARGET_LINK}">'
    )
    if np.any(centroid != 0.0):
        raise element_fail(
            f'{source} <link name="{TARGET_LINK}"> <inertial><origin> xyz',
            "must be 0 0 0: the target's frame is at its centroid",
        )
    if links[PROBE].find("inertial") is not None:
        raise element_fail(
            f'{source} <link name="{PROBE}"> <inertial>', "the probe carries no mass"
        )
    return mass, inertia


def _probe_offset(joint: ET.Element, source: str) -> NDArray[np.float64]:
    """The fixed probe joint's origin (3,): target frame to probe, no rotation."""
    where = f'{source} <joint name="{PROBE}">'
    if joint.get("type") != "fixed":
        raise element_fail(where, f"type must be 'fixed', got {joint.get('type')!r}")
    for tag, want in (("parent", TARGET_LINK), ("child", PROBE)):
        el = joint.find(tag)
        got = el.get("link") if el is not None else None
        if got != want:
            raise element_fail(f"{where} <{tag}>", f"link must be {want!r}, got {got!r}")
    origin = joint.find("origin")
    probe_offset = element_xyz(
        origin.get("xyz") if origin is not None else None, f"{where} <origin> xyz"
    )
    rpy = element_xyz(origin.get("rpy") if origin is not None else None, f"{where} <origin> rpy")
    if np.any(rpy != 0.0):
        raise element_fail(f"{where} <origin> rpy", "must be 0 0 0")
    return probe_offset


def _extension(root: ET.Element, source: str) -> tuple[float, dict[str, NDArray[np.float64]]]:
    """The ``dock:probe`` radius and the ``dock:approach`` vectors (offset, velocity,
    angular_velocity)."""
    found: dict[str, ET.Element] = {}
    for el in root:
        if isinstance(el.tag, str) and el.tag.startswith("{" + DOCK_NS + "}"):
            tag = el.tag.split("}", 1)[1]
            if tag not in ("probe", "approach"):
                raise element_fail(
                    f"{source} <dock:{tag}>", "unknown extension element (probe, approach)"
                )
            if tag in found:
                raise element_fail(f"{source} <dock:{tag}>", "given twice")
            found[tag] = el
    for tag in ("probe", "approach"):
        if tag not in found:
            raise element_fail(source, f"<dock:{tag}> is missing")
    w = f"{source} <dock:probe>"
    element_check_attributes(found["probe"], ("radius",), w)
    radius = element_number(found["probe"], "radius", w)
    if radius <= 0.0:
        raise element_fail(w, f"radius must be > 0 m, got {radius:g}")
    w = f"{source} <dock:approach>"
    names = ("offset", "velocity", "angular_velocity")
    element_check_attributes(found["approach"], names, w)
    values = {}
    for name in names:
        if found["approach"].get(name) is None:
            raise element_fail(w, f"attribute {name!r} is missing")
        values[name] = element_xyz(found["approach"].get(name), f"{w} {name}")
    return radius, values


def read_target(path: str | os.PathLike[str] | None = None) -> DockingScenario:
    """The DockingScenario of the target file at ``path`` (None or "": Table 7's)."""
    p = default_target_file() if path is None or str(path) == "" else Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise element_fail(str(p), "no such file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise element_fail(str(p), f"cannot be read ({err.__class__.__name__}: {err})") from None
    return parse_target(text, str(p))


__all__ = [
    "MechanismError",
    "default_target_file",
    "parse_target",
    "read_target",
    "target_description",
]
