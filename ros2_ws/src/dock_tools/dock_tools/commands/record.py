"""``dock record [-o bags/NAME] [--topics T ...] [--all]``: record topics to a rosbag2 bag.

Runs :mod:`dock_bag.recorder_node` in this process until Ctrl-C (or SIGTERM), then
closes the bag cleanly. Without ``-o`` the bag is ``bags/<YYYYmmdd-HHMMSS>`` in the
checkout. Service events of ``/optimize_stiffness`` and ``/dock/start_scenario`` are
always recorded (while their servers have introspection on).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "-o",
        "--output",
        metavar="BAG",
        help="bag folder to create (default: bags/<YYYYmmdd-HHMMSS>)",
    )
    which = parser.add_mutually_exclusive_group()
    which.add_argument(
        "--topics",
        nargs="+",
        metavar="TOPIC",
        help="record only these topics (plus the service events)",
    )
    which.add_argument(
        "--all",
        action="store_true",
        help="record every topic in the graph, including ones that appear later (the default)",
    )
    parser.add_argument(
        "--exclude",
        nargs="*",
        metavar="REGEX",
        default=None,
        help="with --all: topics not to record (default: /rosout "
        "/parameter_events; give no REGEX to record everything)",
    )
    parser.add_argument(
        "--flush-interval",
        type=float,
        default=1.0,
        metavar="S",
        help="longest time [s] a message stays in memory (default 1)",
    )
    parser.add_argument(
        "--compression",
        choices=("none", "zstd", "lz4"),
        default="none",
        help="MCAP chunk compression (default none, as rosbag2)",
    )


def main(args: argparse.Namespace) -> int:
    from rclpy.parameter import Parameter

    from dock_bag import recorder_node

    output = Path(args.output) if args.output else recorder_node.default_bag_path()
    if output.exists():
        print(f"dock record: {output} exists already; choose another name with -o")
        return 2
    if args.flush_interval <= 0:
        print("dock record: --flush-interval must be > 0")
        return 2
    overrides = [
        Parameter("output", value=str(output)),
        Parameter("flush_interval", value=float(args.flush_interval)),
        Parameter("compression", value=args.compression),
    ]
    if args.topics:
        overrides.append(Parameter("topics", value=list(args.topics)))
    if args.exclude is not None:
        overrides.append(Parameter("exclude", value=list(args.exclude) or [""]))
    print(f"recording to {output} (Ctrl-C to stop)", flush=True)
    return recorder_node.run(overrides)
