"""dock_common.params_file: the parameter files rcl refuses, said in one phrase (issue 21,
item 2). The cases are the ones rcl's parser was seen to refuse (RCLError) on this
machine; the graph test runs the node on them."""

from __future__ import annotations

from pathlib import Path

import pytest

from dock_common.params_file import params_files, problem

SIM_YAML = Path(__file__).resolve().parents[2] / "ros2_ws/src/dock_sim/config/sim_node.yaml"


@pytest.mark.parametrize(
    "text, needle",
    [
        ("- a\n- b\n", "line 1: expected a mapping of node names"),
        ("sim_node: 3\n", "sim_node: expected a mapping"),
        ("sim_node:\n  ros__parameters: 3\n", "ros__parameters must map"),
        ("ros__parameters:\n  a: 1\n", "needs a node name above it"),
        ("sim_node:\n  ros__parameters:\n    a: 1\n   b: 2\n", "not valid YAML at line 4"),
        ("sim_node:\n  ros__parameters:\n    d: [1.0, 0, 2]\n", "write 0.0, not 0"),
        ("sim_node:\n  ros__parameters:\n    q: [abc, 1]\n", "string integer"),
    ],
)
def test_files_rcl_refuses(tmp_path: Path, text: str, needle: str) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(text)
    found = problem(path)
    assert found is not None and needle in found, found


@pytest.mark.parametrize(
    "text",
    [
        "",
        "sim_node:\n  ros__parameters:\n    d: []\n",
        "/**:\n  ros__parameters:\n    use_sim_time: true\n",
        "/chaser:\n  sim_node:\n    ros__parameters:\n      rtol: 1e-06\n      x: [1e-06, 0.5]\n",
        "sim_node:\n  ros__parameters:\n    s: '1.0'\n    q: ['1', 'a']\n",
    ],
)
def test_files_rcl_accepts(tmp_path: Path, text: str) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(text)
    assert problem(path) is None


def test_missing_folder_bytes_and_the_installed_file(tmp_path: Path) -> None:
    assert problem(tmp_path / "missing.yaml") == "no such file"
    assert problem(tmp_path) == "is a folder, not a YAML file"
    (tmp_path / "r.yaml").write_bytes(bytes(range(128, 256)))
    assert "not UTF-8 text" in problem(tmp_path / "r.yaml")
    assert problem(SIM_YAML) is None


def test_params_files_reads_only_ros_args() -> None:
    argv = ["x", "--params-file", "no", "--ros-args", "--params-file", "a.yaml", "-p", "b:=1"]
    assert params_files(argv + ["--", "--params-file", "c"]) == ["a.yaml"]
