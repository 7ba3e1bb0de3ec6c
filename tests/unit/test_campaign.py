"""dock campaign: config checks, seeded cases, engines agree exactly, kill and resume.

Small and fast: short pulse and docking cases; the engines are real (a spawned process
pool, a Dask LocalCluster with two worker processes), the kill is a real SIGKILL of a
real ``dock campaign`` process group.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from dock_tools.campaign.config import ConfigError, draw_case, parse_config
from dock_tools.campaign.store import TABLE_FILE

ROOT = Path(__file__).resolve().parents[2]
DOCK = [sys.executable, "-m", "dock_tools.cli"]

PULSE = {
    "scenario": "pulse",
    "cases": 40,
    "seed": 11,
    "duration_s": 1.5,
    "sample_s": 0.01,
    "rtol": 1e-6,
    "atol": 1e-8,
    "dispersions": {
        "mode": {"choice": ["table3", "damping2"]},
        "pulse_force_n": {"uniform": [50.0, 400.0]},
        "force_direction": {"cone_rad": 0.6},
        "pulse_torque_nm": {"uniform": [50.0, 400.0]},
        "pulse_duration_s": {"uniform": [0.005, 0.02]},
        "spring_tolerance": {"uniform": [-0.1, 0.1]},
    },
    "criteria": {"capture_within_s": None, "peak_base_rate_rad_s": 0.1},
}
DOCKING_SHORT = {
    "scenario": "docking",
    "cases": 30,
    "seed": 5,
    "duration_s": 0.45,
    "rtol": 1e-6,
    "atol": 1e-8,
    "refine_dt_s": 0.0,
    "approach_time_s": 0.05,
    "dispersions": {
        "approach_speed_m_s": {"uniform": [0.3, 1.2]},
        "lateral_offset_m": {"uniform": [0.0, 0.12]},
    },
    "criteria": {"capture_within_s": 0.4},
}


def _write(tmp_path: Path, config: dict, name: str = "c.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(config))
    return path


def _dock(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([*DOCK, *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT)


# ------------------------------------------------------------------ config
@pytest.mark.parametrize(
    ("patch", "key"),
    [
        ({"colour": "red"}, "colour"),
        ({"cases": -5}, "cases"),
        ({"cases": 0}, "cases"),
        (
            {"dispersions": {"pulse_force_n": {"uniform": [200.0, 100.0]}}},
            "dispersions.pulse_force_n.uniform",
        ),
        (
            {"dispersions": {"pulse_force_n": {"uniform": [100.0, 100.0]}}},
            "dispersions.pulse_force_n.uniform",
        ),
        (
            {"dispersions": {"pulse_force_n": {"uniform": [float("nan"), 100.0]}}},
            "dispersions.pulse_force_n.uniform[0]",
        ),
        ({"duration_s": float("nan")}, "duration_s"),
        ({"dispersions": {"target_mass_kg": 3.0}}, "dispersions.target_mass_kg"),
        (
            {"dispersions": {"pulse_duration_s": {"uniform": [-0.01, 0.02]}}},
            "dispersions.pulse_duration_s",
        ),
        ({"dispersions": {"mode": {"choice": ["table3", "soft"]}}}, "dispersions.mode.choice[1]"),
        ({"criteria": {"peak_contact_force_n": 100.0}}, "criteria.peak_contact_force_n"),
        ({"criteria": {"capture_within_s": 20.0}}, "criteria.capture_within_s"),
        ({"seed": 1.5}, "seed"),
        ({"plots": [["pulse_force_n", "nothing"]]}, "plots[0]"),
    ],
)
def test_bad_config_names_the_key(patch: dict, key: str) -> None:
    with pytest.raises(ConfigError) as err:
        parse_config({**PULSE, **patch})
    assert str(err.value).startswith(key + ":"), str(err.value)


def test_controller_modes_need_the_refined_contact() -> None:
    """A docking campaign with a controller mode and refine_dt_s 0 is refused naming it:
    its controller cases would have no contact metrics (the closed loop keeps 10 ms means
    only) where the passive cases measure theirs; passive modes alone may switch it off."""
    modes = {"choice": ["damping2", "skyhook_on_off"]}
    bad = {**DOCKING_SHORT, "dispersions": {**DOCKING_SHORT["dispersions"], "mode": modes}}
    with pytest.raises(ConfigError) as err:
        parse_config(bad)
    assert str(err.value).startswith("refine_dt_s: 0 (off) leaves controller mode 'skyhook_on_off'")
    assert parse_config({**bad, "refine_dt_s": 1e-5}).settings["refine_dt_s"] == 1e-5
    assert parse_config(DOCKING_SHORT).settings["refine_dt_s"] == 0.0  # passive only


def test_docking_cone_must_approach_the_plate() -> None:
    bad = {**DOCKING_SHORT, "dispersions": {"approach_direction": {"cone_rad": 0.7}}}
    with pytest.raises(ConfigError, match=r"^dispersions.approach_direction:"):
        parse_config(bad)


def test_bad_config_cli_exits_before_any_case(tmp_path: Path) -> None:
    text = yaml.safe_dump(PULSE).replace("cases: 40", "cases: 40\nworkerz: 3")
    path = tmp_path / "bad.yaml"
    path.write_text(text + "duration_s: .nan\n")
    out = tmp_path / "out"
    res = _dock("campaign", str(path), "--out", str(out), timeout=60)
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    assert res.stderr.strip().splitlines()[-1].startswith("dock campaign: error: ")
    assert "workerz: unknown key" in res.stderr
    assert not out.exists(), "no case may run (nor a folder appear) for a bad config"
    nan_only = tmp_path / "nan.yaml"
    nan_only.write_text(yaml.safe_dump(PULSE) + "duration_s: .nan\n")
    res = _dock("campaign", str(nan_only), "--out", str(out), timeout=60)
    assert res.returncode == 2 and "duration_s: must be finite" in res.stderr
    assert "Traceback" not in res.stderr


# ------------------------------------------------------------------ draws
def test_case_inputs_depend_only_on_seed_and_id() -> None:
    config = parse_config(PULSE)
    forward = [draw_case(config, i) for i in range(10)]
    backward = [draw_case(config, i) for i in reversed(range(10))][::-1]
    assert forward == backward
    # dispersing one more input leaves every other input's draw unchanged
    more = parse_config(
        {
            **PULSE,
            "dispersions": {**PULSE["dispersions"], "damper_tolerance": {"uniform": [0, 0.1]}},
        }
    )
    for i in range(10):
        a, b = draw_case(config, i), draw_case(more, i)
        assert {k: v for k, v in a.items() if not k.startswith("damper")} == {
            k: v for k, v in b.items() if not k.startswith("damper")
        }
    # the cap draw stays inside the cone, and a different seed draws differently
    assert all(0 <= c["force_off_axis_rad"] <= 0.6 for c in forward)
    other = parse_config({**PULSE, "seed": 12})
    assert draw_case(other, 3)["pulse_force_n"] != forward[3]["pulse_force_n"]


def test_truncnormal_tolerance_is_the_inversion_of_successive_uniforms() -> None:
    """A truncnormal tolerance draws its four joints as four single inversions of the
    input's generator (SeedSequence(seed, (case id, k))), scipy's quantile of each
    uniform in turn: the one-call draw of the campaign gives those values exactly."""
    from scipy.stats import truncnorm

    mean, std, lo, hi = 0.0, 0.05, -0.15, 0.15
    config = parse_config(
        {
            "scenario": "docking",
            "cases": 20,
            "seed": 3,
            "dispersions": {"spring_tolerance": {"truncnormal": [mean, std, lo, hi]}},
        }
    )
    k = [inp.name for inp in config.inputs].index("spring_tolerance")
    cols = config.inputs[k].columns()
    for case_id in range(20):
        rng = np.random.default_rng(np.random.SeedSequence(3, spawn_key=(case_id, k)))
        want = [
            float(truncnorm.ppf(rng.uniform(), (lo - mean) / std, (hi - mean) / std, mean, std))
            for _ in cols
        ]
        row = draw_case(config, case_id)
        assert [row[c] for c in cols] == want
        assert all(lo <= v <= hi for v in want)


def test_controller_values_are_the_settings_of_the_mode_and_a_copy() -> None:
    """controller_values (built once per worker and mode) gives dock simulate
    --controller's settings with the config's over them, a fresh dict each call."""
    from dock_tools.campaign.cases import controller_values
    from dock_tools.commands.simulate_loop import controller_settings

    config = parse_config(
        {
            "scenario": "pulse",
            "cases": 1,
            "dispersions": {"mode": {"choice": ["skyhook_on_off", "lyapunov"]}},
            "controller": {"lock_strategy": "swing"},
        }
    )
    for mode in ("skyhook_on_off", "lyapunov"):
        want, _ = controller_settings(mode, ["lock_strategy=swing"])
        first = controller_values(config, mode)
        assert first == want
        first["lock_strategy"] = "changed"
        assert controller_values(config, mode) == want
    assert controller_values(config, "lyapunov") != controller_values(config, "skyhook_on_off")


def test_nominal_docking_case_is_the_default_scenario() -> None:
    """With nothing dispersed the geometry is exactly DockingScenario()'s default."""
    from dock_sim.docking_experiment import DockingScenario
    from dock_tools.campaign.cases import docking_scenario

    config = parse_config({"scenario": "docking", "cases": 1})
    got = docking_scenario(config, draw_case(config, 0))
    ref = DockingScenario()
    np.testing.assert_allclose(got.initial_state(), ref.initial_state(), atol=1e-15)
    assert got.target_mass == ref.target_mass
    np.testing.assert_allclose(got.target_inertia, ref.target_inertia)


