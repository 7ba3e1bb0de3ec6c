"""Plots and a summary of a recorded run (the core of ``dock report BAG``).

Three layers, each usable on its own:

* **Analysis** (numpy only, no rclpy, unit-tested on hand-made signals):
  :func:`peak`, :func:`settling_time` (the paper's reading: the last time |x|
  exceeds 2 % of its peak), :func:`contact_episodes` / :func:`contact_summary`
  (how long the load/contact wrench is non-zero), :func:`quat_rotate` (the
  odometry twist from base_link to the inertial frame) and :func:`lock_events`
  (clutch/brake state changes).
* **Reading** (:func:`read_run`, needs rclpy for the CDR decoding): a rosbag2 bag
  → a :class:`Run` of SI arrays on one time axis, t = 0 at the start of the
  (first) collision scenario announced on ``/dock/scenario``, or at the first
  sample when there is none. Times are the messages' header stamps (simulated
  time) when every topic used has them, else the bag's receive times.
* **Output**: :func:`plot_joints_report` (joint displacements in deg / mm against
  Table 1, like Figs. 11 to 14, 16, 21), :func:`plot_base_velocity` (Fig. 20),
  :func:`plot_contact` (Fig. 19), :func:`plot_dampers` (MR damper commands and
  states, clutch/brake locks), :func:`summarize` (a JSON-ready dict) and
  :func:`summary_markdown`; :func:`make_report` does all of it for one bag.

Units: SI inside (DESIGN.md); the paper's units (deg, mm, mm/s, deg/s,
N·mm·s/deg, N·s/mm) only on the figures and in the summary, converted with
:mod:`dock_sim.units`.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dock_sim import topics
from dock_sim.parameters import CONTROL_AMPLITUDE, LIMITED_AMPLITUDE
from dock_sim.units import DEG, JOINT_NAMES, MM, damping_to_paper

FloatArray = NDArray[np.float64]

#: The paper's settling criterion: the band is this fraction of the peak.
SETTLING_FRACTION = 0.02
#: A joint whose band is left again within this long of the end is "not settled" [s].
SETTLING_HOLD_S = 1.0
#: |component| above this [N, N·m] counts as a non-zero load/contact wrench.
CONTACT_THRESHOLD = 1e-9
#: A spacing of more than this many nominal sample periods is a gap (messages lost).
GAP_FACTOR = 3.0

JOINT_LABELS = {"gyro_x": "Gyro-X", "gyro_y": "Gyro-Y", "gyro_z": "Gyro-Z", "slide_z": "Slide-Z"}
JOINT_SYMBOLS = {"gyro_x": "x4", "gyro_y": "x5", "gyro_z": "x6", "slide_z": "x10"}
#: SI → paper unit factor and unit name of each joint's displacement.
JOINT_PAPER_UNIT = {"gyro_x": (1 / DEG, "deg"), "gyro_y": (1 / DEG, "deg"),
                    "gyro_z": (1 / DEG, "deg"), "slide_z": (1 / MM, "mm")}
DAMPING_UNITS = ("N·mm·s/deg", "N·mm·s/deg", "N·mm·s/deg", "N·s/mm")
EFFORT_UNITS = ("N·m", "N·m", "N·m", "N")
LOCK_NAMES = ("released", "engaging", "engaged", "slipping")  # DamperState.LOCK_* values
AXES = ("X", "Y", "Z")
WRENCH_LABELS = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")


# =============================================================================
# Analysis (pure numpy)
# =============================================================================
@dataclass(frozen=True)
class Peak:
    """The largest |x| of a signal: its magnitude, when, and the signed value there."""

    value: float
    time: float
    signed: float


def _as_series(t: ArrayLike, x: ArrayLike) -> tuple[FloatArray, FloatArray]:
    t = np.asarray(t, dtype=float).reshape(-1)
    x = np.asarray(x, dtype=float).reshape(-1)
    if t.shape != x.shape:
        raise ValueError(f"t and x must have the same length, got {t.size} and {x.size}")
    return t, x


def peak(t: ArrayLike, x: ArrayLike, t_from: float | None = None) -> Peak | None:
    """Largest |x| over the samples with t ≥ ``t_from`` (all if None); None if there are none.

    NaN samples are ignored; on ties the earliest sample wins.
    """
    t, x = _as_series(t, x)
    keep = np.isfinite(x) & (np.ones_like(t, dtype=bool) if t_from is None else t >= t_from)
    if not keep.any():
        return None
    t, x = t[keep], x[keep]
    i = int(np.argmax(np.abs(x)))
    return Peak(float(abs(x[i])), float(t[i]), float(x[i]))


def settling_time(
    t: ArrayLike,
    x: ArrayLike,
    fraction: float = SETTLING_FRACTION,
    reference: float = 0.0,
    t_from: float | None = None,
    hold: float = 0.0,
) -> float | None:
    """The last time |x − reference| exceeds ``fraction`` of its peak (the paper's reading).

    The peak is max |x − reference| over the samples with t ≥ ``t_from``. The answer is
    the instant where |x − reference| falls through the band for the last time, linearly
    interpolated between the last sample outside the band and the next one.

    Returns:
        That time [s]; the first sample's time if the signal never leaves the band (also
        for a signal that is identically ``reference``); None ("not settled") if the last
        sample is still outside the band, or the signal leaves it again later than
        ``hold`` seconds before the end of the record.
    """
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"fraction must be in (0, 1), got {fraction}")
    t, x = _as_series(t, x)
    keep = np.isfinite(x) & (np.ones_like(t, dtype=bool) if t_from is None else t >= t_from)
    t, e = t[keep], np.abs(x[keep] - reference)
    if t.size == 0:
        return None
    band = fraction * float(e.max())
    outside = np.flatnonzero(e > band)
    if outside.size == 0:
        return float(t[0])
    i = int(outside[-1])
    if i == t.size - 1:
        return None
    # e[i] > band ≥ e[i + 1]: interpolate the crossing.
    ts = float(t[i] + (t[i + 1] - t[i]) * (e[i] - band) / (e[i] - e[i + 1]))
    if t[-1] - ts < hold:
        return None
    return ts


@dataclass(frozen=True)
class Episode:
    """One contact episode: consecutive samples with a non-zero wrench.

    ``start``/``end`` bound the time the samples cover [s]; ``impulse`` is Σ wrench·Δt
    (6,) [N·s ×3, N·m·s ×3]; the peaks are of |F| [N] and |M| [N·m].
    """

    start: float
    end: float
    samples: int
    peak_force: float
    peak_torque: float
    impulse: tuple[float, float, float, float, float, float]

    @property
    def duration(self) -> float:
        return self.end - self.start


def nominal_period(t: ArrayLike) -> float:
    """The median sample spacing of ``t`` [s] (0 for fewer than two samples)."""
    t = np.asarray(t, dtype=float).reshape(-1)
    if t.size < 2:
        return 0.0
    d = np.diff(t)
    d = d[d > 0]
    return float(np.median(d)) if d.size else 0.0


def find_gaps(t: ArrayLike, factor: float = GAP_FACTOR, period: float | None = None
              ) -> list[tuple[float, float]]:
    """Stretches without samples: (last time before, first time after) for every spacing
    longer than ``factor`` × ``period`` (default: the median spacing of ``t``)."""
    t = np.asarray(t, dtype=float).reshape(-1)
    dt = nominal_period(t) if period is None else float(period)
    if t.size < 2 or dt <= 0:
        return []
    idx = np.flatnonzero(np.diff(t) > factor * dt)
    return [(float(t[i]), float(t[i + 1])) for i in idx]


def break_gaps(t: ArrayLike, y: ArrayLike, factor: float = GAP_FACTOR
               ) -> tuple[FloatArray, FloatArray]:
    """``t``, ``y`` with a NaN row inserted in every gap of :func:`find_gaps`, so that a
    line plot shows missing data as a break rather than a straight line across it."""
    t = np.asarray(t, dtype=float).reshape(-1)
    y = np.asarray(y, dtype=float)
    dt = nominal_period(t)
    if t.size < 2 or dt <= 0:
        return t, y
    idx = np.flatnonzero(np.diff(t) > factor * dt) + 1
    if idx.size == 0:
        return t, y
    nan_row = np.full((idx.size, *y.shape[1:]), np.nan)
    return (np.insert(t, idx, 0.5 * (t[idx - 1] + t[idx])), np.insert(y, idx, nan_row, axis=0))


def contact_episodes(
    t: ArrayLike,
    wrench: ArrayLike,
    threshold: float = CONTACT_THRESHOLD,
    period: float | None = None,
) -> list[Episode]:
    """The episodes in which the load/contact wrench is non-zero.

    A sample is *in contact* if any of its components has |w| > ``threshold``. Each
    sample stands for the interval that ends at its stamp, ``min(t_i − t_{i−1}, period)``
    long (sim_node publishes the load averaged over the step that ends at the stamp;
    the cap keeps a message lost just before a contact from stretching it), so k
    consecutive contact samples at spacing dt last k·dt. Contact samples with no zero
    sample between them form one episode, unless more than :data:`GAP_FACTOR` periods
    pass without a message (a lost message or two inside a contact does not split it);
    an episode lasts from the start of its first sample's interval to its last stamp.

    Args:
        t: (N,) sample times [s], increasing.
        wrench: (N, 6) force [N] and torque [N·m] (or (N, k) of any components).
        threshold: the largest |component| still counted as zero.
        period: the nominal sample period [s]; default the median spacing of ``t``.
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    if t.size == 0:
        return []
    w = np.asarray(wrench, dtype=float).reshape(t.size, -1)
    dt_nominal = nominal_period(t) if period is None else float(period)
    gaps = np.diff(t, prepend=t[0] - dt_nominal)
    cover = np.minimum(gaps, dt_nominal) if dt_nominal > 0 else gaps
    active = np.any(np.abs(np.nan_to_num(w)) > threshold, axis=1)
    episodes: list[Episode] = []
    i, n = 0, t.size
    while i < n:
        if not active[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and active[j + 1] and (
                dt_nominal <= 0 or gaps[j + 1] <= GAP_FACTOR * dt_nominal):
            j += 1
        seg = slice(i, j + 1)
        ws, dts = w[seg], cover[seg]
        force = np.linalg.norm(ws[:, :3], axis=1) if ws.shape[1] >= 3 else np.abs(ws).max(axis=1)
        torque = np.linalg.norm(ws[:, 3:6], axis=1) if ws.shape[1] >= 6 else np.zeros(len(dts))
        impulse = np.zeros(6)
        k = min(6, ws.shape[1])
        impulse[:k] = (ws[:, :k] * dts[:, None]).sum(axis=0)
        episodes.append(Episode(
            start=float(t[i] - cover[i]), end=float(t[j]), samples=j - i + 1,
            peak_force=float(force.max()), peak_torque=float(torque.max()),
            impulse=tuple(float(v) for v in impulse),  # type: ignore[arg-type]
        ))
        i = j + 1
    return episodes


def contact_summary(episodes: Sequence[Episode]) -> dict[str, Any]:
    """Total contact time, number of episodes and first-to-last span of ``episodes`` [s]."""
    if not episodes:
        return {"present": False, "total_duration_s": 0.0, "episodes": 0,
                "first_start_s": None, "last_end_s": None, "span_s": 0.0}
    return {
        "present": True,
        "total_duration_s": float(sum(e.duration for e in episodes)),
        "episodes": len(episodes),
        "first_start_s": episodes[0].start,
        "last_end_s": episodes[-1].end,
        "span_s": episodes[-1].end - episodes[0].start,
    }


def quat_rotate(q: ArrayLike, v: ArrayLike) -> FloatArray:
    """R(q)·v for unit quaternions q = (w, x, y, z) (..., 4) and vectors v (..., 3).

    With q the base orientation of the odometry (base_link → inertial), this turns a
    twist given in base_link axes into inertial axes (the inverse of sim_node's A_1ᵀ).
    Quaternions are normalised first.
    """
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    q = q / np.where(norm > 0, norm, 1.0)
    w, u = q[..., :1], q[..., 1:]
    c = np.cross(u, v)
    return v + 2.0 * w * c + 2.0 * np.cross(u, c)


@dataclass(frozen=True)
class LockEvent:
    """A clutch/brake state change of one joint at ``time`` [s]."""

    time: float
    joint: str
    before: str
    after: str


def _lock_name(value: float) -> str:
    if not np.isfinite(value):
        return "unknown"
    k = int(value)
    return LOCK_NAMES[k] if 0 <= k < len(LOCK_NAMES) else f"state {k}"


def lock_events(t: ArrayLike, states: ArrayLike, joints: Sequence[str] = JOINT_NAMES
                ) -> list[LockEvent]:
    """Every change of the lock state (DamperState.LOCK_* values) of each joint, in time order.

    Args:
        t: (N,) sample times [s].
        states: (N, J) lock states; NaN = unknown (never an event by itself).
        joints: the J joint names.
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    if t.size == 0:
        return []
    s = np.asarray(states, dtype=float).reshape(t.size, -1)
    events: list[LockEvent] = []
    for j in range(s.shape[1]):
        col = s[:, j]
        known = np.flatnonzero(np.isfinite(col))
        for a, b in zip(known[:-1], known[1:], strict=True):
            if col[b] != col[a]:
                events.append(LockEvent(float(t[b]), joints[j], _lock_name(col[a]),
                                        _lock_name(col[b])))
    events.sort(key=lambda e: (e.time, joints.index(e.joint) if e.joint in joints else 0))
    return events


# =============================================================================
# Reading a bag
# =============================================================================
@dataclass
class JointSeries:
    """One joint's displacement [rad or m] against time [s], and where it came from."""

    name: str
    t: FloatArray
    x: FloatArray
    source: str


@dataclass
class BaseOdometry:
    """The base odometry: pose in the inertial frame, twist in the child frame (base_link)."""

    t: FloatArray
    position: FloatArray  #: (N, 3) [m], inertial
    orientation: FloatArray  #: (N, 4) (w, x, y, z), base_link → inertial
    v_body: FloatArray  #: (N, 3) [m/s], base_link axes
    w_body: FloatArray  #: (N, 3) [rad/s], base_link axes
    frame_id: str = topics.FRAME_INERTIAL
    child_frame_id: str = topics.FRAME_BASE
    topic: str = topics.BASE_ODOM

    @property
    def v_inertial(self) -> FloatArray:
        """(N, 3) base frame origin velocity in inertial axes [m/s] (y7..y9)."""
        return quat_rotate(self.orientation, self.v_body)

    @property
    def w_inertial(self) -> FloatArray:
        """(N, 3) base angular velocity in inertial axes [rad/s] (y1..y3)."""
        return quat_rotate(self.orientation, self.w_body)


@dataclass
class LoadSeries:
    """The external load / contact wrench on segment 5: (N, 6) [N ×3, N·m ×3]."""

    t: FloatArray
    wrench: FloatArray
    frame_id: str = topics.FRAME_INERTIAL
    topic: str = topics.LOAD


@dataclass
class DamperStates:
    """DamperState samples, columns in :data:`JOINT_NAMES` order (NaN where not reported)."""

    t: FloatArray
    commanded: FloatArray  #: (N, 4) [N·m·s/rad ×3, N·s/m]
    damping: FloatArray  #: (N, 4) reached, same units
    effort: FloatArray  #: (N, 4) [N·m ×3, N]
    coil_current: FloatArray  #: (N, 4) [A]
    lock_state: FloatArray  #: (N, 4) LOCK_* values
    lock_effort: FloatArray  #: (N, 4) [N·m ×3, N]
    dissipated_energy: FloatArray  #: (N,) [J]


@dataclass
class DamperCommands:
    """DamperCommand samples: (N, 4) damping and (N, 4) lock (1 engage, 0 release, NaN keep)."""

    t: FloatArray
    damping: FloatArray
    lock: FloatArray


@dataclass
class ScenarioInfo:
    """A ScenarioEvent: the collision load sim_node applied (inertial frame, SI)."""

    time: float  #: start of the load on the run's time axis [s]
    name: str
    force: tuple[float, float, float]
    torque: tuple[float, float, float]
    duration: float


@dataclass
class Run:
    """A recorded run as arrays on one time axis (t = 0 at :attr:`origin`)."""

    bag: Path
    time_base: str  #: "header stamps (simulated time)" or "bag receive time"
    origin: float  #: absolute time of t = 0 in the time base [s]
    origin_label: str  #: what t = 0 is, for axis labels ("collision start", ...)
    joints: dict[str, JointSeries] = field(default_factory=dict)
    joint_source: str = ""
    base: BaseOdometry | None = None
    load: LoadSeries | None = None
    damper_state: DamperStates | None = None
    damper_command: DamperCommands | None = None
    scenarios: list[ScenarioInfo] = field(default_factory=list)
    topics_used: dict[str, str] = field(default_factory=dict)  #: topic → type
    gaps: dict[str, list[tuple[float, float]]] = field(default_factory=dict)  #: topic → gaps
    complete: bool = True
    warnings: list[str] = field(default_factory=list)

    @property
    def end(self) -> float:
        """Last sample time of any series [s] (0 if there is none)."""
        ends = [s.t[-1] for s in self.joints.values() if s.t.size]
        for obj in (self.base, self.load, self.damper_state, self.damper_command):
            if obj is not None and obj.t.size:
                ends.append(obj.t[-1])
        return float(max(ends)) if ends else 0.0


class ReportError(RuntimeError):
    """The bag has nothing a report can use; the message says what it has."""


TYPE_JOINT_STATE = "sensor_msgs/msg/JointState"
TYPE_ENCODER = "dock_msgs/msg/EncoderReading"
TYPE_SLIDE = "dock_msgs/msg/LinearDisplacement"
TYPE_ODOM = "nav_msgs/msg/Odometry"
TYPE_WRENCH = "geometry_msgs/msg/WrenchStamped"
TYPE_DAMPER_STATE = "dock_msgs/msg/DamperState"
TYPE_DAMPER_COMMAND = "dock_msgs/msg/DamperCommand"
TYPE_SCENARIO = "dock_msgs/msg/ScenarioEvent"

#: role → (preferred topic, type). A role whose topic is missing falls back to the one
#: topic of that type in the bag, if there is exactly one.
ROLES: dict[str, tuple[str, str]] = {
    "joint_states": (topics.JOINT_STATES, TYPE_JOINT_STATE),
    "odom": (topics.BASE_ODOM, TYPE_ODOM),
    "load": (topics.LOAD, TYPE_WRENCH),
    "damper_state": (topics.DAMPER_STATE, TYPE_DAMPER_STATE),
    "damper_command": (topics.DAMPER_COMMAND, TYPE_DAMPER_COMMAND),
    "scenario": (topics.SCENARIO_EVENT, TYPE_SCENARIO),
}


def _norm_type(type_name: str) -> str:
    parts = type_name.split("/")
    return f"{parts[0]}/msg/{parts[-1]}" if len(parts) == 2 else type_name


def select_topics(bag_topics: dict[str, str], joints_from: str = "auto") -> dict[str, str]:
    """topic → role for the topics a report reads, from the bag's topic → type map.

    Roles: those of :data:`ROLES`, plus ``encoder`` (every EncoderReading topic) and
    ``slide`` (every LinearDisplacement topic) when the joints come from the sensors
    (``joints_from`` "sensors", or "auto" without a usable ``/joint_states``).
    """
    if joints_from not in ("auto", "joint_states", "sensors"):
        raise ValueError(f"joints_from must be auto, joint_states or sensors, not {joints_from!r}")
    types = {name: _norm_type(t) for name, t in bag_topics.items()}
    chosen: dict[str, str] = {}
    for role, (name, type_name) in ROLES.items():
        if role == "joint_states" and joints_from == "sensors":
            continue
        if types.get(name) == type_name:
            chosen[name] = role
            continue
        same = [n for n, t in types.items() if t == type_name]
        if len(same) == 1:
            chosen[same[0]] = role
    has_joint_states = "joint_states" in chosen.values()
    if joints_from == "sensors" or (joints_from == "auto" and not has_joint_states):
        for name, t in types.items():
            if t == TYPE_ENCODER:
                chosen[name] = "encoder"
            elif t == TYPE_SLIDE:
                chosen[name] = "slide"
    return chosen


@dataclass
class _Samples:
    """What one role collected: header stamps, receive times, decoded rows."""

    header: list[float] = field(default_factory=list)
    receive: list[float] = field(default_factory=list)
    rows: list[Any] = field(default_factory=list)


def _stamp(header: Any) -> float:
    return header.stamp.sec + 1e-9 * header.stamp.nanosec


def _by_joint(names: Sequence[str], values: Sequence[float]) -> list[float]:
    """Values in JOINT_NAMES order (NaN where missing); unnamed 4-vectors taken in order."""
    vals = list(values)
    if not names:
        return [float(v) for v in vals[:4]] + [math.nan] * (4 - min(4, len(vals)))
    out = [math.nan] * 4
    for n, v in zip(names, vals, strict=False):
        if n in JOINT_NAMES:
            out[JOINT_NAMES.index(n)] = float(v)
    return out


def _decode(role: str, topic: str, msg: Any) -> Any:
    """The numbers of one message that a report needs (plain Python, per role)."""
    if role == "joint_states":
        return _by_joint(list(msg.name), list(msg.position))
    if role == "encoder":
        name = msg.joint_name or topic.rstrip("/").rsplit("/", 1)[-1]
        return name, float(msg.angle)
    if role == "slide":
        return msg.joint_name or "slide_z", float(msg.displacement)
    if role == "odom":
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
        return ((p.x, p.y, p.z), (q.w, q.x, q.y, q.z), (lin.x, lin.y, lin.z),
                (ang.x, ang.y, ang.z), msg.header.frame_id, msg.child_frame_id)
    if role == "load":
        f, m = msg.wrench.force, msg.wrench.torque
        return (f.x, f.y, f.z, m.x, m.y, m.z), msg.header.frame_id
    if role == "damper_state":
        names = list(msg.joint_names)
        return (_by_joint(names, msg.commanded_damping), _by_joint(names, msg.damping),
                _by_joint(names, msg.effort), _by_joint(names, msg.coil_current),
                _by_joint(names, [float(v) for v in msg.lock_state]),
                _by_joint(names, msg.lock_effort), float(msg.dissipated_energy))
    if role == "damper_command":
        damping = [float(v) for v in msg.damping][:4]
        lock = [float(bool(v)) for v in msg.lock][:4]
        return (damping + [math.nan] * (4 - len(damping)),
                lock + [math.nan] * (4 - len(lock)))
    if role == "scenario":
        f, m = msg.force, msg.torque
        return (msg.scenario, (f.x, f.y, f.z), (m.x, m.y, m.z), float(msg.start_time),
                float(msg.duration))
    raise ValueError(role)


def read_run(
    path: str | os.PathLike[str],
    *,
    joints_from: str = "auto",
    time_origin: str = "scenario",
) -> Run:
    """Read the topics a report uses from a bag into a :class:`Run`.

    Args:
        path: bag folder (or one .mcap file).
        joints_from: "auto" (``/joint_states``, else the encoder and Slide-Z displacement
            sensor topics), "joint_states" or "sensors".
        time_origin: "scenario" (t = 0 at the load start of the first ScenarioEvent; the
            first sample if there is none) or "start" (the first sample).

    Raises:
        dock_tools.bag.BagError: the path is no readable bag.
        ReportError: the bag has none of the topics a report uses.
    """
    from rclpy.serialization import deserialize_message

    from dock_tools.bag import BagReader
    from dock_tools.bag.schema import import_message_class

    if time_origin not in ("scenario", "start"):
        raise ValueError(f"time_origin must be scenario or start, not {time_origin!r}")
    reader = BagReader(path)
    bag_topics = {name: info.type for name, info in reader.topics.items()}
    chosen = select_topics(bag_topics, joints_from)
    if joints_from == "joint_states" and "joint_states" not in chosen.values():
        raise ReportError(f"{reader.path} has no {topics.JOINT_STATES} (JointState) topic")
    if not chosen:
        have = ", ".join(f"{n} ({t})" for n, t in sorted(bag_topics.items())) or "(none)"
        raise ReportError(
            f"{reader.path} has none of the topics a report uses (joint states, encoders, "
            f"odometry, load, dampers); its topics are: {have}")
    classes = {name: import_message_class(bag_topics[name]) for name in chosen}
    samples: dict[str, _Samples] = {}
    for m in reader.messages(topics=list(chosen)):
        role = chosen[m.topic]
        msg = deserialize_message(m.data, classes[m.topic])
        key = f"{role}:{m.topic}" if role in ("encoder", "slide") else role
        s = samples.setdefault(key, _Samples())
        s.header.append(_stamp(msg.header))
        s.receive.append(m.timestamp_ns * 1e-9)
        s.rows.append(_decode(role, m.topic, msg))

    run = Run(bag=reader.path, time_base="", origin=0.0, origin_label="",
              complete=reader.complete and not reader.provisional,
              topics_used={n: bag_topics[n] for n in chosen})
    if not run.complete:
        run.warnings.append(
            "the recording was not closed cleanly; the report covers what was saved "
            f"(repair it with: dock bag repair {reader.path})")
    # One time base for the whole run: header stamps if every series has them and they
    # never go back (a sim_node reset restarts simulated time; receive time does not).
    series_keys = [k for k in samples if k != "scenario"]
    use_header = bool(series_keys) and all(
        len(samples[k].header) and max(samples[k].header) > 0.0 for k in series_keys)
    topic_of = {role: name for name, role in chosen.items()}
    backwards = [topic_of.get(k, k.split(":", 1)[-1]) for k in series_keys
                 if len(samples[k].header) > 1 and np.diff(samples[k].header).min() < -1e-6]
    if use_header and backwards:
        use_header = False
        run.warnings.append(
            f"the header stamps go back in time on {', '.join(backwards)} (was sim_node "
            "reset during the recording?): the report uses the bag's receive times instead")
    run.time_base = "header stamps (simulated time)" if use_header else "bag receive time"

    def times(s: _Samples) -> FloatArray:
        return np.asarray(s.header if use_header else s.receive, dtype=float)

    first = min((times(samples[k])[0] for k in series_keys if samples[k].rows), default=0.0)
    scen = samples.get("scenario")
    scen_times: list[float] = []
    if scen is not None:
        for h, r, row in zip(scen.header, scen.receive, scen.rows, strict=True):
            start = row[3] if use_header and row[3] > 0 else (h if use_header else r)
            scen_times.append(start)
    if time_origin == "scenario" and scen_times:
        run.origin = min(scen_times)
        i0 = scen_times.index(run.origin)
        run.origin_label = f"{scen.rows[i0][0]} load start" if scen is not None else ""
    else:
        run.origin = first
        run.origin_label = "first sample"
    if scen is not None:
        for start, row in zip(scen_times, scen.rows, strict=True):
            run.scenarios.append(ScenarioInfo(start - run.origin, row[0], tuple(row[1]),
                                              tuple(row[2]), row[4]))
        run.scenarios.sort(key=lambda s: s.time)

    def ordered(s: _Samples) -> tuple[FloatArray, list[Any]]:
        t = times(s) - run.origin
        order = np.argsort(t, kind="stable")
        return t[order], [s.rows[i] for i in order]

    if "joint_states" in samples:
        t, rows = ordered(samples["joint_states"])
        x = np.array(rows, dtype=float).reshape(-1, 4)
        for j, name in enumerate(JOINT_NAMES):
            if np.isfinite(x[:, j]).any():
                run.joints[name] = JointSeries(name, t, x[:, j], topics.JOINT_STATES)
        run.joint_source = topics.JOINT_STATES
    else:
        sources = []
        for key in sorted(k for k in samples if k.startswith(("encoder:", "slide:"))):
            t, rows = ordered(samples[key])
            topic = key.split(":", 1)[1]
            by_name: dict[str, list[int]] = {}
            for i, (name, _) in enumerate(rows):
                by_name.setdefault(name, []).append(i)
            for name, idx in by_name.items():
                if name not in JOINT_NAMES or name in run.joints:
                    continue
                run.joints[name] = JointSeries(name, t[idx],
                                               np.array([rows[i][1] for i in idx]), topic)
                sources.append(topic)
        run.joint_source = "sensors (" + ", ".join(sources) + ")" if sources else ""
    if not run.joints:
        run.warnings.append("no joint displacements in the bag (neither /joint_states nor "
                            "the encoder and Slide-Z displacement topics)")
    if "odom" in samples:
        t, rows = ordered(samples["odom"])
        run.base = BaseOdometry(
            t=t,
            position=np.array([r[0] for r in rows], dtype=float),
            orientation=np.array([r[1] for r in rows], dtype=float),
            v_body=np.array([r[2] for r in rows], dtype=float),
            w_body=np.array([r[3] for r in rows], dtype=float),
            frame_id=rows[0][4] or topics.FRAME_INERTIAL,
            child_frame_id=rows[0][5] or topics.FRAME_BASE,
            topic=topic_of["odom"],
        )
    if "load" in samples:
        t, rows = ordered(samples["load"])
        run.load = LoadSeries(t, np.array([r[0] for r in rows], dtype=float).reshape(-1, 6),
                              rows[0][1] or topics.FRAME_INERTIAL, topic_of["load"])
    if "damper_state" in samples:
        t, rows = ordered(samples["damper_state"])

        def col(k: int) -> FloatArray:
            return np.array([r[k] for r in rows], dtype=float).reshape(-1, 4)

        run.damper_state = DamperStates(t, col(0), col(1), col(2), col(3), col(4), col(5),
                                        np.array([r[6] for r in rows], dtype=float))
    if "damper_command" in samples:
        t, rows = ordered(samples["damper_command"])
        run.damper_command = DamperCommands(
            t, np.array([r[0] for r in rows], dtype=float).reshape(-1, 4),
            np.array([r[1] for r in rows], dtype=float).reshape(-1, 4))
    _note_gaps(run)
    _note_late_start(run)
    return run


def _note_late_start(run: Run) -> None:
    """Warn when a series begins after the scenario's load start (the recorder was late)."""
    if not run.scenarios:
        return
    t0 = run.scenarios[0].time
    late: list[str] = []
    firsts: dict[str, FloatArray] = {s.source: s.t for s in run.joints.values()}
    for obj in (run.base, run.load):
        if obj is not None:
            firsts[obj.topic] = obj.t
    for topic, t in firsts.items():
        if t.size and t[0] > t0 + 2.0 * max(nominal_period(t), 1e-9):
            late.append(f"{topic} (from t = {t[0]:.2f} s)")
    if late:
        run.warnings.append(
            f"the recording begins after the {run.scenarios[0].name} load start (t = {t0:g} s) "
            f"on {', '.join(late)}: the start of the response is missing, so peaks may be "
            "underestimated and a short contact may not be seen at all")


def _note_gaps(run: Run) -> None:
    """Record the stretches without messages of every series, and warn about them."""
    series: dict[str, FloatArray] = {}
    for s in run.joints.values():
        series.setdefault(s.source, s.t)
    for obj in (run.base, run.load):
        if obj is not None:
            series[obj.topic] = obj.t
    if run.damper_state is not None:
        series[topics.DAMPER_STATE] = run.damper_state.t
    for topic, t in series.items():
        gaps = find_gaps(t)
        if gaps:
            run.gaps[topic] = gaps
    if not run.gaps:
        return
    longest = max((g for gaps in run.gaps.values() for g in gaps), key=lambda g: g[1] - g[0])
    missing = [sum(b - a for a, b in gaps) for gaps in run.gaps.values()]
    counts = [len(gaps) for gaps in run.gaps.values()]
    run.warnings.append(
        f"messages missing on {', '.join(run.gaps)}: {min(counts)}"
        + (f" to {max(counts)}" if max(counts) != min(counts) else "")
        + f" gap(s) longer than 3 sample periods, {min(missing):.2f}"
        + (f" to {max(missing):.2f}" if max(missing) - min(missing) >= 0.005 else "")
        + f" s in all (longest {longest[1] - longest[0]:.2f} s after t = {longest[0]:.2f} s; "
        "see 'gaps' in summary.json); the plots show them as breaks, and a peak or a "
        "settling time may be missed there")


# =============================================================================
# Summary
# =============================================================================
def _f(value: Any) -> Any:
    """JSON-safe float (None for NaN/inf), recursively through lists and tuples."""
    if isinstance(value, (list, tuple)):
        return [_f(v) for v in value]
    if value is None:
        return None
    v = float(value)
    return v if math.isfinite(v) else None


def _band(peak_value: float, control: float, limited: float) -> str:
    if peak_value > limited:
        return "above limited amplitude"
    if peak_value >= control:
        return "between control and limited amplitude"
    return "below control amplitude"


def summarize_joints(
    run: Run, fraction: float = SETTLING_FRACTION, hold: float = SETTLING_HOLD_S
) -> dict[str, Any]:
    """Per joint: peak after t = 0 in paper units against Table 1, and the settling time."""
    out: dict[str, Any] = {}
    for j, name in enumerate(JOINT_NAMES):
        series = run.joints.get(name)
        factor, unit = JOINT_PAPER_UNIT[name]
        control = float(CONTROL_AMPLITUDE[j] * factor)
        limited = float(LIMITED_AMPLITUDE[j] * factor)
        entry: dict[str, Any] = {"label": JOINT_LABELS[name], "unit": unit,
                                 "control_amplitude": control, "limited_amplitude": limited,
                                 "source": series.source if series else None}
        pk = peak(series.t, series.x, t_from=0.0) if series else None
        if pk is None:
            entry.update({"peak": None, "peak_time_s": None, "peak_signed": None,
                          "peak_over_control": None, "band": None, "settling_time_s": None,
                          "settled": None})
        else:
            ts = settling_time(series.t, series.x, fraction, t_from=0.0, hold=hold)
            entry.update({
                "peak": pk.value * factor, "peak_time_s": pk.time,
                "peak_signed": pk.signed * factor,
                "peak_over_control": pk.value * factor / control,
                "meets_control_amplitude": bool(pk.value * factor >= control),
                "within_limited_amplitude": bool(pk.value * factor <= limited),
                "band": _band(pk.value * factor, control, limited),
                "settling_time_s": ts, "settled": ts is not None,
                "final": float(series.x[-1] * factor),
            })
        out[name] = entry
    return out


def summarize_base(run: Run) -> dict[str, Any] | None:
    """Peak and final base velocities in inertial axes (mm/s, deg/s), from t = 0 on."""
    base = run.base
    if base is None or base.t.size == 0:
        return None
    keep = base.t >= 0.0
    if not keep.any():
        keep = np.ones_like(base.t, dtype=bool)
    out: dict[str, Any] = {"topic": base.topic, "frame": base.frame_id,
                           "twist_frame": base.child_frame_id,
                           "linear_velocity_mm_s": {}, "angular_velocity_deg_s": {}}
    for key, data, factor in (("linear_velocity_mm_s", base.v_inertial, 1 / MM),
                              ("angular_velocity_deg_s", base.w_inertial, 1 / DEG)):
        for k, axis in enumerate(AXES):
            pk = peak(base.t[keep], data[keep, k])
            out[key][axis] = {"peak": pk.value * factor if pk else None,
                              "peak_time_s": pk.time if pk else None,
                              "final": float(data[keep, k][-1] * factor)}
    return out


def summarize_contact(run: Run, threshold: float = CONTACT_THRESHOLD) -> dict[str, Any] | None:
    """Contact duration, episodes and span of the load/contact wrench (None without one)."""
    load = run.load
    if load is None or load.t.size == 0:
        return None
    episodes = contact_episodes(load.t, load.wrench, threshold)
    out = contact_summary(episodes)
    out.update({
        "topic": load.topic, "frame": load.frame_id, "threshold": threshold,
        "sample_period_s": nominal_period(load.t),
        "episode_list": [
            {"start_s": e.start, "end_s": e.end, "duration_s": e.duration, "samples": e.samples,
             "peak_force_N": e.peak_force, "peak_torque_Nm": e.peak_torque,
             "impulse": list(e.impulse)} for e in episodes],
    })
    if load.wrench.size:
        peaks = np.max(np.abs(load.wrench), axis=0)
        out["peak_components"] = dict(zip(WRENCH_LABELS, (float(p) for p in peaks), strict=True))
    return out


def summarize_dampers(run: Run) -> dict[str, Any] | None:
    """Damping ranges (paper units), dissipated energy, lock events, command count."""
    ds, dc = run.damper_state, run.damper_command
    if ds is None and dc is None:
        return None
    out: dict[str, Any] = {"damping_units": dict(zip(JOINT_NAMES, DAMPING_UNITS, strict=True))}
    if ds is not None and ds.t.size:
        reached = damping_to_paper(ds.damping)
        commanded = damping_to_paper(ds.commanded)
        out["state"] = {
            "samples": int(ds.t.size),
            "damping_min": _f(np.nanmin(reached, axis=0).tolist()),
            "damping_max": _f(np.nanmax(reached, axis=0).tolist()),
            "commanded_min": _f(np.nanmin(commanded, axis=0).tolist()),
            "commanded_max": _f(np.nanmax(commanded, axis=0).tolist()),
            "dissipated_energy_J": _f(ds.dissipated_energy[-1]),
            "final_lock_state": [_lock_name(v) for v in ds.lock_state[-1]],
        }
        out["lock_events"] = [
            {"time_s": e.time, "joint": e.joint, "from": e.before, "to": e.after}
            for e in lock_events(ds.t, ds.lock_state)]
    if dc is not None and dc.t.size:
        changes = np.any(np.isfinite(dc.lock), axis=1)
        out["command"] = {
            "samples": int(dc.t.size),
            "damping_min": _f(np.nanmin(damping_to_paper(dc.damping), axis=0).tolist()),
            "damping_max": _f(np.nanmax(damping_to_paper(dc.damping), axis=0).tolist()),
            "lock_commands": int(changes.sum()),
        }
    return out


def summarize(
    run: Run,
    fraction: float = SETTLING_FRACTION,
    hold: float = SETTLING_HOLD_S,
    threshold: float = CONTACT_THRESHOLD,
) -> dict[str, Any]:
    """The report summary as a JSON-ready dict (paper units where named, seconds from t = 0)."""
    docking = any(s.name == "docking" for s in run.scenarios)
    return {
        "bag": str(run.bag),
        "complete": run.complete,
        "time_base": run.time_base,
        "time_origin": run.origin_label,
        "time_origin_abs_s": run.origin,
        "record_end_s": run.end,
        "topics": run.topics_used,
        "scenarios": [{"time_s": s.time, "scenario": s.name, "force_N": list(s.force),
                       "torque_Nm": list(s.torque), "duration_s": s.duration}
                      for s in run.scenarios],
        "docking": docking,
        "settling": {"fraction": fraction, "hold_s": hold,
                     "rule": "last time |x| exceeds fraction × its peak (t ≥ 0); null = not "
                             "settled (still outside the band within hold_s of the end)"},
        "joints": summarize_joints(run, fraction, hold),
        "joint_source": run.joint_source,
        "base": summarize_base(run),
        "contact": summarize_contact(run, threshold),
        "dampers": summarize_dampers(run),
        "gaps": {topic: [list(g) for g in gaps] for topic, gaps in run.gaps.items()},
        "warnings": list(run.warnings),
    }


def _fmt(value: Any, digits: int = 2) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if abs(value) < 1e-9:
            return f"{0.0:.{digits}f}"
        if value != 0 and (abs(value) < 10 ** -digits or abs(value) >= 1e6):
            return f"{value:.3g}"
        return f"{value:.{digits}f}"
    return str(value)


def summary_markdown(summary: dict[str, Any], figures: Iterable[str] = ()) -> str:
    """The summary as a Markdown page (tables of peaks, settling, contact, dampers)."""
    lines = [f"# Run report: {Path(summary['bag']).name}", ""]
    lines.append(f"- bag: `{summary['bag']}`" + ("" if summary["complete"]
                                                  else " (**not closed cleanly**)"))
    lines.append(f"- time axis: {summary['time_base']}, t = 0 at the {summary['time_origin']}"
                 f" (absolute {summary['time_origin_abs_s']:.3f} s); record ends at "
                 f"t = {summary['record_end_s']:.2f} s")
    for s in summary["scenarios"]:
        lines.append(f"- scenario `{s['scenario']}` at t = {s['time_s']:.3f} s: F = "
                     f"{_vec(s['force_N'])} N, M = {_vec(s['torque_Nm'])} N·m for "
                     f"{s['duration_s']:.3g} s (inertial frame)")
    for w in summary["warnings"]:
        lines.append(f"- **warning:** {w}")
    lines += ["", "## Joint peaks against Table 1", ""]
    lines.append(f"From {summary['joint_source'] or '(no joint data)'}; peaks over t ≥ 0. "
                 f"Settling time: the last time |x| exceeds "
                 f"{100 * summary['settling']['fraction']:g} % of its peak (– = not settled "
                 f"within the record, i.e. outside that band within "
                 f"{summary['settling']['hold_s']:g} s of its end).")
    lines += ["", "| joint | peak | at t [s] | control | limited | peak/control | Table 1 band "
              "| settling time [s] |", "|---|---:|---:|---:|---:|---:|---|---:|"]
    for j in summary["joints"].values():
        unit = j["unit"]
        lines.append(
            f"| {j['label']} | {_fmt(j['peak'])} {unit} | {_fmt(j['peak_time_s'], 3)} | "
            f"{_fmt(j['control_amplitude'], 1)} {unit} | {_fmt(j['limited_amplitude'], 1)} "
            f"{unit} | {_fmt(j['peak_over_control'])} | {j['band'] or '–'} | "
            f"{_fmt(j['settling_time_s'])} |")
    base = summary["base"]
    if base is not None:
        lines += ["", "## Base velocity (inertial frame)", "",
                  f"From `{base['topic']}`: the twist (in `{base['twist_frame']}`) rotated into "
                  f"`{base['frame']}` axes with the pose quaternion; t ≥ 0.", "",
                  "| axis | peak linear [mm/s] | final linear [mm/s] | peak angular [deg/s] "
                  "| final angular [deg/s] |", "|---|---:|---:|---:|---:|"]
        for axis in AXES:
            lin, ang = base["linear_velocity_mm_s"][axis], base["angular_velocity_deg_s"][axis]
            lines.append(f"| {axis} | {_fmt(lin['peak'], 3)} | {_fmt(lin['final'], 3)} | "
                         f"{_fmt(ang['peak'], 3)} | {_fmt(ang['final'], 3)} |")
    contact = summary["contact"]
    if contact is not None:
        lines += ["", "## Contact / load wrench", ""]
        if not contact["present"]:
            lines.append(f"`{contact['topic']}` is zero throughout.")
        else:
            lines.append(
                f"From `{contact['topic']}` ({contact['frame']} frame, sampled every "
                f"{contact['sample_period_s']:.4g} s; a sample stands for the step that ends "
                f"at its stamp): contact (any |component| > {contact['threshold']:g}) for "
                f"**{contact['total_duration_s']:.4g} s** in total, in "
                f"{contact['episodes']} episode(s), first to last spanning "
                f"{contact['span_s']:.4g} s (t = {contact['first_start_s']:.4g} to "
                f"{contact['last_end_s']:.4g} s).")
            if summary["docking"]:
                lines.append("The paper (Section 6) reports a contact time of about 0.01 s for "
                             "the rigid mechanism and about 0.18 s with the bionic mechanism.")
            lines += ["", "| episode | start [s] | end [s] | duration [s] | samples | peak \\|F\\| "
                      "[N] | peak \\|M\\| [N·m] |", "|---:|---:|---:|---:|---:|---:|---:|"]
            for i, e in enumerate(contact["episode_list"][:50], 1):
                lines.append(f"| {i} | {e['start_s']:.4f} | {e['end_s']:.4f} | "
                             f"{e['duration_s']:.4f} | {e['samples']} | "
                             f"{e['peak_force_N']:.4g} | {e['peak_torque_Nm']:.4g} |")
            if len(contact["episode_list"]) > 50:
                lines.append(f"| … | {len(contact['episode_list']) - 50} more in summary.json "
                             "| | | | | |")
    dampers = summary["dampers"]
    if dampers is not None:
        lines += ["", "## MR dampers and clutch/brake locks", ""]
        state = dampers.get("state")
        if state is not None:
            lines += ["| joint | reached damping (min – max) | commanded (min – max) | unit "
                      "| final lock |", "|---|---:|---:|---|---|"]
            for j, name in enumerate(JOINT_NAMES):
                lines.append(
                    f"| {JOINT_LABELS[name]} | {_fmt(state['damping_min'][j], 4)} – "
                    f"{_fmt(state['damping_max'][j], 4)} | {_fmt(state['commanded_min'][j], 4)}"
                    f" – {_fmt(state['commanded_max'][j], 4)} | {DAMPING_UNITS[j]} | "
                    f"{state['final_lock_state'][j]} |")
            lines += ["", f"Energy dissipated by dampers and slipping locks: "
                      f"{_fmt(state['dissipated_energy_J'], 4)} J."]
        command = dampers.get("command")
        if command is not None:
            lines.append(f"{command['samples']} damper commands, {command['lock_commands']} of "
                         "them with lock commands.")
        events = dampers.get("lock_events", [])
        if state is not None:
            lines.append(f"Lock state changes: {len(events) or 'none'}.")
        if events:
            lines += ["", "| t [s] | joint | from | to |", "|---:|---|---|---|"]
            for e in events[:50]:
                lines.append(f"| {e['time_s']:.3f} | {JOINT_LABELS.get(e['joint'], e['joint'])}"
                             f" | {e['from']} | {e['to']} |")
            if len(events) > 50:
                lines.append(f"| … | {len(events) - 50} more in summary.json | | |")
    figures = list(figures)
    if figures:
        lines += ["", "## Figures", ""]
        lines += [f"- [{f}]({f})" for f in figures]
    return "\n".join(lines) + "\n"


def _vec(v: Sequence[float]) -> str:
    return "(" + ", ".join(f"{x:g}" for x in v) + ")"


# =============================================================================
# Figures
# =============================================================================
def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _time_label(run: Run) -> str:
    return f"time since {run.origin_label} [s]"


def _lead(run: Run) -> float:
    """How much of the record before t = 0 the figures show [s]."""
    return 0.03 * max(run.end, 1e-3)


def _crop(t: FloatArray, run: Run) -> NDArray[np.bool_]:
    return t >= -_lead(run)


def _mark_scenarios(ax: Any, run: Run, label: bool) -> None:
    for i, s in enumerate(run.scenarios):
        ax.axvline(s.time, color="tab:red", lw=0.8, alpha=0.5, ls="-.",
                   label=f"{s.name} start" if label and i == 0 else None)


def _shade_gaps(ax: Any, run: Run, topic: str, label: bool) -> None:
    """Grey bands where ``topic`` has no messages (see :func:`find_gaps`)."""
    for i, (a, b) in enumerate(run.gaps.get(topic, [])):
        ax.axvspan(a, b, color="grey", alpha=0.12, lw=0,
                   label="no data (messages lost)" if label and i == 0 else None)


def _finish(fig: Any, path: Path, handles: list[Any], labels: list[str], ncol: int) -> Path:
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncol=ncol, fontsize=9,
                   frameon=False)
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path


