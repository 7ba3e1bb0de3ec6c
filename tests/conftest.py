"""Shared pytest fixtures for the dock suite's tests (real rclpy, real Fast DDS).

- Every test run gets its own ROS_DOMAIN_ID, and every pytest-xdist worker of a run
  (``make test`` runs two) one of its own, and DDS discovery stays on this host, so
  parallel runs and workers (two developers, CI) never see each other's nodes.
  The values go into os.environ, so every spawned process inherits them.
- ``spawn`` starts a real process in its own session (process group) with its
  output in files, and on teardown stops the whole group: SIGINT, up to 10 s
  of grace, then SIGKILL (dock_common.proc, as the CLI commands do). No process
  outlives its test.

- Scheduling on pytest-xdist workers (``make test``: ``--dist loadfile
  --no-loadscope-reorder``): the files go to the workers whole, so that a fixture shared
  by a module's tests is built once, on one worker, not once on each (``loadgroup``'s
  ``xdist_group`` marks do nothing here: pytest-xdist 3.8 renames the item's
  ``_nodeid``, which pytest 9's ``nodeid`` no longer reads); the files of
  :data:`LONG_TESTS` are collected first, so that the longest do not start last and leave
  one worker idle at the end of the run.

Layout: tests/unit holds the pure tests (no rclpy imported), tests/graph the tests with
real nodes (their ``probe`` fixture is in tests/graph/conftest.py), tests/reference
the independent MuJoCo model.
"""

from __future__ import annotations

import os
import re
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from dock_common import proc as process_group
from dock_common.proc import STOP_GRACE_S

#: Highest ROS_DOMAIN_ID a test run uses (Fast DDS's ports allow up to 232 on this host).
MAX_DOMAIN_ID = 200


def _run_domain_id() -> int:
    """A ROS_DOMAIN_ID for this process: a base plus the pytest-xdist worker's number.

    The base is DOCK_TEST_ROS_DOMAIN_ID, else 1..101 from the pid (of the controlling
    pytest under xdist: PYTEST_XDIST_TESTRUNUID is the same in every worker of a run).
    Worker gwN gets base + N, so the graph tests of two workers never see each other's
    nodes; a run of W workers uses the domains base .. base + W - 1.
    """
    explicit = os.environ.get("DOCK_TEST_ROS_DOMAIN_ID")
    if explicit:
        base = int(explicit)
    elif run_uid := os.environ.get("PYTEST_XDIST_TESTRUNUID"):
        base = 1 + int(run_uid[:8], 16) % 101
    else:
        base = 1 + os.getpid() % 101
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    domain = base + int(worker.removeprefix("gw"))
    if not 0 <= domain <= MAX_DOMAIN_ID:
        raise pytest.UsageError(
            f"ROS domain {domain} (DOCK_TEST_ROS_DOMAIN_ID {base} + worker {worker}) is not in "
            f"0..{MAX_DOMAIN_ID}"
        )
    return domain


def _configure_ros_environment() -> None:
    os.environ["ROS_DOMAIN_ID"] = str(_run_domain_id())
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    os.environ.setdefault("PYTHONUNBUFFERED", "1")


# Set at import time as well, so that a test module which initialises rclpy
# while it is being collected already sees the run's domain.
_configure_ros_environment()


#: Test files that take far longer than most, longest first (the sum of their tests'
#: durations in seconds, measured on a ``make test`` of 2 workers on 2 cores beside four
#: other developers' work, load 7-12, 2052 s in all): collected first, so that the xdist
#: workers start them first and the run does not end with one worker on a long file while
#: the other idles. Only the order changes, never what runs.
LONG_TESTS = (
    "tests/unit/test_design.py",  # 425 s (pool against Dask, a killed design resumed)
    "tests/graph/test_ros2cli.py",  # 283 s (its README quick start test: 252 s)
    "tests/graph/test_faults_cli_round3.py",  # 283 s
    "tests/graph/test_faults_cli.py",  # 258 s
    "tests/unit/test_simulate_scenarios.py",  # 210 s
    "tests/unit/test_design_controller.py",  # 202 s
    "tests/graph/test_evaluate_nodes.py",  # 198 s
    "tests/unit/test_campaign.py",  # 179 s
    "tests/graph/test_faults_round3.py",  # 176 s
    "tests/graph/test_report.py",  # 169 s
    "tests/graph/test_every_path.py",  # 120 s
    "tests/graph/test_viz_animation.py",  # 103 s
    "tests/graph/test_mechanism_file_controller.py",  # 101 s
)