def test_first_contact_lands_at_the_drawn_offset() -> None:
    """The simulation's own contact detection puts the first touch where the case aims."""
    from dock_sim.docking_experiment import simulate_docking
    from dock_sim.kane_model import tip_positions
    from dock_sim.packed import body_of
    from dock_tools.campaign.cases import docking_scenario

    config = parse_config(
        {
            **DOCKING_SHORT,
            "dispersions": {
                "lateral_offset_m": 0.11,
                "lateral_offset_azimuth_rad": 2.0,
                "approach_speed_m_s": 0.4,
                "approach_direction": {"cone_rad": 0.3},
            },
        }
    )
    inputs = draw_case(config, 7)
    run = simulate_docking(
        "damping2", 0.1, scenario=docking_scenario(config, inputs), refine_dt=0.0
    )
    on = np.nonzero(run.depth > 0)[0]
    assert on.size, "the probe must reach the plate"
    first = on[0]
    assert abs(run.t[first] - 0.05) < 2e-4  # approach_time_s, 0.1 ms samples
    tip = tip_positions(np.ascontiguousarray(run.state[:, :23]), body_of(run.mechanism))
    centre = run.state[first, 23:26] - tip[first]
    assert math.hypot(centre[0], centre[1]) == pytest.approx(0.11, abs=1e-4)
    assert math.atan2(centre[1], centre[0]) == pytest.approx(2.0, abs=1e-3)


