"""The controller side of one mechanism file (docs/mechanism.md), real commands and nodes.

A 500 kg chaser base with MR dampers of its own (saturated at 2 N·m·s/rad and 50 N·s/m,
a fifth of the paper's) written as a robot description:

- ``dock simulate --controller lyapunov --mechanism FILE``: the closed loop on that
  mechanism (plant and controller); the commands switch between the file's off-state
  and its maximum, never the paper's 10 N·m·s/rad; the motion is the 500 kg base's,
  not the paper's; a bad file is one line and exit code 2;
- ``dock tune --mechanism FILE``: its search runs on the file (brake damping inside the
  file's MR range), the printed suggestion names the file;
- a campaign controller mode with ``mechanism:`` runs (it used to stop naming the key);
- controller_node + sim_node in lock-step with the same file (``dock evaluate
  --mechanism``): the node run gives the offline loop's command sequence with that file;
- controller_node's ``mechanism_file`` set at run time: the defaults that follow the
  file follow it; a bad file is refused naming the element and the node keeps running;
- ``dock up --mechanism`` gives the three nodes the same full path; a bad file stops it.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from probe import Probe
from rclpy.serialization import deserialize_message

from dock_common import paper_tables as P
from dock_common import topics
from dock_controller import closed_loop
from dock_controller.controller_settings import PARAMETERS, mechanism_defaults
from dock_msgs.msg import DamperCommand
from dock_sim.description import PAPER, Mechanism, read_mechanism
from dock_sim.urdf import robot_description

DAMPING_MAX = np.array([2.0, 2.0, 2.0, 50.0])


def _chaser(tmp_path: Path) -> Path:
    inertia = P.TABLE2.inertia.copy()
    inertia[0] = [137.5, 137.5, 125.0]  # the same box at 500 kg
    body = P.MechanismParameters(P.TABLE2.mass * [2.5, 1, 1, 1, 1], inertia, P.TABLE2.d, P.TABLE2.r)
    path = tmp_path / "chaser_500kg.urdf"
    mech = Mechanism(body=body, stiffness=PAPER.stiffness, damping_max=DAMPING_MAX)
    path.write_text(robot_description(mech))
    return path


def _bad(tmp_path: Path) -> Path:
    path = tmp_path / "tilted.urdf"
    text = robot_description(PAPER).replace('<axis xyz="0 1 0"/>', '<axis xyz="1 0 0"/>', 1)
    path.write_text(text)
    return path


BAD_ELEMENT = '<joint name="gyro_y"> <axis> xyz'


def _dock(*args: str, timeout: float = 400.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "dock_tools.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _one_line(r: subprocess.CompletedProcess, prefix: str) -> str:
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr + r.stdout
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(prefix), lines
    return lines[0]


def _values(mech: Mechanism, path: Path | None, **more: Any) -> dict[str, Any]:
    values = {p.name: p.default for p in PARAMETERS}
    values.update(mechanism_defaults(mech), mechanism_file=str(path or ""), **more)
    return values


def test_simulate_controller_runs_the_500kg_file(tmp_path: Path) -> None:
    path = _chaser(tmp_path)
    mech = read_mechanism(path)
    csv_file = tmp_path / "loop.csv"
    r = _dock(
        "simulate",
        "--controller",
        "lyapunov",
        "--mechanism",
        str(path),
        "--duration",
        "3",
        "--output",
        str(csv_file),
    )
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["mechanism"] == str(path)
    with csv_file.open() as f:
        rows = list(csv.DictReader(f))
    damping = np.array([[float(row[c]) for c in ("c_x", "c_y", "c_z", "c_s")] for row in rows])
    # the dampers of the file: inside its range, at its maximum while the law brakes
    assert np.all(damping <= DAMPING_MAX * (1 + 1e-9))
    assert np.all(damping >= mech.damping_off * (1 - 1e-9))
    np.testing.assert_allclose(damping.max(axis=0), DAMPING_MAX, rtol=1e-3)

    paper = _dock("simulate", "--controller", "lyapunov", "--duration", "3")
    assert paper.returncode == 0, paper.stderr
    paper_peaks = np.array(json.loads(paper.stdout)["peaks"])
    # the 500 kg base and the weaker dampers: another motion than the paper's
    assert not np.allclose(summary["peaks"], paper_peaks, rtol=1e-2)
    # and the one the same closed loop gives in process for that mechanism
    plant = closed_loop.PlantSettings(mechanism=mech)
    run = closed_loop.run("lyapunov", _values(mech, path, sensor_period=0.01), 3.0, plant)
    off = closed_loop.evaluate(run, 3.0)
    np.testing.assert_allclose(summary["peaks"], off["peaks"], rtol=1e-12)

    line = _one_line(
        _dock("simulate", "--controller", "lyapunov", "--mechanism", str(_bad(tmp_path))),
        "dock simulate: error: --mechanism:",
    )
    assert BAD_ELEMENT in line
    line = _one_line(
        _dock(
            "simulate",
            "--controller",
            "lyapunov",
            "--set",
            f"mechanism_file={path}",
        ),
        "dock simulate: error: --set: give mechanism_file with --mechanism",
    )


def test_tune_with_mechanism(tmp_path: Path) -> None:
    path = _chaser(tmp_path)
    mech = read_mechanism(path)
    out = tmp_path / "tune"
    r = _dock(
        "tune",
        "--mechanism",
        str(path),
        "--trials",
        "3",
        "--population",
        "3",
        "--scenarios",
        "pulse_6d",
        "--processes",
        "1",
        "--output",
        str(out),
    )
    assert r.returncode == 0, r.stderr
    assert f"--mechanism {path}" in r.stdout
    suggestion = [line for line in r.stdout.splitlines() if "dock simulate --controller" in line]
    assert suggestion and f"--mechanism {path}" in suggestion[0], r.stdout
    with (out / "trials.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3
    for row in rows:  # swing_brake_scale: a fraction of the file's MR range
        s = float(row["swing_brake_scale"])
        brake = mech.damping_off + s * (mech.damping_max - mech.damping_off)
        assert np.all(brake <= DAMPING_MAX)
    line = _one_line(
        _dock("tune", "--mechanism", str(_bad(tmp_path)), "--output", str(out)),
        "dock tune: error: --mechanism:",
    )
    assert BAD_ELEMENT in line


def test_campaign_controller_mode_with_mechanism(tmp_path: Path) -> None:
    from dock_tools.campaign.cases import run_case
    from dock_tools.campaign.config import parse_config

    path = _chaser(tmp_path)
    rows = {}
    for name, extra in (("file", {"mechanism": str(path)}), ("paper", {})):
        config = parse_config(
            {
                "scenario": "docking",
                "cases": 1,
                "duration_s": 2.0,
                "criteria": {"capture_within_s": 1.5},
                "dispersions": {"mode": "lyapunov", "sensor_noise_seed": 0},
                **extra,
            }
        )
        rows[name] = run_case(config, 0)
    assert rows["file"]["status"] == "ok", rows["file"]
    peaks = [f"peak_{j}" for j in ("x4_rad", "x5_rad", "x6_rad", "x10_m")]
    assert [rows["file"][p] for p in peaks] != pytest.approx([rows["paper"][p] for p in peaks])
    # the same run as dock simulate --controller --mechanism
    r = _dock(
        "simulate",
        "--scenario",
        "docking",
        "--controller",
        "lyapunov",
        "--mechanism",
        str(path),
        "--duration",
        "2.0",
    )
    assert r.returncode == 0, r.stderr
    ref = json.loads(r.stdout.strip().splitlines()[-1])
    # a campaign row's peaks are tracked inside the integrator's steps (every mode); the
    # case builds the start geometry from offset and speed, a few ulp from the command's,
    # which moves the step sequence of the rtol 1e-8 integration (seen: 2.2e-9 relative)
    assert [rows["file"][p] for p in peaks] == pytest.approx(ref["integrator_peaks"], rel=1e-7)


def _bag_commands(bag: Path) -> list[DamperCommand]:
    out = []
    for file in sorted(bag.glob("*.mcap")):
        with open(file, "rb") as f:
            for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
                if channel.topic.lstrip("/") == topics.DAMPER_COMMAND.lstrip("/"):
                    out.append(deserialize_message(message.data, DamperCommand))
    return out


@pytest.mark.timeout(600)
def test_lockstep_nodes_with_the_same_file_give_the_offline_loop(tmp_path: Path) -> None:
    path = _chaser(tmp_path)
    mech = read_mechanism(path)
    duration = 1.5
    out = tmp_path / "evaluate"
    r = _dock(
        "evaluate",
        "--mechanism",
        str(path),
        "--modes",
        "lyapunov",
        "--duration",
        str(duration),
        "--output",
        str(out),
        timeout=500.0,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"mechanism_file): {path}" in (out / "evaluation.md").read_text()
    cmds = [
        m
        for m in _bag_commands(out / "bags" / "lyapunov")
        if m.sensor_stamp.sec + 1e-9 * m.sensor_stamp.nanosec <= duration + 1e-9
    ]
    plant = closed_loop.PlantSettings(mechanism=mech)
    offline = closed_loop.run("lyapunov", _values(mech, path), duration, plant)
    assert len(cmds) == offline.t.size
    np.testing.assert_array_equal(np.array([list(m.lock) for m in cmds]), offline.lock)
    damping = np.array([list(m.damping) for m in cmds])
    np.testing.assert_allclose(damping, offline.damping, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(damping.max(axis=0), DAMPING_MAX, rtol=1e-3)  # the file's
    node = json.loads((out / "evaluation.json").read_text())["runs"]["lyapunov"]
    np.testing.assert_allclose(node["peaks"], closed_loop.evaluate(offline, duration)["peaks"])
    # and not the paper's mechanism
    paper = closed_loop.run("lyapunov", _values(PAPER, None), duration)
    assert not np.allclose(paper.damping, offline.damping)

    line = _one_line(
        _dock("evaluate", "--mechanism", str(_bad(tmp_path)), "--output", str(out)),
        "dock evaluate: --mechanism:",
    )
    assert BAD_ELEMENT in line


def _listed(values: dict[str, Any]) -> dict[str, Any]:
    return {k: v if isinstance(v, str) else [float(x) for x in v] for k, v in values.items()}


def test_controller_node_mechanism_file_at_run_time(
    spawn: Any, python_exe: str, probe: Probe, tmp_path: Path
) -> None:
    path = _chaser(tmp_path)
    given = [9.0, 1.0, 1.0, 100.0]  # given at start-up: stays
    node = spawn(
        [
            python_exe,
            "-m",
            "dock_controller.controller_node",
            "--ros-args",
            "-p",
            f"skyhook_gain:={given}",
        ]
    )
    node.wait_for_output("controller_node ready", 60.0, stream="stderr")
    names = ["passive_damping", "swing_brake_damping", "skyhook_gain", "mechanism_file"]
    before = _listed(probe.get_parameters(names, node="/controller_node"))
    assert before["swing_brake_damping"] == [float(v) for v in P.MR_DAMPING_MAX]

    result = probe.set_parameter("mechanism_file", str(path), node="/controller_node")
    assert result.successful, result.reason
    after = _listed(probe.get_parameters(names, node="/controller_node"))
    new = mechanism_defaults(read_mechanism(path))
    assert after["mechanism_file"] == str(path)
    assert after["swing_brake_damping"] == new["swing_brake_damping"] == [2.0, 2.0, 2.0, 50.0]
    assert after["passive_damping"] == new["passive_damping"] != before["passive_damping"]
    assert after["skyhook_gain"] == given  # the user's value stays

    # a damping above the file's MR maximum is refused naming the range of the file
    result = probe.set_parameter("passive_damping", [5.0, 1.0, 1.0, 100.0], node="/controller_node")
    assert not result.successful
    assert result.reason.startswith(
        f"passive_damping: values must lie in the MR dampers' range of {path}"
    )

    # a bad file: refused with the element named, the node keeps the file it has
    result = probe.set_parameter("mechanism_file", str(_bad(tmp_path)), node="/controller_node")
    assert not result.successful
    assert BAD_ELEMENT in result.reason, result.reason
    assert _listed(probe.get_parameters(names, node="/controller_node")) == after
    assert node.poll() is None

    # a bad file at start-up: exit code 2, one line naming the element
    bad = subprocess.run(
        [
            python_exe,
            "-m",
            "dock_controller.controller_node",
            "--ros-args",
            "-p",
            f"mechanism_file:={_bad(tmp_path)}",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2, bad.stderr
    assert BAD_ELEMENT in bad.stderr and "Traceback" not in bad.stderr


def test_dock_up_gives_the_nodes_the_same_file(tmp_path: Path) -> None:
    from dock_tools.commands.up import add_arguments, commands

    path = _chaser(tmp_path)
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(["--mechanism", str(path)])
    argv = {name: cmd for name, cmd, _ in commands(args, tmp_path / "bag")}
    for name in ("sim_node", "controller_node", "optimizer_node"):
        assert argv[name][-2:] == ["-p", f"mechanism_file:={path.resolve()}"], argv[name]
    assert not any("mechanism_file" in a for a in argv["recorder_node"])
    line = _one_line(_dock("up", "--mechanism", str(_bad(tmp_path)), "--no-record"), "dock up: ")
    assert BAD_ELEMENT in line and "--mechanism" in line
