"""``dock replay BAG [--rate R] [--loop] [--topics T ...] [--clock [HZ]]``: play a bag back.

Publishes the recorded serialized messages on their topics with the recorded timing
scaled by ``--rate``; ``--clock`` also publishes ``/clock`` from the bag's timestamps
so that nodes with ``use_sim_time`` follow. Plays bags of rosbag2 itself as well.
"""

from __future__ import annotations

import argparse
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.epilog = (
        "exit status: 0 every message played; 1 nothing to play; 2 bad input, "
        "or no message could be read; 3 the bag is damaged and only part of it "
        "was played (a WARN line gives the counts)"
    )
    parser.add_argument("bag", metavar="BAG", help="bag folder (metadata.yaml + .mcap) or .mcap")
    parser.add_argument(
        "--rate",
        type=float,
        default=1.0,
        metavar="R",
        help="playback speed factor (default 1; 2 = twice as fast)",
    )
    parser.add_argument("--loop", action="store_true", help="play again and again until Ctrl-C")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC", help="play only these topics")
    parser.add_argument(
        "--clock",
        nargs="?",
        type=float,
        const=100.0,
        default=None,
        metavar="HZ",
        help="publish /clock from the bag's timestamps, at HZ (default 100 Hz when given)",
    )
    parser.add_argument(
        "--wait",
        type=float,
        default=3.0,
        metavar="S",
        help="wait up to S seconds for a subscriber on every topic before playing (default 3)",
    )
    parser.add_argument(
        "--delay",
        type=float,
        default=0.0,
        metavar="S",
        help="sleep S seconds more before the first message",
    )


def main(args: argparse.Namespace) -> int:
    from dock_bag.player import PlayOptions, play

    return play(PlayOptions.from_args(args, log=_log))


def _log(text: str) -> None:
    """The player's lines: errors (``dock replay: ...``) on stderr, the rest on stdout."""
    print(text, file=sys.stderr if text.startswith("dock replay: ") else sys.stdout, flush=True)