def test_wilson_interval_textbook_values() -> None:
    from dock_tools.campaign.report import wilson_interval

    lo, hi = wilson_interval(8, 10)  # Wilson (1927); Newcombe (1998) Table I: 0.4902, 0.9433
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    lo, hi = wilson_interval(0, 20)  # Newcombe: 0, 0.1611
    assert lo == pytest.approx(0.0, abs=1e-12) and hi == pytest.approx(0.1611, abs=1e-4)


# ------------------------------------------------------------------ engines
def test_local_pool_and_dask_give_the_same_table(tmp_path: Path) -> None:
    from dock_tools.campaign.engines import DaskEngine, LocalEngine
    from dock_tools.campaign.run import run_campaign

    config = parse_config(PULSE)
    tables = {}
    for name, make, chunk in (
        ("pool2", lambda: LocalEngine(2), 1),
        ("pool1", lambda: LocalEngine(1), 7),
        ("dask2", lambda: DaskEngine(None, 2), 3),
    ):
        engine = make()
        try:
            summary = run_campaign(
                config, tmp_path / name, engine, chunk=chunk, progress=False, plots=name == "pool2"
            )
        finally:
            engine.close()
        assert summary["cases_done"] == 40
        tables[name] = (tmp_path / name / TABLE_FILE).read_bytes()
    assert tables["pool2"] == tables["pool1"] == tables["dask2"]
    assert len(tables["pool2"].decode().splitlines()) == 41
    summary = json.loads((tmp_path / "pool2" / "summary.json").read_text())
    assert 0 < summary["success"]["passed"] < 40, "the test campaign should have both"
    assert (tmp_path / "pool2" / "envelope_pulse_force_n__pulse_torque_nm.png").stat().st_size


