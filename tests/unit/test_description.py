"""The mechanism file and its reader (dock_sim.description, no rclpy).

The shipped dock_paper.urdf reads back as the paper's tables to the last digit (so
every figure and test gives today's numbers), and every description the model cannot
represent is refused with one line naming the element.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from dock_common import paper_tables as P
from dock_sim.description import (
    PAPER,
    Mechanism,
    MechanismError,
    default_file,
    parse_mechanism,
    read_mechanism,
)
from dock_sim.urdf import robot_description

SHIPPED = default_file()
TEXT = SHIPPED.read_text(encoding="utf-8")


def test_shipped_file_is_the_paper_to_the_last_digit():
    m = read_mechanism()
    assert SHIPPED.name == "dock_paper.urdf" and m.source == str(SHIPPED)
    for name in ("mass", "inertia", "d", "r"):
        np.testing.assert_array_equal(getattr(m.body, name), getattr(P.TABLE2, name))
    np.testing.assert_array_equal(m.limited_amplitude, P.LIMITED_AMPLITUDE)
    np.testing.assert_array_equal(m.control_amplitude, P.CONTROL_AMPLITUDE)
    np.testing.assert_array_equal(m.stiffness, P.STIFFNESS_TABLE6)
    np.testing.assert_array_equal(m.damping_off, P.MR_DAMPING_OFF)
    np.testing.assert_array_equal(m.damping_max, P.MR_DAMPING_MAX)
    np.testing.assert_array_equal(m.lock_holding, P.LOCK_HOLDING)
    assert (m.mr_time_constant, m.mr_current_max) == (P.MR_TIME_CONSTANT, P.MR_CURRENT_MAX)
    assert (m.lock_kinetic_ratio, m.lock_engage_time) == (
        P.LOCK_KINETIC_RATIO,
        P.LOCK_ENGAGE_TIME,
    )
    assert m == PAPER
    assert m.urdf == TEXT
    # and the generator still writes exactly the shipped file (python -m dock_sim.urdf)
    assert robot_description(PAPER) == TEXT


def test_devices_follow_the_file():
    dev = read_mechanism().devices()
    np.testing.assert_array_equal(dev.damping_max, P.MR_DAMPING_MAX)
    np.testing.assert_array_equal(dev.holding, P.LOCK_HOLDING)
    assert dev.time_constant == P.MR_TIME_CONSTANT


def test_edits_are_read():
    text = TEXT.replace('<mass value="200.0"/>', '<mass value="500.0"/>')
    text = text.replace(
        'ixx="55.0" ixy="0" ixz="0" iyy="55.0"', 'ixx="137.5" ixy="0" ixz="0" iyy="137.5"'
    )
    text = text.replace('izz="50.0"/>', 'izz="125.0"/>')
    m = parse_mechanism(text)
    assert m.body.mass[0] == 500.0
    np.testing.assert_array_equal(m.body.inertia[0], [137.5, 137.5, 125.0])
    # a joint origin off the Z axis is representable (d_k is a 3-vector in the model)
    text = re.sub(
        r'(<joint name="slide_z".*?<origin xyz=")[^"]*"', r'\g<1>0.01 0.0 0.25"', text, flags=re.S
    )
    np.testing.assert_array_equal(parse_mechanism(text).body.d[3], [0.01, 0.0, 0.25])
    assert Mechanism(body=m.body) != PAPER


def _one_line(err: pytest.ExceptionInfo[MechanismError]) -> str:
    message = str(err.value)
    assert "\n" not in message and message
    return message


def _refused(text: str) -> str:
    with pytest.raises(MechanismError) as err:
        parse_mechanism(text, "mine.urdf")
    message = _one_line(err)
    assert message.startswith("mine.urdf")
    return message


def test_missing_file_and_not_xml(tmp_path: Path):
    with pytest.raises(MechanismError) as err:
        read_mechanism(tmp_path / "nope.urdf")
    assert "nope.urdf: no such file" in _one_line(err)
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link></robot>")
    with pytest.raises(MechanismError) as err:
        read_mechanism(bad)
    assert "not XML" in _one_line(err)
    assert "root element must be <robot>" in _refused("<mujoco/>")


@pytest.mark.parametrize(
    "old,new,names",
    [
        # another topology: an extra segment, a missing joint, a re-parented joint
        (
            "</robot>",
            '<link name="arm"/><joint name="extra" type="fixed"><parent link="base_link"/>'
            '<child link="arm"/></joint></robot>',
            '<link name="arm">',
        ),
        (
            '<joint name="gyro_y" type="revolute">',
            '<joint name="gyro_y" type="continuous">',
            "gyro_y",
        ),
        ('<parent link="gyro_frame_3"/>', '<parent link="base_link"/>', "<parent>"),
        # joint axes not as the model's
        ('<axis xyz="0 1 0"/>', '<axis xyz="1 0 0"/>', '"gyro_y"> <axis> xyz'),
        # a tilted joint frame, an offset gyro joint
        ('rpy="0 0 0"/><axis xyz="0 0 1"', 'rpy="0 0.1 0"/><axis xyz="0 0 1"', "rpy"),
        # inertia: not positive definite, products of inertia, negative mass, no inertial
        ('izz="50.0"', 'izz="-50.0"', '<link name="base_link"> <inertia>'),
        ('ixy="0" ixz="0" iyy="55.0"', 'ixy="60" ixz="0" iyy="55.0"', "positive definite"),
        ('ixy="0" ixz="0" iyy="55.0"', 'ixy="1" ixz="0" iyy="55.0"', "ixy, ixz, iyz must be 0"),
        ('izz="50.0"', 'izz="500.0"', "triangle inequality"),
        ('<mass value="8.0"/>', '<mass value="-8.0"/>', '<link name="sliding_frame_2"> <mass>'),
        # limits and the extension
        ('lower="-1.2217304763960306"', 'lower="-1.0"', "<limit>"),
        ("<dock:devices ", "<dock:gadgets ", "<dock:gadgets>"),
        ('control_amplitude="0.8726646259971648"', 'control_amplitude="2.0"', "control_amplitude"),
        ('<dock:joint name="slide_z"', '<dock:joint name="slide_q"', "slide_q"),
    ],
)
def test_refused_with_one_line_naming_the_element(old: str, new: str, names: str):
    assert old in TEXT, old
    message = _refused(TEXT.replace(old, new, 1))
    assert names in message, message


def test_gyro_joints_share_one_point():
    text = re.sub(
        r'(<joint name="gyro_z".*?<origin xyz=")[^"]*"', r'\g<1>0.0 0.0 0.1"', TEXT, flags=re.S
    )
    assert "share one point" in _refused(text)


# ---- the docking target (Table 7) ---------------------------------------------------


def test_shipped_target_is_table7_and_edits_are_read():
    from dock_sim.docking_experiment import DockingScenario
    from dock_sim.target_description import default_target_file, parse_target, read_target

    got, want = read_target(), DockingScenario()
    for name in ("target_inertia", "target_offset", "target_velocity", "target_angular_velocity"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
    assert (got.target_mass, got.probe_radius) == (want.target_mass, want.probe_radius)
    np.testing.assert_array_equal(got.probe_offset, want.probe_offset)
    text = default_target_file().read_text().replace('<mass value="2.0"/>', '<mass value="20.0"/>')
    assert parse_target(text).target_mass == 20.0


@pytest.mark.parametrize(
    "old,new,names",
    [
        ('<mass value="2.0"/>', '<mass value="0.0"/>', '<link name="target"> <mass>'),
        (
            '<origin xyz="0 0 0" rpy="0 0 0"/><mass',
            '<origin xyz="0 0 0.1" rpy="0 0 0"/><mass',
            "centroid",
        ),
        ('<dock:probe radius="0.05"/>', "", "<dock:probe> is missing"),
        ('velocity="-0.5 -0.5 -0.5"', 'velocity="-0.5 -0.5"', "<dock:approach> velocity"),
        ("</robot>", '<link name="second"/></robot>', '<link name="second">'),
    ],
)
def test_target_refused_with_one_line_naming_the_element(old: str, new: str, names: str):
    from dock_sim.target_description import default_target_file, parse_target

    text = default_target_file().read_text()
    assert old in text, old
    with pytest.raises(MechanismError) as err:
        parse_target(text.replace(old, new, 1), "target.urdf")
    assert names in _one_line(err)


# ---- a campaign config's mechanism: key ----------------------------------------------


def test_campaign_mechanism_key(tmp_path: Path):
    import yaml

    from dock_tools.campaign.cases import run_case
    from dock_tools.campaign.config import ConfigError, load_config, parse_config

    heavy = tmp_path / "chaser.urdf"
    heavy.write_text(TEXT.replace('<mass value="200.0"/>', '<mass value="500.0"/>'))
    base = {"scenario": "pulse", "cases": 2, "duration_s": 1.0, "rtol": 1e-6, "atol": 1e-8}
    base["criteria"] = {"capture_within_s": None}
    (tmp_path / "c.yaml").write_text(yaml.safe_dump({**base, "mechanism": "chaser.urdf"}))
    config = load_config(tmp_path / "c.yaml")  # relative to the config's folder
    assert config.mechanism == str(heavy.resolve()) and config.raw["mechanism"] == config.mechanism
    ours = run_case(config, 0)
    paper = run_case(parse_config(base), 0)
    assert ours["status"] == paper["status"] == "ok"
    assert ours["peak_x4_rad"] != paper["peak_x4_rad"]  # the base mass matters
    assert parse_config(config.raw).mechanism == config.mechanism  # what workers re-read
    with pytest.raises(ConfigError) as err:
        parse_config({**base, "mechanism": str(tmp_path / "none.urdf")})
    assert str(err.value).startswith("mechanism: ") and "no such file" in str(err.value)
