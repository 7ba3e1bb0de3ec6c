"""Fault injection, round three (issue 21): the node side, each fault run as the issue
writes it, against real processes over real Fast DDS.

Items: 1 (a period out of range), 2 (bad parameter files), 3 (a mechanism that cannot be
integrated), 4 (more than 10 simultaneous StartScenario calls), 10 and 11 (damaged MCAP
files through ``ros2 bag reindex``), 12 (invalid names), 14 and 17 (unknown parameters),
15 (``ros2 topic pub`` of the wrong type), 16 (a frozen controller in ``dock evaluate``).
"""

from __future__ import annotations

import os
import re
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from dock_common import topics
from dock_msgs.srv import StartScenario


def run(*cmd: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """A command of the suite as a user types it, output captured."""
    return subprocess.run(
        list(cmd), capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL
    )


def one_line_error(proc: subprocess.CompletedProcess, code: int, *needles: str) -> str:
    """The process exited with ``code`` and said one line on stderr holding every needle."""
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == code, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    assert len(lines) == 1, proc.stderr
    for needle in needles:
        assert needle in lines[0], (needle, proc.stderr)
    return lines[0]


def sim_node(spawn: Any, python_exe: str, *params: str) -> Any:
    cmd = [python_exe, "-m", "dock_sim.sim_node", "--ros-args"]
    for p in params:
        cmd += ["-p", p]
    proc = spawn(cmd)
    proc.wait_for_output(r"sim_node ready", timeout=60.0, stream="stderr")
    return proc


# --------------------------------------------------------------------------- item 1
def test_a_tiny_real_time_factor_is_refused_and_the_node_lives(spawn: Any, python_exe: str) -> None:
    proc = sim_node(spawn, python_exe, "real_time_factor:=0.0")
    for name, value in (("real_time_factor", "1.0e-17"), ("marker_rate", "1.0e-17")):
        answer = run("ros2", "param", "set", "/sim_node", name, value)
        assert answer.returncode == 1, (answer.stdout, answer.stderr)
        assert f"Setting parameter failed: {name}: must be 0" in answer.stderr, answer.stderr
    assert run("ros2", "param", "set", "/sim_node", "real_time_factor", "0.001").returncode == 0
    time.sleep(0.5)
    assert proc.poll() is None, proc.describe()
    assert "Traceback" not in proc.stderr()
    # at start-up: one line, exit 2
    start = run(
        python_exe, "-m", "dock_sim.sim_node", "--ros-args", "-p", "real_time_factor:=1.0e-12"
    )
    one_line_error(start, 2, "real_time_factor", "1e-12")


# --------------------------------------------------------------------------- item 2
@pytest.mark.parametrize(
    "content, needle",
    [
        (None, "no such file"),
        (bytes(range(128, 256)) * 4, "not UTF-8 text"),
        (b"- a\n- b\n", "got a list"),
        (b"sim_node:\n  ros__parameters:\n    rtol: 1.0e-6\n   sensor_rate: 50.0\n", "line 4"),
        (b"sim_node:\n  ros__parameters:\n    damping: [1.0, 0, 2.0, 3.0]\n", "one type"),
    ],
    ids=["missing", "random-bytes", "yaml-list", "bad-indentation", "mixed-list"],
)
def test_a_bad_params_file_is_one_line_and_exit_2(
    tmp_path: Path, content: bytes | None, needle: str
) -> None:
    path = tmp_path / "missing.yaml"
    if content is not None:
        path = tmp_path / "params.yaml"
        path.write_bytes(content)
    proc = run("ros2", "run", "dock_sim", "sim_node", "--ros-args", "--params-file", str(path))
    one_line_error(proc, 2, str(path), needle)
    up = run(sys.executable, "-m", "dock_tools.cli", "up", "--no-record", "--sim-params", str(path))
    one_line_error(up, 2, "--sim-params", str(path), needle)


# --------------------------------------------------------------------------- item 3
def test_a_mechanism_the_model_cannot_integrate_is_refused_naming_it(
    spawn: Any, python_exe: str, probe: Any
) -> None:
    proc = sim_node(spawn, python_exe, "real_time_factor:=0.0")
    answer = run("ros2", "param", "set", "/sim_node", "d", "[1.0e+300, 0.0, 0.0, 0.21, 0.22]")
    assert answer.returncode == 1 and "Setting parameter failed: d:" in answer.stderr, (
        answer.stdout,
        answer.stderr,
    )
    # the mechanism is unchanged: a scenario runs and the joints are published
    joints = probe.listen(JointState, topics.JOINT_STATES)
    response = probe.call(
        StartScenario, topics.START_SCENARIO, StartScenario.Request(scenario="pulse_6d", reset=True)
    )
    assert response.success, response.message
    probe.spin_until(lambda: len(joints) > 20, 30.0, "joint states after the scenario")
    assert proc.poll() is None and "Traceback" not in proc.stderr(), proc.describe()


# --------------------------------------------------------------------------- item 4
def test_more_than_ten_simultaneous_start_scenario_calls_are_all_answered(
    spawn: Any, python_exe: str, probe: Any
) -> None:
    sim_node(spawn, python_exe, "real_time_factor:=0.0")
    clients = [probe.node.create_client(StartScenario, topics.START_SCENARIO) for _ in range(30)]
    for c in clients:
        probe.spin_until(lambda c=c: c.service_is_ready(), 30.0, "the StartScenario service")
    futures = [c.call_async(StartScenario.Request(scenario="pulse_6d")) for c in clients]
    probe.spin_until(
        lambda: all(f.done() for f in futures),
        35.0,
        f"30 answers ({sum(f.done() for f in futures)} so far)",
    )
    answers = [f.result() for f in futures]
    assert all(a is not None and a.message for a in answers)
    assert any(a.success for a in answers), [a.message for a in answers]


# --------------------------------------------------------------------------- items 14, 17
def test_unknown_parameters_are_warned_at_start_and_refused_when_set(
    spawn: Any, python_exe: str, tmp_path: Path
) -> None:
    params = tmp_path / "sim.yaml"
    params.write_text("sim_node:\n  ros__parameters:\n    real_time_facter: 0.0\n")
    proc = spawn(
        [
            python_exe,
            "-m",
            "dock_sim.sim_node",
            "--ros-args",
            "--params-file",
            str(params),
            "-p",
            "no_such_param:=1",
        ]
    )
    proc.wait_for_output(r"sim_node ready", timeout=60.0, stream="stderr")
    err = proc.stderr()
    warning = next(line for line in err.splitlines() if "not a parameter of sim_node" in line)
    assert "WARN" in warning and "'no_such_param'" in warning, err
    assert "'real_time_facter' (did you mean 'real_time_factor'?)" in warning, err
    answer = run("ros2", "param", "set", "/sim_node", "no_such_param", "1")
    assert answer.returncode == 1, (answer.stdout, answer.stderr)
    assert "Setting parameter failed: no_such_param: not a parameter of /sim_node" in (
        answer.stderr
    ), answer.stderr
    assert "[]" not in answer.stderr
    assert proc.poll() is None, proc.describe()


# --------------------------------------------------------------------------- item 12
@pytest.mark.parametrize(
    "args, name",
    [
        (["topic", "echo", "bad topic name"], "bad topic name"),
        (["topic", "hz", "bad topic name"], "bad topic name"),
        (["topic", "info", "bad topic name"], "bad topic name"),
        (["topic", "pub", "--once", "bad topic", "std_msgs/msg/String", "{data: x}"], "bad topic"),
        (["service", "call", "bad service", "std_srvs/srv/Trigger", "{}"], "bad service"),
        (["service", "type", "bad service"], "bad service"),
        (["param", "get", "bad node", "x"], "bad node"),
        (["node", "info", "bad node"], "bad node"),
    ],
    ids=lambda a: "-".join(a[:2]) if isinstance(a, list) else None,
)
def test_an_invalid_name_is_one_line_for_every_verb(args: list[str], name: str) -> None:
    proc = run("ros2", *args, timeout=30.0)
    one_line_error(proc, 1, f"{name!r} is not a valid")


# --------------------------------------------------------------------------- item 15
def test_topic_pub_of_another_type_says_so_and_exits(spawn: Any, python_exe: str) -> None:
    sim_node(spawn, python_exe, "real_time_factor:=0.0")
    started = time.monotonic()
    proc = run(
        "ros2",
        "topic",
        "pub",
        "-t",
        "5",
        "-r",
        "100",
        "/dock/damper_command",
        "std_msgs/msg/String",
        "{data: hello}",
        timeout=60.0,
    )
    one_line_error(proc, 1, "/dock/damper_command has type dock_msgs/msg/DamperCommand")
    assert time.monotonic() - started < 30.0


# --------------------------------------------------------------------------- items 10, 11
def _write_mcap(path: Path, n: int = 3000) -> None:
    """``n`` std_msgs/String messages on /chatter in chunks of about 4 KiB (mcap's writer)."""
    with path.open("wb") as f:
        w = Writer(f, chunk_size=4096, compression=CompressionType.NONE)
        w.start(profile="ros2", library="test")
        schema = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
        channel = w.register_channel("/chatter", "cdr", schema)
        for i in range(n):
            text = f"hello {i:06d}".encode() + b"\0"
            data = b"\x00\x01\x00\x00" + struct.pack("<I", len(text)) + text
            w.add_message(channel, log_time=i * 1_000_000, data=data, publish_time=i * 1_000_000)
        w.finish()


def _chunks(path: Path) -> list[tuple[int, int, int]]:
    """(offset, length, messages) of every chunk of the file, read before any damage."""
    out = []
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
        for index in summary.chunk_indexes:
            f.seek(index.chunk_start_offset)
            chunk = next(StreamReader(f, skip_magic=True, emit_chunks=True).records)
            assert isinstance(chunk, Chunk)
            count = sum(isinstance(r, Message) for r in breakup_chunk(chunk))
            out.append((index.chunk_start_offset, index.chunk_length, count))
    return out


def _read_back(path: Path) -> int:
    """Messages an independent reader (mcap, CRCs checked) reads from the file."""
    with path.open("rb") as f:
        return sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages())


