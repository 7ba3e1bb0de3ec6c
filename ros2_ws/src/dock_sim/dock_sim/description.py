"""The mechanism from one robot description file: a URDF plus the ``dock:`` extension (pure).

The file is the ``robot_description`` that sim_node publishes and that
robot_state_publisher, RViz, Foxglove and MuJoCo read; :func:`read_mechanism` turns it
into a :class:`Mechanism` (Table 2 body, Table 1 amplitudes, springs, MR dampers,
locks), and refuses with one line naming the element (:class:`MechanismError`)
whatever the model (paper Section 3, DESIGN.md) cannot represent. docs/mechanism.md
is the user's page; the elements, in SI units:

* links ``base_link``, ``gyro_frame_2``, ``gyro_frame_3``, ``sliding_frame_1``,
  ``sliding_frame_2`` (segments k = 1..5, the link frame is frame k) and the massless
  tip link ``docking_plate``; each segment's ``<inertial>``: ``<mass>`` = m_k, origin
  xyz = r_k (rpy 0), a diagonal ``<inertia>`` = the principal inertias about the
  centroid in frame k (Table 2);
* joints ``gyro_x`` (revolute, axis 1 0 0, base_link → gyro_frame_2), ``gyro_y``
  (revolute, 0 1 0), ``gyro_z`` (revolute, 0 0 1), ``slide_z`` (prismatic, 0 0 1,
  sliding_frame_1 → sliding_frame_2) and ``plate`` (fixed, → docking_plate); joint
  origin xyz = d_k of the parent segment (rpy 0; gyro_y and gyro_z at 0: one gyro
  point), ``<limit lower="-a" upper="a">`` = Table 1's limited amplitude,
  ``effort`` = the lock's rated holding torque/force (clutch, brake slide: the only
  device that resists joint motion beyond the spring), ``velocity`` is required by URDF
  and not used by the model; ``<dynamics damping>`` = the MR damper's zero-current
  (off-state) coefficient;
* the extension, in the XML namespace :data:`DOCK_NS` (URDF readers skip elements of
  other namespaces, as they do Gazebo's ``<gazebo>`` tags, so the file stays one
  robot_description): per joint ``<dock:joint name=".." stiffness=".."
  control_amplitude=".." damping_max=".."/>`` (the spring fitted, Table 1's control
  amplitude, the saturated MR coefficient) and once ``<dock:devices
  mr_time_constant=".." mr_current_max=".." lock_kinetic_ratio=".."
  lock_engage_time=".."/>``.

An extension inside the file rather than a YAML beside it: one file is what
/robot_description publishes, what a user copies and edits, and what a
``--mechanism FILE`` names; a second file could be forgotten or mismatched.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from dock_common import paper_tables as P
from dock_common.paper_tables import MechanismParameters

if TYPE_CHECKING:
    from dock_sim.devices import DeviceParameters

DOCK_NS = "urn:dock:mechanism:1"
"""XML namespace of the extension elements (``xmlns:dock="urn:dock:mechanism:1"``)."""

SEGMENT_LINKS = ("base_link", "gyro_frame_2", "gyro_frame_3", "sliding_frame_1", "sliding_frame_2")
TIP_LINK = "docking_plate"
JOINTS = ("gyro_x", "gyro_y", "gyro_z", "slide_z")
TIP_JOINT = "plate"
_KINDS = ("revolute", "revolute", "revolute", "prismatic")
_AXES = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, 1.0))
_JOINT_ATTRIBUTES = ("stiffness", "control_amplitude", "damping_max")
_DEVICE_ATTRIBUTES = (
    "mr_time_constant",
    "mr_current_max",
    "lock_kinetic_ratio",
    "lock_engage_time",
)

_VECTORS = (
    "limited_amplitude",
    "control_amplitude",
    "stiffness",
    "damping_off",
    "damping_max",
    "lock_holding",
)

DEFAULT_FILE_NAME = "dock_paper.urdf"


def default_file() -> Path:
    """The shipped description of the paper's mechanism (share/dock_sim/description)."""
    here = Path(__file__).resolve().parents[1] / "description" / DEFAULT_FILE_NAME
    if here.is_file():  # source tree, or a --symlink-install build
        return here
    prefix = Path(__file__).resolve()
    for parent in prefix.parents:  # <prefix>/lib/python3.x/site-packages/dock_sim/...
        candidate = parent / "share" / "dock_sim" / "description" / DEFAULT_FILE_NAME
        if candidate.is_file():
            return candidate
    return here


