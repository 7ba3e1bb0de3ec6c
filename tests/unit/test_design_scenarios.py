"""dock design takes every campaign scenario: it builds on the campaign's case API.

A design config is a campaign config plus ``design:``, and every candidate runs as a
campaign config through dock_tools.campaign.cases; so the campaign scenarios of the
registry (pulse, unidirectional, wrench_csv, docking) are the design's. Checked here:
each parses with the modes it can choose (the load scenarios: the passive damping sets,
as the pulse design), and a small wrench_csv design runs end to end through the local
pool, its candidates' cases being the campaign's and its worst held-out case replaying
alone with the same numbers.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from dock_tools.campaign.config import SCENARIOS, ConfigError
from dock_tools.design.config import parse_design

ROOT = Path(__file__).resolve().parents[2]
DOCK = [sys.executable, "-m", "dock_tools.cli"]
WRENCH = ROOT / "docs" / "campaigns" / "contact-wrench.csv"

DESIGN = {
    "population": 2,
    "generations": 1,
    "seed": 3,
    "variables": {
        "stiffness_gyro_y": [3.0, 20.0],
        "damper_scale_gyro_y": [0.5, 4.0],
        "mode": {"choice": ["damping1", "damping2"]},
    },
    "objectives": ["success_rate", "margin_min", "cost"],
    "cost": {"damper_scale_gyro_y": 1.0},
    "holdout": {"cases": 3, "seed": 6},
    "verify": 1,
}
#: campaign scenario -> its keys and dispersions of a small design
ENVELOPES: dict[str, dict[str, Any]] = {
    "pulse": {"dispersions": {"mode": "damping2", "load_start_s": {"uniform": [0.0, 0.02]}}},
    "unidirectional": {
        "dispersions": {
            "mode": "damping2",
            "axis": {"choice": ["fx", "my"]},
            "pulse_magnitude": {"uniform": [50.0, 150.0]},
        }
    },
    "wrench_csv": {
        "file": str(WRENCH),
        "dispersions": {
            "mode": "damping2",
            "wrench_scale": {"uniform": [0.5, 2.0]},
            "wrench_time_scale": {"uniform": [0.5, 2.0]},
        },
    },
    "docking": {"refine_dt_s": 0.0, "approach_time_s": 0.05, "dispersions": {"mode": "damping2"}},
}


def _design(scenario: str, **design: Any) -> dict[str, Any]:
    return {
        "scenario": scenario,
        "cases": 3,
        "seed": 5,
        "duration_s": 0.5,
        "rtol": 1e-6,
        "atol": 1e-8,
        **json.loads(json.dumps(ENVELOPES[scenario])),
        "criteria": {"capture_within_s": 0.5},
        "design": {**DESIGN, **design},
    }


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_every_campaign_scenario_is_a_design_envelope(scenario: str) -> None:
    design = parse_design(_design(scenario))
    assert design.campaign.scenario == scenario
    assert design.baseline["mode"] == "damping2"
    if scenario != "docking":  # a load scenario chooses among the damping sets
        with pytest.raises(ConfigError, match=r"^design\.variables\.mode\.choice\[1\]: "):
            parse_design(
                _design(scenario, variables={"mode": {"choice": ["damping2", "skyhook_on_off"]}})
            )


def test_wrench_csv_design_end_to_end(tmp_path: Path) -> None:
    data = _design("wrench_csv")
    data["file"] = "series.csv"  # relative to the config's folder, as in a campaign
    (tmp_path / "series.csv").write_bytes(WRENCH.read_bytes())
    path = tmp_path / "design.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    cmd = [*DOCK, "design", str(path), "--out", str(out), "--no-progress"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    summary = json.loads((out / "summary.json").read_text())
    for entry in ("baseline", "recommended"):
        e = summary[entry]
        assert 0.0 <= e["wilson_low"] <= e["success_rate"] <= e["wilson_high"] <= 1.0
    # a front design's campaign config is a wrench_csv campaign of the same series
    d = summary["recommended"]
    camp = yaml.safe_load(Path(d["files"]["campaign"]).read_text())
    assert camp["scenario"] == "wrench_csv"
    assert camp["file"] == str((tmp_path / "series.csv").resolve())
    # its worst held-out case replays alone with the same numbers
    replay = d["replay_worst_case"].split()
    res = subprocess.run(
        [*DOCK, *replay[1:]], capture_output=True, text=True, timeout=300, cwd=ROOT
    )
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["matches_campaign_table"] is True
