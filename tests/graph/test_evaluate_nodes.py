"""dock evaluate end to end through the real nodes (sim_node, controller_node, recorder),
and dock report on a bag the real recorder wrote agreeing with dock evaluate's analysis;
dock evaluate --offline giving the node pair's table.
(The metric functions themselves: tests/unit/test_evaluation.py.)"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from probe import dock_report


def test_end_to_end_damping1_vs_skyhook(tmp_path: Path) -> None:
    """Two modes through the real processes: finite peaks, and over 2..4 s the skyhook
    joints move less than Damping 1's."""
    out = tmp_path / "eval"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "dock_tools.cli",
            "evaluate",
            "--modes",
            "passive_damping1",
            "skyhook",
            "--duration",
            "4",
            "--output",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=150,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    doc = json.loads((out / "evaluation.json").read_text())
    runs = doc["runs"]
    assert set(runs) == {"passive_damping1", "skyhook"}
    for r in runs.values():
        assert len(r["peaks"]) == 4 and all(math.isfinite(p) and p > 0 for p in r["peaks"])
    assert runs["skyhook"]["late_motion"] < runs["passive_damping1"]["late_motion"]
    assert (out / "evaluation.md").is_file()
    assert (out / "bags" / "skyhook" / "metadata.yaml").is_file()
    # dock report on a bag the real recorder wrote agrees with dock evaluate's analysis
    # (t = 0 at the scenario start for both; the pulse acts from that instant on)
    from dock_common.units import JOINT_NAMES, displacement_to_paper

    bag = out / "bags" / "skyhook"
    summary = dock_report(bag)
    assert summary["time_origin_abs_s"] == pytest.approx(runs["skyhook"]["collision_time_s"])
    peaks = displacement_to_paper(runs["skyhook"]["peaks"])
    for j, name in enumerate(JOINT_NAMES):
        assert summary["joints"][name]["peak"] == pytest.approx(peaks[j], rel=1e-9), name


def _evaluate(out: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "dock_tools.cli", "evaluate", "--output", str(out), *args],
        capture_output=True,
        text=True,
        timeout=300,
    )


def _rows(out: Path) -> list[str]:
    """The table's rows of evaluation.md (the title, which names the path, left out)."""
    return [r for r in (out / "evaluation.md").read_text().splitlines() if r.startswith("|")]


@pytest.mark.parametrize(
    "args",
    [
        # the pulse with seeded sensor noise: a passive preset and a capture
        [
            "--modes",
            "passive_damping1",
            "lyapunov",
            "--duration",
            "2.5",
            "--set",
            "hold_time=0.05",
            "--sim-set",
            "encoder_noise_std=2e-5",
            "--sim-set",
            "noise_seed=11",
        ],
        # the docking (dampers and locks commanded; the contact force column)
        ["--scenario", "docking", "--modes", "skyhook_on_off", "--duration", "1.5"],
    ],
    ids=["pulse", "docking"],
)
def test_offline_gives_the_node_pairs_table(tmp_path: Path, args: list[str]) -> None:
    """dock evaluate --offline (the fused offline loop, no nodes) prints the table the
    lock-step node pair prints, row for row to the printed digit: the same closed loop
    (tests/graph/test_lockstep_nodes.py: the same commands) and the same metrics."""
    nodes = _evaluate(tmp_path / "nodes", *args)
    assert nodes.returncode == 0, nodes.stdout + nodes.stderr
    offline = _evaluate(tmp_path / "offline", "--offline", *args)
    assert offline.returncode == 0, offline.stdout + offline.stderr
    rows = _rows(tmp_path / "nodes")
    modes = json.loads((tmp_path / "nodes" / "evaluation.json").read_text())["runs"]
    assert len(rows) == 2 + len(modes)  # header, rule, one row per mode
    assert _rows(tmp_path / "offline") == rows
    assert not (tmp_path / "offline" / "bags").exists()
    doc = json.loads((tmp_path / "offline" / "evaluation.json").read_text())
    assert doc["offline"] is True and set(doc["runs"]) == set(modes)


@pytest.mark.parametrize(
    ("extra", "named"),
    [
        (["--step-mode", "free"], "--step-mode"),
        (["--real-time-factor", "2"], "--real-time-factor"),
        (["--sim-set", "marker_rate=5"], "marker_rate"),
        (["--scenario", "docking", "--sim-set", "stiffness=[1,1,1,1]"], "stiffness"),
    ],
)
def test_offline_refuses_what_it_does_not_use(tmp_path: Path, extra: list[str], named: str) -> None:
    """An option the offline loop does not use is one line naming it, exit 2."""
    res = _evaluate(tmp_path, "--offline", "--modes", "skyhook", *extra)
    assert res.returncode == 2, res.stdout + res.stderr
    assert named in res.stderr and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
