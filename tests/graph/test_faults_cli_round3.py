"""Bad input and faults against the ``dock`` commands, round three (issue 21), as real
processes: each command as the issue writes it must end with one line naming the option or
key, exit 2 (or the documented code) and no traceback, before any work; nothing is created
or lost on the way. Bags are written by the project's writer; loopback addresses only.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from dock_bag import BagWriter


def _dock(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "dock_tools.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _ros2(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "dock_ros2cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _refused(
    r: subprocess.CompletedProcess, *words: str, code: int = 2, marker: str = "error"
) -> str:
    """The one error line (holding ``marker``) of a refused command (exit ``code``, no
    traceback), which holds every one of ``words``."""
    text = (r.stderr + r.stdout).strip()
    assert "Traceback" not in text, text
    assert r.returncode == code, (r.returncode, text)
    errors = [line for line in text.splitlines() if marker in line]
    assert len(errors) == 1, text
    for word in words:
        assert word in errors[0], (word, errors[0])
    return errors[0]


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """2 s of /joint_states at 50 Hz, no contact and no load."""
    path = tmp_path_factory.mktemp("bags") / "small"
    t0 = 1_700_000_000_000_000_000
    with BagWriter(path) as w:
        js = w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        for k in range(100):
            t = k / 50.0
            msg = JointState(
                name=["gyro_x", "gyro_y", "gyro_z", "slide_z"], position=[0.01 * t, 0, 0, 0]
            )
            msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), round((t % 1) * 1e9)
            w.write(js, t0 + round(t * 1e9), serialize_message(msg))
    return path


# ------------------------------------------------------------------ items 6, 13
@pytest.mark.parametrize("rate", ["nan", "inf", "0", "-1", "1e-9"])
def test_replay_and_bag_play_refuse_a_rate_that_would_never_end(small_bag: Path, rate: str) -> None:
    started = time.monotonic()
    _refused(_dock("replay", str(small_bag), "--rate", rate, "--wait", "0"), "--rate")
    # ros2's own convention (ros2cli): one line, exit 1
    _refused(_ros2("bag", "play", str(small_bag), "--rate", rate), "--rate", code=1, marker="ros2")
    assert time.monotonic() - started < 60.0


def test_replay_refuses_nan_waits_and_clock(small_bag: Path) -> None:
    _refused(_dock("replay", str(small_bag), "--wait", "nan"), "--wait")
    _refused(_dock("replay", str(small_bag), "--clock", "nan"), "--clock")


@pytest.mark.parametrize("value", ["-5", "nan"])
def test_report_refuses_a_negative_contact_threshold(
    small_bag: Path, tmp_path: Path, value: str
) -> None:
    out = tmp_path / "r"
    _refused(
        _dock("report", str(small_bag), "-o", str(out), "--contact-threshold", value),
        "--contact-threshold",
    )
    assert not out.exists()


# ------------------------------------------------------------------ items 14, 17, 18
@pytest.mark.parametrize(
    "args, word",
    [
        (["simulate", "--duration", "1e-17"], "--duration"),
        (["simulate", "--duration", "0.001", "--sample", "0.01"], "--sample"),
        (["simulate", "--duration", "nan"], "--duration"),
        (["simulate", "--scenario", "unidirectional", "--magnitude", "nan"], "--magnitude"),
        (["simulate", "--scenario", "unidirectional", "--magnitude", "1e6"], "--magnitude"),
        (
            ["simulate", "--scenario", "unidirectional", "--axis", "mz", "--magnitude", "-2e4"],
            "--magnitude",
        ),
        (["simulate", "--rtol", "nan"], "--rtol"),
        (["simulate", "--controller", "skyhook", "--duration", "1e-17"], "--duration"),
        (["tune", "--trials", "1000000000"], "--trials"),
        (["tune", "--seed", "-1"], "--seed"),
        (["tune", "--noise-seed", "-1"], "--noise-seed"),
        (["optimize", "--wait", "-1"], "--wait"),
        (["optimize", "--timeout", "nan"], "--timeout"),
        (["optimize", "--seed", "-1"], "--seed"),
        (["optimize", "--c1", "nan"], "--c1"),
        (["campaign", "x.yaml", "--workers", "0"], "--workers"),
    ],
)
def test_bad_option_values_are_refused_naming_the_option(args: list[str], word: str) -> None:
    started = time.monotonic()
    _refused(_dock(*args, timeout=60.0), word)
    assert time.monotonic() - started < 30.0  # refused up front: no simulation, no node


def test_animate_and_output_refuse_a_missing_folder_alike(tmp_path: Path) -> None:
    missing = tmp_path / "nonexistent"
    for flag, name in (("--animate", "a.gif"), ("--output", "a.csv")):
        r = _dock(
            "simulate", "--scenario", "docking", "--duration", "0.1", flag, str(missing / name)
        )
        _refused(r, flag, "does not exist")
        assert not missing.exists()


# ------------------------------------------------------------------ item 5
def test_optimize_refuses_a_zero_load(spawn) -> None:
    """The optimizer_node that dock optimize starts answers success false naming the fields
    at once, with no simulation run (spawned: on a time-out the fixture's SIGINT lets dock
    optimize stop the node it started)."""
    cmd = ["optimize", "--force", "0", "0", "0", "--torque", "0", "0", "0", "--json"]
    p = spawn([sys.executable, "-m", "dock_tools.cli", *cmd])
    code = p.popen.wait(timeout=240.0)
    out, err = p.stdout(), p.stderr()
    assert "Traceback" not in out + err, err
    assert code == 1, (code, out, err)
    answer = json.loads(out.strip().splitlines()[-1])
    assert not answer["success"] and answer["simulations"] == 0, answer
    assert answer["message"].startswith("invalid request: force, torque: the load is zero"), answer
    assert "limited amplitude" not in answer["message"]


# ------------------------------------------------------------------ items 7, 8, 9
def _config(tmp_path: Path, **more) -> Path:
    raw = {
        "scenario": "pulse",
        "cases": 3,
        "duration_s": 0.5,
        "sample_s": 0.05,
        "criteria": {"capture_within_s": 0.4},
        **more,
    }
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.fixture
def silent_listener() -> Iterator[int]:
    """A loopback TCP port that accepts connections and never says a word (not a Dask
    scheduler)."""
    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    try:
        yield server.getsockname()[1]
    finally:
        server.close()


def _closed_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("listener", ["silent", "closed"])
def test_campaign_scheduler_that_does_not_answer_fails_within_seconds(
    tmp_path: Path, request: pytest.FixtureRequest, listener: str
) -> None:
    port = request.getfixturevalue("silent_listener") if listener == "silent" else _closed_port()
    started = time.monotonic()
    r = _dock(
        "campaign",
        str(_config(tmp_path)),
        "--out",
        str(tmp_path / "out"),
        "--scheduler",
        f"tcp://127.0.0.1:{port}",
        timeout=60.0,
    )
    took = time.monotonic() - started
    _refused(r, f"127.0.0.1:{port}", "Dask scheduler")
    assert took < 25.0, took  # 5 s connect time-out plus the start of python and dask


@pytest.mark.parametrize(
    "content, word",
    [
        (b"\x89\xff\xfe random bytes \x00\x81", "not a text file"),
        ({"sample_s": 1.0e-17}, "sample_s"),
        ({"duration_s": 1.0e300}, "duration_s"),
        ({"dispersions": {"pulse_force_n": {"uniform": [50.0, 1.0e300]}}}, "pulse_force_n"),
        ({"refine_dt_s": 1.0e-17, "scenario": "docking"}, "refine_dt_s"),
        (
            {"scenario": "docking", "dispersions": {"target_mass_kg": {"uniform": [1, 1e300]}}},
            "target_mass_kg",
        ),
    ],
)
def test_campaign_refuses_a_config_before_any_case_runs(
    tmp_path: Path, content: object, word: str
) -> None:
    if isinstance(content, bytes):
        path = tmp_path / "c.yaml"
        path.write_bytes(content)
    else:
        path = _config(tmp_path, **content)
    out = tmp_path / "out"
    _refused(_dock("campaign", str(path), "--out", str(out), timeout=60.0), word)
    assert not (out / "cases.jsonl").exists()


def test_campaign_resumes_past_a_garbage_line_and_keeps_it_aside(tmp_path: Path) -> None:
    config, out = _config(tmp_path), tmp_path / "out"
    args = ("campaign", str(config), "--out", str(out), "--workers", "1", "--no-plots")
    first = _dock(*args, "--no-progress", timeout=300.0)
    assert first.returncode == 0, first.stderr
    results = out / "cases.jsonl"
    lines = results.read_bytes().splitlines(keepends=True)
    assert len(lines) == 3
    table = (out / "cases.csv").read_text()
    garbage = b"}{ not a case \xff\n"
    results.write_bytes(lines[0] + garbage + lines[1])  # case 3 lost, garbage in the middle
    second = _dock(*args, "--no-progress", timeout=300.0)
    text = second.stdout + second.stderr
    assert second.returncode == 0 and "Traceback" not in text, text
    assert "1 line(s) are not case rows (line 2)" in second.stderr, second.stderr
    assert "ran 1 cases (2 resumed)" in second.stdout, second.stdout
    assert (out / "cases.jsonl.rejected").read_bytes() == garbage
    assert (out / "cases.csv").read_text() == table  # the same table as the clean run


def test_a_real_scheduler_still_connects(spawn) -> None:
    """The identity check in front of the Client lets a real ``dask scheduler`` through."""
    from dock_tools.campaign.engines import connect

    port = _closed_port()
    sched = spawn(
        [
            sys.executable,
            "-m",
            "distributed.cli.dask_scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--no-dashboard",
        ]
    )
    sched.wait_for_output("Scheduler at", timeout=60.0, stream="stderr")
    client = connect(f"tcp://127.0.0.1:{port}")
    try:
        assert client.scheduler_info()["address"] == f"tcp://127.0.0.1:{port}"
    finally:
        client.close()
