"""dock_common: the node in its docstring, run as written (parameters and callbacks only).

The example is taken from ``dock_common.__doc__`` and run as a real process: it starts
with its declared defaults, exits with code 2 naming the parameter for a bad start-up
value, refuses a bad run-time value with the reason (and keeps running), applies a good
one through its callback, shows the rule's range in its ParameterDescriptor, prints its
parameter file, and stops cleanly on SIGINT.
"""

from __future__ import annotations

import re
import subprocess
import textwrap
from pathlib import Path
from typing import Any

import yaml
from probe import Probe
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.srv import DescribeParameters
from std_msgs.msg import Float64

import dock_common


def _example(tmp_path: Path) -> Path:
    block = re.search(r"::\n\n(.*?)\n\nThat node", dock_common.__doc__ or "", re.S)
    assert block, "the example node is missing from dock_common's docstring"
    path = tmp_path / "echo_node.py"
    path.write_text(textwrap.dedent(block.group(1)) + "\n")
    return path


def test_the_docstring_node_declares_refuses_applies_and_exits_cleanly(
    tmp_path: Path, spawn: Any, python_exe: str, probe: Probe
) -> None:
    script = _example(tmp_path)
    bad = subprocess.run(
        [python_exe, str(script), "--ros-args", "-p", "rate:=0.0"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2  # refused by the descriptor's range (rclpy's own check)
    assert "Parameter rate out of range Min: 0.1, Max: 1000.0" in bad.stderr, bad.stderr
    bad = subprocess.run(
        [python_exe, str(script), "--ros-args", "-p", "unit:=furlong"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2  # refused by the rule
    assert bad.stderr.strip() == (
        "echo_node: invalid parameter unit: must be one of ['rad', 'deg'], got 'furlong'"
    )
    printed = subprocess.run(
        [python_exe, str(script), "--print-params-yaml"],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    params = yaml.safe_load(printed.stdout)["echo_node"]["ros__parameters"]
    assert params == {"rate": 10.0, "unit": "rad"}

    node = spawn([python_exe, str(script)])
    out = probe.listen(Float64, "/out", 10)
    probe.target_node = "/echo_node"
    probe.spin_until(lambda: bool(out), 30.0, "the example node's output")
    assert out[-1].data == 1.0

    refused = probe.set_parameter("unit", "furlong")
    assert not refused.successful
    assert refused.reason == "unit: must be one of ['rad', 'deg'], got 'furlong'"
    assert probe.set_parameter("unit", "deg").successful
    n = len(out)
    probe.spin_until(lambda: len(out) > n + 1 and out[-1].data == 57.3, 10.0, "output in deg")
    assert probe.set_parameter("rate", 50.0).successful

    described = probe.call(
        DescribeParameters,
        "/echo_node/describe_parameters",
        DescribeParameters.Request(names=["rate"]),
    )
    d: ParameterDescriptor = described.descriptors[0]
    assert d.description == "Publish rate [Hz]."
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (
        0.1,
        1000.0,
    )

    assert node.poll() is None
    assert node.stop() == 0
    assert "Traceback" not in node.stderr(), node.stderr()
