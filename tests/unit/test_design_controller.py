"""dock design with controller-mode candidates, end to end.

A small docking design whose candidates are controller modes (skyhook_on_off and the
controller-driven Damping 2 preset) with a searched clutch rating, lock strategy and
strategy settings: the search runs each candidate's cases through the campaign's case
API (its closed loop), and a front design's files are what its cases ran: its
``campaign.yaml``, run by ``dock campaign`` as its own process, gives the held-out
rows again, and its controller_node.yaml holds the strategy settings of the
campaign's ``controller`` key. The baseline (passive Damping 2) gets no controller
file and ``dock up --no-controller`` with its held dampers.
"""

from __future__ import annotations

import copy
import csv
import json
import subprocess
from pathlib import Path

import pytest
import yaml
from test_design import DOCK, ROOT, SMALL  # tests/unit: its small design, one place

from dock_tools.campaign.config import ConfigError
from dock_tools.design.config import parse_design

#: test_design's SMALL docking design with controller-mode candidates: 2 cases with the
#: contact refinement on, a population of 3 and the clutch rating, lock strategy and
#: strategy settings searched.
CONTROLLER = copy.deepcopy(SMALL)
CONTROLLER.update(cases=2, refine_dt_s=1e-4)
CONTROLLER["criteria"]["capture_within_s"] = 0.35
CONTROLLER["design"].update(
    population=3,
    seed=4,
    variables={
        "stiffness_gyro_x": [0.3, 5.0],
        "damper_scale_gyro_y": [0.5, 4.0],
        "mode": {"choice": ["skyhook_on_off", "passive_damping2"]},
        "lock_holding_gyro_x": [2.0, 10.0],
        "lock_strategy": {"choice": ["rate", "swing"]},
        "hold_time": [0.0, 0.5],
        "swing_lead_time": [0.0, 0.08],
    },
    cost={"lock_holding_gyro_x": 1.0},
    holdout={"cases": 2, "seed": 6},
)


