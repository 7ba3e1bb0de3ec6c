"""A bag → a :class:`~dock_tools.analysis.run.Run` of SI arrays on one time axis (``dock report``).

:func:`read_run` in four steps: :func:`select_topics` (which topics play which role, matched
by type), :func:`collect` (the numbers of each decoded message, through
:class:`~dock_bag.decoded.DecodedBag`), :func:`choose_time_base` and :func:`set_origin`
(one time axis: header stamps or receive times, t = 0 at the first collision scenario's load
start), then :func:`build_series` (the arrays). The pure checks of the result (gaps, a late
start) are :mod:`dock_tools.analysis.run`. Needs rclpy for the CDR decoding.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dock_bag.decoded import DecodedBag, norm_type
from dock_common import topics
from dock_common.units import JOINT_NAMES
from dock_tools.analysis.run import (
    BaseOdometry,
    DamperCommands,
    DamperStates,
    FloatArray,
    JointSeries,
    LoadSeries,
    ReportError,
    Run,
    ScenarioInfo,
    note_gaps,
    note_late_start,
)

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
    "joint_states": (topics.absolute(topics.JOINT_STATES), TYPE_JOINT_STATE),
    "odom": (topics.absolute(topics.BASE_ODOM), TYPE_ODOM),
    "load": (topics.absolute(topics.LOAD), TYPE_WRENCH),
    "damper_state": (topics.absolute(topics.DAMPER_STATE), TYPE_DAMPER_STATE),
    "damper_command": (topics.absolute(topics.DAMPER_COMMAND), TYPE_DAMPER_COMMAND),
    "scenario": (topics.absolute(topics.SCENARIO_EVENT), TYPE_SCENARIO),
}


def select_topics(bag_topics: dict[str, str], joints_from: str = "auto") -> dict[str, str]:
    """topic → role for the topics a report reads, from the bag's topic → type map.

    Roles: those of :data:`ROLES`, plus ``encoder`` (every EncoderReading topic) and
    ``slide`` (every LinearDisplacement topic) when the joints come from the sensors
    (``joints_from`` "sensors", or "auto" without a usable ``/joint_states``).
    """
    if joints_from not in ("auto", "joint_states", "sensors"):
        raise ValueError(f"joints_from must be auto, joint_states or sensors, not {joints_from!r}")
    types = {name: norm_type(t) for name, t in bag_topics.items()}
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


def _row(role: str, topic: str, msg: Any) -> Any:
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
        return (
            (p.x, p.y, p.z),
            (q.w, q.x, q.y, q.z),
            (lin.x, lin.y, lin.z),
            (ang.x, ang.y, ang.z),
            msg.header.frame_id,
            msg.child_frame_id,
        )
    if role == "load":
        f, m = msg.wrench.force, msg.wrench.torque
        return (f.x, f.y, f.z, m.x, m.y, m.z), msg.header.frame_id
    if role == "damper_state":
        names = list(msg.joint_names)
        return (
            _by_joint(names, msg.commanded_damping),
            _by_joint(names, msg.damping),
            _by_joint(names, msg.effort),
            _by_joint(names, msg.coil_current),
            _by_joint(names, [float(v) for v in msg.lock_state]),
            _by_joint(names, msg.lock_effort),
            float(msg.dissipated_energy),
        )
    if role == "damper_command":
        damping = [float(v) for v in msg.damping][:4]
        lock = [float(bool(v)) for v in msg.lock][:4]
        return (damping + [math.nan] * (4 - len(damping)), lock + [math.nan] * (4 - len(lock)))
    if role == "scenario":
        f, m = msg.force, msg.torque
        return (
            msg.scenario,
            (f.x, f.y, f.z),
            (m.x, m.y, m.z),
            float(msg.start_time),
            float(msg.duration),
        )
    raise ValueError(role)


def collect(bag: DecodedBag, chosen: dict[str, str]) -> dict[str, _Samples]:
    """Header stamps, receive times and the numbers of every message of the chosen topics,
    by role (``encoder:<topic>`` / ``slide:<topic>`` for the per-sensor roles)."""
    samples: dict[str, _Samples] = {}
    for m in bag.messages(list(chosen)):
        role = chosen[m.topic]
        key = f"{role}:{m.topic}" if role in ("encoder", "slide") else role
        s = samples.setdefault(key, _Samples())
        s.header.append(m.stamp)
        s.receive.append(m.receive_time)
        s.rows.append(_row(role, m.topic, m.msg))
    return samples


def choose_time_base(
    samples: dict[str, _Samples], chosen: dict[str, str]
) -> tuple[bool, list[str]]:
    """Whether the run uses header stamps (else receive times), and warnings.

    Header stamps if every series has them and they never go back (a sim_node reset
    restarts simulated time; receive time does not).
    """
    series_keys = [k for k in samples if k != "scenario"]
    use_header = bool(series_keys) and all(
        len(samples[k].header) and max(samples[k].header) > 0.0 for k in series_keys
    )
    topic_of = {role: name for name, role in chosen.items()}
    backwards = [
        topic_of.get(k, k.split(":", 1)[-1])
        for k in series_keys
        if len(samples[k].header) > 1 and np.diff(samples[k].header).min() < -1e-6
    ]
    if use_header and backwards:
        return False, [
            f"the header stamps go back in time on {', '.join(backwards)} (was sim_node "
            "reset during the recording?): the report uses the bag's receive times instead"
        ]
    return use_header, []


def _times(s: _Samples, use_header: bool) -> FloatArray:
    return np.asarray(s.header if use_header else s.receive, dtype=float)


def set_origin(run: Run, samples: dict[str, _Samples], use_header: bool, time_origin: str) -> None:
    """Set ``run.origin``/``origin_label`` and ``run.scenarios`` (times from the origin)."""
    first = min(
        (_times(samples[k], use_header)[0] for k in samples if k != "scenario" and samples[k].rows),
        default=0.0,
    )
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
            run.scenarios.append(
                ScenarioInfo(start - run.origin, row[0], tuple(row[1]), tuple(row[2]), row[4])
            )
        run.scenarios.sort(key=lambda s: s.time)


def _joints_from_sensors(run: Run, samples: dict[str, _Samples], ordered: Any) -> None:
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
            run.joints[name] = JointSeries(name, t[idx], np.array([rows[i][1] for i in idx]), topic)
            sources.append(topic)
    run.joint_source = "sensors (" + ", ".join(sources) + ")" if sources else ""


def build_series(
    run: Run, samples: dict[str, _Samples], chosen: dict[str, str], use_header: bool
) -> None:
    """Fill the run's series from the samples (times from ``run.origin``, sorted)."""
    topic_of = {role: name for name, role in chosen.items()}

    def ordered(s: _Samples) -> tuple[FloatArray, list[Any]]:
        t = _times(s, use_header) - run.origin
        order = np.argsort(t, kind="stable")
        return t[order], [s.rows[i] for i in order]

    def array(rows: list[Any], k: int, width: int | None = None) -> FloatArray:
        a = np.array([r[k] for r in rows], dtype=float)
        return a if width is None else a.reshape(-1, width)

    if "joint_states" in samples:
        t, rows = ordered(samples["joint_states"])
        x = np.array(rows, dtype=float).reshape(-1, 4)
        for j, name in enumerate(JOINT_NAMES):
            if np.isfinite(x[:, j]).any():
                run.joints[name] = JointSeries(name, t, x[:, j], topic_of["joint_states"])
        run.joint_source = topic_of["joint_states"]
    else:
        _joints_from_sensors(run, samples, ordered)
    if not run.joints:
        run.warnings.append(
            "no joint displacements in the bag (neither /joint_states nor "
            "the encoder and Slide-Z displacement topics)"
        )
    if "odom" in samples:
        t, rows = ordered(samples["odom"])
        run.base = BaseOdometry(
            t=t,
            position=array(rows, 0),
            orientation=array(rows, 1),
            v_body=array(rows, 2),
            w_body=array(rows, 3),
            frame_id=rows[0][4] or topics.FRAME_INERTIAL,
            child_frame_id=rows[0][5] or topics.FRAME_BASE,
            topic=topic_of["odom"],
        )
    if "load" in samples:
        t, rows = ordered(samples["load"])
        run.load = LoadSeries(
            t, array(rows, 0, 6), rows[0][1] or topics.FRAME_INERTIAL, topic_of["load"]
        )
    if "damper_state" in samples:
        t, rows = ordered(samples["damper_state"])
        run.damper_state = DamperStates(t, *(array(rows, k, 4) for k in range(6)), array(rows, 6))
    if "damper_command" in samples:
        t, rows = ordered(samples["damper_command"])
        run.damper_command = DamperCommands(t, array(rows, 0, 4), array(rows, 1, 4))


