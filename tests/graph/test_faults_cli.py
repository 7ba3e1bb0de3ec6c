"""Fault injection against the ``dock`` command line (issue 13), as real processes.

Every bag tool (``dock bag info``, ``dock report``, ``dock replay``, ``dock bag repair``)
meets damaged bags, and ``dock simulate`` meets absurd arguments. Each must end with a
clear message and no traceback: a one-line error and exit 2 where nothing could be
read or the input is refused before any work, a WARN with the counts where part of a
bag could be read (``dock replay`` then exits 3), and ``dock bag repair`` fixes what
can be fixed. Bags are read back by the ``mcap`` package, independent of our reader.
"""

from __future__ import annotations

import random
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from dock_bag import BagWriter

RATE = 100.0
SECONDS = 20.0
N_EACH = int(SECONDS * RATE)


def _dock(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "dock_tools.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _no_traceback(r: subprocess.CompletedProcess) -> None:
    assert "Traceback" not in r.stdout + r.stderr, r.stdout + r.stderr


def _one_line_error(r: subprocess.CompletedProcess, code: int = 2) -> str:
    _no_traceback(r)
    assert r.returncode == code, (r.returncode, r.stdout, r.stderr)
    text = (r.stderr + r.stdout).strip()
    lines = [line for line in text.splitlines() if "error" in line or "dock" in line]
    assert lines, text
    return text


def _independent_count(bag: Path) -> tuple[int, float]:
    """Messages and the last log time [s after the first] as the mcap package reads them."""
    n, first, last = 0, None, 0
    for path in bag.glob("*.mcap"):
        with open(path, "rb") as f:
            for _schema, _channel, msg in make_reader(f).iter_messages():
                n += 1
                first = msg.log_time if first is None else min(first, msg.log_time)
                last = max(last, msg.log_time)
    return n, 0.0 if first is None else (last - first) / 1e9


@pytest.fixture(scope="module")
def good_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """20 s of /joint_states and /dock/base/odom at 100 Hz (about 2 MCAP chunks)."""
    path = tmp_path_factory.mktemp("bags") / "good"
    t0 = 1_700_000_000_000_000_000
    with BagWriter(path) as w:
        js = w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        od = w.add_topic("/dock/base/odom", "nav_msgs/msg/Odometry")
        for k in range(N_EACH):
            t = k / RATE
            msg = JointState(
                name=["gyro_x", "gyro_y", "gyro_z", "slide_z"],
                position=[0.1 * t, 0.0, 0.0, 0.001],
                velocity=[0.1, 0, 0, 0],
            )
            msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), round((t % 1) * 1e9)
            w.write(js, t0 + round(t * 1e9), serialize_message(msg))
            odom = Odometry(child_frame_id="base_link")
            odom.header = msg.header
            odom.header.frame_id = "world"
            odom.pose.pose.orientation.w = 1.0
            w.write(od, t0 + round(t * 1e9), serialize_message(odom))
    return path


def _copy(good: Path, tmp_path: Path) -> tuple[Path, Path]:
    bag = tmp_path / "bag"
    shutil.copytree(good, bag)
    return bag, next(bag.glob("*.mcap"))


@pytest.mark.parametrize("damage", ["random_bytes", "file_paths_42"])
def test_damaged_metadata_every_tool_says_so_and_repair_fixes_it(
    good_bag: Path, tmp_path: Path, damage: str
) -> None:
    bag, _ = _copy(good_bag, tmp_path)
    meta = bag / "metadata.yaml"
    if damage == "random_bytes":
        meta.write_bytes(random.Random(1).randbytes(600))
    else:
        meta.write_text(
            meta.read_text().replace(
                "relative_file_paths:", "relative_file_paths: 42\n  old_paths:"
            )
        )
    assert "metadata" in _one_line_error(_dock("bag", "info", str(bag)))
    assert "metadata" in _one_line_error(_dock("report", str(bag), "-o", str(tmp_path / "r")))
    assert "metadata" in _one_line_error(_dock("replay", str(bag), "--wait", "0"))
    r = _dock("bag", "repair", str(bag))
    _no_traceback(r)
    assert r.returncode == 0, r.stdout + r.stderr
    info = _dock("bag", "info", str(bag))
    assert info.returncode == 0 and f"Messages:          {2 * N_EACH}" in info.stdout, info.stdout
    assert _independent_count(bag)[0] == 2 * N_EACH