class MechanismError(ValueError):
    """A description the model cannot use; the message is one line naming the element."""


def _vector4(values: Any) -> NDArray[np.float64]:
    return np.asarray(values, dtype=float).reshape(4).copy()


@dataclass(frozen=True)
class Mechanism:
    """Everything a robot description file says about the mechanism, SI.

    Attributes:
        body: Table 2 (masses, principal inertias, d_k, r_k).
        limited_amplitude, control_amplitude: (4,) Table 1 [rad ×3, m].
        stiffness: (4,) the springs fitted [N·m/rad ×3, N/m] (default Table 6).
        damping_off, damping_max: (4,) MR damper range [N·m·s/rad ×3, N·s/m].
        lock_holding: (4,) rated holding torque [N·m ×3] and force [N].
        mr_time_constant, mr_current_max, lock_kinetic_ratio, lock_engage_time: [s],
            [A], [-], [s]: see :class:`dock_sim.devices.DeviceParameters`.
        urdf: the file's text (what /robot_description publishes), "" if generated.
        source: the file's path, "" if generated.
    """

    body: MechanismParameters = field(default_factory=lambda: P.TABLE2)
    limited_amplitude: NDArray[np.float64] = field(
        default_factory=lambda: P.LIMITED_AMPLITUDE.copy()
    )
    control_amplitude: NDArray[np.float64] = field(
        default_factory=lambda: P.CONTROL_AMPLITUDE.copy()
    )
    stiffness: NDArray[np.float64] = field(default_factory=lambda: P.STIFFNESS_TABLE6.copy())
    damping_off: NDArray[np.float64] = field(default_factory=lambda: P.MR_DAMPING_OFF.copy())
    damping_max: NDArray[np.float64] = field(default_factory=lambda: P.MR_DAMPING_MAX.copy())
    lock_holding: NDArray[np.float64] = field(default_factory=lambda: P.LOCK_HOLDING.copy())
    mr_time_constant: float = P.MR_TIME_CONSTANT
    mr_current_max: float = P.MR_CURRENT_MAX
    lock_kinetic_ratio: float = P.LOCK_KINETIC_RATIO
    lock_engage_time: float = P.LOCK_ENGAGE_TIME
    urdf: str = field(default="", compare=False, repr=False)
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name in _VECTORS:
                object.__setattr__(self, f.name, _vector4(getattr(self, f.name)))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Mechanism):
            return NotImplemented
        for f in fields(self):
            if not f.compare:
                continue
            a, b = getattr(self, f.name), getattr(other, f.name)
            if isinstance(a, MechanismParameters):
                same = all(
                    np.array_equal(getattr(a, n), getattr(b, n))
                    for n in ("mass", "inertia", "d", "r")
                )
            else:
                same = bool(np.array_equal(a, b))
            if not same:
                return False
        return True

    __hash__ = None  # type: ignore[assignment]

    def devices(self) -> DeviceParameters:
        """The MR damper and lock parameters of :mod:`dock_sim.devices`."""
        from dock_sim.devices import DeviceParameters

        return DeviceParameters(
            damping_off=self.damping_off,
            damping_max=self.damping_max,
            time_constant=self.mr_time_constant,
            current_max=self.mr_current_max,
            holding=self.lock_holding,
            kinetic_ratio=self.lock_kinetic_ratio,
            engage_time=self.lock_engage_time,
        )


PAPER = Mechanism()
"""The paper's mechanism from dock_common.paper_tables (what dock_paper.urdf holds)."""


# ------------------------------------------------------------------------------------
# Reading
# ------------------------------------------------------------------------------------


# The element readers below are shared with dock_sim.target_description.


def element_fail(where: str, message: str) -> MechanismError:
    """The refusal of the element ``where`` ("file <element ...>"), one line."""
    return MechanismError(f"{where}: {message}")


def element_xyz(text: str | None, where: str) -> NDArray[np.float64]:
    """An ``xyz``/``rpy`` attribute (3 finite numbers; absent: 0 0 0)."""
    try:
        v = np.array([float(x) for x in (text or "0 0 0").split()])
    except ValueError:
        raise element_fail(where, f"needs 3 numbers, got {text!r}") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise element_fail(where, f"needs 3 finite numbers, got {text!r}")
    return v


