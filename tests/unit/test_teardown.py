"""dock_common.teardown.bounded: a stuck teardown ends the process with its exit code."""

from __future__ import annotations

import subprocess
import sys
import time

STUCK = """
import time
from dock_common import teardown
print("done", flush=True)
with teardown.bounded(3, seconds=0.3, what="probe"):
    time.sleep(30)  # a teardown that never returns
"""

QUICK = """
import time
from dock_common import teardown
with teardown.bounded(3, seconds=0.3, what="probe"):
    pass
time.sleep(0.6)  # past the bound: the cancelled timer must not fire
raise SystemExit(0)
"""


def test_a_stuck_teardown_exits_with_the_code_and_one_line() -> None:
    start = time.monotonic()
    out = subprocess.run([sys.executable, "-c", STUCK], capture_output=True, text=True, timeout=20)
    assert time.monotonic() - start < 10.0
    assert out.returncode == 3
    assert out.stdout == "done\n"
    assert out.stderr == "probe: middleware teardown did not finish in 0.3 s; exiting\n"


def test_a_teardown_that_finishes_is_left_alone() -> None:
    out = subprocess.run([sys.executable, "-c", QUICK], capture_output=True, text=True, timeout=20)
    assert out.returncode == 0 and out.stderr == ""
