"""dock design: config checks, the same front through the pool and through Dask, a
killed design that resumes to the same front, and the files a front design gets.

Small: short docking cases (0.45 s, no contact refinement), a population of 4 over 2
generations and 3 design cases; the engines are real (a spawned process pool, a Dask
LocalCluster with two worker processes), the kill is a real SIGKILL of a real
``dock design`` process group.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from dock_tools.campaign.config import ConfigError
from dock_tools.design.config import parse_design

ROOT = Path(__file__).resolve().parents[2]
DOCK = [sys.executable, "-m", "dock_tools.cli"]

SMALL = {
    "scenario": "docking",
    "cases": 3,
    "seed": 5,
    "duration_s": 0.45,
    "rtol": 1e-6,
    "atol": 1e-8,
    "refine_dt_s": 0.0,
    "approach_time_s": 0.05,
    "dispersions": {
        "mode": "damping2",
        "approach_speed_m_s": {"uniform": [0.3, 1.2]},
        "lateral_offset_m": {"uniform": [0.0, 0.12]},
    },
    "criteria": {"capture_within_s": 0.4, "peak_base_rate_rad_s": 0.004},
    "design": {
        "population": 4,
        "generations": 2,
        "seed": 3,
        "variables": {
            "stiffness_gyro_x": [0.3, 5.0],
            "stiffness_gyro_y": [3.0, 20.0],
            "damper_scale_gyro_x": [0.5, 4.0],
            "mode": {"choice": ["damping1", "damping2"]},
        },
        "objectives": ["success_rate", "margin_min", "cost"],
        "cost": {"damper_scale_gyro_x": 1.0},
        "holdout": {"cases": 4, "seed": 6},
        "verify": 1,
    },
}


def _write(tmp_path: Path, data: dict, name: str = "design.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def _dock(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([*DOCK, *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def _front(out: Path) -> list[dict[str, str]]:
    with open(out / "front.csv") as fh:
        return list(csv.DictReader(fh))


def _with(path: str, value) -> dict:
    """SMALL with ``path`` (dotted) set to ``value`` (None: removed)."""
    data = json.loads(json.dumps(SMALL))
    *head, last = path.split(".")
    node = data
    for k in head:
        node = node[k]
    if value is None:
        node.pop(last)
    else:
        node[last] = value
    return data


@pytest.mark.parametrize(
    ("path", "value", "key"),
    [
        ("design.variables.stiffness_gyro_x", [0.3, 500.0], "design.variables.stiffness_gyro_x[1]"),
        ("design.variables.spring_x", [1.0, 2.0], "design.variables.spring_x"),
        (
            "design.variables.lock_holding_gyro_x",
            [1.0, 9.0],
            "design.variables.lock_holding_gyro_x",
        ),
        (
            "design.variables.mode",
            {"choice": ["damping2", "warp"]},
            "design.variables.mode.choice[1]",
        ),
        ("design.objectives", ["cost"], "design.objectives"),
        ("design.objectives", ["success_rate", "speed"], "design.objectives[1]"),
        ("design.cost", {"mode": 1.0}, "design.cost.mode"),
        ("design.population", 1, "design.population"),
        ("design.holdout", {"cases": 10, "seed": 5}, "design.holdout.seed"),
        ("design.colour", 3, "design.colour"),
        ("dispersions.mode", {"choice": ["damping1", "damping2"]}, "dispersions.mode"),
        ("criteria.peak_base_rate_rad_s", -1.0, "criteria.peak_base_rate_rad_s"),
        ("design", None, "design"),
        # a controller candidate with the contact refinement off (SMALL: refine_dt_s 0)
        ("design.variables.mode", {"choice": ["damping2", "skyhook_on_off"]}, "refine_dt_s"),
    ],
)
def test_bad_design_config_names_the_key(path: str, value, key: str) -> None:
    with pytest.raises(ConfigError) as err:
        parse_design(_with(path, value))
    assert str(err.value).startswith(key + ":"), str(err.value)


def _yaml_text(data: dict) -> str:
    return yaml.safe_dump(data)


@pytest.mark.parametrize(
    ("text", "prefix"),
    [
        (
            _yaml_text(_with("design.variables.damper_scale_gyro_z", [0.0, 2.0])),
            "design.variables.damper_scale_gyro_z[0]:",
        ),
        (
            _yaml_text(_with("design.variables.lock_strategy", "rate")),
            "design.variables.lock_strategy:",
        ),
        (_yaml_text({**SMALL, "controller": {"hold_time": 0.2}}), "controller:"),
        (_yaml_text(_with("design", None)), "design:"),
        (
            _yaml_text(_with("dispersions.approach_speed_m_s", {"uniform": [2.0, 1.0]})),
            "dispersions.approach_speed_m_s.uniform:",
        ),
        (_yaml_text(_with("design.holdout", {"cases": 0})), "design.holdout.cases:"),
        ("scenario: docking\ndesign: [1, 2\n", "{path}: not valid YAML"),
    ],
    ids=["bounds", "unused", "controller", "no-design", "campaign-key", "holdout", "yaml"],
)
def test_bad_config_cli_is_one_line_exit_2(tmp_path: Path, text: str, prefix: str) -> None:
    path = tmp_path / "design.yaml"
    path.write_text(text)
    res = _dock("design", str(path), "--out", str(tmp_path / "out"))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    assert lines[0].startswith("dock design: error: " + prefix.format(path=path)), lines[0]
    assert not (tmp_path / "out").exists(), "nothing runs (or is written) on a bad config"


def test_resume_with_another_config_is_one_line(tmp_path: Path) -> None:
    """A folder holds one design: another config there names the first key that differs."""
    from dock_tools.design.run import open_folder

    out = tmp_path / "out"
    open_folder(parse_design(SMALL), out)
    before = sorted(p.name for p in out.iterdir())
    res = _dock("design", str(_write(tmp_path, _with("seed", 9))), "--out", str(out))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    assert lines[0].startswith("dock design: error: seed: differs from the design already in")
    assert sorted(p.name for p in out.iterdir()) == before


@pytest.fixture(scope="module")
def pool_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """SMALL designed once on the local pool (chunks of 2)."""
    tmp = tmp_path_factory.mktemp("pool")
    out = tmp / "pool"
    res = _dock(
        "design", str(_write(tmp, SMALL)), "--out", str(out), "--no-progress", "--chunk", "2"
    )
    assert res.returncode == 0, res.stderr
    return out


def test_pool_and_dask_give_the_same_front(pool_run: Path, tmp_path: Path) -> None:
    dask = tmp_path / "dask"
    res = _dock(
        "design",
        str(_write(tmp_path, SMALL)),
        "--out",
        str(dask),
        "--no-progress",
        "--engine",
        "dask",
        "--chunk",
        "3",
    )
    assert res.returncode == 0, res.stderr
    assert _front(pool_run) == _front(dask)
    assert (pool_run / "trials.csv").read_text() == (dask / "trials.csv").read_text()


def test_front_designs_get_the_files_and_replay(pool_run: Path, tmp_path: Path) -> None:
    assert (pool_run / "front.png").stat().st_size > 10_000
    summary = json.loads((pool_run / "summary.json").read_text())
    for entry in ("baseline", "recommended"):
        e = summary[entry]
        assert 0.0 <= e["wilson_low"] <= e["success_rate"] <= e["wilson_high"] <= 1.0
        assert e["limiting_criterion"] in (None, "capture", "base_rate", "joint_limit")
    # every front design gets the files the rest of the suite takes
    from dock_sim.description import read_mechanism

    for e in summary["front"]:
        d = pool_run / "designs" / e["name"]
        assert (d / "sim_node.yaml").exists() and (d / "campaign.yaml").exists()
        mech = read_mechanism(d / "mechanism.urdf")
        assert mech.stiffness[0] == pytest.approx(e["values"]["stiffness_gyro_x"])
    # the recommended design's worst held-out case replays alone with the same numbers
    cmd = summary["recommended"]["replay_worst_case"].split()
    assert cmd[:2] == ["dock", "simulate"]
    res = _dock(*cmd[1:])
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["matches_campaign_table"] is True
    # and its campaign config runs as a campaign: the held-out success rate again
    res = _dock(
        "campaign",
        summary["recommended"]["files"]["campaign"],
        "--out",
        str(tmp_path / "c"),
        "--json",
        "--no-plots",
        "--no-progress",
    )
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["success"]["rate"] == summary["recommended"]["success_rate"]


def test_killed_design_resumes_to_the_same_front(pool_run: Path, tmp_path: Path, spawn) -> None:
    """Killed half way (one worker, chunks of 1) and resumed: the front and trials of the
    uninterrupted design (pool_run; the front does not depend on the engine or the chunk
    size, test_pool_and_dask_give_the_same_front)."""
    path = _write(tmp_path, SMALL)
    out = tmp_path / "run"
    args = ["design", str(path), "--out", str(out), "--workers", "1", "--chunk", "1"]
    proc = spawn([*DOCK, *args, "--no-progress"], cwd=ROOT)
    rows = out / "evaluations.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if rows.exists() and rows.read_bytes().count(b"\n") >= 8:
            break
        assert proc.poll() is None, proc.describe()
        time.sleep(0.05)
    else:
        raise AssertionError("no run finished in time\n" + proc.describe())
    os.killpg(proc.pid, signal.SIGKILL)
    proc.popen.wait(timeout=10)
    kept = rows.read_bytes()
    assert not (out / "front.csv").exists(), "the kill must land half way"

    res = _dock(*args, "--no-progress")
    assert res.returncode == 0, res.stderr
    assert rows.read_bytes().startswith(kept[: kept.rfind(b"\n") + 1])
    assert _front(out) == _front(pool_run)
    assert (out / "trials.csv").read_text() == (pool_run / "trials.csv").read_text()


def test_hardware_key_is_the_stiffness_set_it_names() -> None:
    """A campaign's hardware.stiffness equal to Table 4's springs runs the very case
    that stiffness_set: min_fitness runs (two paths to the same plant), and a damper
    twice the paper's in Damping 2 is the same case as Damping 2 with +100 % tolerance."""
    from dock_common import paper_tables as P
    from dock_tools.campaign.cases import run_case
    from dock_tools.campaign.config import parse_config

    pulse = {
        "scenario": "pulse",
        "cases": 1,
        "duration_s": 1.5,
        "rtol": 1e-8,
        "atol": 1e-10,
        "criteria": {"capture_within_s": None},
    }
    by_set = run_case(parse_config({**pulse, "dispersions": {"stiffness_set": "min_fitness"}}), 0)
    by_hw = run_case(
        parse_config({**pulse, "hardware": {"stiffness": P.STIFFNESS_MIN_FITNESS.tolist()}}), 0
    )
    assert by_set["peak_x4_rad"] == by_hw["peak_x4_rad"]
    assert by_set["peak_base_rate_rad_s"] == by_hw["peak_base_rate_rad_s"]
    scaled = run_case(parse_config({**pulse, "hardware": {"damper_scale": [2.0] * 4}}), 0)
    tol = run_case(parse_config({**pulse, "dispersions": {"damper_tolerance": 1.0}}), 0)
    assert scaled["peak_x5_rad"] == pytest.approx(tol["peak_x5_rad"], rel=1e-12)
    assert scaled["peak_x5_rad"] != by_set["peak_x5_rad"]


def test_passive_modes_refuse_lock_and_controller_keys() -> None:
    from dock_tools.campaign.config import parse_config

    base = {"scenario": "docking", "cases": 1, "dispersions": {"mode": "damping2"}}
    with pytest.raises(ConfigError, match=r"^hardware\.lock_holding: mode 'damping2'"):
        parse_config({**base, "hardware": {"lock_holding": [5.0, 5.0, 5.0, 100.0]}})
    with pytest.raises(ConfigError, match=r"^controller\.hold_time: mode 'damping2'"):
        parse_config({**base, "controller": {"hold_time": 0.1}})
    ctl = {**base, "dispersions": {"mode": "skyhook_on_off"}}
    with pytest.raises(ConfigError, match=r"^controller\.hold_time:"):
        parse_config({**ctl, "controller": {"hold_time": -1.0}})
    with pytest.raises(ConfigError, match=r"^hardware\.damper_scale\[2\]:"):
        parse_config({**ctl, "hardware": {"damper_scale": [1.0, 1.0, 0.0, 1.0]}})