def test_reindex_of_a_chunk_with_flipped_bytes_recovers_the_rest_and_fails(
    tmp_path: Path,
) -> None:
    bag = tmp_path / "bag"
    bag.mkdir()
    mcap = bag / "bag_0.mcap"
    _write_mcap(mcap)
    chunks = _chunks(mcap)
    assert len(chunks) >= 5
    offset, length, lost = chunks[2]
    data = bytearray(mcap.read_bytes())
    for i in range(offset + length // 2, offset + length // 2 + 16):
        data[i] ^= 0xFF
    mcap.write_bytes(bytes(data))

    proc = run("ros2", "bag", "reindex", str(bag))
    one_line_error(proc, 1, "some data was not recoverable")
    assert f"NOT RECOVERABLE: 1 damaged chunk(s), {lost} messages" in proc.stdout, proc.stdout
    assert _read_back(mcap) == 3000 - lost
    assert (bag / "bag_0.mcap.orig").is_file()
    info = run("ros2", "bag", "info", str(bag))
    assert info.returncode == 0 and f"{3000 - lost}" in info.stdout, info.stdout + info.stderr
    # dock bag repair says the same of the same damage (on a fresh copy)
    mcap.write_bytes(bytes(data))
    (bag / "metadata.yaml").unlink()
    again = run(sys.executable, "-m", "dock_tools.cli", "bag", "repair", str(bag))
    assert again.returncode == 1 and "NOT RECOVERABLE" in again.stdout, again.stdout + again.stderr


def test_reindex_of_an_mcap_with_damaged_magic_rebuilds_it(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    bag.mkdir()
    mcap = bag / "bag_0.mcap"
    _write_mcap(mcap)
    data = bytearray(mcap.read_bytes())
    data[0:8] = b"XXXXXXXX"
    mcap.write_bytes(bytes(data))
    proc = run("ros2", "bag", "reindex", str(bag))
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stdout + proc.stderr
    assert "rebuilt a complete MCAP file (3000 messages)" in proc.stdout, proc.stdout
    assert _read_back(mcap) == 3000


# --------------------------------------------------------------------------- item 16
def _child(parent: int, needle: str, timeout: float) -> int:
    """The pid of a process started by ``parent`` whose command line holds ``needle``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for entry in Path("/proc").iterdir():
            if not entry.name.isdigit():
                continue
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
                cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            except (OSError, IndexError, ValueError):
                continue
            if ppid == parent and needle in cmdline:
                return int(entry.name)
        time.sleep(0.1)
    raise AssertionError(f"no child {needle!r} of {parent} within {timeout} s")


def test_evaluate_fails_a_run_at_the_first_lockstep_timeout_naming_the_controller(
    spawn: Any, python_exe: str, probe: Any, tmp_path: Path
) -> None:
    clock = probe.listen(Clock, topics.CLOCK)
    evaluate = spawn(
        [
            python_exe,
            "-m",
            "dock_tools.cli",
            "evaluate",
            "--modes",
            "lyapunov",
            "--duration",
            "30",
            "--output",
            str(tmp_path / "eval"),
        ]
    )
    controller = _child(evaluate.pid, "dock_controller.controller_node", 60.0)
    try:
        probe.wait_sim_time(clock, 0.5, timeout=120.0)
        os.kill(controller, signal.SIGSTOP)
        frozen = time.monotonic()
        evaluate.wait_for_output(r"FAILED", timeout=60.0, stream="stderr")
        took = time.monotonic() - frozen
        evaluate.popen.wait(timeout=60.0)
    finally:
        try:
            os.kill(controller, signal.SIGCONT)
        except ProcessLookupError:
            pass
    line = next(x for x in evaluate.stderr().splitlines() if "FAILED" in x)
    assert "controller_node sent no DamperCommand within sim_node's lockstep_timeout" in line
    assert "stopped" in line, line
    assert 9.0 < took < 25.0, took  # the first 10 s timeout, not --timeout's 180 s
    assert evaluate.popen.returncode != 0
    assert "Traceback" not in evaluate.stderr(), evaluate.describe()


# --------------------------------------------------------------------------- item 27
def test_dock_up_stops_on_a_sigint_to_itself_alone_and_logs_each_exit(
    spawn: Any, tmp_path: Path
) -> None:
    """A SIGINT to ``dock up`` alone (not its group) is passed on at once: every
    component exits by itself with code 0 (none killed) and its exit time is logged."""
    up = spawn([sys.executable, "-m", "dock_tools.cli", "up", "-o", str(tmp_path / "up")])
    up.wait_for_output(r"running; Ctrl-C stops everything", timeout=60)
    up.wait_for_output(r"sim_node ready", timeout=120, stream="stderr")
    up.wait_for_output(r"ready: /?optimize_stiffness", timeout=120, stream="stderr")
    os.kill(up.pid, signal.SIGINT)
    up.popen.wait(timeout=30)
    out = up.stdout()
    assert up.popen.returncode == 0, up.describe()
    for name in ("recorder_node", "sim_node", "controller_node", "optimizer_node"):
        assert re.search(rf"dock up: {name} exited \d+\.\d\d s after the stop \(exit code 0\)", out)
    assert "killing it" not in up.stderr(), up.describe()
