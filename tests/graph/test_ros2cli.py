"""The ``ros2`` command of the pip install against real nodes (real processes, Fast DDS).

- The README's quick start and record/replay blocks run as written (every line, in
  order, from a scratch folder): ``ros2 run`` of sim_node and optimizer_node, ``ros2 bag
  record -a``, ``ros2 param set``, ``ros2 service call`` of a scenario and of the PSO,
  ``ros2 topic echo``, then ``ros2 bag info|play|reindex`` and ``dock report``.
- What they did is checked independently: the bag is read back with the ``mcap`` reader
  and ``mcap_ros2`` decoder, the echoed YAML with PyYAML, the played-back scenario event
  by a separate ``ros2 topic echo`` process, the parameter through the node's own
  parameter service (``ros2 param get``).
- The other verbs (node, topic, service, param, interface, pkg) on the same graph, and
  bad input: one line on stderr, exit code 1, no traceback.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2._dynamic import generate_dynamic

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
MARK = "<!-- tests/graph/test_ros2cli.py runs this block as written -->"
#: Commands that run until Ctrl-C, and what each prints when it is up.
BACKGROUND = {
    "ros2 run dock_sim sim_node": r"sim_node ready",
    "ros2 run dock_controller optimizer_node": r"ready: /?optimize_stiffness",
    "ros2 bag record": r"recording to",
}


def readme_blocks() -> list[list[str]]:
    """The command lines of the README's tested bash blocks (comments stripped)."""
    text = README.read_text(encoding="utf-8")
    blocks = []
    for part in text.split(MARK)[1:]:
        body = part.split("```bash\n", 1)[1].split("```", 1)[0]
        lines = []
        for line in body.splitlines():
            command = line.split("  #", 1)[0].strip()
            if command and not command.startswith("#"):
                lines.append(command)
        blocks.append(lines)
    return blocks