def element_number(element: ET.Element, name: str, where: str, *, required: bool = True) -> float:
    text = element.get(name)
    if text is None:
        if required:
            raise element_fail(where, f"attribute {name!r} is missing")
        return 0.0
    try:
        value = float(text)
    except ValueError:
        raise element_fail(where, f"{name}={text!r} is not a number") from None
    if not math.isfinite(value):
        raise element_fail(where, f"{name}={text!r} must be finite")
    return value


def parse_with_urdf_parser(text: str, where: str) -> Any:
    """The URDF as urdf_parser_py reads it (ROS's Python URDF parser); its complaints
    about elements outside the dock: namespace become a MechanismError."""
    from urdf_parser_py import urdf as U
    from urdf_parser_py.xml_reflection import core

    complaints: list[str] = []

    def collect(message: str) -> None:
        if "{" + DOCK_NS + "}" not in message:
            complaints.append(message)

    previous = core.on_error
    core.on_error = collect
    try:
        robot = U.URDF.from_xml_string(text)
    except Exception as err:  # the parser raises its own ParseError and plain errors
        raise element_fail(
            where, f"not a URDF the parser accepts: {' '.join(str(err).split())}"
        ) from None
    finally:
        core.on_error = previous
    if complaints:
        raise element_fail(where, complaints[0])
    return robot


def element_link_parameters(
    link: ET.Element, where: str
) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
    """(m_k, principal inertias (3,), r_k (3,)) of one segment's ``<inertial>``."""
    inertial = link.find("inertial")
    if inertial is None:
        raise element_fail(where, "<inertial> is missing (every segment has a mass)")
    origin = inertial.find("origin")
    r = element_xyz(
        origin.get("xyz") if origin is not None else None, f"{where} <inertial><origin> xyz"
    )
    rpy = element_xyz(
        origin.get("rpy") if origin is not None else None, f"{where} <inertial><origin> rpy"
    )
    if np.any(rpy != 0.0):
        raise element_fail(
            f"{where} <inertial><origin> rpy",
            "must be 0 0 0: the model takes principal inertias along the link axes",
        )
    mass_el = inertial.find("mass")
    if mass_el is None:
        raise element_fail(where, "<inertial><mass> is missing")
    mass = element_number(mass_el, "value", f"{where} <mass>")
    if mass <= 0.0:
        raise element_fail(f"{where} <mass>", f"value must be > 0 kg, got {mass:g}")
    inertia_el = inertial.find("inertia")
    if inertia_el is None:
        raise element_fail(where, "<inertial><inertia> is missing")
    w = f"{where} <inertia>"
    ixx, iyy, izz = (element_number(inertia_el, n, w) for n in ("ixx", "iyy", "izz"))
    ixy, ixz, iyz = (
        element_number(inertia_el, n, w, required=False) for n in ("ixy", "ixz", "iyz")
    )
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    if np.min(np.linalg.eigvalsh(tensor)) <= 0.0:
        raise element_fail(
            w, f"not positive definite (ixx={ixx:g}, iyy={iyy:g}, izz={izz:g} kg*m^2)"
        )
    if ixy != 0.0 or ixz != 0.0 or iyz != 0.0:
        raise element_fail(
            w,
            "ixy, ixz, iyz must be 0: the model takes principal inertias along the link "
            "axes (rotate the link frame onto the principal axes)",
        )
    diag = np.array([ixx, iyy, izz])
    for i in range(3):
        others = diag.sum() - diag[i]
        if diag[i] > others * (1.0 + 1e-9):
            raise element_fail(
                w,
                f"violates the triangle inequality ({'xyz'[i] * 2} {diag[i]:g} > sum of the "
                f"other two {others:g}): no rigid body has these principal inertias",
            )
    return mass, diag, r