def _long_rank(item: pytest.Item) -> int:
    """Position of the item's file in :data:`LONG_TESTS`, or its length for every other."""
    return next(
        (k for k, prefix in enumerate(LONG_TESTS) if item.nodeid.startswith(prefix)),
        len(LONG_TESTS),
    )


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The long files first (module docstring); the rest keep their order (a stable sort)."""
    items.sort(key=_long_rank)


@pytest.fixture(scope="session", autouse=True)
def ros_test_environment() -> Iterator[int]:
    """The run's ROS_DOMAIN_ID (also in os.environ, with LOCALHOST discovery)."""
    _configure_ros_environment()
    yield int(os.environ["ROS_DOMAIN_ID"])


class SpawnedProcess:
    """A process started by ``spawn``: the Popen plus its captured output."""

    def __init__(self, cmd: list[str], log_dir: Path, index: int, **popen_kwargs) -> None:
        self.cmd = list(cmd)
        name = re.sub(r"[^A-Za-z0-9_.-]+", "_", Path(str(cmd[0])).name)[:40] or "proc"
        self.stdout_path = log_dir / f"spawn{index:02d}_{name}.stdout"
        self.stderr_path = log_dir / f"spawn{index:02d}_{name}.stderr"
        self.popen = process_group.start(
            self.cmd, self.stdout_path, stderr_log=self.stderr_path, **popen_kwargs
        )

    @property
    def pid(self) -> int:
        return self.popen.pid

    def poll(self) -> int | None:
        return self.popen.poll()

    def stdout(self) -> str:
        return self.stdout_path.read_text(errors="replace")

    def stderr(self) -> str:
        return self.stderr_path.read_text(errors="replace")

    def wait_for_output(self, pattern: str, timeout: float = 20.0, stream: str = "stdout") -> str:
        """Wait until the regex ``pattern`` shows in the stream; return that text.

        Fails early, with both streams in the message, if the process exits first.
        """
        read = self.stdout if stream == "stdout" else self.stderr
        deadline = time.monotonic() + timeout
        while True:
            text = read()
            if re.search(pattern, text):
                return text
            if self.popen.poll() is not None:
                text = read()
                if re.search(pattern, text):
                    return text
                raise AssertionError(
                    f"{self.cmd} exited with {self.popen.returncode} before printing "
                    f"{pattern!r}\n{self.describe()}"
                )
            if time.monotonic() > deadline:
                raise AssertionError(
                    f"{self.cmd} did not print {pattern!r} within {timeout} s\n{self.describe()}"
                )
            time.sleep(0.05)

    def describe(self) -> str:
        return f"--- stdout ---\n{self.stdout()}\n--- stderr ---\n{self.stderr()}"

    def stop(self, grace: float = STOP_GRACE_S) -> int | None:
        """SIGINT to the process group, up to ``grace`` s, then SIGKILL to what is left
        of the group; returns the exit code."""
        process_group.stop(self.popen, grace)
        return self.popen.returncode


@pytest.fixture
def spawn(tmp_path: Path) -> Iterator[Callable[..., SpawnedProcess]]:
    """Factory: ``spawn(cmd, **popen_kwargs)`` starts a real process, stopped at teardown."""
    started: list[SpawnedProcess] = []

    def _spawn(cmd: list[str], **popen_kwargs) -> SpawnedProcess:
        proc = SpawnedProcess(cmd, tmp_path, len(started), **popen_kwargs)
        started.append(proc)
        return proc

    yield _spawn
    for proc in reversed(started):
        proc.stop()


@pytest.fixture
def python_exe() -> str:
    """The interpreter running the tests (the venv's), for child scripts."""
    return sys.executable