def plot_joints_report(path: str | Path, run: Run, summary: dict[str, Any]) -> Path | None:
    """Joint displacements (deg, mm) against the Table 1 amplitudes, peaks and settling marked.

    The style of Figs. 11 to 14, 16 and 21: one panel per joint. None without joint data.
    """
    if not run.joints:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(12, 7.5), sharex=True, layout="constrained")
    for j, (name, ax) in enumerate(zip(JOINT_NAMES, axes.flat, strict=True)):
        factor, unit = JOINT_PAPER_UNIT[name]
        info = summary["joints"][name]
        control, limited = info["control_amplitude"], info["limited_amplitude"]
        series = run.joints.get(name)
        title = f"{JOINT_LABELS[name]} joint ({JOINT_SYMBOLS[name]})"
        ax.set_ylabel(f"displacement [{unit}]")
        ax.grid(alpha=0.3)
        for level, ls, what in ((control, ":", "control"), (limited, "--", "limited")):
            ax.axhline(level, color="grey", ls=ls, lw=1.0,
                       label=f"±{what} amplitude (Table 1)" if j == 0 else None)
            ax.axhline(-level, color="grey", ls=ls, lw=1.0)
        _mark_scenarios(ax, run, label=j == 0)
        if series is None:
            ax.set_title(f"{title}: not recorded")
            ax.set_ylim(-1.12 * limited, 1.12 * limited)
            continue
        keep = _crop(series.t, run)
        ax.plot(*break_gaps(series.t[keep], series.x[keep] * factor), lw=1.2,
                color="tab:blue", label="displacement")
        _shade_gaps(ax, run, series.source, label=True)
        if info["peak"] is not None:
            ax.plot(info["peak_time_s"], info["peak_signed"], "o", color="tab:orange", ms=6,
                    label="peak")
            ts = info["settling_time_s"]
            if ts is not None:
                ax.axvline(ts, color="tab:green", lw=1.0, ls="--",
                           label=f"settled ({100 * summary['settling']['fraction']:g} % of "
                                 "peak)")
            title += (f": peak {info['peak']:.1f} {unit} at {info['peak_time_s']:.2f} s, "
                      + (f"settled at {ts:.2f} s" if ts is not None else "not settled"))
        ax.set_title(title, fontsize=11)
        top = 1.12 * max(limited, info["peak"] or 0.0)
        ax.set_ylim(-top, top)
    for ax in axes[1]:
        ax.set_xlabel(_time_label(run))
    # Legend entries from every panel (the settled line may only exist on some).
    handles, labels = [], []
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.suptitle(f"Joint vibration displacements from {run.joint_source} — {run.bag.name}")
    return _finish(fig, Path(path), handles, labels, ncol=6)


