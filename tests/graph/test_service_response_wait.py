"""A service server waits for a new client's response reader (scripts/fastdds_profiles.xml).

rmw_fastrtps sends a response only to a client response reader that the server has
matched; it waits for that match at most the response writer's max_blocking_time and then
drops the response with nothing but a RuntimeWarning, and the client never hears back.
The client's wait_for_service sees only its own side of the match, so on a loaded machine
a quick answer to a first call can be lost (the one-time 300 s timeout of
test_mechanism_file.py::test_optimize_stiffness_with_mechanism_file is this class of
fault). The suite's profile makes the wait 5 s instead of Fast DDS's 100 ms.

The reproducer: a client whose response reader no server can match (it asks for
TRANSIENT_LOCAL responses, a server offers VOLATILE), so the server takes the request and
waits the whole max_blocking_time before it drops the response; the server reports how
long that was. Without the profile it reports 0.10 s.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

from probe import Probe
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

ROOT = Path(__file__).resolve().parents[2]
PROFILES = ROOT / "scripts" / "fastdds_profiles.xml"
#: the "service" profile's max_blocking_time [s]
RESPONSE_READER_WAIT_S = 5.0

SERVER = r"""
import sys, time, warnings
import rclpy
from std_srvs.srv import Trigger

taken = []

def show(message, category, filename, lineno, file=None, line=None):
    print(f"dropped {time.monotonic() - taken[-1]:.3f} s after the request: {message}", flush=True)

warnings.showwarning = show
rclpy.init()
node = rclpy.create_node("response_wait_server")

def answer(request, response):
    taken.append(time.monotonic())
    print("request taken", flush=True)
    response.success = True
    return response

node.create_service(Trigger, "response_wait", answer)
print("ready", flush=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
"""


def test_the_suite_environment_loads_the_profiles() -> None:
    assert os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE") == str(PROFILES), (
        "scripts/env.sh exports FASTRTPS_DEFAULT_PROFILES_FILE=scripts/fastdds_profiles.xml"
    )


def test_a_server_waits_for_the_clients_response_reader(
    spawn: Any, python_exe: str, probe: Probe
) -> None:
    server = spawn([python_exe, "-c", SERVER])
    server.wait_for_output(r"^ready$", timeout=60.0)
    unmatched = QoSProfile(
        depth=10,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )
    client = probe.node.create_client(Trigger, "response_wait", qos_profile=unmatched)
    # its wait_for_service never succeeds (no response writer matches): an ordinary client
    # of the same node says when the node's request writers have matched the server's
    # request reader (the client's writer was created before, so it is paired by then)
    ordinary = probe.client(Trigger, "response_wait")
    assert ordinary.wait_for_service(timeout_sec=20.0), server.describe()
    future = client.call_async(Trigger.Request())
    probe.spin_until(
        lambda: "dropped" in server.stdout(),
        timeout=60.0,
        what=f"the server to drop the response\n{server.describe()}",
    )
    match = re.search(r"dropped ([0-9.]+) s after the request: (.*)", server.stdout())
    assert match, server.describe()
    assert "client will not receive response" in match.group(2), match.group(2)
    # the profile's wait, not Fast DDS's 100 ms (a loaded machine can only make it longer)
    assert float(match.group(1)) >= RESPONSE_READER_WAIT_S - 0.05, match.group(0)
    assert not future.done()
