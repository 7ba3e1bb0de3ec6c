"""The report summary of a :class:`~dock_tools.analysis.run.Run` as a JSON-ready dict.

Peaks after t = 0 in paper units against Table 1, settling times
(:func:`dock_sim.response_times.settling_time`), base velocities in inertial axes, contact
episodes, damper ranges and lock events.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from dock_common.paper_tables import CONTROL_AMPLITUDE, LIMITED_AMPLITUDE
from dock_common.units import DEG, JOINT_NAMES, MM, damping_to_paper
from dock_sim.response_times import (
    SETTLING_FRACTION,
    SETTLING_HOLD_S,
    capture_time,
    settling_time,
)
from dock_sim.signals import lock_events, lock_name, nominal_period, peak
from dock_tools.analysis.episodes import CONTACT_THRESHOLD, contact_episodes, contact_summary
from dock_tools.analysis.labels import (
    AXES,
    DAMPING_UNITS,
    JOINT_LABELS,
    JOINT_PAPER_UNIT,
    WRENCH_LABELS,
)
from dock_tools.analysis.run import Run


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
        entry: dict[str, Any] = {
            "label": JOINT_LABELS[name],
            "unit": unit,
            "control_amplitude": control,
            "limited_amplitude": limited,
            "source": series.source if series else None,
        }
        pk = peak(series.t, series.x, t_from=0.0) if series else None
        if pk is None:
            entry.update(
                {
                    "peak": None,
                    "peak_time_s": None,
                    "peak_signed": None,
                    "peak_over_control": None,
                    "band": None,
                    "settling_time_s": None,
                    "settled": None,
                }
            )
        else:
            ts = settling_time(series.t, series.x, fraction, t_from=0.0, hold=hold)
            entry.update(
                {
                    "peak": pk.value * factor,
                    "peak_time_s": pk.time,
                    "peak_signed": pk.signed * factor,
                    "peak_over_control": pk.value * factor / control,
                    "meets_control_amplitude": bool(pk.value * factor >= control),
                    "within_limited_amplitude": bool(pk.value * factor <= limited),
                    "band": _band(pk.value * factor, control, limited),
                    "settling_time_s": ts,
                    "settled": ts is not None,
                    "final": float(series.x[-1] * factor),
                }
            )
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
    out: dict[str, Any] = {
        "topic": base.topic,
        "frame": base.frame_id,
        "twist_frame": base.child_frame_id,
        "linear_velocity_mm_s": {},
        "angular_velocity_deg_s": {},
    }
    for key, data, factor in (
        ("linear_velocity_mm_s", base.v_inertial, 1 / MM),
        ("angular_velocity_deg_s", base.w_inertial, 1 / DEG),
    ):
        for k, axis in enumerate(AXES):
            pk = peak(base.t[keep], data[keep, k])
            out[key][axis] = {
                "peak": pk.value * factor if pk else None,
                "peak_time_s": pk.time if pk else None,
                "final": float(data[keep, k][-1] * factor),
            }
    return out


def summarize_contact(run: Run, threshold: float = CONTACT_THRESHOLD) -> dict[str, Any] | None:
    """Contact duration, episodes and span of the load/contact wrench (None without one)."""
    load = run.load
    if load is None or load.t.size == 0:
        return None
    episodes = contact_episodes(load.t, load.wrench, threshold)
    out = contact_summary(episodes)
    out.update(
        {
            "topic": load.topic,
            "frame": load.frame_id,
            "threshold": threshold,
            "sample_period_s": nominal_period(load.t),
            "episode_list": [
                {
                    "start_s": e.start,
                    "end_s": e.end,
                    "duration_s": e.duration,
                    "samples": e.samples,
                    "peak_force_N": e.peak_force,
                    "peak_torque_Nm": e.peak_torque,
                    "impulse": list(e.impulse),
                }
                for e in episodes
            ],
        }
    )
    if load.wrench.size:
        peaks = np.max(np.abs(load.wrench), axis=0)
        out["peak_components"] = dict(zip(WRENCH_LABELS, (float(p) for p in peaks), strict=True))
    return out


def summarize_dampers(run: Run) -> dict[str, Any] | None:
    """Damping ranges (paper units), dissipated energy, lock events, the capture time (first
    DamperState from t = 0 on after which all four locks stay engaged; None if never),
    command count."""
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
            "final_lock_state": [lock_name(v) for v in ds.lock_state[-1]],
            # the controller's LOCKING → CAPTURED (dock_sim.response_times.capture_time)
            "captured_s": capture_time(ds.t, np.nan_to_num(ds.lock_state, nan=-1.0), t_from=0.0),
        }
        out["lock_events"] = [
            {"time_s": e.time, "joint": e.joint, "from": e.before, "to": e.after}
            for e in lock_events(ds.t, ds.lock_state)
        ]
    if dc is not None and dc.t.size:
        changes = np.any(np.isfinite(dc.lock), axis=1)
        out["command"] = {
            "samples": int(dc.t.size),
            "damping_min": _f(np.nanmin(damping_to_paper(dc.damping), axis=0).tolist()),
            "damping_max": _f(np.nanmax(damping_to_paper(dc.damping), axis=0).tolist()),
            "lock_commands": int(changes.sum()),
        }
    return out


def mark_held_joints(joints: dict[str, Any], dampers: dict[str, Any] | None) -> None:
    """``held_by_lock_s`` of every joint entry: the time its lock engaged for the last
    time when it is still engaged at the end of the record (the joint is captured: held
    at whatever offset it had, so its free vibration no longer "settles" about zero),
    else None."""
    state = (dampers or {}).get("state")
    events = (dampers or {}).get("lock_events", [])
    for j, name in enumerate(JOINT_NAMES):
        held = None
        if state is not None and state["final_lock_state"][j] == "engaged":
            times = [e["time_s"] for e in events if e["joint"] == name and e["to"] == "engaged"]
            held = times[-1] if times else 0.0
        joints[name]["held_by_lock_s"] = held


def summarize(
    run: Run,
    fraction: float = SETTLING_FRACTION,
    hold: float = SETTLING_HOLD_S,
    threshold: float = CONTACT_THRESHOLD,
) -> dict[str, Any]:
    """The report summary as a JSON-ready dict (paper units where named, seconds from t = 0)."""
    docking = any(s.name == "docking" for s in run.scenarios)
    joints = summarize_joints(run, fraction, hold)
    dampers = summarize_dampers(run)
    mark_held_joints(joints, dampers)
    return {
        "bag": str(run.bag),
        "complete": run.complete,
        "time_base": run.time_base,
        "time_origin": run.origin_label,
        "time_origin_abs_s": run.origin,
        "record_end_s": run.end,
        "topics": run.topics_used,
        "scenarios": [
            {
                "time_s": s.time,
                "scenario": s.name,
                "force_N": list(s.force),
                "torque_Nm": list(s.torque),
                "duration_s": s.duration,
            }
            for s in run.scenarios
        ],
        "docking": docking,
        "settling": {
            "fraction": fraction,
            "hold_s": hold,
            "rule": "last time |x| exceeds fraction × its peak (t ≥ 0); null = not "
            "settled (still outside the band within hold_s of the end); held_by_lock_s: "
            "when its lock engaged, if it holds the joint at the end (captured)",
        },
        "joints": joints,
        "joint_source": run.joint_source,
        "base": summarize_base(run),
        "contact": summarize_contact(run, threshold),
        "dampers": dampers,
        "gaps": {topic: [list(g) for g in gaps] for topic, gaps in run.gaps.items()},
        "warnings": list(run.warnings),
    }


def jsonable(value: Any) -> Any:
    """Plain JSON types (NaN/inf → null) throughout a nested structure."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value