def _dock_elements(root: ET.Element, where: str) -> tuple[dict[str, ET.Element], ET.Element]:
    joints: dict[str, ET.Element] = {}
    devices: ET.Element | None = None
    for el in root:
        if not isinstance(el.tag, str) or not el.tag.startswith("{" + DOCK_NS + "}"):
            continue
        tag = el.tag.split("}", 1)[1]
        if tag == "joint":
            name = el.get("name", "")
            if name not in JOINTS:
                raise element_fail(
                    f"{where} <dock:joint name={name!r}>", f"name must be one of {JOINTS}"
                )
            if name in joints:
                raise element_fail(f"{where} <dock:joint name={name!r}>", "given twice")
            joints[name] = el
        elif tag == "devices":
            if devices is not None:
                raise element_fail(f"{where} <dock:devices>", "given twice")
            devices = el
        else:
            raise element_fail(
                f"{where} <dock:{tag}>", "unknown extension element (joint, devices)"
            )
    for name in JOINTS:
        if name not in joints:
            raise element_fail(
                where, f'<dock:joint name="{name}"> is missing (springs, dampers, Table 1)'
            )
    if devices is None:
        raise element_fail(where, "<dock:devices> is missing (MR damper lag and current, locks)")
    return joints, devices


def element_check_attributes(el: ET.Element, allowed: tuple[str, ...], where: str) -> None:
    for name in el.attrib:
        if name not in allowed:
            raise element_fail(where, f"unknown attribute {name!r} (allowed: {', '.join(allowed)})")


def read_robot(
    text: str, source: str
) -> tuple[ET.Element, dict[str, ET.Element], dict[str, ET.Element]]:
    """(root, links by name, joints by name) of URDF ``text``, checked as XML with a
    <robot> root and by urdf_parser_py; MechanismError (one line) otherwise. Shared by the
    mechanism and the target file (dock_sim.target_description)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        raise element_fail(source, f"not XML ({err})") from None
    if root.tag != "robot":
        raise element_fail(source, f"the root element must be <robot>, got <{root.tag}>")
    parse_with_urdf_parser(text, source)
    links = {el.get("name", ""): el for el in root.findall("link")}
    joints = {el.get("name", ""): el for el in root.findall("joint")}
    return root, links, joints


Vec = NDArray[np.float64]


def parse_mechanism(text: str, source: str = "<string>") -> Mechanism:
    """The :class:`Mechanism` of URDF ``text`` (module doc); MechanismError otherwise.

    The steps: the model's topology (:func:`_check_topology`), the segments' Table 2
    values (:func:`_segments`), each URDF joint's frame (:func:`_joint_frame`) and its
    limits and MR off-state (:func:`_joint_limits`), the ``dock:`` joints
    (:func:`_dock_joints`) and devices (:func:`_devices`)."""
    root, links, joints = read_robot(text, source)
    _check_topology(root, links, joints, source)
    mass, inertia, r = _segments(links, source)
    d = np.empty((5, 3))
    limited, holding, damping_off = np.empty(4), np.empty(4), np.empty(4)
    for j, name in enumerate((*JOINTS, TIP_JOINT)):
        where = f'{source} <joint name="{name}">'
        d[j] = _joint_frame(joints[name], j, name, where)
        if j < 4:
            limited[j], holding[j], damping_off[j] = _joint_limits(joints[name], j, where)
    dock_joints, devices_el = _dock_elements(root, source)
    values = _dock_joints(dock_joints, limited, damping_off, source)
    dev = _devices(devices_el, source)
    try:
        body = MechanismParameters(mass=mass, inertia=inertia, d=d, r=r)
    except ValueError as err:
        raise element_fail(source, str(err)) from None
    return Mechanism(
        body=body,
        limited_amplitude=limited,
        control_amplitude=values["control_amplitude"],
        stiffness=values["stiffness"],
        damping_off=damping_off,
        damping_max=values["damping_max"],
        lock_holding=holding,
        mr_time_constant=dev["mr_time_constant"],
        mr_current_max=dev["mr_current_max"],
        lock_kinetic_ratio=dev["lock_kinetic_ratio"],
        lock_engage_time=dev["lock_engage_time"],
        urdf=text,
        source=source,
    )


def _check_topology(
    root: ET.Element, links: dict[str, ET.Element], joints: dict[str, ET.Element], source: str
) -> None:
    """The model's chain: exactly its links and joints, no transmission."""
    expected_links = (*SEGMENT_LINKS, TIP_LINK)
    for name in links:
        if name not in expected_links:
            raise element_fail(
                f'{source} <link name="{name}">',
                "not a segment of the model (another topology: the model is the chain "
                f"{' -> '.join(expected_links)})",
            )
    for name in expected_links:
        if name not in links:
            raise element_fail(source, f'<link name="{name}"> is missing')
    for name in joints:
        if name not in (*JOINTS, TIP_JOINT):
            raise element_fail(
                f'{source} <joint name="{name}">',
                f"not a joint of the model (another topology: joints {(*JOINTS, TIP_JOINT)})",
            )
    for name in (*JOINTS, TIP_JOINT):
        if name not in joints:
            raise element_fail(source, f'<joint name="{name}"> is missing')
    if root.findall("transmission"):
        raise element_fail(f"{source} <transmission>", "the model has no actuators to transmit to")


