"""dock_tools.analysis.summary and .markdown on hand-made runs (no bag, no rclpy): peaks
against Table 1, settling (the closed-form crossing of a Gaussian bump), base velocity in
inertial axes, contact episodes, lock events and capture, and the Markdown page."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from dock_common.units import DEG, MM
from dock_tools.analysis.markdown import summary_markdown
from dock_tools.analysis.run import (
    BaseOdometry,
    DamperStates,
    JointSeries,
    LoadSeries,
    Run,
    ScenarioInfo,
    note_gaps,
)
from dock_tools.analysis.summary import jsonable, summarize, summarize_joints


def test_joint_summary_against_table1() -> None:
    t = np.arange(-1.0, 5.0, 0.01)
    bump = np.exp(-(((t - 1.0) / 0.2) ** 2))
    joints = {  # gyro_x between control (50) and limited (70); gyro_z above limited
        "gyro_x": JointSeries("gyro_x", t, 60.0 * DEG * bump, "/joint_states"),
        "gyro_z": JointSeries("gyro_z", t, -95.0 * DEG * bump, "/joint_states"),
        "slide_z": JointSeries("slide_z", t, 5.0 * MM * bump, "/joint_states"),
    }
    run = Run(bag=Path("x"), time_base="", origin=0.0, origin_label="", joints=joints)
    s = summarize_joints(run)
    assert s["gyro_x"]["peak"] == pytest.approx(60.0) and s["gyro_x"]["unit"] == "deg"
    assert s["gyro_x"]["band"] == "between control and limited amplitude"
    assert s["gyro_x"]["meets_control_amplitude"] and s["gyro_x"]["within_limited_amplitude"]
    assert s["gyro_z"]["peak_signed"] == pytest.approx(-95.0)
    assert s["gyro_z"]["band"] == "above limited amplitude"
    assert s["slide_z"]["peak"] == pytest.approx(5.0) and s["slide_z"]["unit"] == "mm"
    assert s["slide_z"]["band"] == "below control amplitude"
    assert s["slide_z"]["peak_over_control"] == pytest.approx(5.0 / 17.0)
    # |x| > 2 % of the peak while |t − 1| < 0.2 √ln 50
    assert s["gyro_x"]["settling_time_s"] == pytest.approx(
        1.0 + 0.2 * math.sqrt(math.log(50)), abs=2e-3
    )
    assert s["gyro_y"]["peak"] is None and s["gyro_y"]["source"] is None


def hand_made_run() -> Run:
    """100 Hz from t = −0.5 to 6 s: Gyro-X bump of 60 deg at 1 s, the base turned 90° about
    Z with 0.1 m/s along base_link X, one 0.2 s contact (50 N along Z), all four locks
    engaged for good at 3.1 s, and 0.5 s of /dock/load lost after 4 s."""
    t = np.round(np.arange(-0.5, 6.0 + 1e-9, 0.01), 9)
    bump = np.exp(-(((t - 1.0) / 0.2) ** 2))
    n = t.size
    q = np.tile([math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)], (n, 1))
    v_body = np.tile([0.1, 0.0, 0.0], (n, 1))
    wrench = np.zeros((n, 6))
    wrench[(t > 1.995) & (t < 2.195), 2] = 50.0
    keep = (t <= 4.0) | (t >= 4.5)
    locks = np.where(t[:, None] < 3.0, 0, np.where(t[:, None] < 3.1, 1, 2)) * np.ones((1, 4))
    four = np.full((n, 4), 0.01)
    run = Run(
        bag=Path("hand-made"),
        time_base="header stamps (simulated time)",
        origin=10.0,
        origin_label="docking load start",
        joints={"gyro_x": JointSeries("gyro_x", t, 60.0 * DEG * bump, "/joint_states")},
        joint_source="/joint_states",
        base=BaseOdometry(t, np.zeros((n, 3)), q, v_body, np.zeros((n, 3))),
        load=LoadSeries(t[keep], wrench[keep]),
        damper_state=DamperStates(
            t, four, four, four * 0, four * 0, locks, four * 0, 0.001 * np.maximum(t, 0.0)
        ),
        scenarios=[ScenarioInfo(0.0, "docking", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.01)],
    )
    note_gaps(run)
    return run


def test_summary_of_a_hand_made_run() -> None:
    s = summarize(hand_made_run())
    gx = s["joints"]["gyro_x"]
    assert gx["peak"] == pytest.approx(60.0) and gx["peak_time_s"] == pytest.approx(1.0)
    assert gx["settling_time_s"] == pytest.approx(1.0 + 0.2 * math.sqrt(math.log(50)), abs=2e-3)
    assert s["joints"]["gyro_y"]["peak"] is None
    lin = s["base"]["linear_velocity_mm_s"]
    assert lin["Y"]["peak"] == pytest.approx(100.0) and lin["X"]["peak"] < 1e-9
    c = s["contact"]
    assert c["episodes"] == 1 and c["total_duration_s"] == pytest.approx(0.2)
    assert c["episode_list"][0]["impulse"][2] == pytest.approx(50.0 * 0.2)
    d = s["dampers"]
    assert d["state"]["captured_s"] == pytest.approx(3.1)
    assert d["state"]["final_lock_state"] == ["engaged"] * 4
    assert len(d["lock_events"]) == 8  # released → engaging → engaged, four joints
    assert d["state"]["dissipated_energy_J"] == pytest.approx(0.006)
    assert list(s["gaps"]) == ["/dock/load"]
    assert s["gaps"]["/dock/load"][0] == [pytest.approx(4.0), pytest.approx(4.5)]
    assert any("messages missing on /dock/load" in w for w in s["warnings"])
    json.dumps(jsonable(s), allow_nan=False)  # JSON-ready: no NaN left


def test_markdown_page_of_a_hand_made_run() -> None:
    s = summarize(hand_made_run())
    md = summary_markdown(s, ["joints.png"])
    assert md.startswith("# Run report: hand-made\n")
    assert "| Gyro-X | 60.00 deg | 1.000 | 50.0 deg | 70.0 deg | 1.20 |" in md
    assert "| Slide-Z | – mm |" in md  # not recorded
    assert "**0.2 s** in total, in 1 episode(s)" in md
    assert "0.18 s with the bionic mechanism" in md  # a docking run
    assert "All four locks engaged for good (captured) at t = 3.100 s." in md
    assert "- [joints.png](joints.png)" in md
