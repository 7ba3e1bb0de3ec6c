"""dock_ros2cli.message_yaml: message <-> YAML on the generated classes (no rclpy).

Expectations come from the interface definitions themselves (the .msg/.srv text and
the generated classes' defaults), not from this module's own output.
"""

from __future__ import annotations

import math

import pytest
import yaml
from geometry_msgs.msg import Vector3
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from dock_msgs.msg import DamperCommand, EncoderReading
from dock_msgs.srv import OptimizeStiffness, StartScenario
from dock_ros2cli.message_yaml import (
    InterfaceTypeError,
    MessageFieldError,
    interface_class,
    message_to_dict,
    message_to_yaml,
    parse_yaml_values,
    set_message_fields,
    type_name_of,
)


def test_interface_class_resolves_long_and_short_names() -> None:
    assert interface_class("dock_msgs/srv/StartScenario", "srv") is StartScenario
    assert interface_class("dock_msgs/StartScenario", "srv") is StartScenario
    assert interface_class("sensor_msgs/msg/JointState") is JointState
    assert type_name_of(JointState()) == "sensor_msgs/msg/JointState"


@pytest.mark.parametrize(
    "name, kind",
    [
        ("dock_msgs/srv/NoSuchThing", "srv"),
        ("no_such_pkg/msg/X", "msg"),
        ("not a type", "msg"),
        ("dock_msgs/msg/DamperCommand", "srv"),  # a message where a service is wanted
        ("dock_msgs/srv/StartScenario", "msg"),
    ],
)
def test_interface_class_refuses_bad_names(name: str, kind: str) -> None:
    with pytest.raises(InterfaceTypeError):
        interface_class(name, kind)


def test_empty_request_keeps_every_default() -> None:
    request = set_message_fields(OptimizeStiffness.Request(), parse_yaml_values("{}"))
    assert request == OptimizeStiffness.Request()
    assert parse_yaml_values("") == {} and parse_yaml_values(None) == {}


def test_fields_nested_arrays_and_int_to_float() -> None:
    request = set_message_fields(
        StartScenario.Request(),
        parse_yaml_values(
            "{scenario: custom, magnitude: 50, force: {x: 1, y: 2.5}, duration: 0.02, reset: true}"
        ),
    )
    assert request.scenario == "custom"
    assert request.magnitude == 50.0 and isinstance(request.magnitude, float)
    assert request.force == Vector3(x=1.0, y=2.5, z=0.0)
    assert request.torque == Vector3()
    assert request.reset is True
    cmd = set_message_fields(
        DamperCommand(),
        {
            "damping": [1, 2, 3, 4.5],
            "lock": [True, False, True, False],
            "header": {"frame_id": "base_link", "stamp": {"sec": 3}},
        },
    )
    assert list(cmd.damping) == [1.0, 2.0, 3.0, 4.5]
    assert list(cmd.lock) == [True, False, True, False]
    assert cmd.header.frame_id == "base_link" and cmd.header.stamp.sec == 3


@pytest.mark.parametrize(
    "values, needle",
    [
        ({"no_such_field": 1}, "no_such_field"),
        ({"force": {"w": 1.0}}, "force.w"),
        ({"magnitude": "large"}, "magnitude"),
        ({"reset": 1}, "reset"),
        ({"scenario": 5}, "scenario"),
        ({"force": 3.0}, "force"),
    ],
)
def test_bad_values_name_the_field(values: dict, needle: str) -> None:
    with pytest.raises(MessageFieldError, match=needle.replace(".", r"\.")):
        set_message_fields(StartScenario.Request(), values)


def test_integer_range_and_array_kinds() -> None:
    with pytest.raises(MessageFieldError, match="swarm_size"):
        set_message_fields(OptimizeStiffness.Request(), {"swarm_size": -1})
    with pytest.raises(MessageFieldError, match="seed"):
        set_message_fields(OptimizeStiffness.Request(), {"seed": 2**32})
    with pytest.raises(MessageFieldError, match=r"weights\[1\]"):
        set_message_fields(OptimizeStiffness.Request(), {"weights": [0.5, "x"]})
    with pytest.raises(MessageFieldError, match="lower_bound"):
        set_message_fields(OptimizeStiffness.Request(), {"lower_bound": 1.0})


@pytest.mark.parametrize("text", ["{a: 1", "[1, 2]", "just text", "a: b: c"])
def test_malformed_or_non_mapping_yaml(text: str) -> None:
    with pytest.raises(MessageFieldError):
        parse_yaml_values(text)


def test_to_yaml_round_trips_through_an_independent_parser() -> None:
    msg = JointState(
        header=Header(frame_id="world"),
        name=["gyro_x", "slide_z"],
        position=[0.5, -1.25e-3],
        velocity=[float("nan"), 2.0],
    )
    msg.header.stamp.sec = 12
    msg.header.stamp.nanosec = 500
    parsed = yaml.safe_load(message_to_yaml(msg))
    assert list(parsed) == ["header", "name", "position", "velocity", "effort"]
    assert parsed["header"] == {"stamp": {"sec": 12, "nanosec": 500}, "frame_id": "world"}
    assert parsed["name"] == ["gyro_x", "slide_z"]
    assert parsed["position"] == [0.5, -1.25e-3]
    assert math.isnan(parsed["velocity"][0]) and parsed["velocity"][1] == 2.0
    assert parsed["effort"] == []
    # and back into a message of the same type: equal field by field
    again = set_message_fields(JointState(), {k: v for k, v in parsed.items() if k != "velocity"})
    assert again.header == msg.header and list(again.position) == list(msg.position)


def test_truncation_of_long_arrays() -> None:
    msg = JointState(position=[float(i) for i in range(200)])
    assert message_to_dict(msg, truncate=3)["position"] == [0.0, 1.0, 2.0, "..."]
    assert len(message_to_dict(msg)["position"]) == 200


def test_message_with_every_integer_kind() -> None:
    reading = set_message_fields(EncoderReading(), {"counts": -5, "angle": 0.25})
    assert message_to_dict(reading)["counts"] == -5
    assert message_to_dict(reading)["angle"] == 0.25
