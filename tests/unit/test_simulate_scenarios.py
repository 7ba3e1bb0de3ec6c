"""``dock simulate`` offers the registry's scenarios, open and closed loop, and refuses an
option the chosen path does not use (exit 2, one line naming it, no traceback).

- every registered scenario runs open loop and with ``--controller`` from the command
  line, and the load options reach the run: ``--controller skyhook --force 60 -120 80
  --torque -90 40 110`` applies that pulse (its peaks differ from the Section 5.1
  pulse's, which it used to apply silently);
- ``--axis`` with pulse_6d, ``--force`` with docking, ``--stiffness`` with
  ``--controller``, ``--noise-seed`` without it: refused naming the option.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from dock_sim.scenarios import SCENARIOS


def _dock(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "dock_tools.cli", "simulate", *args],
        capture_output=True,
        text=True,
        timeout=300,
    )


def _args(name: str, tmp_path: Path) -> list[str]:
    csv = tmp_path / "w.csv"
    csv.write_text("t,Fx,Fy,Fz,Mx,My,Mz\n0,0,0,0,0,0,0\n0.005,150,0,0,0,0,80\n0.01,0,0,0,0,0,0\n")
    return {
        "pulse_6d": ["--scenario", "pulse_6d", "--magnitude", "80"],
        "custom": ["--force", "60", "-120", "80", "--torque", "-90", "40", "110"],
        "unidirectional": ["--scenario", "unidirectional", "--axis", "mz", "--start", "0.1"],
        "docking": ["--scenario", "docking", "--mode", "damping1"],
        "wrench_csv": ["--scenario", "wrench_csv", "--file", str(csv), "--start", "0.05"],
    }[name]


@pytest.mark.parametrize("name", SCENARIOS)
@pytest.mark.parametrize("loop", ["open", "closed"])
def test_every_scenario_through_dock_simulate(name: str, loop: str, tmp_path: Path) -> None:
    extra = ["--controller", "skyhook"] if loop == "closed" else []
    res = _dock(*_args(name, tmp_path), "--duration", "1.0", *extra)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["scenario"] == name
    if loop == "closed":
        peaks = out["peaks"]
        if name == "docking":  # the refined contact metrics of the closed loop
            assert out["contact"]["contact_episodes"] >= 1
            assert out["contact"]["peak_contact_force_n"] > 100.0
    else:
        peaks = [out[f"peak_{j}"] for j in ("x4", "x5", "x6", "x10")]
    assert max(peaks) > 1e-4, peaks


def test_the_closed_loop_applies_the_pulse_it_is_given() -> None:
    base = json.loads(_dock("--controller", "skyhook", "--duration", "2.0").stdout)
    given = json.loads(
        _dock(
            "--controller",
            "skyhook",
            "--duration",
            "2.0",
            "--force",
            "60",
            "-120",
            "80",
            "--torque",
            "-90",
            "40",
            "110",
        ).stdout
    )
    assert given["scenario"] == "custom" and base["scenario"] == "pulse_6d"
    assert given["peaks"] != base["peaks"]
    # a 1.1 times larger torque about Z than the paper's 100 N·m: Gyro-Z swings further
    assert given["peaks"][2] > base["peaks"][2]


@pytest.mark.parametrize(
    "args, option",
    [
        (["--scenario", "pulse_6d", "--axis", "fx"], "--axis"),
        (["--scenario", "docking", "--force", "1", "0", "0"], "--force"),
        (["--scenario", "docking", "--start", "0.1"], "--start"),
        (["--scenario", "unidirectional", "--force", "1", "0", "0"], "--force"),
        (["--scenario", "custom", "--file", "w.csv"], "--file"),
        (["--controller", "skyhook", "--stiffness", "1", "1", "1", "1"], "--stiffness"),
        (["--controller", "skyhook", "--sample", "0.1"], "--sample"),
        (["--noise-seed", "3"], "--noise-seed"),
        (["--set", "hold_time=0.1"], "--set"),
        (["--controller", "skyhook", "--scenario", "docking", "--mode", "rigid"], "--mode"),
    ],
)
def test_an_unused_option_is_refused_naming_it(args: list[str], option: str) -> None:
    res = _dock(*args, "--duration", "0.5")
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert res.stderr.startswith(f"dock simulate: error: {option}:"), res.stderr
    assert "Traceback" not in res.stderr and res.stdout == ""
