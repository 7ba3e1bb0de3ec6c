"""controller_node's installed parameter file is its declarations' defaults, and current."""

from __future__ import annotations

from pathlib import Path

import yaml

from dock_controller.controller_settings import PARAMETERS

ROOT = Path(__file__).resolve().parents[2]
PARAMS_FILE = ROOT / "ros2_ws/src/dock_controller/config/controller_node.yaml"


def test_params_file_is_the_declared_defaults_and_current() -> None:
    loaded = yaml.safe_load(PARAMS_FILE.read_text())["controller_node"]["ros__parameters"]
    assert loaded == PARAMETERS.defaults()
    assert loaded["mode"] == "lyapunov"  # the default law (docs/capture-and-tune.md)
    assert PARAMS_FILE.read_text() == PARAMETERS.yaml(), "regenerate with --print-params-yaml"
