"""dock_tools.figures on a hand-made run (no bag, no rclpy): every report figure is a PNG
with something drawn, a figure without its data is not written, and matplotlib is set up
in one place only (figures.common)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_summary import hand_made_run  # tests/unit is on sys.path

from dock_tools.analysis.run import Run
from dock_tools.analysis.summary import summarize
from dock_tools.figures.base import plot_base_velocity
from dock_tools.figures.contact import plot_contact
from dock_tools.figures.dampers import plot_dampers
from dock_tools.figures.joints import plot_joints, plot_joints_report
from dock_tools.figures.tradeoff import plot_tradeoff


def _check_png(path: Path, min_height: int = 400, min_width: int = 600) -> None:
    import matplotlib.image as mpimg

    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", path
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > min_height and img.shape[1] > min_width, img.shape
    assert float(np.ptp(img[..., :3])) > 0.5, f"{path} is blank"


def test_report_figures_of_a_hand_made_run(tmp_path: Path) -> None:
    run = hand_made_run()
    summary = summarize(run)
    paths = [
        plot_joints_report(tmp_path / "joints.png", run, summary),
        plot_base_velocity(tmp_path / "base.png", run),
        plot_contact(tmp_path / "contact.png", run),
        plot_dampers(tmp_path / "dampers.png", run),
    ]
    for p in paths:
        assert p is not None
        _check_png(p)


def test_figures_without_their_data_are_not_written(tmp_path: Path) -> None:
    empty = Run(bag=Path("empty"), time_base="", origin=0.0, origin_label="first sample")
    summary = summarize(empty)
    assert plot_joints_report(tmp_path / "j.png", empty, summary) is None
    assert plot_base_velocity(tmp_path / "b.png", empty) is None
    assert plot_contact(tmp_path / "c.png", empty) is None
    assert plot_dampers(tmp_path / "d.png", empty) is None
    run = hand_made_run()
    run.load.wrench[:] = 0.0  # a load topic that is zero throughout: no contact figure
    assert plot_contact(tmp_path / "c.png", run) is None
    assert list(tmp_path.iterdir()) == []


def test_joint_series_and_tradeoff_figures(tmp_path: Path) -> None:
    t = np.linspace(0.0, 5.0, 501)
    joints = np.outer(np.exp(-t) * np.sin(6 * t), [0.5, 0.3, 0.2, 0.01])
    _check_png(
        plot_joints(
            tmp_path / "demo.png", {"sensors": (t, joints), "model": (t, 0.9 * joints)}, "demo"
        )
    )
    results = {
        f"skyhook g={g}": {
            "base_peak_rate": 0.05 * g,
            "capture_s": 1.0 + g,
            "simulated_s": 10.0,
            "mode": "skyhook",
        }
        for g in (1, 2)
    }
    results["skyhook g=3"] = {
        "base_peak_rate": 0.2,
        "capture_s": None,
        "simulated_s": 10.0,
        "mode": "skyhook",
    }
    plot_tradeoff(tmp_path / "tradeoff.png", results, "g", "pulse_6d", 10.0)
    _check_png(tmp_path / "tradeoff.png", 300, 500)


@pytest.mark.parametrize("package", ["dock_tools", "dock_controller", "dock_sim"])
def test_matplotlib_is_set_up_in_one_place(package: str) -> None:
    root = Path(__file__).resolve().parents[2] / "ros2_ws" / "src" / package / package
    users = sorted(
        str(p.relative_to(root))
        for p in root.rglob("*.py")
        if "matplotlib.use(" in p.read_text(encoding="utf-8")
    )
    assert users == (["figures/common.py"] if package == "dock_tools" else [])


def test_figures_import_no_rclpy() -> None:
    code = (
        "import sys, dock_tools.figures.joints, dock_tools.figures.base, "
        "dock_tools.figures.contact, dock_tools.figures.dampers, "
        "dock_tools.figures.tradeoff, dock_tools.figures.study; "
        "assert 'rclpy' not in sys.modules, 'rclpy imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_study_figures_and_report(tmp_path: Path) -> None:
    """A tiny study (2 runs, 4 particles, 3 iterations, 5 s): write_report with the study
    figures writes Figs. 9 to 14 and lists them in summary.json; without, the CSV only."""
    from dock_controller.stiffness_request import problem_from_request, stiffness_request
    from dock_controller.study import run_study, write_report
    from dock_tools.figures.study import FIGURE_NAMES, write_figures

    problem, settings, _ = problem_from_request(
        stiffness_request(dict(swarm_size=4, max_iterations=3, horizon=5.0, seed=1))
    )
    study = run_study(2, 1, problem, settings)
    result = write_report(study, tmp_path / "plots", figures=write_figures)
    names = ["fig09_fitness.png", "fig10_stiffness.png", *FIGURE_NAMES]
    assert [Path(result["files"][k]).name for k in result["files"] if k != "csv"] == names
    for name in names:
        _check_png(tmp_path / "plots" / name, 300, 600)
    write_report(study, tmp_path / "csv-only")
    assert sorted(p.name for p in (tmp_path / "csv-only").iterdir()) == [
        "study.csv",
        "summary.json",
    ]