def read_run(
    path: str | os.PathLike[str],
    *,
    joints_from: str = "auto",
    time_origin: str = "scenario",
) -> Run:
    """Read the topics a report uses from a bag into a :class:`Run`.

    Times are the messages' header stamps (simulated time) when every topic used has them,
    else the bag's receive times; t = 0 at the start of the (first) collision scenario
    announced on ``/dock/scenario``, or at the first sample when there is none.

    Args:
        path: bag folder (or one .mcap file).
        joints_from: "auto" (``/joint_states``, else the encoder and Slide-Z displacement
            sensor topics), "joint_states" or "sensors".
        time_origin: "scenario" (t = 0 at the load start of the first ScenarioEvent; the
            first sample if there is none) or "start" (the first sample).

    Raises:
        dock_bag.BagError: the path is no readable bag.
        ReportError: the bag has none of the topics a report uses.
    """
    if time_origin not in ("scenario", "start"):
        raise ValueError(f"time_origin must be scenario or start, not {time_origin!r}")
    bag = DecodedBag(path)
    bag_topics = {name: info.type for name, info in bag.reader.topics.items()}
    chosen = select_topics(bag_topics, joints_from)
    if joints_from == "joint_states" and "joint_states" not in chosen.values():
        raise ReportError(
            f"{bag.path} has no {topics.absolute(topics.JOINT_STATES)} (JointState) topic"
        )
    if not chosen:
        have = ", ".join(f"{n} ({t})" for n, t in sorted(bag_topics.items())) or "(none)"
        raise ReportError(
            f"{bag.path} has none of the topics a report uses (joint states, encoders, "
            f"odometry, load, dampers); its topics are: {have}"
        )
    samples = collect(bag, chosen)
    damage = bag.damage(list(chosen))
    if damage and not any(s.rows for s in samples.values()):
        raise ReportError(f"{bag.path}: no message could be read: {damage}")
    run = Run(
        bag=bag.path,
        time_base="",
        origin=0.0,
        origin_label="",
        complete=bag.complete,
        topics_used={n: bag_topics[n] for n in chosen},
    )
    if not run.complete:
        run.warnings.append(
            "the recording was not closed cleanly; the report covers what was saved "
            f"(repair it with: dock bag repair {bag.path})"
        )
    if damage:
        run.warnings.append(f"the bag is damaged: {damage}")
    use_header, warnings = choose_time_base(samples, chosen)
    run.warnings += warnings
    run.time_base = "header stamps (simulated time)" if use_header else "bag receive time"
    set_origin(run, samples, use_header, time_origin)
    build_series(run, samples, chosen, use_header)
    note_gaps(run)
    note_late_start(run)
    return run
