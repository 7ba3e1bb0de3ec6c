"""Writes docs/foxglove/dock_layout.json, the Foxglove layout of the dock suite.

    python docs/foxglove/make_layout.py        (after `source scripts/env.sh`)

A 3-D panel on /dock/markers with TF and the URDF from /robot_description, plots of
the four joints (/joint_states) against their Table 1 control and limited amplitudes
(horizontal reference lines, SI: rad, m), the MR damper coefficients and the lock
states (/dock/damper_state). Topic names and amplitudes come from dock_sim, so the
layout follows them; tests/unit/test_viz_layout.py checks that the file is current.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from dock_common import topics
from dock_common.paper_tables import CONTROL_AMPLITUDE, LIMITED_AMPLITUDE
from dock_common.units import JOINT_NAMES

OUTPUT = Path(__file__).with_name("dock_layout.json")
LABELS = ("Gyro-X [rad]", "Gyro-Y [rad]", "Gyro-Z [rad]", "Slide-Z [m]")
COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728")


def _abs(name: str) -> str:
    """Foxglove names topics absolutely (the suite's names may be relative)."""
    return "/" + name.lstrip("/")


def _path(value: str, label: str, color: str | None = None) -> dict[str, Any]:
    p: dict[str, Any] = {
        "value": value,
        "enabled": True,
        "timestampMethod": "headerStamp",
        "label": label,
    }
    if color:
        p["color"] = color
    return p


def _plot(title: str, paths: list[dict[str, Any]]) -> dict[str, Any]:
    """A synced time plot with a floating legend."""
    return {
        "title": title,
        "paths": paths,
        "showLegend": True,
        "legendDisplay": "floating",
        "isSynced": True,
        "xAxisVal": "timestamp",
    }


def _joint_plot(j: int) -> dict[str, Any]:
    c, lim = float(CONTROL_AMPLITUDE[j]), float(LIMITED_AMPLITUDE[j])
    return _plot(
        f"{LABELS[j]}: joint vs Table 1 control / limited amplitude",
        [
            _path(f"{_abs(topics.JOINT_STATES)}.position[{j}]", JOINT_NAMES[j], COLOURS[j]),
            _path(f"{c:.6g}", "control amplitude", "#888888"),
            _path(f"{-c:.6g}", "-control amplitude", "#888888"),
            _path(f"{lim:.6g}", "limited amplitude", "#000000"),
            _path(f"{-lim:.6g}", "-limited amplitude", "#000000"),
        ],
    )


def _damper_plot(field: str, title: str) -> dict[str, Any]:
    """One line a joint of a /dock/damper_state array."""
    return _plot(
        title,
        [
            _path(f"{_abs(topics.DAMPER_STATE)}.{field}[{j}]", JOINT_NAMES[j], COLOURS[j])
            for j in range(4)
        ],
    )


def layout() -> dict[str, Any]:
    config: dict[str, Any] = {
        "3D!dock": {
            "followTf": topics.FRAME_INERTIAL,
            "followMode": "follow-position",
            "scene": {"transforms": {"showLabel": False, "axisScale": 0.3}},
            "cameraState": {
                "distance": 3.0,
                "perspective": True,
                "phi": 65.0,
                "thetaOffset": 45.0,
                "targetOffset": [0.0, 0.0, 6.8],
                "fovy": 45.0,
                "near": 0.01,
                "far": 5000.0,
            },
            "topics": {_abs(topics.MARKERS): {"visible": True}},
            "layers": {
                "grid": {
                    "layerId": "foxglove.Grid",
                    "visible": True,
                    "label": "Grid",
                    "frameId": topics.FRAME_INERTIAL,
                    "size": 10,
                    "divisions": 10,
                    "order": 1,
                },
                "urdf": {
                    "layerId": "foxglove.Urdf",
                    "visible": False,
                    "label": "URDF (/robot_description)",
                    "sourceType": "topic",
                    "topic": _abs(topics.ROBOT_DESCRIPTION),
                    "order": 2,
                },
            },
        },
        "Plot!damping": _damper_plot(
            "damping", "MR damper coefficients reached [N*m*s/rad x3, N*s/m]"
        ),
        "Plot!locks": _damper_plot(
            "lock_state", "Lock states (0 released, 1 engaging, 2 engaged, 3 slipping)"
        ),
    }
    for j, name in enumerate(JOINT_NAMES):
        config[f"Plot!{name}"] = _joint_plot(j)

    def row(a: str, b: str) -> dict[str, Any]:
        return {"first": a, "second": b, "direction": "row", "splitPercentage": 50}

    plots = {
        "first": row(f"Plot!{JOINT_NAMES[0]}", f"Plot!{JOINT_NAMES[1]}"),
        "second": {
            "first": row(f"Plot!{JOINT_NAMES[2]}", f"Plot!{JOINT_NAMES[3]}"),
            "second": row("Plot!damping", "Plot!locks"),
            "direction": "column",
            "splitPercentage": 50,
        },
        "direction": "column",
        "splitPercentage": 33,
    }
    return {
        "configById": config,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": {"first": "3D!dock", "second": plots, "direction": "row", "splitPercentage": 45},
    }


def text() -> str:
    return json.dumps(layout(), indent=2) + "\n"


if __name__ == "__main__":
    OUTPUT.write_text(text(), encoding="utf-8")
    print(OUTPUT, file=sys.stderr)