def ros2(
    *args: str, timeout: float = 60.0, cwd: Path | None = None, check: bool = True
) -> subprocess.CompletedProcess:
    proc = subprocess.run(
        ["ros2", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
        stdin=subprocess.DEVNULL,
    )
    if check:
        assert proc.returncode == 0, f"ros2 {' '.join(args)}\n{proc.stdout}\n{proc.stderr}"
    return proc


def run_line(line: str, cwd: Path, timeout: float = 180.0) -> subprocess.CompletedProcess:
    proc = subprocess.run(
        shlex.split(line),
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
    )
    assert proc.returncode == 0, f"{line}\n--- stdout\n{proc.stdout}\n--- stderr\n{proc.stderr}"
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc


def read_bag(folder: Path) -> dict[str, list[Any]]:
    """Topic → decoded messages, by the mcap reader (CRC checked) and mcap_ros2's parser."""
    (path,) = sorted(folder.glob("*.mcap"))
    out: dict[str, list[Any]] = {}
    decoders: dict[str, Any] = {}
    with path.open("rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            if schema.name not in decoders:
                # mcap_ros2 insists on names without '_' (rosidl's .msg rule), which the
                # generated service-event types break: parse the same text with them renamed.
                text, name = schema.data.decode(), schema.name
                base = name.rsplit("/", 1)[1]
                if base.endswith("_Event"):
                    service = base.removesuffix("_Event")
                    text = text.replace(f"{service}_", service)
                    name = name.replace(f"/srv/{base}", f"/msg/{service}Event")
                decoders[schema.name] = generate_dynamic(name, text)[name]
            out.setdefault(channel.topic, []).append(decoders[schema.name](message.data))
    return out


def test_ros2_is_the_suites_own_in_the_pip_install() -> None:
    path = shutil.which("ros2")
    assert path is not None and Path(path).parent == Path(sys.prefix) / "bin"
    assert "dock-suite ros2 wrapper" in Path(path).read_text()
    help_text = ros2("--help").stdout
    assert "subset of ros2cli" in help_text
    for verb in ("run", "pkg", "node", "topic", "service", "param", "interface", "bag"):
        assert re.search(rf"^\s+{verb}\s", help_text, re.M), verb
    executables = ros2("pkg", "executables", "dock_sim").stdout.split("\n")
    assert "dock_sim sim_node" in executables
    controller = ros2("pkg", "executables", "dock_controller").stdout
    assert "dock_controller controller_node" in controller
    assert "dock_controller optimizer_node" in controller
    # interface show: the installed definition, nested types expanded
    shown = ros2("interface", "show", "dock_msgs/srv/StartScenario").stdout
    own = (
        Path(ros2("pkg", "prefix", "dock_msgs").stdout.strip())
        / "share/dock_msgs/srv/StartScenario.srv"
    ).read_text()
    assert shown.startswith(own.split("geometry_msgs/Vector3 force")[0])
    assert "geometry_msgs/Vector3 force\n\tfloat64 x\n\tfloat64 y\n\tfloat64 z\n" in shown
    assert "\n---\n" in shown


def test_readme_quick_start_and_record_replay(spawn: Any, tmp_path: Path) -> None:
    quick_start, record_replay = readme_blocks()
    assert quick_start[0] == "ros2 run dock_sim sim_node"
    assert any(line.startswith("ros2 service call /optimize_stiffness") for line in quick_start)
    background = []
    outputs: dict[str, str] = {}
    for line in quick_start:
        ready = next((p for prefix, p in BACKGROUND.items() if line.startswith(prefix)), None)
        if ready is not None:
            proc = spawn(shlex.split(line), cwd=tmp_path)
            proc.wait_for_output(
                ready, timeout=120.0, stream="stdout" if "bag record" in line else "stderr"
            )
            background.append(proc)
        else:
            outputs[line] = run_line(line, tmp_path).stdout

    # ros2 param set took effect: the node's own parameter service says so
    (set_line,) = [k for k in outputs if k.startswith("ros2 param set")]
    assert outputs[set_line].strip() == "Set parameter successful"
    got = ros2("param", "get", "/sim_node", "real_time_factor").stdout.strip()
    assert got == "Double value is: 2.0"
    # the scenario call: request and response printed as upstream does
    (scenario_line,) = [k for k in outputs if "/dock/start_scenario" in k]
    out = outputs[scenario_line]
    assert (
        "requester: making request: dock_msgs.srv.StartScenario_Request(scenario='pulse_6d'" in out
    )
    assert re.search(r"response:\ndock_msgs\.srv\.StartScenario_Response\(success=True", out)
    # the PSO call with every field at its default: the paper's stop rule met
    (optimize_line,) = [k for k in outputs if "/optimize_stiffness" in k]
    out = outputs[optimize_line]
    assert "dock_msgs.srv.OptimizeStiffness_Request(swarm_size=0, max_iterations=0" in out
    assert re.search(r"OptimizeStiffness_Response\(success=True.*criterion_met=True", out)
    # topic echo: one message as YAML (parsed by PyYAML) and the --- separator
    (echo_line,) = [k for k in outputs if k.startswith("ros2 topic echo")]
    text = outputs[echo_line]
    assert text.rstrip().endswith("---")
    reading = yaml.safe_load(text.rstrip().removesuffix("---"))
    assert reading["joint_name"] == "gyro_x" and reading["counts_per_revolution"] == 131072
    assert isinstance(reading["angle"], float)

    # Ctrl-C in the shells: the recorder (last started) first, so that the bag holds the
    # quick start only; the other verbs meanwhile on the nodes still running
    for proc in reversed(background):
        assert proc.stop() == 0, proc.describe()
        if "bag" in proc.cmd:
            _other_verbs_on_the_live_graph()
    bag = tmp_path / "bags/mine"
    messages = read_bag(bag)
    counts = Counter({topic: len(msgs) for topic, msgs in messages.items()})
    for topic in (
        "/clock",
        "/joint_states",
        "/dock/encoders/gyro_x",
        "/dock/slide_z/displacement",
        "/optimize_stiffness/progress",
    ):
        assert counts[topic] > 0, counts
    (event,) = messages["/dock/scenario"]
    assert event.scenario == "pulse_6d"
    calls = messages["/optimize_stiffness/_service_event"]
    responses = [e.response[0] for e in calls if e.response]
    assert responses and responses[-1].success and responses[-1].criterion_met
    assert "/rosout" not in counts and "/parameter_events" not in counts

    # the record/replay block; the replayed scenario event reaches a separate process
    echo = spawn(
        ["ros2", "topic", "echo", "/dock/scenario", "dock_msgs/msg/ScenarioEvent", "--once"],
        cwd=tmp_path,
    )
    _wait_for_subscription("/dock/scenario")
    for line in record_replay:
        out = run_line(line, tmp_path).stdout
        if line.startswith("ros2 bag info"):
            assert "/dock/encoders/gyro_x" in out
        if line.startswith("ros2 bag play"):
            assert re.search(r"played \d+ messages", out), out
    assert echo.popen.wait(timeout=30) == 0, echo.describe()
    assert yaml.safe_load(echo.stdout().rstrip().removesuffix("---"))["scenario"] == "pulse_6d"
    assert (bag / "report").is_dir()
    assert (bag / "metadata.yaml").is_file()


def _wait_for_subscription(topic: str) -> None:
    import time

    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("_test_probe", context=context)
    try:
        deadline = time.monotonic() + 20.0
        while node.count_subscribers(topic) < 1:
            assert time.monotonic() < deadline, f"no subscriber on {topic}"
            time.sleep(0.05)
    finally:
        node.destroy_node()
        context.try_shutdown()


def _other_verbs_on_the_live_graph() -> None:
    """The list/info/param verbs, run side by side (each is mostly waiting on discovery)."""
    calls = {
        "nodes": ["node", "list"],
        "info": ["node", "info", "/sim_node"],
        "topics": ["topic", "list", "-t"],
        "topic_info": ["topic", "info", "/joint_states"],
        "services": ["service", "list"],
        "service_type": ["service", "type", "/optimize_stiffness"],
        "params": ["param", "list", "/sim_node"],
        "describe": ["param", "describe", "/sim_node", "sensor_rate"],
        "dump": ["param", "dump", "/sim_node"],
        "refused": ["param", "set", "/sim_node", "sensor_rate", "-5.0"],
    }
    procs = {
        key: subprocess.Popen(
            ["ros2", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            stdin=subprocess.DEVNULL,
        )
        for key, args in calls.items()
    }
    out: dict[str, tuple[int, str, str]] = {}
    for key, proc in procs.items():
        stdout, stderr = proc.communicate(timeout=90)
        out[key] = (proc.returncode, stdout, stderr)
        if key != "refused":
            assert proc.returncode == 0, (calls[key], stdout, stderr)

    assert {"/sim_node", "/optimizer_node"} <= set(out["nodes"][1].split())
    info = out["info"][1]
    assert info.startswith("/sim_node\n  Subscribers:\n")
    assert "    /dock/damper_command: dock_msgs/msg/DamperCommand" in info
    assert "    /joint_states: sensor_msgs/msg/JointState" in info
    assert "    /dock/start_scenario: dock_msgs/srv/StartScenario" in info
    assert "/joint_states [sensor_msgs/msg/JointState]" in out["topics"][1].splitlines()
    assert out["topic_info"][1].startswith(
        "Type: sensor_msgs/msg/JointState\nPublisher count: 1\nSubscription count: "
    )
    services = out["services"][1].split()
    assert "/dock/start_scenario" in services and "/optimize_stiffness" in services
    assert out["service_type"][1].strip() == "dock_msgs/srv/OptimizeStiffness"
    names = out["params"][1].split()
    assert "real_time_factor" in names and "stiffness" in names
    assert out["describe"][1].startswith("Parameter name: sensor_rate\n  Type: double\n")
    params = yaml.safe_load(out["dump"][1])["/sim_node"]["ros__parameters"]
    assert params["real_time_factor"] == 2.0 and len(params["stiffness"]) == 4
    # a refused value: the node's reason, on stderr, exit 1
    code, _stdout, stderr = out["refused"]
    assert code == 1 and stderr.startswith("Setting parameter failed"), stderr
    # hz: a rate, then the min/max line, as upstream prints them
    hz = subprocess.Popen(
        ["ros2", "topic", "hz", "/dock/encoders/gyro_x"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        line = ""
        while "average rate" not in line:
            line = hz.stdout.readline()
            assert line, hz.stderr.read()
        assert float(line.split(":")[1]) > 0
        assert hz.stdout.readline().lstrip().startswith("min: ")
    finally:
        os.killpg(hz.pid, 2)
        hz.wait(timeout=10)


@pytest.mark.parametrize(
    "args, needle",
    [
        (
            ["service", "call", "/dock/start_scenario", "dock_msgs/srv/NoSuch", "{}"],
            "unknown srv type",
        ),
        (
            [
                "service",
                "call",
                "/dock/start_scenario",
                "dock_msgs/srv/StartScenario",
                "{scenario: ",
            ],
            "malformed YAML",
        ),
        (
            [
                "service",
                "call",
                "/dock/start_scenario",
                "dock_msgs/srv/StartScenario",
                "{speed: 1.0}",
            ],
            "unknown field 'speed'",
        ),
        (
            ["service", "call", "/no_such_service", "std_srvs/srv/Trigger", "{}", "--wait", "1"],
            "not available",
        ),
        (
            ["topic", "pub", "--once", "/x", "dock_msgs/msg/DamperCommand", "{damping: [a]}"],
            "damping[0]",
        ),
        (["param", "get", "/no_such_node", "x", "--timeout", "1"], "Node not found"),
        (["node", "info", "/no_such_node", "--timeout", "1"], "Node not found"),
        (["interface", "show", "dock_msgs/msg/Nope"], "unknown interface type"),
        (["run", "dock_sim", "no_such_exe"], "No executable found"),
        (["run", "no_such_pkg", "x"], "Package not found"),
        (["bag", "play", "no/such/bag"], "no bag"),
        (["bag", "info", "/"], "ros2 bag info"),
        (["bag", "record"], "say what to record"),
    ],
)
def test_bad_input_is_one_line_on_stderr(args: list[str], needle: str) -> None:
    proc = ros2(*args, check=False, timeout=30)
    assert proc.returncode == 1, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


def test_dock_sim_takes_ros_args_without_double_dash() -> None:
    """``./dock sim --ros-args ...`` reaches the node as ``ros2 run`` would pass it."""
    for argv in (
        ["sim", "--ros-args", "-p", "sensor_rate:=-1.0"],
        ["sim", "--", "--ros-args", "-p", "sensor_rate:=-1.0"],
    ):
        proc = subprocess.run(
            [sys.executable, "-m", "dock_tools.cli", *argv],
            capture_output=True,
            text=True,
            timeout=60,
            stdin=subprocess.DEVNULL,
        )
        # the node itself refused the value it was given: the argument got through
        assert proc.returncode != 0
        assert "sensor_rate" in proc.stderr and "Traceback" not in proc.stderr


def test_an_importable_upstream_ros2cli_takes_over(tmp_path: Path) -> None:
    """Where ros2cli is importable (a full ROS 2 install), ``ros2`` runs upstream's main."""
    fake = tmp_path / "ros2cli"
    fake.mkdir()
    (fake / "__init__.py").write_text("")
    (fake / "cli.py").write_text("def main():\n    print('upstream ros2cli')\n    return 0\n")
    env = dict(os.environ, PYTHONPATH=f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    proc = subprocess.run(
        [sys.executable, "-m", "dock_ros2cli", "--help"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "upstream ros2cli", proc
