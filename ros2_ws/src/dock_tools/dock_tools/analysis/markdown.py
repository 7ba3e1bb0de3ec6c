"""The report summary (:mod:`dock_tools.analysis.summary`) as a Markdown page."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from dock_common.units import JOINT_NAMES
from dock_tools.analysis.labels import AXES, DAMPING_UNITS, JOINT_LABELS


def _fmt(value: Any, digits: int = 2) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if abs(value) < 1e-9:
            return f"{0.0:.{digits}f}"
        if value != 0 and (abs(value) < 10**-digits or abs(value) >= 1e6):
            return f"{value:.3g}"
        return f"{value:.{digits}f}"
    return str(value)


def _settling(joint: dict[str, Any]) -> str:
    """The settling column: the time; not settled but held by its lock: "held from t";
    else "–"."""
    if joint["settling_time_s"] is None and joint.get("held_by_lock_s") is not None:
        return f"held from {joint['held_by_lock_s']:.3f}"
    return _fmt(joint["settling_time_s"])


def summary_markdown(summary: dict[str, Any], figures: Iterable[str] = ()) -> str:
    """The summary as a Markdown page (tables of peaks, settling, contact, dampers)."""
    lines = [
        *_header_lines(summary),
        *_joint_lines(summary),
        *_base_lines(summary),
        *_contact_lines(summary),
        *_damper_lines(summary),
        *_figure_lines(figures),
    ]
    return "\n".join(lines) + "\n"


def _header_lines(summary: dict[str, Any]) -> list[str]:
    """The title and the bag, time axis, scenario and warning bullets."""
    lines = [f"# Run report: {Path(summary['bag']).name}", ""]
    lines.append(
        f"- bag: `{summary['bag']}`" + ("" if summary["complete"] else " (**not closed cleanly**)")
    )
    lines.append(
        f"- time axis: {summary['time_base']}, t = 0 at the {summary['time_origin']}"
        f" (absolute {summary['time_origin_abs_s']:.3f} s); record ends at "
        f"t = {summary['record_end_s']:.2f} s"
    )
    for s in summary["scenarios"]:
        lines.append(
            f"- scenario `{s['scenario']}` at t = {s['time_s']:.3f} s: F = "
            f"{_vec(s['force_N'])} N, M = {_vec(s['torque_Nm'])} N·m for "
            f"{s['duration_s']:.3g} s (inertial frame)"
        )
    for w in summary["warnings"]:
        lines.append(f"- **warning:** {w}")
    return lines


def _joint_lines(summary: dict[str, Any]) -> list[str]:
    """The joint peaks against Table 1, with their settling times."""
    lines: list[str] = []
    lines += ["", "## Joint peaks against Table 1", ""]
    lines.append(
        f"From {summary['joint_source'] or '(no joint data)'}; peaks over t ≥ 0. "
        f"Settling time: the last time |x| exceeds "
        f"{100 * summary['settling']['fraction']:g} % of its peak (– = not settled "
        f"within the record, i.e. outside that band within "
        f"{summary['settling']['hold_s']:g} s of its end). A joint that has not "
        "settled but is held by its clutch/brake at the end is marked *held from* the time "
        "its lock engaged: it is captured where it stood, and that offset is not a "
        "vibration that settles."
    )
    lines += [
        "",
        "| joint | peak | at t [s] | control | limited | peak/control | Table 1 band "
        "| settling time [s] |",
        "|---|---:|---:|---:|---:|---:|---|---:|",
    ]
    for j in summary["joints"].values():
        unit = j["unit"]
        lines.append(
            f"| {j['label']} | {_fmt(j['peak'])} {unit} | {_fmt(j['peak_time_s'], 3)} | "
            f"{_fmt(j['control_amplitude'], 1)} {unit} | {_fmt(j['limited_amplitude'], 1)} "
            f"{unit} | {_fmt(j['peak_over_control'])} | {j['band'] or '–'} | "
            f"{_settling(j)} |"
        )
    return lines


def _base_lines(summary: dict[str, Any]) -> list[str]:
    """The base velocity table (inertial frame); none without base odometry."""
    base = summary["base"]
    if base is None:
        return []
    lines: list[str] = []
    lines += [
        "",
        "## Base velocity (inertial frame)",
        "",
        f"From `{base['topic']}`: the twist (in `{base['twist_frame']}`) rotated into "
        f"`{base['frame']}` axes with the pose quaternion; t ≥ 0.",
        "",
        "| axis | peak linear [mm/s] | final linear [mm/s] | peak angular [deg/s] "
        "| final angular [deg/s] |",
        "|---|---:|---:|---:|---:|",
    ]
    for axis in AXES:
        lin, ang = base["linear_velocity_mm_s"][axis], base["angular_velocity_deg_s"][axis]
        lines.append(
            f"| {axis} | {_fmt(lin['peak'], 3)} | {_fmt(lin['final'], 3)} | "
            f"{_fmt(ang['peak'], 3)} | {_fmt(ang['final'], 3)} |"
        )
    return lines


def _contact_lines(summary: dict[str, Any]) -> list[str]:
    """The contact / load wrench episodes; none without the wrench topic."""
    contact = summary["contact"]
    if contact is None:
        return []
    lines: list[str] = []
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
            f"{contact['last_end_s']:.4g} s)."
        )
        if summary["docking"]:
            lines.append(
                "The paper (Section 6) reports a contact time of about 0.01 s for "
                "the rigid mechanism and about 0.18 s with the bionic mechanism."
            )
        lines += [
            "",
            "| episode | start [s] | end [s] | duration [s] | samples | peak \\|F\\| "
            "[N] | peak \\|M\\| [N·m] |",
            "|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for i, e in enumerate(contact["episode_list"][:50], 1):
            lines.append(
                f"| {i} | {e['start_s']:.4f} | {e['end_s']:.4f} | "
                f"{e['duration_s']:.4f} | {e['samples']} | "
                f"{e['peak_force_N']:.4g} | {e['peak_torque_Nm']:.4g} |"
            )
        if len(contact["episode_list"]) > 50:
            lines.append(
                f"| … | {len(contact['episode_list']) - 50} more in summary.json | | | | | |"
            )
    return lines


def _damper_lines(summary: dict[str, Any]) -> list[str]:
    """The MR dampers and the clutch/brake locks; none without their topics."""
    dampers = summary["dampers"]
    if dampers is None:
        return []
    lines: list[str] = []
    lines += ["", "## MR dampers and clutch/brake locks", ""]
    state = dampers.get("state")
    if state is not None:
        lines += [
            "| joint | reached damping (min – max) | commanded (min – max) | unit | final lock |",
            "|---|---:|---:|---|---|",
        ]
        for j, name in enumerate(JOINT_NAMES):
            lines.append(
                f"| {JOINT_LABELS[name]} | {_fmt(state['damping_min'][j], 4)} – "
                f"{_fmt(state['damping_max'][j], 4)} | {_fmt(state['commanded_min'][j], 4)}"
                f" – {_fmt(state['commanded_max'][j], 4)} | {DAMPING_UNITS[j]} | "
                f"{state['final_lock_state'][j]} |"
            )
        lines += [
            "",
            f"Energy dissipated by dampers and slipping locks: "
            f"{_fmt(state['dissipated_energy_J'], 4)} J.",
        ]
        if state.get("captured_s") is not None:
            lines.append(
                f"All four locks engaged for good (captured) at t = {state['captured_s']:.3f} s."
            )
    command = dampers.get("command")
    if command is not None:
        lines.append(
            f"{command['samples']} damper commands, {command['lock_commands']} of "
            "them with lock commands."
        )
    events = dampers.get("lock_events", [])
    if state is not None:
        lines.append(f"Lock state changes: {len(events) or 'none'}.")
    if events:
        lines += ["", "| t [s] | joint | from | to |", "|---:|---|---|---|"]
        for e in events[:50]:
            lines.append(
                f"| {e['time_s']:.3f} | {JOINT_LABELS.get(e['joint'], e['joint'])}"
                f" | {e['from']} | {e['to']} |"
            )
        if len(events) > 50:
            lines.append(f"| … | {len(events) - 50} more in summary.json | | |")
    return lines


def _figure_lines(figures: Iterable[str]) -> list[str]:
    """Links to the figures written beside the page."""
    figures = list(figures)
    if not figures:
        return []
    lines: list[str] = []
    lines += ["", "## Figures", ""]
    lines += [f"- [{f}]({f})" for f in figures]
    return lines


def _vec(v: Sequence[float]) -> str:
    return "(" + ", ".join(f"{x:g}" for x in v) + ")"