def _segments(links: dict[str, ET.Element], source: str) -> tuple[Vec, Vec, Vec]:
    """Table 2 of the segment links: mass (5,), principal inertias (5, 3), centroid r
    (5, 3); the tip link carries no mass."""
    mass = np.empty(5)
    inertia = np.empty((5, 3))
    r = np.empty((5, 3))
    for k, name in enumerate(SEGMENT_LINKS):
        mass[k], inertia[k], r[k] = element_link_parameters(
            links[name], f'{source} <link name="{name}">'
        )
    if links[TIP_LINK].find("inertial") is not None:
        raise element_fail(
            f'{source} <link name="{TIP_LINK}"> <inertial>',
            "the tip link carries no mass in the model (put it in sliding_frame_2)",
        )
    return mass, inertia, r


def _joint_frame(el: ET.Element, j: int, name: str, where: str) -> Vec:
    """Joint ``j``'s type, parent and child, origin (d of Table 2, (3,)), no element
    the model does not have."""
    chain = (*SEGMENT_LINKS, TIP_LINK)
    kind = "fixed" if j == 4 else _KINDS[j]
    if el.get("type") != kind:
        raise element_fail(where, f"type must be {kind!r}, got {el.get('type')!r}")
    parent, child = el.find("parent"), el.find("child")
    for tag, found, want in (("parent", parent, chain[j]), ("child", child, chain[j + 1])):
        got = found.get("link") if found is not None else None
        if got != want:
            raise element_fail(f"{where} <{tag}>", f"link must be {want!r}, got {got!r}")
    origin = el.find("origin")
    xyz = element_xyz(origin.get("xyz") if origin is not None else None, f"{where} <origin> xyz")
    rpy = element_xyz(origin.get("rpy") if origin is not None else None, f"{where} <origin> rpy")
    if np.any(rpy != 0.0):
        raise element_fail(
            f"{where} <origin> rpy", "must be 0 0 0: segment frames are parallel at x = 0"
        )
    if name in ("gyro_y", "gyro_z") and np.any(xyz != 0.0):
        raise element_fail(
            f"{where} <origin> xyz", "must be 0 0 0: the three gyro joints share one point"
        )
    for tag in ("mimic", "calibration", "safety_controller"):
        if el.find(tag) is not None:
            raise element_fail(f"{where} <{tag}>", "the model has no such element")
    return xyz


def _joint_limits(el: ET.Element, j: int, where: str) -> tuple[float, float, float]:
    """Moving joint ``j``'s axis (the model's), its (limited amplitude, lock holding,
    MR off-state damping) from <limit> and <dynamics>."""
    axis_el = el.find("axis")
    axis = element_xyz(
        axis_el.get("xyz") if axis_el is not None else "1 0 0", f"{where} <axis> xyz"
    )
    norm = float(np.linalg.norm(axis))
    if norm == 0.0 or not np.allclose(axis / norm, _AXES[j], rtol=0.0, atol=1e-12):
        raise element_fail(
            f"{where} <axis> xyz",
            f"must be {' '.join(f'{a:g}' for a in _AXES[j])} as in the model, "
            f"got {' '.join(f'{a:g}' for a in axis)}",
        )
    limit = el.find("limit")
    if limit is None:
        raise element_fail(where, "<limit> is missing (Table 1's limited amplitude)")
    lower = element_number(limit, "lower", f"{where} <limit>")
    upper = element_number(limit, "upper", f"{where} <limit>")
    if not (upper > 0.0 and lower == -upper):
        raise element_fail(
            f"{where} <limit>",
            f"lower and upper must be -a and a with a > 0 (one limited amplitude), "
            f"got {lower:g}, {upper:g}",
        )
    holding = element_number(limit, "effort", f"{where} <limit>")
    if holding < 0.0:
        raise element_fail(
            f"{where} <limit>", f"effort (lock holding) must be >= 0, got {holding:g}"
        )
    dynamics = el.find("dynamics")
    damping_off = (
        0.0
        if dynamics is None
        else element_number(dynamics, "damping", f"{where} <dynamics>", required=False)
    )
    friction = (
        0.0
        if dynamics is None
        else element_number(dynamics, "friction", f"{where} <dynamics>", required=False)
    )
    if friction != 0.0:
        raise element_fail(
            f"{where} <dynamics>", "friction must be 0: the model has no joint friction"
        )
    if damping_off < 0.0:
        raise element_fail(f"{where} <dynamics>", f"damping must be >= 0, got {damping_off:g}")
    return upper, holding, damping_off