def plot_base_velocity(path: str | Path, run: Run) -> Path | None:
    """Base linear (mm/s) and angular (deg/s) velocity in inertial axes, like Fig. 20."""
    base = run.base
    if base is None or base.t.size == 0:
        return None
    plt = _pyplot()
    keep = _crop(base.t, run)
    t = base.t[keep]
    v, w = base.v_inertial[keep] / MM, base.w_inertial[keep] / DEG
    fig, axes = plt.subplots(2, 3, figsize=(13, 7), sharex=True, layout="constrained")
    frame = base.frame_id
    for k, axis in enumerate(AXES):
        for row, data, kind, sym, unit in ((0, v, "line", "v", "mm/s"),
                                           (1, w, "angle", "ω", "deg/s")):
            ax = axes[row, k]
            ax.plot(*break_gaps(t, data[:, k]), lw=1.2,
                    color="tab:blue" if row == 0 else "tab:purple",
                    label=("base frame origin velocity" if row == 0 else
                           "base angular velocity") + f" ({frame} axes)" if k == 0 else None)
            ax.axhline(0.0, color="grey", lw=0.6)
            _mark_scenarios(ax, run, label=row == 0 and k == 0)
            _shade_gaps(ax, run, base.topic, label=row == 0 and k == 0)
            ax.set_title(f"{axis}-{kind} velocity of base")
            ax.set_ylabel(f"{sym}_{axis}, inertial frame ({frame}) [{unit}]")
            ax.grid(alpha=0.3)
            ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4), useOffset=False)
    for ax in axes[1]:
        ax.set_xlabel(_time_label(run))
    handles, labels = [], []
    for ax in (axes[0, 0], axes[1, 0]):
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.append(h)
            labels.append(lab)
    fig.suptitle(f"Base velocity in the inertial frame (twist from {base.child_frame_id} "
                 f"rotated by the pose) — {run.bag.name}")
    return _finish(fig, Path(path), handles, labels, ncol=4)


