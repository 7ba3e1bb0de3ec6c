"""Every scenario of the registry through the campaign path, open loop and closed loop.

For each registered scenario (dock_sim.scenarios.names()) a one-case campaign of the
same collision runs through the campaign's case API (dock_tools.campaign.cases.run_case,
what every engine's worker runs), in a passive mode and in a controller mode, and its
row is compared with ``dock simulate`` of the same case, run as a real process: the
peaks it prints, the base rate and rest time of the trajectory it writes (read back
from its CSV here), and ``dock simulate --controller``'s dock evaluate metrics. A
scenario registered without a campaign (REGISTRY_SCENARIOS) or without a case here
fails :func:`test_every_registered_scenario_has_a_campaign`.

The new campaign scenarios (unidirectional, wrench_csv) also run whole through
``dock campaign`` on the local pool and on Dask (the same table), resume, and replay
one case alone with ``dock simulate --campaign``.
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from dock_sim import scenarios
from dock_tools.campaign.config import REGISTRY_SCENARIOS, ConfigError, parse_config

ROOT = Path(__file__).resolve().parents[2]
DOCK = [sys.executable, "-m", "dock_tools.cli"]
WRENCH = ROOT / "docs" / "campaigns" / "contact-wrench.csv"
DURATION = 1.5  # s of each open-loop load case (the docking: DOCKING_DURATION)
DOCKING_DURATION = 1.0
#: a controller that captures (locks engaged, joints at rest) every case within 3 s
CONTROLLER, STRATEGY, CONTROLLER_DURATION = "lyapunov", "swing", 3.0

_F, _M = (60.0, -120.0, 80.0), (-90.0, 40.0, 110.0)


def _norm(v: tuple[float, ...]) -> float:
    return float(np.linalg.norm(v))


#: registered scenario -> (campaign config without mode, dock simulate's scenario options)
CASES: dict[str, tuple[dict[str, Any], list[str]]] = {
    "pulse_6d": (
        {
            "scenario": "pulse",
            "dispersions": {
                "pulse_force_n": 150.0 * math.sqrt(3.0),
                "pulse_torque_nm": 150.0 * math.sqrt(3.0),
                "pulse_duration_s": 0.02,
                "load_start_s": 0.013,
            },
        },
        ["--scenario", "pulse_6d", "--magnitude", "150", "--pulse", "0.02", "--start", "0.013"],
    ),
    "custom": (
        {
            "scenario": "pulse",
            "dispersions": {
                "pulse_force_n": _norm(_F),
                "force_direction": {"cone_rad": 0.0, "axis": list(_F)},
                "pulse_torque_nm": _norm(_M),
                "torque_direction": {"cone_rad": 0.0, "axis": list(_M)},
                "load_start_s": 0.02,
            },
        },
        ["--scenario", "custom", "--force", *map(str, _F), "--torque", *map(str, _M)]
        + ["--start", "0.02"],
    ),
    "unidirectional": (
        {
            "scenario": "unidirectional",
            "dispersions": {
                "axis": "mx",
                "pulse_magnitude": -80.0,
                "pulse_duration_s": 0.015,
                "load_start_s": 0.021,
            },
        },
        ["--scenario", "unidirectional", "--axis", "mx", "--magnitude", "-80", "--pulse", "0.015"]
        + ["--start", "0.021"],
    ),
    "wrench_csv": (
        {"scenario": "wrench_csv", "file": str(WRENCH), "dispersions": {"load_start_s": 0.017}},
        ["--scenario", "wrench_csv", "--file", str(WRENCH), "--start", "0.017"],
    ),
    "docking": ({"scenario": "docking", "dispersions": {}}, ["--scenario", "docking"]),
}


def _dock(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([*DOCK, *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def _config(name: str, mode: str) -> tuple[Any, list[str], float]:
    """The one-case campaign of registered scenario ``name`` in ``mode``, dock simulate's
    options of the same case, and the duration."""
    base, options = CASES[name]
    docking = base["scenario"] == "docking"
    duration = DOCKING_DURATION if docking else DURATION
    data = json.loads(json.dumps(base))
    if mode == CONTROLLER:
        duration = CONTROLLER_DURATION
        data["controller"] = {"lock_strategy": STRATEGY}
    data.update(cases=1, seed=3, duration_s=duration)
    data["dispersions"].update(mode=mode, sensor_noise_seed=0)
    data["criteria"] = {"capture_within_s": duration}
    return parse_config(data), options, duration


def _origin(options: list[str]) -> float:
    return float(options[options.index("--start") + 1]) if "--start" in options else 0.0


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    with open(path) as fh:
        rows = list(csv.reader(fh))
    data = np.array(rows[1:], dtype=float)
    return {c: data[:, i] for i, c in enumerate(rows[0])}


@pytest.mark.parametrize("name", scenarios.names())
def test_every_registered_scenario_has_a_campaign(name: str) -> None:
    assert name in REGISTRY_SCENARIOS, f"{name}: registered, but no campaign scenario runs it"
    assert name in CASES, f"{name}: registered, but this test has no campaign case of it"
    config, _, _ = _config(name, "damping2")
    assert config.scenario == REGISTRY_SCENARIOS[name]


@pytest.mark.parametrize("name", scenarios.names())
def test_passive_case_is_dock_simulate(name: str, tmp_path: Path) -> None:
    """Open loop: the campaign row is ``dock simulate``'s run of the same collision."""
    from dock_tools.campaign.cases import run_case

    config, options, duration = _config(name, "damping2")
    row = run_case(config, 0)
    assert row["status"] == "ok", row["status"]
    out = tmp_path / "traj.csv"
    # Damping 2: a docking's mode (Table 9), a load's damping set
    damping = ["--mode" if config.scenario == "docking" else "--damping-set", "damping2"]
    res = _dock("simulate", *options, *damping, "--duration", str(duration), "--output", str(out))
    assert res.returncode == 0, res.stderr
    ref = json.loads(res.stdout)
    # the same integration; a docking case builds the default geometry from offset and
    # speed (equal to a few ulp, test_campaign), which the adaptive steps through the
    # contact at rtol 1e-8 carry to about 1e-6 of the peaks
    rel = 1e-5 if config.scenario == "docking" else 1e-9
    peaks = [row[c] for c in ("peak_x4_rad", "peak_x5_rad", "peak_x6_rad", "peak_x10_m")]
    assert peaks == pytest.approx([ref[f"peak_{j}"] for j in ("x4", "x5", "x6", "x10")], rel=rel)
    assert max(peaks) > 0.0  # the load moved the joints
    traj = _read_csv(out)  # the trajectory dock simulate wrote, read back here
    w = np.linalg.norm(np.column_stack([traj["y1"], traj["y2"], traj["y3"]]), axis=1)
    assert row["peak_base_rate_rad_s"] == pytest.approx(w.max(), rel=rel)
    if config.scenario == "docking":
        assert row["first_contact_s"] == pytest.approx(ref["first_contact_s"], rel=rel)
        assert row["peak_contact_force_n"] == pytest.approx(ref["peak_contact_force_n"], rel=rel)
        return
    # the rest time of dock simulate's trajectory (dock_sim.response_times' definition),
    # counted from the load's start
    from dock_sim.response_times import rest_time

    rates = np.column_stack([traj["y4"], traj["y5"], traj["y6"], traj["y10"]])
    rest = rest_time(traj["t"], rates)
    if rest is None:
        assert row["rest_time_s"] is None
    else:
        assert row["rest_time_s"] == pytest.approx(max(rest - _origin(options), 0.0), abs=1e-9)
    assert row["capture_time_s"] == row["rest_time_s"] and row["lock_time_s"] is None


