"""A design's node parameter YAMLs run the suite: ``dock up`` with a front design's files.

A tiny controller-mode design (``dock design``, a real process) writes its front
design's sim_node.yaml and controller_node.yaml; its printed ``dock up`` command is
started as written (plus ``--no-record --no-optimizer`` and an output folder), as a
real process group on this test's ROS domain (loopback discovery), and each node's
own parameter service (``ros2 param dump`` of the project's dock_ros2cli, a separate
process) must report every value of its file. The passive baseline's
``dock up ... --no-controller`` gives sim_node its held MR damper coefficients.
"""

from __future__ import annotations

import json
import shlex
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
DOCK = [sys.executable, "-m", "dock_tools.cli"]

TINY = {
    "scenario": "docking",
    "cases": 1,
    "seed": 5,
    "duration_s": 0.3,
    "rtol": 1e-6,
    "atol": 1e-8,
    "refine_dt_s": 1e-4,
    "approach_time_s": 0.05,
    "dispersions": {"mode": "damping2", "approach_speed_m_s": {"uniform": [0.3, 1.2]}},
    "criteria": {"capture_within_s": 0.25},
    "design": {
        "population": 2,
        "generations": 1,
        "seed": 2,
        "variables": {
            "stiffness_gyro_x": [0.5, 4.0],
            "damper_scale_gyro_x": [0.5, 3.0],
            "mode": "skyhook_on_off",
            "lock_holding_gyro_x": [2.0, 9.0],
            "lock_strategy": "rate",
            "hold_time": [0.05, 0.45],
        },
        "objectives": ["success_rate", "cost"],
        "cost": {"lock_holding_gyro_x": 1.0},
        "holdout": {"cases": 1, "seed": 6},
        "verify": 1,
    },
}


def _dump(node: str) -> dict[str, Any]:
    """Every parameter of ``node`` as its own parameter service reports them."""
    res = subprocess.run(
        ["ros2", "param", "dump", node, "--timeout", "30"],
        capture_output=True,
        text=True,
        timeout=90,
        stdin=subprocess.DEVNULL,
    )
    assert res.returncode == 0, res.stderr
    (entry,) = yaml.safe_load(res.stdout).values()
    return entry["ros__parameters"]


def _same(file_params: dict[str, Any], node_params: dict[str, Any]) -> None:
    for name, value in file_params.items():
        got = node_params[name]
        if isinstance(value, list):
            assert list(got) == pytest.approx(value, rel=1e-12), name
        else:
            assert got == value, name


def _up(spawn: Any, command: str, tmp_path: Path, name: str) -> Any:
    argv = shlex.split(command)
    assert argv[:2] == ["dock", "up"], command
    up = spawn(
        [*DOCK, *argv[1:], "--no-record", "--no-optimizer", "-o", str(tmp_path / name)],
        cwd=ROOT,
    )
    up.wait_for_output(r"running; Ctrl-C stops everything", timeout=60)
    up.wait_for_output(r"sim_node ready", timeout=180, stream="stderr")
    return up


def test_dock_up_takes_a_front_designs_parameters(spawn: Any, tmp_path: Path) -> None:
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(TINY))
    out = tmp_path / "design"
    res = subprocess.run(
        [*DOCK, "design", str(path), "--out", str(out), "--no-progress", "--workers", "1"],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
    )
    assert res.returncode == 0, res.stderr
    summary = json.loads((out / "summary.json").read_text())
    rec = summary["recommended"]
    sim_file = yaml.safe_load(Path(rec["files"]["sim_params"]).read_text())
    ctl_file = yaml.safe_load(Path(rec["files"]["controller_params"]).read_text())

    up = _up(spawn, rec["dock_up"], tmp_path, "bag_design")
    up.wait_for_output(r"controller_node ready", timeout=180, stream="stderr")
    sim = _dump("/sim_node")
    _same(sim_file["sim_node"]["ros__parameters"], sim)
    assert sim["stiffness"][0] == pytest.approx(rec["values"]["stiffness_gyro_x"], rel=1e-12)
    ctl = _dump("/controller_node")
    _same(ctl_file["controller_node"]["ros__parameters"], ctl)
    assert ctl["mode"] == "skyhook_on_off"
    assert ctl["hold_time"] == pytest.approx(rec["values"]["hold_time"], rel=1e-12)
    assert up.stop() == 0, up.describe()

    base = summary["baseline"]
    assert "--no-controller" in base["dock_up"]
    base_file = yaml.safe_load(Path(base["files"]["sim_params"]).read_text())
    up = _up(spawn, base["dock_up"], tmp_path, "bag_baseline")
    sim = _dump("/sim_node")
    _same(base_file["sim_node"]["ros__parameters"], sim)
    from dock_common import paper_tables as P

    assert list(sim["damping"]) == pytest.approx(list(P.DAMPING_2), rel=1e-12)
    assert up.stop() == 0, up.describe()
