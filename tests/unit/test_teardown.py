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


#: A teardown stuck in C with the GIL held (as Fast DDS's destroy_participant spun inside
#: ``ros2 param dump``): re.match of a catastrophic pattern runs in C and never releases it.
STUCK_WITH_GIL = """
import re
from dock_common import teardown
with teardown.bounded(3, seconds=0.3, what="probe"):
    re.match(r"(a+)+$", "a" * 64 + "b")
"""


def test_a_teardown_stuck_with_the_gil_held_still_ends() -> None:
    start = time.monotonic()
    out = subprocess.run(
        [sys.executable, "-c", STUCK_WITH_GIL], capture_output=True, text=True, timeout=30
    )
    # the Python timer cannot run; faulthandler's watchdog (a C thread) ends it
    assert time.monotonic() - start < 15.0
    assert out.returncode == 1
    assert out.stderr == ""
