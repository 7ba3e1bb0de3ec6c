"""The swing capture meets issue 9's goal through the real closed loop; ``dock tune``.

- the swing strategy captures the Section 5.1 pulse (Table 6 springs, MR dampers at
  Damping 1) within 2 s with held offsets <= 2 deg and 1 mm, run through
  dock_controller.closed_loop with sensor noise and 17-bit quantisation (seeded),
  judged from the plant's own state and lock codes (not the evaluation metrics);
- ``dock_controller.tuning.search`` on a tiny budget: the marked front is exactly the
  non-dominated set (dominance checked here, independently), and the same seed gives
  the same trials;
- the plant spread of the robustness study reaches the plant: a stiffer spring, a
  faster swing;
- ``dock tune`` refuses bad input with one line naming the field, exit code 2.
"""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from dock_controller import closed_loop, tuning
from dock_controller.controller_settings import PARAMETERS
from dock_sim.devices import LOCK_ENGAGED


def _values(**changes: object) -> dict[str, object]:
    values = {p.name: p.default for p in PARAMETERS}
    values.update(changes)
    return values


def _capture_from_state(r: closed_loop.LoopResult) -> tuple[float, np.ndarray]:
    """First tick from which every lock reports ENGAGED and every joint rate stays
    below 1 deg/s, 1 mm/s to the end; the joint positions then."""
    rates = np.abs(r.state[:, [14, 15, 16, 20]])
    slow = np.all(rates < np.array([math.radians(1.0)] * 3 + [1e-3]), axis=1)
    good = slow & np.all(r.lock_state == LOCK_ENGAGED, axis=1)
    bad = np.nonzero(~good)[0]
    k = 0 if bad.size == 0 else bad[-1] + 1
    assert k < len(r.t), "not captured for good"
    return float(r.t[k]), r.state[k, [4, 5, 6, 10]]


def test_swing_captures_the_pulse_within_2_s_nearly_unloaded() -> None:
    plant = closed_loop.PlantSettings(
        scenario="pulse_6d", encoder_noise_std=5e-5, displacement_noise_std=1e-6, noise_seed=3
    )
    r = closed_loop.run("lyapunov", _values(lock_strategy="swing"), 3.0, plant)
    assert r.status == "ok"
    t_cap, held = _capture_from_state(r)  # the pulse starts at t = 0
    assert t_cap <= 2.0
    assert np.all(np.abs(held[:3]) <= math.radians(2.0))
    assert abs(held[3]) <= 1e-3


def _short_cases() -> list[tuning.Case]:
    return [replace(c, duration=1.5) for c in tuning.cases(noise_seed=1, scenarios=("docking",))]


def _dominates(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return all(x <= y for x, y in zip(a, b, strict=True)) and a != b


def test_search_front_is_non_dominated_and_reproducible() -> None:
    base = _values()
    kw = dict(trials=4, population=2, seed=5, case_list=_short_cases(), processes=2)
    a = tuning.search("lyapunov", base, "swing", **kw)
    b = tuning.search("lyapunov", base, "swing", **kw)
    assert [t.x for t in a] == [t.x for t in b]
    assert [t.values for t in a] == [t.values for t in b]
    assert len(a) == 4 and len({tuple(t.x.values()) for t in a}) > 1
    for t in a:
        dominated = any(_dominates(o.values, t.values) for o in a)
        assert t.front == (not dominated), (t.number, t.values)
    assert all(math.isfinite(v) for t in a for v in t.values)


def test_plant_spread_reaches_the_plant() -> None:
    base = closed_loop.PlantSettings(scenario="pulse_6d")
    values = _values(auto_lock=False)
    nominal = closed_loop.run("passive_damping1", values, 0.3, base)
    stiff = closed_loop.run(
        "passive_damping1", values, 0.3, replace(base, stiffness_scale=(1.1,) * 4)
    )
    damped = closed_loop.run(
        "passive_damping1", values, 0.3, replace(base, damper_scale=(1.1,) * 4)
    )
    # Gyro-Z, the largest swing: a stiffer spring stops it sooner
    assert np.abs(stiff.state[:, 6]).max() < np.abs(nominal.state[:, 6]).max()
    # the dampers' work c·q'^2 grows with their coefficient
    assert damped.dissipated[-1] > nominal.dissipated[-1]
    with pytest.raises(ValueError, match="damper_scale"):
        closed_loop.PlantSettings(damper_scale=(1.0, 1.0, 0.0, 1.0))


@pytest.mark.parametrize(
    "argv, field",
    [
        (["--strategy", "bogus"], "--strategy"),
        (["--trials", "0"], "--trials"),
        (["--population", "1"], "--population"),
        (["--scenarios", "moon"], "--scenarios"),
        (["--set", "lock_rate_threshold=[nan,0.01,0.01,0.01]"], "lock_rate_threshold"),
        (["--controller", "nosuch"], "--controller"),
    ],
)
def test_tune_refuses_bad_input(argv: list[str], field: str) -> None:
    p = subprocess.run(
        [sys.executable, "-m", "dock_tools.cli", "tune", *argv],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in p.stderr


def test_tune_writes_front_csv_and_png(tmp_path) -> None:
    out = tmp_path / "tune"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "dock_tools.cli",
            "tune",
            "--scenarios",
            "docking",
            "--trials",
            "2",
            "--population",
            "2",
            "--output",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    rows = list(csv.DictReader((out / "pareto.csv").open()))
    assert rows and all(r["set"].startswith("lock_strategy=swing") for r in rows)
    assert (out / "pareto.png").stat().st_size > 1000
    # the budget the front came from, printed with what it cost
    budget = [line for line in p.stdout.splitlines() if line.startswith("budget:")]
    assert len(budget) == 1 and "2 trials (1 generation of 2) x 1 cases" in budget[0]
    assert "CPU s" in budget[0]


def test_default_budget_is_200_trials() -> None:
    """dock tune's default budget fills the front (issue 20: more than a handful of
    points): 200 settings, said in the help."""
    import argparse

    from dock_tools.commands import tune

    parser = argparse.ArgumentParser()
    tune.add_arguments(parser)
    assert parser.parse_args([]).trials == tune.DEFAULT_TRIALS == 200
    assert "default 200" in parser.format_help()