def plot_contact(path: str | Path, run: Run, threshold: float = CONTACT_THRESHOLD
                 ) -> Path | None:
    """Contact forces (N) and torques (N·m) around the contact, like Fig. 19.

    None when the bag has no load topic or the wrench is zero throughout.
    """
    load = run.load
    if load is None or load.t.size == 0:
        return None
    episodes = contact_episodes(load.t, load.wrench, threshold)
    if not episodes:
        return None
    plt = _pyplot()
    period = nominal_period(load.t)
    start, end = episodes[0].start, episodes[-1].end
    pad = max(5 * period, 0.25 * (end - start), 1e-3)
    lo, hi = start - pad, end + pad
    keep = (load.t >= lo - period) & (load.t <= hi + period)
    t, wr = load.t[keep], load.wrench[keep]
    fig, axes = plt.subplots(2, 3, figsize=(13, 7), sharex=True, layout="constrained")
    for k in range(6):
        ax = axes[k // 3, k % 3]
        axis = AXES[k % 3]
        is_force = k < 3
        ax.plot(*break_gaps(t, wr[:, k]), drawstyle="steps-pre", lw=1.3,
                color="tab:blue" if is_force else "tab:purple",
                label=("contact force" if is_force else "contact torque")
                + " (mean over each step)" if k % 3 == 0 else None)
        for i, e in enumerate(episodes):
            if e.end >= lo and e.start <= hi:
                ax.axvspan(e.start, e.end, color="tab:orange", alpha=0.15,
                           label="contact episode" if k == 0 and i == 0 else None)
        ax.axhline(0.0, color="grey", lw=0.6)
        ax.set_title(f"{axis}-{'line contact force' if is_force else 'angle contact torque'}")
        unit = "N" if is_force else "N·m"
        ax.set_ylabel(f"{'F' if is_force else 'M'}_{axis}, {load.frame_id} frame [{unit}]")
        ax.grid(alpha=0.3)
        ax.set_xlim(lo, hi)
    for ax in axes[1]:
        ax.set_xlabel(_time_label(run))
    total = sum(e.duration for e in episodes)
    handles, labels = [], []
    for ax in (axes[0, 0], axes[1, 0]):
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.append(h)
            labels.append(lab)
    fig.suptitle(f"Contact forces and torques on segment 5 ({load.topic}): "
                 f"{total:.3g} s of contact in {len(episodes)} episode(s) — {run.bag.name}")
    return _finish(fig, Path(path), handles, labels, ncol=3)


def plot_dampers(path: str | Path, run: Run) -> Path | None:
    """MR damping (commanded, reached, commands), damper/lock effort and lock states."""
    ds, dc = run.damper_state, run.damper_command
    if (ds is None or ds.t.size == 0) and (dc is None or dc.t.size == 0):
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(3, 4, figsize=(15, 9), sharex=True, layout="constrained")
    for j, name in enumerate(JOINT_NAMES):
        ax_b, ax_e, ax_l = axes[0, j], axes[1, j], axes[2, j]
        first = j == 0
        if ds is not None and ds.t.size:
            keep = _crop(ds.t, run)
            t = ds.t[keep]
            ax_b.plot(*break_gaps(t, damping_to_paper(ds.commanded[keep])[:, j]), lw=2.2,
                      alpha=0.45, color="tab:blue",
                      label="commanded (DamperState)" if first else None)
            ax_b.plot(*break_gaps(t, damping_to_paper(ds.damping[keep])[:, j]), lw=1.0,
                      color="tab:green",
                      label="reached (DamperState)" if first else None)
            ax_e.plot(*break_gaps(t, ds.effort[keep, j]), lw=1.0, color="tab:blue",
                      label="damper effort" if first else None)
            ax_e.plot(*break_gaps(t, ds.lock_effort[keep, j]), lw=1.0, color="tab:red", ls="--",
                      label="lock effort" if first else None)
            ax_l.plot(*break_gaps(t, ds.lock_state[keep, j]), drawstyle="steps-post", lw=1.3,
                      color="tab:brown", label="lock state" if first else None)
            for e in lock_events(ds.t, ds.lock_state):
                if e.joint == name:
                    ax_l.axvline(e.time, color="tab:brown", lw=0.6, alpha=0.4)
        if dc is not None and dc.t.size:
            keep = _crop(dc.t, run)
            ax_b.plot(dc.t[keep], damping_to_paper(dc.damping[keep])[:, j], ".", ms=3,
                      color="tab:orange", label="DamperCommand" if first else None)
            lock = dc.lock[keep, j]
            sel = np.isfinite(lock)
            if sel.any():
                # Commands drawn on the state axis: engage → "engaged" level, release → 0.
                ax_l.plot(dc.t[keep][sel], np.where(lock[sel] > 0.5, 2.0, 0.0), "v", ms=5,
                          color="tab:orange", label="lock command" if first else None)
        ax_b.set_title(f"{JOINT_LABELS[name]} damper")
        ax_b.set_ylabel(f"damping [{DAMPING_UNITS[j]}]")
        ax_e.set_ylabel(f"effort [{EFFORT_UNITS[j]}]")
        lock_kind = "brake" if name == "slide_z" else "clutch"
        ax_l.set_ylabel(f"{lock_kind} state")
        ax_l.set_yticks(range(len(LOCK_NAMES)), LOCK_NAMES if first else [""] * 4)
        ax_l.set_ylim(-0.4, len(LOCK_NAMES) - 0.6)
        ax_l.set_xlabel(_time_label(run))
        for ax in (ax_b, ax_e, ax_l):
            ax.grid(alpha=0.3)
            _mark_scenarios(ax, run, label=first and ax is ax_b)
            _shade_gaps(ax, run, topics.DAMPER_STATE, label=first and ax is ax_b)
        for ax in (ax_b, ax_e):
            ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4), useOffset=False)
    handles, labels = [], []
    for ax in axes[:, 0]:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.suptitle(f"MR dampers and clutch/brake locks — {run.bag.name}")
    return _finish(fig, Path(path), handles, labels, ncol=7)


