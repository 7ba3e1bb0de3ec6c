"""Start and stop processes as whole process groups (the CLI commands and the tests).

A node started with :func:`start` runs in its own session, so it and every child it
starts form one process group; :func:`stop` sends SIGINT to the group (the nodes'
clean shutdown; with a SIGCONT, so that a stopped group handles it too), waits up to
``grace`` seconds, and then SIGKILLs whatever is left of the group, so nothing outlives
its caller. No rclpy here.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

STOP_GRACE_S = 10.0


def node_command(
    module: str,
    *params: str,
    params_file: str | os.PathLike[str] | None = None,
    python: str = sys.executable,
) -> list[str]:
    """``python -m MODULE --ros-args [--params-file F] -p NAME:=VALUE ...``: a node's command.

    ``params`` are ``NAME:=VALUE`` overrides, applied after ``params_file``.
    """
    cmd = [python, "-m", module, "--ros-args"]
    if params_file is not None:
        cmd += ["--params-file", str(params_file)]
    for p in params:
        cmd += ["-p", p]
    return cmd


def start(
    cmd: Sequence[str],
    log: str | os.PathLike[str] | None = None,
    *,
    stderr_log: str | os.PathLike[str] | None = None,
    **popen_kwargs: Any,
) -> subprocess.Popen:
    """Start ``cmd`` in a new session with stdin from /dev/null.

    ``log``: file for stdout (and stderr, unless ``stderr_log`` names its own file);
    None leaves both streams as the caller's (or as ``popen_kwargs`` say).
    """
    popen_kwargs.setdefault("stdin", subprocess.DEVNULL)
    if log is None:
        return subprocess.Popen(list(cmd), start_new_session=True, **popen_kwargs)
    with open(Path(log), "wb") as out:
        if stderr_log is None:
            return subprocess.Popen(
                list(cmd),
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
                **popen_kwargs,
            )
        with open(Path(stderr_log), "wb") as err:
            return subprocess.Popen(
                list(cmd), stdout=out, stderr=err, start_new_session=True, **popen_kwargs
            )


def signal_group(pgid: int, sig: int) -> None:
    """Send ``sig`` to a process group; a group that is gone already is no error."""
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def stop(procs: subprocess.Popen | Iterable[subprocess.Popen], grace: float = STOP_GRACE_S) -> None:
    """SIGINT to each process group, up to ``grace`` s in all for them to exit, then
    SIGKILL to each group (the leaders that did not exit and any children left)."""
    group = [procs] if isinstance(procs, subprocess.Popen) else list(procs)
    for proc in group:
        if proc.poll() is None:
            signal_group(proc.pid, signal.SIGINT)
            # a stopped process (SIGSTOP, Ctrl-Z) handles the SIGINT only once continued
            signal_group(proc.pid, signal.SIGCONT)
    end = time.monotonic() + grace
    for proc in group:
        try:
            proc.wait(timeout=max(end - time.monotonic(), 0.1))
        except subprocess.TimeoutExpired:
            pass
    for proc in group:
        signal_group(proc.pid, signal.SIGKILL)
        try:
            proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            pass
