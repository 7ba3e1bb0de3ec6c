"""docs/foxglove/dock_layout.json: valid JSON, current, and naming only what the suite publishes."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from dock_common import topics
from dock_common.paper_tables import CONTROL_AMPLITUDE, LIMITED_AMPLITUDE
from dock_msgs.msg import DamperState

ROOT = Path(__file__).resolve().parents[2]
LAYOUT = ROOT / "docs/foxglove/dock_layout.json"
#: What sim_node publishes that the layout may name, with the message class.
PUBLISHED = {
    "/" + topics.JOINT_STATES.lstrip("/"): JointState,
    "/" + topics.DAMPER_STATE.lstrip("/"): DamperState,
    "/" + topics.MARKERS.lstrip("/"): MarkerArray,
    "/" + topics.ROBOT_DESCRIPTION.lstrip("/"): None,
}


def _generator():
    spec = importlib.util.spec_from_file_location("make_layout", LAYOUT.with_name("make_layout.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_layout_is_json_and_current() -> None:
    data = json.loads(LAYOUT.read_text(encoding="utf-8"))
    assert {"configById", "layout"} <= set(data)
    assert LAYOUT.read_text(encoding="utf-8") == _generator().text(), (
        "regenerate with python docs/foxglove/make_layout.py"
    )

    def leaves(node):
        if isinstance(node, str):
            yield node
        else:
            yield from leaves(node["first"])
            yield from leaves(node["second"])

    assert sorted(leaves(data["layout"])) == sorted(data["configById"])


def test_layout_names_only_published_topics_and_fields() -> None:
    config = json.loads(LAYOUT.read_text(encoding="utf-8"))["configById"]
    three_d = config["3D!dock"]
    named = set(three_d["topics"]) | {
        layer["topic"] for layer in three_d["layers"].values() if "topic" in layer
    }
    references = []
    for key, panel in config.items():
        for path in panel.get("paths", []):
            value = path["value"]
            try:
                references.append(float(value))
                continue
            except ValueError:
                pass
            m = re.fullmatch(r"(/[\w/]+)\.(\w+)\[(\d)\]", value)
            assert m, f"{key}: {value}"
            topic, fld, index = m.group(1), m.group(2), int(m.group(3))
            named.add(topic)
            cls = PUBLISHED[topic]
            assert fld in cls.get_fields_and_field_types(), f"{cls.__name__} has no {fld}"
            assert index < 4
    assert named <= set(PUBLISHED), named - set(PUBLISHED)
    assert named == set(PUBLISHED)
    # the reference lines are Table 1's amplitudes, both signs
    for a in (*CONTROL_AMPLITUDE, *LIMITED_AMPLITUDE):
        assert any(r == pytest.approx(a, rel=1e-5) for r in references)
        assert any(r == pytest.approx(-a, rel=1e-5) for r in references)