def test_killed_campaign_resumes_and_loses_nothing(tmp_path: Path, spawn) -> None:
    path = _write(tmp_path, DOCKING_SHORT)
    out = tmp_path / "run"
    args = ["campaign", str(path), "--out", str(out), "--workers", "1", "--no-plots"]
    proc = spawn([*DOCK, *args], cwd=ROOT)
    results = out / "cases.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if results.exists() and results.read_bytes().count(b"\n") >= 4:
            break
        assert proc.poll() is None, proc.describe()
        time.sleep(0.05)
    else:
        raise AssertionError("no case finished in time\n" + proc.describe())
    os.killpg(proc.pid, signal.SIGKILL)
    proc.popen.wait(timeout=10)
    before = results.read_bytes()
    kept = before[: before.rfind(b"\n") + 1]
    done = [json.loads(line)["case_id"] for line in kept.splitlines()]
    assert 4 <= len(done) < 30, "the kill must land half way"
    assert not (out / TABLE_FILE).exists()

    res = _dock(*args, "--no-progress")
    assert res.returncode == 0, res.stderr
    assert f"({len(done)} resumed)" in res.stdout
    after = results.read_bytes()
    assert after.startswith(kept), "finished cases are kept as they were"
    ids = [json.loads(line)["case_id"] for line in after.splitlines()]
    assert sorted(ids) == list(range(30)), "every case exactly once"
    # the resumed table equals an uninterrupted run of the same config
    from dock_tools.campaign.engines import LocalEngine
    from dock_tools.campaign.run import run_campaign

    engine = LocalEngine(2)
    try:
        run_campaign(
            parse_config(DOCKING_SHORT), tmp_path / "whole", engine, progress=False, plots=False
        )
    finally:
        engine.close()
    assert (out / TABLE_FILE).read_bytes() == (tmp_path / "whole" / TABLE_FILE).read_bytes()

    # any case re-runs alone with the same numbers
    res = _dock("simulate", "--campaign", str(out), "--case", str(done[-1]))
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["matches_campaign_table"] is True


def _assert_tracked_peaks(row: dict, ref: dict) -> None:
    """A controller row's peaks are those tracked inside the integrator's steps, as the
    passive modes' rows: ``dock simulate --controller``'s integrator_peaks, and at least
    the 10 ms samples' peaks (dock evaluate's "peaks")."""
    peaks = [row[c] for c in ("peak_x4_rad", "peak_x5_rad", "peak_x6_rad", "peak_x10_m")]
    assert peaks == pytest.approx(ref["integrator_peaks"], rel=1e-9)
    assert all(p >= s * (1 - 1e-12) for p, s in zip(peaks, ref["peaks"], strict=True)), (
        peaks,
        ref["peaks"],
    )


def test_controller_mode_case_is_dock_simulate_controller() -> None:
    """A controller-mode case with nominal inputs is ``dock simulate --controller``'s run."""
    config = parse_config(
        {
            "scenario": "docking",
            "cases": 1,
            "duration_s": 3.0,
            "criteria": {"capture_within_s": 2.5},
            "dispersions": {"mode": "skyhook_on_off", "sensor_noise_seed": 0},
        }
    )
    from dock_tools.campaign.cases import run_case

    row = run_case(config, 0)
    res = _dock(
        "simulate", "--scenario", "docking", "--controller", "skyhook_on_off", "--duration", "3.0"
    )
    assert res.returncode == 0, res.stderr
    ref = json.loads(res.stdout.strip().splitlines()[-1])
    assert row["status"] == "ok"
    # the contact from the same refined integration (1 us), not the 10 ms means
    contact = ref["contact"]
    assert row["first_contact_s"] == pytest.approx(contact["first_contact_s"], rel=1e-9)
    assert row["contact_episodes"] == contact["contact_episodes"] >= 1
    assert row["peak_contact_force_n"] == pytest.approx(contact["peak_contact_force_n"], rel=1e-9)
    # the lock (capture) and rest times under their own names, counted from the first
    # contact (dock evaluate counts from the 10 ms period of the collision)
    shift = ref["collision_time_s"] - contact["first_contact_s"]
    assert row["lock_time_s"] == pytest.approx(ref["capture_s"] + shift, abs=1e-12)
    assert row["rest_time_s"] == pytest.approx(ref["rest_s"] + shift, abs=1e-12)
    assert row["capture_time_s"] == max(row["lock_time_s"], row["rest_time_s"])
    # the case builds the default geometry from offset and speed (equal to a few ulp)
    assert row["peak_base_rate_rad_s"] == pytest.approx(ref["base_peak_rate"], rel=1e-9)
    _assert_tracked_peaks(row, ref)
    assert row["pass_capture"] is True


