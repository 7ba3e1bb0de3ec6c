"""dock evaluate end to end through the real nodes (sim_node, controller_node, recorder),
and dock report on a bag the real recorder wrote agreeing with dock evaluate's analysis.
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