@pytest.mark.parametrize("name", scenarios.names())
def test_controller_case_is_dock_simulate_controller(name: str) -> None:
    """Closed loop: the campaign row is ``dock simulate --controller``'s run."""
    from dock_tools.campaign.cases import run_case

    config, options, duration = _config(name, CONTROLLER)
    row = run_case(config, 0)
    assert row["status"] == "ok", row["status"]
    res = _dock(
        "simulate", *options, "--controller", CONTROLLER, "--set", f"lock_strategy={STRATEGY}",
        "--duration", str(duration),
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    ref = json.loads(res.stdout.strip().splitlines()[-1])
    assert ref["rest_s"] is not None and ref["capture_s"] is not None, "captured in the run"
    peaks = [row[c] for c in ("peak_x4_rad", "peak_x5_rad", "peak_x6_rad", "peak_x10_m")]
    assert peaks == pytest.approx(ref["integrator_peaks"], rel=1e-9)
    assert row["peak_base_rate_rad_s"] == pytest.approx(ref["base_peak_rate"], rel=1e-9)
    # dock evaluate counts from the 10 ms period of the collision; the campaign from the
    # first contact (docking) or the load's start, in every mode
    origin = ref["contact"]["first_contact_s"] if config.scenario == "docking" else _origin(options)
    shift = ref["collision_time_s"] - origin
    for col, key in (("rest_time_s", "rest_s"), ("lock_time_s", "capture_s")):
        assert row[col] == pytest.approx(max(ref[key] + shift, 0.0), abs=1e-12)
    assert row["capture_time_s"] == max(row["rest_time_s"], row["lock_time_s"])
    assert row["pass_capture"] is True


def _write_config(tmp_path: Path, data: dict[str, Any], name: str) -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def test_wrench_csv_campaign_on_pool_and_dask(tmp_path: Path) -> None:
    """A dispersed wrench_csv campaign: the same table on the local pool and on Dask; a
    scaled case is ``dock simulate`` of the series scaled in its file; a case replays
    alone; a changed file is refused on resume."""
    series = tmp_path / "series.csv"
    series.write_bytes(WRENCH.read_bytes())
    data = {
        "scenario": "wrench_csv",
        "file": "series.csv",  # relative to the config's folder
        "cases": 6,
        "seed": 4,
        "duration_s": 1.0,
        "rtol": 1e-6,
        "atol": 1e-8,
        "dispersions": {
            "mode": {"choice": ["table3", "damping2"]},
            "wrench_scale": {"uniform": [0.5, 2.0]},
            "wrench_time_scale": {"uniform": [0.5, 2.0]},
            "load_start_s": {"uniform": [0.0, 0.05]},
        },
        "criteria": {"capture_within_s": 1.0},
    }
    path = _write_config(tmp_path, data, "w.yaml")
    tables = []
    for engine in ("local", "dask"):
        out = tmp_path / engine
        res = _dock(
            "campaign", str(path), "--out", str(out), "--no-plots", "--no-progress",
            "--engine", engine, "--json",
        )  # fmt: skip
        assert res.returncode == 0, res.stderr
        tables.append((out / "cases.csv").read_text())
    assert tables[0] == tables[1]
    rows = list(csv.DictReader(tables[0].splitlines()))
    assert len(rows) == 6 and all(r["status"] == "ok" for r in rows)
    assert len({r["wrench_scale"] for r in rows}) == 6
    # case 0 is dock simulate of the series scaled in a file of its own
    r = rows[0]
    a, ts, start = float(r["wrench_scale"]), float(r["wrench_time_scale"]), float(r["load_start_s"])
    with open(WRENCH) as fh:
        raw = list(csv.reader(fh))
    scaled = tmp_path / "scaled.csv"
    with open(scaled, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(raw[0])
        for line in raw[1:]:
            v = [float(x) for x in line]
            w.writerow([repr(v[0] * ts), *(repr(x * a) for x in v[1:])])
    damping = r["mode"]
    res = _dock(
        "simulate", "--scenario", "wrench_csv", "--file", str(scaled), "--start", repr(start),
        "--damping-set", damping, "--duration", "1.0", "--rtol", "1e-6", "--atol", "1e-8",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    ref = json.loads(res.stdout)
    assert float(r["peak_x4_rad"]) == pytest.approx(ref["peak_x4"], rel=1e-6)
    assert float(r["peak_x10_m"]) == pytest.approx(ref["peak_x10"], rel=1e-6)
    # any case replays alone with the same numbers
    res = _dock("simulate", "--campaign", str(tmp_path / "local"), "--case", "5")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["matches_campaign_table"] is True
    # the series changed: a resume and a replay refuse it, naming file_sha256
    series.write_text(WRENCH.read_text().replace("150.000", "151.000"))
    res = _dock("campaign", str(path), "--out", str(tmp_path / "local"), "--no-progress")
    assert res.returncode == 2
    assert res.stderr.strip().count("\n") == 0 and "file_sha256" in res.stderr, res.stderr
    res = _dock("simulate", "--campaign", str(tmp_path / "local"), "--case", "5")
    assert res.returncode == 2 and "file_sha256" in res.stderr, res.stderr


def test_unidirectional_example_runs_as_a_campaign(tmp_path: Path) -> None:
    """``dock campaign`` of docs/campaigns/unidirectional.yaml, cut to 12 cases of 0.5 s:
    every case runs and the axes drawn cover several of the six."""
    src = yaml.safe_load((ROOT / "docs" / "campaigns" / "unidirectional.yaml").read_text())
    src.update(cases=12, duration_s=0.5, criteria={"capture_within_s": 0.5})
    path = _write_config(tmp_path, src, "u.yaml")
    out = tmp_path / "u"
    res = _dock("campaign", str(path), "--out", str(out), "--no-plots", "--no-progress", "--json")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["cases_done"] == 12 and summary["errors"] == 0
    with open(out / "cases.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len({r["axis"] for r in rows}) >= 3
    assert all(0.0 <= float(r["load_start_s"]) <= 0.05 for r in rows)


@pytest.mark.parametrize(
    ("patch", "key"),
    [
        ({"scenario": "custom"}, "scenario"),  # registered; drawn by scenario: pulse
        (
            {"scenario": "unidirectional", "dispersions": {"axis": "fw"}},
            "dispersions.axis.choice[0]",
        ),
        (
            {"scenario": "unidirectional", "dispersions": {"pulse_magnitude": 2e4}},
            "dispersions.pulse_magnitude",
        ),
        (
            {"scenario": "unidirectional", "dispersions": {"pulse_force_n": 100.0}},
            "dispersions.pulse_force_n",
        ),
        ({"scenario": "unidirectional", "file": str(WRENCH)}, "file"),
        ({"scenario": "pulse", "file": str(WRENCH)}, "file"),
        ({"scenario": "pulse", "dispersions": {"load_start_s": 2.0}}, "dispersions.load_start_s"),
        ({"scenario": "wrench_csv"}, "file"),
        ({"scenario": "wrench_csv", "file": "/nonexistent/w.csv"}, "file"),
        (
            {"scenario": "wrench_csv", "file": str(WRENCH), "dispersions": {"wrench_scale": 90.0}},
            "dispersions.wrench_scale",
        ),
        (
            {
                "scenario": "wrench_csv",
                "file": str(WRENCH),
                "dispersions": {"wrench_time_scale": 0.0},
            },
            "dispersions.wrench_time_scale",
        ),
        (
            {"scenario": "wrench_csv", "file": str(WRENCH), "file_sha256": "0" * 64},
            "file_sha256",
        ),
        (
            {"scenario": "wrench_csv", "file": str(WRENCH), "dispersions": {"axis": "fx"}},
            "dispersions.axis",
        ),
    ],
)
def test_bad_scenario_config_names_the_key(patch: dict, key: str) -> None:
    data = {"cases": 2, "duration_s": 1.0, "criteria": {"capture_within_s": 1.0}, **patch}
    with pytest.raises(ConfigError) as err:
        parse_config(data)
    assert str(err.value).startswith(key + ":"), str(err.value)
    assert "\n" not in str(err.value)


def test_bad_wrench_file_cli_is_one_line_exit_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("t,Fx,Fy,Fz,Mx,My,Mz\n0,0,0,0,0,0,0\n0.01,1,2,x,0,0,0\n")
    path = _write_config(
        tmp_path, {"scenario": "wrench_csv", "file": "bad.csv", "cases": 2}, "bad.yaml"
    )
    res = _dock("campaign", str(path), "--out", str(tmp_path / "o"), "--no-progress")
    assert res.returncode == 2
    assert res.stderr.strip().count("\n") == 0, res.stderr
    assert "file:" in res.stderr and "line 3" in res.stderr, res.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "path", sorted((ROOT / "docs" / "campaigns").glob("*.yaml")), ids=lambda p: p.name
)
def test_example_configs_are_valid(path: Path) -> None:
    """Every shipped example (docs/campaigns/*.yaml) passes the checks as shipped."""
    from dock_tools.campaign.config import load_config
    from dock_tools.design.config import load_design

    if "design" in yaml.safe_load(path.read_text()):
        assert load_design(path).campaign.cases >= 1
    else:
        assert load_config(path).cases >= 1
