"""``dock sim``: run sim_node, the same executable as ``ros2 run dock_sim sim_node``.

Every argument after ``sim`` goes to the node unchanged, as with ``ros2 run``, e.g.
``dock sim --ros-args -p real_time_factor:=0.0`` (a leading ``--`` is accepted too).
"""

from __future__ import annotations

import argparse
import sys


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "ros_args",
        nargs=argparse.REMAINDER,
        help="arguments for the node, e.g. dock sim --ros-args -p sensor_rate:=200.0",
    )


def main(args: argparse.Namespace) -> int:
    from dock_sim import sim_node

    extra = [a for a in args.ros_args if a != "--"]
    sys.argv = ["sim_node", *extra]
    return int(sim_node.main() or 0)
