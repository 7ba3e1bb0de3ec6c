"""Issue 21, the pure parts (no rclpy): the shared option rules, the demo's peak marks,
``dock tune``'s front in units and its pick, held joints in a report, the dampers zoom,
dense signals drawn as lines, the optimiser's zero-load refusal and cancel wording, and a
failed campaign case that passes nothing."""

from __future__ import annotations

import argparse
import math
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from test_summary import hand_made_run  # tests/unit is on sys.path

from dock_common import paper_tables as P
from dock_common.units import displacement_from_paper
from dock_tools.commands.options import SEED, Number, count, seconds


# ------------------------------------------------------------------ option rules
@pytest.mark.parametrize(
    "rule, text, ok",
    [
        (Number(), "nan", False),
        (Number(), "inf", False),
        (Number(), "-1e12", True),
        (seconds(), "0", False),
        (seconds(), "1e-17", True),  # a duration's floor is the run-length check's
        (seconds(wait=True), "0", True),
        (seconds(wait=True), "-1", False),
        (seconds(wait=True), "nan", False),
        (seconds(wait=True), "1e9", False),  # at most a day
        (SEED, "-1", False),
        (SEED, "4294967295", True),
        (SEED, "4294967296", False),
        (SEED, "1.5", False),
        (count(1, 1000), "1000000000", False),
        (count(1, 1000), "0", False),
    ],
)
def test_option_rules(rule: Number, text: str, ok: bool) -> None:
    if ok:
        rule(text)
    else:
        with pytest.raises(argparse.ArgumentTypeError, match="must be"):
            rule(text)


# ------------------------------------------------------------------ item 21
def test_demo_table_marks_peaks_above_the_control_amplitude(capsys) -> None:
    from dock_tools.commands.demo import _print_table

    # the README's demo: Gyro-Y 25.44 deg > 20, Slide-Z 24.95 mm > 17 (both below limited)
    peaks = displacement_from_paper([38.66, 25.44, 69.12, 24.95])
    _print_table(peaks, peaks)
    rows = {line.split()[0]: line for line in capsys.readouterr().out.splitlines() if line}
    assert "!" not in rows["Gyro-X"] and "!" not in rows["Gyro-Z"]
    assert rows["Gyro-Y"].count("!") == 2 and "!!" not in rows["Gyro-Y"]  # sensor and model
    assert rows["Slide-Z"].count("!") == 2 and "!!" not in rows["Slide-Z"]
    assert P.amplitude_marks(peaks) == ["", "!", "", "!"]
    over = displacement_from_paper([71.0, 0.0, 0.0, 0.0])
    assert P.amplitude_marks(over) == ["!!", "", "", ""]


# ------------------------------------------------------------------ item 24
@dataclass
class _Outcome:
    capture_s: float | None
    offsets: tuple[float, ...]
    base_peak_rate: float


@dataclass
class _Trial:
    number: int
    values: tuple[float, ...]
    outcomes: list[_Outcome]
    x: dict[str, float] = field(default_factory=lambda: {"lead_time": 0.1})


def test_tune_front_in_units_and_the_pick() -> None:
    from dock_tools.commands.tune import front_table, pick

    off = (math.radians(1.5), 0.0, 0.0, 0.4e-3)
    a = _Trial(1, (0.9, 0.75, 0.01, 1.0), [_Outcome(1.8, off, 0.01)])  # margin 10 %
    b = _Trial(2, (0.5, 0.6, 0.02, 2.0), [_Outcome(1.0, off, 0.02)])  # margin 40 %
    c = _Trial(3, (0.2, 1.5, 0.00, 0.5), [_Outcome(0.4, off, 0.00)])  # misses the offset
    assert pick([a, b, c]) == (b, True)
    assert pick([c]) == (c, False)
    assert pick([]) == (None, False)
    lines = front_table([b], ["lead_time"], ["pulse_6d"])
    assert "pulse_6d capture [s]" in lines[0] and "held gyro [deg]" in lines[0]
    assert "held slide [mm]" in lines[0] and "base rate [deg/s]" in lines[0]
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    assert cells == ["2", "0.1", "1.000", "1.50", "0.400", "1.15", "2", "+40%"]


# ------------------------------------------------------------------ item 25
def test_a_joint_held_by_its_lock_is_held_not_unsettled(tmp_path: Path) -> None:
    from dock_tools.analysis.markdown import summary_markdown
    from dock_tools.analysis.summary import summarize

    run = hand_made_run()  # Gyro-X settles at 1.4 s, all locks engaged for good at 3.1 s
    s = summarize(run)
    gx = s["joints"]["gyro_x"]
    assert gx["held_by_lock_s"] == pytest.approx(3.1) and gx["settling_time_s"] is not None
    gx["settling_time_s"] = None  # as a joint captured away from zero
    md = summary_markdown(s)
    row = next(line for line in md.splitlines() if line.startswith("| Gyro-X"))
    assert row.endswith("| held from 3.100 |"), row
    assert "held from" in md and "captured where it stood" in md