def test_flipped_bytes_warn_with_counts(good_bag: Path, tmp_path: Path) -> None:
    bag, mcap = _copy(good_bag, tmp_path)
    data = bytearray(mcap.read_bytes())
    rng = random.Random(7)
    for i in rng.sample(range(len(data) // 4, len(data) // 2), 50):
        data[i] ^= 0xFF
    mcap.write_bytes(bytes(data))
    r = _dock("replay", str(bag), "--wait", "0", "--rate", "1000")
    _no_traceback(r)
    assert r.returncode == 3, (r.returncode, r.stdout, r.stderr)
    assert f"of the {2 * N_EACH} messages" in r.stdout, r.stdout
    r = _dock("report", str(bag), "-o", str(tmp_path / "r"))
    _no_traceback(r)
    assert r.returncode == 0 and "damaged" in r.stderr, r.stdout + r.stderr
    r = _dock("bag", "repair", str(bag))
    _no_traceback(r)
    # The damaged chunks are lost: repair says so and exits 1 (issue 21 item 10); what it
    # recovered is a complete bag that plays without a warning.
    assert r.returncode == 1 and "NOT RECOVERABLE" in r.stdout, r.stdout + r.stderr
    r = _dock("replay", str(bag), "--wait", "0", "--rate", "1000")
    _no_traceback(r)
    assert r.returncode == 0, (r.returncode, r.stdout, r.stderr)


@pytest.mark.parametrize("storage", ["zero_bytes", "garbage"])
def test_unreadable_storage_is_an_error(good_bag: Path, tmp_path: Path, storage: str) -> None:
    bag, mcap = _copy(good_bag, tmp_path)
    mcap.write_bytes(b"" if storage == "zero_bytes" else random.Random(3).randbytes(5000))
    assert "no message" in _one_line_error(_dock("replay", str(bag), "--wait", "0"))
    assert "no message" in _one_line_error(_dock("report", str(bag), "-o", str(tmp_path / "r")))
    assert "no message" in _one_line_error(_dock("bag", "info", str(bag)))


def test_repair_of_a_cut_bag_keeps_what_was_written_before_the_cut(
    good_bag: Path, tmp_path: Path
) -> None:
    bag, mcap = _copy(good_bag, tmp_path)
    data = mcap.read_bytes()
    cut = int(0.75 * len(data))
    mcap.write_bytes(data[:cut])
    r = _dock("bag", "repair", str(bag))
    _no_traceback(r)
    assert r.returncode == 0, r.stdout + r.stderr
    n, span = _independent_count(bag)
    # messages are spread evenly over the file: 75 % of the bytes hold ~75 % of the time
    assert span >= 0.7 * SECONDS, (n, span)
    assert 0.7 * 2 * N_EACH <= n < 2 * N_EACH


@pytest.mark.parametrize(
    "args, word",
    [
        (["--duration", "1e9"], "--duration"),
        (["--sample", "1e-9", "--duration", "1"], "--sample"),
        (["--output", "/nonexistent/dir/x.csv", "--duration", "1"], "--output"),
        (["--output", ".", "--duration", "1"], "--output"),
        (["--method", "rk4", "--dt", "1e9", "--duration", "1", "--sample", "0.5"], "--dt"),
        (["--method", "rk4", "--dt", "10", "--duration", "1"], "--dt"),
        (["--scenario", "docking", "--force", "1", "2", "3"], "--force"),
        (["--torque", "-1e12", "0", "0", "--duration", "1"], "--torque"),
        (["--mode", "rigid", "--duration", "1"], "--mode"),
        (["--stiffness", "1e300", "1", "1", "1", "--duration", "1"], "--stiffness"),
    ],
)
def test_simulate_refuses_up_front(args: list[str], word: str) -> None:
    r = _dock("simulate", *args, timeout=60.0)
    text = _one_line_error(r)
    assert word in text and len(text.splitlines()) == 1, text


def test_simulate_custom_force_run_is_labelled_custom() -> None:
    import json

    r = _dock(
        "simulate",
        "--force",
        "10",
        "0",
        "0",
        "--torque",
        "0",
        "0",
        "0",
        "--duration",
        "0.5",
        "--sample",
        "0.1",
    )
    _no_traceback(r)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["scenario"] == "custom"


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--set", "nonsense:=1"], "controller_node has no parameter 'nonsense'"),
        (["--set", "hold_time:=abc"], "hold_time must be in [0, 60], got abc"),
        (["--set", "hold_time=-1"], "hold_time must be in [0, 60], got -1"),
        (["--set", "hold_time"], "needs NAME=VALUE (or NAME:=VALUE)"),
        (["--set", "collision_rate_threshold:=[1.0,2.0]"], "collision_rate_threshold needs"),
        (["--sim-set", "noise_seed:=-3"], "noise_seed must be in"),
        (["--sim-set", "bogus=3"], "sim_node has no parameter 'bogus'"),
        (["--sweep", "hold_time", "0.1", "x"], "'hold_time=x': hold_time must be"),
    ],
)
def test_evaluate_refuses_bad_parameters_in_one_line(argv: list[str], needle: str) -> None:
    """Refused before any node starts: one line naming the item and the field, exit 2
    (``NAME:=VALUE``, ROS's own syntax, is accepted: test_lockstep_nodes runs with it)."""
    done = _dock("evaluate", "--modes", "skyhook", "--output", "/nonexistent/never", *argv)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, done
    assert len(lines) == 1 and needle in lines[0], done.stderr
    assert lines[0].startswith("dock evaluate: ") and "Traceback" not in done.stderr