def test_controller_mode_pulse_case_is_dock_simulate_controller() -> None:
    """A controller-mode pulse case with nominal inputs (the Section 5.1 pulse) is
    ``dock simulate --controller``'s run: the same fused closed loop and metrics."""
    config = parse_config(
        {
            "scenario": "pulse",
            "cases": 1,
            "duration_s": 3.0,
            "criteria": {"capture_within_s": 2.5},
            "dispersions": {"mode": "lyapunov", "sensor_noise_seed": 0},
            "controller": {"lock_strategy": "swing"},
        }
    )
    from dock_tools.campaign.cases import run_case

    row = run_case(config, 0)
    res = _dock(
        "simulate", "--controller", "lyapunov", "--set", "lock_strategy=swing", "--duration", "3.0"
    )
    assert res.returncode == 0, res.stderr
    ref = json.loads(res.stdout.strip().splitlines()[-1])
    assert row["status"] == "ok" and ref["collision_time_s"] == 0.0
    # times from the pulse's start in both (no contact column in a pulse campaign)
    assert "peak_contact_force_n" not in row
    assert row["lock_time_s"] == pytest.approx(ref["capture_s"], abs=1e-12)
    assert row["rest_time_s"] == pytest.approx(ref["rest_s"], abs=1e-12)
    assert row["capture_time_s"] == max(row["lock_time_s"], row["rest_time_s"])
    assert row["peak_base_rate_rad_s"] == pytest.approx(ref["base_peak_rate"], rel=1e-9)
    _assert_tracked_peaks(row, ref)
    assert row["pass_capture"] is True


def test_study_on_dask_equals_the_lockstep_study(tmp_path: Path) -> None:
    """dock study --engine dask: the same runs as the in-process lockstep study."""
    common = [
        "study",
        "--runs",
        "3",
        "--seed",
        "4",
        "--swarm-size",
        "6",
        "--iterations",
        "3",
        "--horizon",
        "2",
        "--run-all",
        "--no-plots",
        "--no-check",
    ]
    tables = {}
    for name, extra in (("inprocess", []), ("dask", ["--engine", "dask"])):
        res = _dock(*common, "--out", str(tmp_path / name), *extra)
        assert res.returncode in (0, 1), res.stderr
        rows = (tmp_path / name / "study.csv").read_text().splitlines()
        cols = rows[0].split(",")
        keep = [i for i, c in enumerate(cols) if c != "finished_s"]  # wall time
        tables[name] = [[r.split(",")[i] for i in keep] for r in rows]
    assert len(tables["dask"]) == 4
    assert tables["dask"] == tables["inprocess"]


def test_passive_and_controller_cases_share_the_refined_contact() -> None:
    """Issue 21 item 19: one docking case in passive mode damping1 and in controller mode
    passive_damping1 (the dampers held at Damping 1 in both): the same contact metrics
    from the same 1 us refinement; the rest and lock times under their own names."""
    from dock_tools.campaign.cases import run_case

    rows = {}
    for mode in ("damping1", "passive_damping1"):
        config = parse_config(
            {
                "scenario": "docking",
                "cases": 1,
                "duration_s": 1.0,
                "criteria": {"capture_within_s": None, "rest_within_s": 0.9},
                "dispersions": {"mode": mode, "sensor_noise_seed": 0},
            }
        )
        rows[mode] = run_case(config, 0)
    passive, controlled = rows["damping1"], rows["passive_damping1"]
    assert passive["status"] == controlled["status"] == "ok"
    assert controlled["contact_episodes"] == passive["contact_episodes"] >= 1
    for key, rel in (
        ("first_contact_s", 1e-4),
        ("contact_duration_s", 2e-3),
        ("peak_contact_force_n", 2e-3),
    ):
        assert controlled[key] == pytest.approx(passive[key], rel=rel), key
    # the joint peaks: tracked inside the integrator's steps in both modes (a controller
    # row once took the 10 ms samples' peaks)
    for key in ("peak_x4_rad", "peak_x5_rad", "peak_x6_rad", "peak_x10_m"):
        assert controlled[key] == pytest.approx(passive[key], rel=2e-3), key
    assert passive["lock_time_s"] is None  # a passive mode has no locks
    assert passive["capture_time_s"] == passive["rest_time_s"]
    assert "margin_rest" in passive and "pass_lock" in controlled
