"""The closed loop in one process (dock_controller.closed_loop) and ``dock simulate
--controller``: reproducible with a seed, physically sound, bad input refused.

- two runs with sensor noise and the same seed are identical, another seed differs;
- energy: what the dampers and locks took never exceeds the pulse's work, and the
  locked run holds;
- ``dock simulate --controller`` prints the ``dock evaluate`` fields as JSON; its help
  lists every controller parameter with its unit; unknown mode or parameter, NaN and
  negative thresholds give one line naming the field, exit code 2, no traceback;
- the closed loop's controller is the typed ControllerSettings: values by name are
  checked by controller_node's rules (its reason, word for word) before a run.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from dock_controller import closed_loop
from dock_controller.controller_settings import PARAMETERS
from dock_sim import layout as L

FAST_CAPTURE = [
    "collision_rate_threshold=[0.5,0.5,0.5,0.1]",
    "hold_time=0.05",
    "lock_rate_threshold=[0.05,0.05,0.05,0.01]",
]


def _values(**changes: object) -> dict[str, object]:
    values = {p.name: p.default for p in PARAMETERS}
    values.update(changes)
    return values


def test_seeded_noise_is_reproducible_and_the_seed_matters() -> None:
    plant = closed_loop.PlantSettings(
        encoder_noise_std=2e-5, displacement_noise_std=2e-6, noise_seed=7
    )
    a = closed_loop.run("skyhook_on_off", _values(), 1.0, plant)
    b = closed_loop.run("skyhook_on_off", _values(), 1.0, plant)
    np.testing.assert_array_equal(a.damping, b.damping)
    np.testing.assert_array_equal(a.state, b.state)
    other = closed_loop.PlantSettings(
        encoder_noise_std=2e-5, displacement_noise_std=2e-6, noise_seed=8
    )
    c = closed_loop.run("skyhook_on_off", _values(), 1.0, other)
    assert not np.array_equal(a.damping, c.damping)
    assert a.t.size == 100 and a.t[-1] == pytest.approx(1.0)


def test_energy_bounded_by_the_pulse_work_and_the_capture_holds() -> None:
    values = _values(
        collision_rate_threshold=[0.5, 0.5, 0.5, 0.1],
        hold_time=0.05,
        lock_rate_threshold=[0.05, 0.05, 0.05, 0.01],
    )
    result = closed_loop.run("lyapunov", values, 3.0)
    r = closed_loop.evaluate(result, 3.0)
    assert r["locked"] and r["capture_s"] is not None and r["capture_s"] < 3.0
    # energy balance: the dampers and locks cannot take more than the pulse put in
    # (the load's work, integrated by the model beside the state)
    work = float(result.state[-1, L.I_WORK])
    assert 0.0 < r["energy_total_j"] <= work * (1 + 1e-6)
    assert result.lock[-1].all() and (result.lock_state[-1] == 2).all()


def _dock(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "dock_tools.cli", "simulate", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_cli_prints_the_evaluate_fields() -> None:
    out = _dock(
        "--controller",
        "lyapunov",
        "--duration",
        "2.5",
        "--encoder-noise-std",
        "1e-5",
        "--noise-seed",
        "3",
        *sum((["--set", s] for s in FAST_CAPTURE), []),
    )
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    for key in (
        "capture_s",
        "base_relative_settling_s",
        "peaks",
        "capture_offsets",
        "jolt_ratio",
        "energy_total_j",
        "energy_damper_j",
        "energy_lock_j",
        "base_peak_rate",
        "first_lock_s",
        "paper_units",
    ):
        assert key in r
    assert r["capture_s"] is not None and r["mode"] == "lyapunov"


def test_help_lists_every_controller_parameter_with_units() -> None:
    out = _dock("--help")
    assert out.returncode == 0
    for p in PARAMETERS:
        if p.name not in ("rate", "step_mode", "mode"):
            assert f"  {p.name} (default" in out.stdout, p.name
    assert "[rad/s] x3, [m/s]" in out.stdout and "[s]" in out.stdout


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["--controller", "lyapunovv"], "--controller"),
        (["--controller", "lyapunov", "--set", "hold_tim=0.1"], "hold_tim"),
        (["--controller", "lyapunov", "--set", "hold_time=nan"], "hold_time"),
        (
            ["--controller", "skyhook", "--set", "lock_rate_threshold=[-0.1,0.01,0.01,0.001]"],
            "lock_rate_threshold",
        ),
        (["--controller", "skyhook", "--set", "skyhook_gain=[1,2,nan,4]"], "skyhook_gain"),
        (["--controller", "lyapunov", "--duration", "nan"], "--duration"),
        # every scenario has a closed loop now (issue 20); one without its file is refused
        (["--controller", "lyapunov", "--scenario", "wrench_csv"], "--file"),
    ],
)
def test_bad_input_is_one_line_naming_the_field(args: list[str], field: str) -> None:
    out = _dock(*args)
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], out.stderr


def test_run_many_gives_what_run_gives() -> None:
    plant = closed_loop.PlantSettings(encoder_noise_std=1e-5, noise_seed=2)
    jobs = [closed_loop.Job(mode, _values(), 0.5, plant) for mode in ("skyhook", "balance")]
    many = closed_loop.run_many(jobs, processes=2)
    for job, (result, metrics) in zip(jobs, many, strict=True):
        alone = closed_loop.run(job.mode, job.controller, job.duration, job.plant)
        np.testing.assert_array_equal(result.damping, alone.damping)
        assert metrics is not None and metrics["samples"] == 50


def test_workers_kept_across_batches_give_what_run_gives() -> None:
    """closed_loop.Workers: one pool for several run_many calls (dock tune's
    generations): the same workers serve every batch, and each run is run()'s."""
    plant = closed_loop.PlantSettings(encoder_noise_std=1e-5, noise_seed=3)
    batches = [
        [closed_loop.Job(mode, _values(), 0.3, plant) for mode in ("skyhook", "lyapunov")],
        [closed_loop.Job(mode, _values(), 0.3, plant) for mode in ("groundhook", "balance")],
    ]
    with closed_loop.Workers(2) as workers:
        first = closed_loop.run_many(batches[0], workers=workers)
        pool = workers._pool
        second = closed_loop.run_many(batches[1], workers=workers)
        assert pool is not None and workers._pool is pool  # not started again
    assert workers._pool is None  # stopped at the end of the block
    for jobs, many in zip(batches, (first, second), strict=True):
        for job, (result, _) in zip(jobs, many, strict=True):
            alone = closed_loop.run(job.mode, job.controller, job.duration, job.plant)
            np.testing.assert_array_equal(result.damping, alone.damping)
            np.testing.assert_array_equal(result.state, alone.state)


def test_values_by_name_are_checked_by_the_node_rules() -> None:
    typed = closed_loop.controller_settings(_values(hold_time=0.2), "balance")
    assert typed.mode == "balance" and typed.hold_time == 0.2
    assert closed_loop.controller_settings(typed) == typed
    for bad in (
        {"lock_rate_threshold": [1.0, 1.0, 1.0, 1.0]},
        {"passive_damping": [1e6, 1.0, 1.0, 1.0]},
        {"hold_time": float("nan")},
    ):
        reason = PARAMETERS.validate(bad)
        assert reason is not None
        with pytest.raises(ValueError) as err:
            closed_loop.run("passive", _values(**bad), 0.1)
        assert str(err.value) == reason
    with pytest.raises(ValueError, match="^mode: must be one of"):
        closed_loop.controller_settings(typed, "nope")