def test_sim_node_d_and_r_descriptions_say_what_they_are() -> None:
    from dock_sim.sim_settings import PARAMETERS

    text = {p.name: p.description for p in PARAMETERS}
    assert "next joint" in text["d"] and "docking plate" in text["d"]
    assert "centre of mass" in text["r"]


# ------------------------------------------------------------------ item 23
def test_dampers_figure_zooms_on_collision_and_capture(tmp_path: Path) -> None:
    from dock_tools.figures.dampers import plot_dampers, zoom_window

    run = hand_made_run()  # load at 0 s, captured at 3.1 s, record to 6 s
    lo, hi = zoom_window(run) or (None, None)
    assert lo is None  # 3.8 s of a 6.5 s record: nothing to zoom in on
    long = _stretched(run, 48.0)
    lo, hi = zoom_window(long)
    assert lo == pytest.approx(-0.2) and hi == pytest.approx(3.1 + 0.5)
    import matplotlib.image as mpimg

    path = plot_dampers(tmp_path / "dampers.png", long)
    assert mpimg.imread(path).shape[0] > 1100  # four rows of panels


def _stretched(run, end: float):
    """``run`` with its damper record continued (locks held) to ``end`` [s]."""
    import dataclasses

    ds = run.damper_state
    extra = np.arange(ds.t[-1] + 0.01, end, 0.01)
    t = np.concatenate([ds.t, extra])

    def grow(a):
        return np.concatenate([a, np.repeat(a[-1:], extra.size, axis=0)])

    fields = {f.name: getattr(ds, f.name) for f in dataclasses.fields(ds)}
    grown = {k: (t if k == "t" else grow(v)) for k, v in fields.items()}
    return dataclasses.replace(run, damper_state=type(ds)(**grown))


def test_a_dense_signal_is_drawn_as_lines_not_a_solid_band() -> None:
    from dock_tools.figures.common import draw_signal, pyplot

    t = np.linspace(0.0, 50.0, 5001)
    y = 20.0 * np.exp(-t / 200.0) * np.sin(2 * np.pi * 2.0 * t)  # 100 oscillations
    plt = pyplot()
    fig, ax = plt.subplots()
    draw_signal(ax, t, y, label="slide")
    assert not ax.collections, "a filled band hides the oscillation"
    assert any(line.get_xdata().size == t.size for line in ax.lines)  # the signal itself
    plt.close(fig)


# ------------------------------------------------------------------ item 5
def test_optimiser_refuses_a_zero_load_and_says_cancelled() -> None:
    from dock_controller.fitness import StiffnessProblem, optimize_stiffness
    from dock_controller.pso import PSOSettings
    from dock_controller.stiffness_request import problem_from_request, stiffness_request

    with pytest.raises(ValueError, match=r"^force, torque: the load is zero"):
        problem_from_request(stiffness_request(dict(force=[0.0, 0.0, 0.0], torque=[0.0, 0.0, 0.0])))
    problem_from_request(
        stiffness_request(dict(force=[0.0, 0.0, 0.0], torque=[0.0, 0.0, 1.0]))
    )  # one non-zero is a load
    cancel = threading.Event()
    cancel.set()
    result = optimize_stiffness(
        StiffnessProblem(), PSOSettings(swarm_size=4, max_iterations=2), cancel=cancel
    )
    assert result.message.startswith("cancelled after 0 iterations"), result.message
    assert "limited amplitude" not in result.message and not result.success


def test_a_horizon_shorter_than_the_pulse_names_the_horizon() -> None:
    """Issue 21 item 17: a tiny horizon was reported as "pulse: must be in (0, horizon]"."""
    from dock_controller.stiffness_request import problem_from_request, stiffness_request

    with pytest.raises(ValueError, match=r"^horizon: must be at least the pulse duration"):
        problem_from_request(stiffness_request(dict(horizon=0.001)))
    with pytest.raises(ValueError, match=r"^pulse: must be finite and >= 0"):
        problem_from_request(stiffness_request(dict(pulse=-1.0)))


# ------------------------------------------------------------------ item 9
def test_a_failed_campaign_case_passes_no_criterion() -> None:
    from dock_tools.campaign.cases import PEAK_NAMES, _criteria
    from dock_tools.campaign.config import parse_config

    config = parse_config({"scenario": "pulse"})
    row = {name: 0.0 for name in PEAK_NAMES}
    row.update(status="integration failed: step size too small", capture_time_s=0.0)
    row["peak_base_rate_rad_s"] = 0.0
    _criteria(config, row, 0.0)
    assert row["pass"] is False
    assert all(row[f"pass_{c}"] is False for c in ("joint_limit", "capture", "base_rate"))
    assert math.isnan(row["margin_min"]) and math.isnan(row["margin_joint_limit"])