# =============================================================================
# The whole report
# =============================================================================
@dataclass
class ReportFiles:
    """What :func:`make_report` wrote."""

    output: Path
    figures: list[Path]
    markdown: Path
    json: Path
    summary: dict[str, Any]

    @property
    def paths(self) -> list[Path]:
        return [*self.figures, self.markdown, self.json]


def default_output(bag: str | os.PathLike[str]) -> Path:
    """``<BAG>/report`` for a bag folder, ``<dir>/<stem>-report`` for a bare .mcap file."""
    bag = Path(bag)
    return bag.parent / f"{bag.stem}-report" if bag.is_file() else bag / "report"


def make_report(
    bag: str | os.PathLike[str],
    output: str | os.PathLike[str] | None = None,
    *,
    joints_from: str = "auto",
    time_origin: str = "scenario",
    fraction: float = SETTLING_FRACTION,
    hold: float = SETTLING_HOLD_S,
    threshold: float = CONTACT_THRESHOLD,
) -> ReportFiles:
    """Read ``bag``, write the figures, summary.md and summary.json into ``output``.

    Figures (each only when the bag has its data): joints.png, base_velocity.png,
    contact_wrench.png (only if the wrench is non-zero somewhere), dampers.png.
    """
    run = read_run(bag, joints_from=joints_from, time_origin=time_origin)
    out = Path(output) if output is not None else default_output(bag)
    out.mkdir(parents=True, exist_ok=True)
    summary = summarize(run, fraction, hold, threshold)
    figures = [p for p in (
        plot_joints_report(out / "joints.png", run, summary),
        plot_base_velocity(out / "base_velocity.png", run),
        plot_contact(out / "contact_wrench.png", run, threshold),
        plot_dampers(out / "dampers.png", run),
    ) if p is not None]
    summary["figures"] = [p.name for p in figures]
    md = out / "summary.md"
    md.write_text(summary_markdown(summary, summary["figures"]), encoding="utf-8")
    js = out / "summary.json"
    js.write_text(json.dumps(_jsonable(summary), indent=2, allow_nan=False) + "\n",
                  encoding="utf-8")
    return ReportFiles(out, figures, md, js, summary)


def _jsonable(value: Any) -> Any:
    """Plain JSON types (NaN/inf → null) throughout a nested structure."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value