def _dock(*args: str, timeout: float = 900) -> subprocess.CompletedProcess:
    return subprocess.run([*DOCK, *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def test_controller_keys_are_checked_by_name() -> None:
    bad = json.loads(json.dumps(CONTROLLER))
    bad["design"]["variables"]["lock_strategy"] = {"choice": ["rate", "spin"]}
    with pytest.raises(ConfigError, match=r"^design\.variables\.lock_strategy\.choice\[1\]:"):
        parse_design(bad)
    bad = json.loads(json.dumps(CONTROLLER))
    bad["design"]["variables"]["hold_time"] = [0.0, 9.0]
    with pytest.raises(ConfigError, match=r"^design\.variables\.hold_time\[1\]:"):
        parse_design(bad)
    bad = json.loads(json.dumps(CONTROLLER))
    bad["controller"] = {"hold_time": 0.2}
    with pytest.raises(ConfigError, match=r"^controller:"):
        parse_design(bad)


def test_a_candidate_keeps_its_own_strategy_settings_alone() -> None:
    """A swing candidate does not carry the rate strategy's hold_time (nor a rate one
    swing_lead_time): two candidates differing only by an unused setting are one."""
    from dock_tools.design.candidate import campaign_raw, key_of, values_of

    design = parse_design(CONTROLLER)
    swing = {
        "mode": "skyhook_on_off",
        "lock_strategy": "swing",
        "hold_time": 0.1,
        "swing_lead_time": 0.03,
    }
    a = values_of(design, swing)
    b = values_of(design, {**swing, "hold_time": 0.4})
    assert "hold_time" not in a and a["swing_lead_time"] == 0.03
    assert key_of(a) == key_of(b)
    raw = campaign_raw(design, a)
    assert raw["controller"]["lock_strategy"] == "swing"
    assert raw["controller"]["swing_lead_time"] == 0.03
    assert "hold_time" not in raw["controller"]
    assert raw["hardware"]["lock_holding"][0] == design.baseline["lock_holding_gyro_x"]


@pytest.fixture(scope="module")
def controller_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("ctl")
    path = tmp / "design.yaml"
    path.write_text(yaml.safe_dump(CONTROLLER))
    out = tmp / "out"
    res = _dock("design", str(path), "--out", str(out), "--no-progress", "--chunk", "2")
    assert res.returncode == 0, res.stderr
    return out


def test_controller_design_runs_end_to_end(controller_run: Path, tmp_path: Path) -> None:
    out = controller_run
    with open(out / "trials.csv") as fh:
        trials = list(csv.DictReader(fh))
    assert len(trials) == 6
    assert {t["mode"] for t in trials} <= {"skyhook_on_off", "passive_damping2"}
    for t in trials:  # every candidate ran with its clutch rating and strategy
        assert 2.0 <= float(t["lock_holding_gyro_x"]) <= 10.0
        assert t["lock_strategy"] in ("rate", "swing")
    rows = [json.loads(line) for line in (out / "evaluations.jsonl").read_text().splitlines()]
    assert len(rows) == len({(r["candidate"], r["case_id"]) for r in rows})
    assert all(r["status"] == "ok" for r in rows), [r["status"] for r in rows]
    assert all(r["first_contact_s"] > 0.0 for r in rows)  # the contact metrics came through
    # the candidates differ: the search saw passes and failures
    assert 0 < sum(r["pass"] for r in rows) < len(rows)

    summary = json.loads((out / "summary.json").read_text())
    rec = summary["recommended"]
    assert rec["values"]["mode"] in ("skyhook_on_off", "passive_damping2")
    files = rec["files"]
    ctl = yaml.safe_load(Path(files["controller_params"]).read_text())
    params = ctl["controller_node"]["ros__parameters"]
    assert params["mode"] == rec["values"]["mode"]
    assert params["lock_strategy"] == rec["values"]["lock_strategy"]
    campaign = yaml.safe_load(Path(files["campaign"]).read_text())
    for k, v in campaign["controller"].items():
        assert params[k] == v, k
    assert campaign["hardware"]["lock_holding"][0] == rec["values"]["lock_holding_gyro_x"]
    assert f"--controller-params {files['controller_params']}" in rec["dock_up"]

    # the design's held-out rows are the rows its campaign config gives as a campaign
    res = _dock(
        "campaign",
        files["campaign"],
        "--out",
        str(tmp_path / "c"),
        "--json",
        "--no-plots",
        "--no-progress",
    )
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["success"]["rate"] == rec["success_rate"]
    held = [json.loads(line) for line in (out / "holdout.jsonl").read_text().splitlines()]
    mine = sorted(
        (r for r in held if r["candidate"] == json.dumps(rec["values"], sort_keys=True)),
        key=lambda r: r["case_id"],
    )
    again = sorted(
        (json.loads(line) for line in (tmp_path / "c" / "cases.jsonl").read_text().splitlines()),
        key=lambda r: r["case_id"],
    )
    assert [r["margin_min"] for r in mine] == [r["margin_min"] for r in again]
    assert [r["peak_base_rate_rad_s"] for r in mine] == [r["peak_base_rate_rad_s"] for r in again]

    # the passive baseline: no controller file, dock up without a controller
    base = summary["baseline"]
    assert "controller_params" not in base["files"]
    assert base["dock_up"].endswith("--no-controller")
    sim = yaml.safe_load(Path(base["files"]["sim_params"]).read_text())
    from dock_common import paper_tables as P

    assert sim["sim_node"]["ros__parameters"]["damping"] == pytest.approx(list(P.DAMPING_2))


def test_controller_design_on_dask_gives_the_same_front(
    controller_run: Path, tmp_path: Path
) -> None:
    path = tmp_path / "design.yaml"
    path.write_text(yaml.safe_dump(CONTROLLER))
    out = tmp_path / "dask"
    res = _dock(
        "design", str(path), "--out", str(out), "--no-progress", "--engine", "dask", "--chunk", "3"
    )
    assert res.returncode == 0, res.stderr
    for name in ("front.csv", "trials.csv"):
        assert (out / name).read_text() == (controller_run / name).read_text(), name
