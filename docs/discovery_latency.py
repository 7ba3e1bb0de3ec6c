"""How late a new process sees the nodes already running: the wait behind ``ros2 * list``.

Run: ``source scripts/env.sh && python docs/discovery_latency.py [--rounds 10]
[--probes 10] [--no-recorder]``.

sim_node and optimizer_node run; each round starts and stops a recorder (``ros2 bag
record -a``, as the README's quick start does before its other verbs), then starts
``--probes`` fresh processes at once. Each probe creates one rclpy node and polls the graph
every 0.1 s for 6 s, noting when each of the two nodes (its name and its services) first
appears, counted from the moment its own node was created. Printed: the spread of those
times over all probes, how many probes saw a node more than 2 s and 3 s late, and how many
hung in the middleware's teardown (dock_common.teardown) after their report.

The list verbs of ``ros2`` (dock_ros2cli.graph.settled) wait one Fast DDS participant
announcement period (3 s) and 1 s for the exchange that follows for this reason: a
participant whose first announcements a new process missed is seen at its next periodic one.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: What each probe waits for: the two nodes and a service of each.
EXPECTED = ("/sim_node", "/optimizer_node", "svc:/dock/start_scenario", "svc:/optimize_stiffness")
PROBE_S = 6.0
#: A probe still running this long after its probe time is stuck in teardown [s].
STUCK_S = 20.0


def probe() -> None:
    """One probe process: print {"first": {item: seconds after node creation}} as JSON."""
    import rclpy

    from dock_ros2cli.graph import node_names

    rclpy.init(args=[])
    node = rclpy.create_node(
        f"_latency_probe_{os.getpid()}", start_parameter_services=False, enable_rosout=False
    )
    created = time.monotonic()
    first: dict[str, float] = {}
    while time.monotonic() < created + PROBE_S and len(first) < len(EXPECTED):
        names = set(node_names(node, include_hidden=True))
        names |= {"svc:" + s for s, _ in node.get_service_names_and_types()}
        for item in EXPECTED:
            if item in names and item not in first:
                first[item] = time.monotonic() - created
        time.sleep(0.1)
    print(json.dumps({"first": first}))
    node.destroy_node()
    rclpy.try_shutdown()


def _report(probe: subprocess.Popen) -> str | None:
    """A probe's JSON line; None if it had not exited STUCK_S after the probe time."""
    try:
        return probe.communicate(timeout=PROBE_S + STUCK_S)[0]
    except subprocess.TimeoutExpired:
        return None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=10)
    parser.add_argument("--probes", type=int, default=10, help="processes started at once")
    parser.add_argument("--no-recorder", action="store_true", help="no recorder between rounds")
    parser.add_argument("--probe", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.probe:
        probe()
        return 0

    from dock_common import proc

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    work = Path(tempfile.mkdtemp(prefix="discovery_latency_"))
    nodes = [
        proc.start(["ros2", "run", "dock_sim", "sim_node"], work / "sim.log", cwd=work),
        proc.start(
            ["ros2", "run", "dock_controller", "optimizer_node"], work / "opt.log", cwd=work
        ),
    ]
    lateness: list[float] = []  # per probe: when the last expected item appeared [s]
    first_sign: list[float] = []  # per probe: the later node's first item (name or service)
    missing = stuck = 0
    try:
        time.sleep(8.0)  # both nodes up (their start-up, not measured)
        for r in range(args.rounds):
            if not args.no_recorder:
                rec = proc.start(
                    ["ros2", "bag", "record", "-a", "-o", str(work / f"bag{r}")],
                    work / "rec.log",
                )
                time.sleep(4.0)
                proc.stop(rec)
            cmd = [sys.executable, str(Path(__file__).resolve()), "--probe"]
            probes = [
                proc.start(cmd, stdout=subprocess.PIPE, text=True) for _ in range(args.probes)
            ]
            try:
                reports = [_report(p) for p in probes]
            finally:
                proc.stop(probes, grace=1.0)
            for report in reports:
                if report is None:
                    stuck += 1
                    continue
                first = json.loads(report)["first"]
                if len(first) < len(EXPECTED):
                    missing += 1
                else:
                    lateness.append(max(first.values()))
                    first_sign.append(
                        max(
                            min(first["/sim_node"], first["svc:/dock/start_scenario"]),
                            min(first["/optimizer_node"], first["svc:/optimize_stiffness"]),
                        )
                    )
    finally:
        proc.stop(nodes)
        shutil.rmtree(work, ignore_errors=True)
    lateness.sort()
    n = len(lateness)
    print(
        f"{args.rounds} rounds x {args.probes} probes"
        f"{'' if args.no_recorder else ', a recorder stopped before each round'}"
    )
    print(
        "last of the two nodes seen after the probe's node was created [s]: "
        f"median {lateness[n // 2]:.2f}, 90th {lateness[int(0.9 * (n - 1))]:.2f}, "
        f"max {lateness[-1]:.2f}; its first sign (name or service) max {max(first_sign):.2f}"
    )
    print(
        f"probes that saw a node > 2 s late: {sum(t > 2.0 for t in lateness)} of {n}; "
        f"> 3 s late: {sum(t > 3.0 for t in lateness)}; "
        f"not within {PROBE_S:g} s: {missing}"
    )
    print(f"probes stuck in the middleware's teardown ({STUCK_S:g} s after their report): {stuck}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
