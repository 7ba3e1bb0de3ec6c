"""``dock bag info BAG`` and ``dock bag repair BAG``: inspect or repair a recorded bag.

``info`` prints files, duration, message counts and topics (like ``ros2 bag info``);
``repair`` rebuilds metadata.yaml and, for MCAP files cut short by a killed recorder,
a complete MCAP file holding every message written before the kill; a complete file
with damaged chunks (CRC) is rebuilt from its valid chunks, and the repair then says
what was lost and exits with code 1.
"""

from __future__ import annotations

import argparse
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="bag_command", metavar="{info,repair}", required=True)
    info = sub.add_parser("info", help="describe a bag")
    info.add_argument("bag", metavar="BAG", help="bag folder (or a single .mcap file)")
    repair = sub.add_parser("repair", help="rebuild metadata.yaml (and a cut MCAP file)")
    repair.add_argument("bag", metavar="BAG", help="bag folder")


def main(args: argparse.Namespace) -> int:
    from dock_bag import BagError, describe_bag, repair_bag

    try:
        if args.bag_command == "info":
            print(describe_bag(args.bag))
        else:
            report = repair_bag(args.bag)
            print(report.summary())
            if report.data_lost:  # what could be recovered is written; the rest is gone
                print(
                    f"dock bag repair: {args.bag}: some data was not recoverable", file=sys.stderr
                )
                return 1
    except BagError as exc:
        print(f"dock bag {args.bag_command}: {exc}")
        return 2
    return 0