def _dock_joints(
    dock_joints: dict[str, ET.Element], limited: Vec, damping_off: Vec, source: str
) -> dict[str, Vec]:
    """The ``dock:joint`` attributes (4,) each, by name: control amplitude within the
    limited one, springs, MR maximum not below the off-state."""
    values = {n: np.empty(4) for n in _JOINT_ATTRIBUTES}
    for j, name in enumerate(JOINTS):
        el = dock_joints[name]
        where = f'{source} <dock:joint name="{name}">'
        element_check_attributes(el, ("name", *_JOINT_ATTRIBUTES), where)
        for attr in _JOINT_ATTRIBUTES:
            v = element_number(el, attr, where)
            if v < 0.0:
                raise element_fail(where, f"{attr} must be >= 0, got {v:g}")
            values[attr][j] = v
        c = values["control_amplitude"][j]
        if not 0.0 < c <= limited[j]:
            raise element_fail(
                where,
                f"control_amplitude must be in (0, limited amplitude {limited[j]:g}], got {c:g}",
            )
        if values["damping_max"][j] < damping_off[j]:
            raise element_fail(
                where,
                f"damping_max {values['damping_max'][j]:g} is below the <dynamics damping> "
                f"(MR off-state) {damping_off[j]:g}",
            )
    return values


def _devices(devices_el: ET.Element, source: str) -> dict[str, float]:
    """The ``dock:devices`` attributes: MR lag and current, the locks' kinetic ratio and
    engage time."""
    where = f"{source} <dock:devices>"
    element_check_attributes(devices_el, _DEVICE_ATTRIBUTES, where)
    dev = {a: element_number(devices_el, a, where) for a in _DEVICE_ATTRIBUTES}
    if not (dev["mr_time_constant"] > 0 and dev["mr_current_max"] > 0):
        raise element_fail(where, "mr_time_constant and mr_current_max must be > 0")
    if not 0.0 < dev["lock_kinetic_ratio"] <= 1.0:
        raise element_fail(
            where, f"lock_kinetic_ratio must be in (0, 1], got {dev['lock_kinetic_ratio']:g}"
        )
    if dev["lock_engage_time"] < 0.0:
        raise element_fail(where, f"lock_engage_time must be >= 0, got {dev['lock_engage_time']:g}")
    return dev


def read_mechanism(path: str | os.PathLike[str] | None = None) -> Mechanism:
    """The :class:`Mechanism` of the file at ``path`` (None or "": the shipped paper file).

    Raises MechanismError (one line naming the file and element) for a missing or
    unreadable file, text that is not XML, or a description the model cannot represent.
    """
    p = default_file() if path is None or str(path) == "" else Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise element_fail(str(p), "no such file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise element_fail(str(p), f"cannot be read ({err.__class__.__name__}: {err})") from None
    return parse_mechanism(text, str(p))


# ------------------------------------------------------------------------------------
# The node parameter (one definition for sim_node, controller_node, optimizer_node)
# ------------------------------------------------------------------------------------

MECHANISM_FILE_HELP = (
    "The mechanism's robot description: a URDF with the dock: extension "
    "(docs/mechanism.md); '' = the paper's (share/dock_sim/description/dock_paper.urdf)."
)


def check_mechanism_file(value: Any) -> str | None:
    """Why ``value`` is not a usable mechanism file (the reader's one line), or None."""
    if str(value) == "":
        return None
    try:
        read_mechanism(str(value))
    except MechanismError as err:
        return str(err)
    return None


def mechanism_file_param(read_only: bool = True) -> Any:
    """The ``mechanism_file`` field of a node's settings dataclass (dock_common.params)."""
    from dock_common.params import custom, param

    return param(
        "",
        MECHANISM_FILE_HELP,
        custom(check_mechanism_file, "'' or a robot description file the model can represent"),
        read_only=read_only,
    )
