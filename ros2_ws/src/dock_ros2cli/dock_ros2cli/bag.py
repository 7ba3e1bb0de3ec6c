"""``ros2 bag record|play|info|reindex`` on the suite's recorder, player and repair.

The options are upstream's (``-a``, ``-o``, ``-s mcap``, ``--topics``, ``-r/--rate``,
``-l/--loop``, ``--clock [HZ]``, ``-d/--delay``); the work is done by
:mod:`dock_bag.recorder_node`, :mod:`dock_bag.player` and :mod:`dock_bag`, as
``dock record``, ``dock replay`` and ``dock bag`` do. Only MCAP storage exists here.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .cli import CliError
from .options import add_verbs

#: Upstream's default ``--clock`` rate when given without a value [Hz].
DEFAULT_CLOCK_HZ = 40.0


def _storage(value: str) -> str:
    if value != "mcap":
        raise argparse.ArgumentTypeError(f"only the mcap storage exists here, not {value!r}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = add_verbs(parser)
    _add_record(sub.add_parser("record", help="record topics to a bag until Ctrl-C"))
    _add_play(sub.add_parser("play", help="play a bag back on its topics"))
    info = sub.add_parser("info", help="files, duration, counts and topics of a bag")
    info.add_argument("bag", metavar="BAG")
    info.add_argument("-s", "--storage", type=_storage, default="mcap", metavar="mcap")
    reindex = sub.add_parser("reindex", help="rebuild metadata.yaml (and a cut MCAP file)")
    reindex.add_argument("bag", metavar="BAG")
    reindex.add_argument("-s", "--storage", type=_storage, default="mcap", metavar="mcap")


def _add_record(rec: argparse.ArgumentParser) -> None:
    """The options of ``ros2 bag record``."""
    rec.add_argument("topics_positional", nargs="*", metavar="TOPIC", help="topics to record")
    rec.add_argument(
        "--topics",
        nargs="+",
        default=[],
        metavar="TOPIC",
        help="topics to record (same as the positional TOPICs)",
    )
    rec.add_argument(
        "-a",
        "--all",
        action="store_true",
        help="every topic of the graph (those that appear later too), except "
        "/rosout and /parameter_events unless --include-rosout",
    )
    rec.add_argument(
        "-e",
        "--regex",
        metavar="REGEX",
        help="with no TOPIC: topics matching REGEX (every topic is discovered, then filtered)",
    )
    rec.add_argument(
        "-x",
        "--exclude",
        nargs="+",
        default=None,
        metavar="REGEX",
        help="with -a: topics not to record",
    )
    rec.add_argument(
        "--include-rosout",
        action="store_true",
        help="with -a: record /rosout and /parameter_events as well",
    )
    rec.add_argument(
        "-o",
        "--output",
        metavar="BAG",
        help="bag folder to create (default: bags/<YYYYmmdd-HHMMSS> in the checkout)",
    )
    rec.add_argument("-s", "--storage", type=_storage, default="mcap", metavar="mcap")
    rec.add_argument(
        "--compression-format",
        choices=("zstd", "lz4"),
        default=None,
        help="MCAP chunk compression (default none)",
    )
    rec.add_argument(
        "--max-cache-size-seconds",
        "--flush-interval",
        dest="flush_interval",
        type=float,
        default=1.0,
        metavar="S",
        help="longest time a message stays in memory (default 1 s)",
    )


def _add_play(play: argparse.ArgumentParser) -> None:
    """The options of ``ros2 bag play``."""
    play.add_argument("bag", metavar="BAG", help="bag folder (metadata.yaml + .mcap) or .mcap")
    play.add_argument(
        "-r",
        "--rate",
        type=float,
        default=1.0,
        metavar="R",
        help="playback speed factor (default 1)",
    )
    play.add_argument("-l", "--loop", action="store_true", help="play again and again")
    play.add_argument("--topics", nargs="+", metavar="TOPIC", help="play only these topics")
    play.add_argument(
        "--clock",
        nargs="?",
        type=float,
        const=DEFAULT_CLOCK_HZ,
        default=None,
        metavar="HZ",
        help=f"publish /clock from the bag's timestamps at HZ "
        f"(default {DEFAULT_CLOCK_HZ:g} Hz when given)",
    )
    play.add_argument(
        "-d", "--delay", type=float, default=0.0, metavar="S", help="sleep S seconds before playing"
    )
    play.add_argument(
        "--wait",
        type=float,
        default=3.0,
        metavar="S",
        help="wait up to S seconds for a subscriber on every topic (default 3)",
    )
    play.add_argument("-s", "--storage", type=_storage, default="mcap", metavar="mcap")


def main(args: argparse.Namespace) -> int:
    return {"record": _record, "play": _play, "info": _info, "reindex": _info}[args.verb](args)


def record_overrides(args: argparse.Namespace, output: Path) -> list:
    """The recorder_node parameters for ``ros2 bag record`` arguments."""
    from rclpy.parameter import Parameter

    topics = [*args.topics_positional, *args.topics]
    if not (topics or args.all or args.regex):
        raise CliError(
            "ros2 bag record: say what to record: -a (every topic), TOPIC ..., or --regex REGEX"
        )
    if topics and (args.all or args.regex):
        raise CliError("ros2 bag record: give either TOPICs or -a / --regex, not both")
    if args.flush_interval <= 0:
        raise CliError("ros2 bag record: --max-cache-size-seconds must be > 0")
    overrides = [
        Parameter("output", value=str(output)),
        Parameter("flush_interval", value=float(args.flush_interval)),
        Parameter("compression", value=args.compression_format or "none"),
    ]
    if topics:
        overrides.append(Parameter("topics", value=topics))
    exclude = list(args.exclude or [])
    if args.regex:
        exclude.append(f"(?!.*(?:{args.regex})).*")
    if not args.include_rosout:
        exclude += ["/rosout", "/parameter_events"]
    overrides.append(Parameter("exclude", value=exclude or [""]))
    return overrides


def _record(args: argparse.Namespace) -> int:
    from dock_bag import recorder_node

    output = Path(args.output) if args.output else recorder_node.default_bag_path()
    if output.exists():
        raise CliError(f"ros2 bag record: {output} exists already; choose another name with -o")
    overrides = record_overrides(args, output)
    print(f"recording to {output} (Ctrl-C to stop)", flush=True)
    return recorder_node.run(overrides)


def _play(args: argparse.Namespace) -> int:
    from dock_bag.player import PlayOptions, play

    if problem := PlayOptions.from_args(args).problem():
        raise CliError(f"ros2 bag play: {problem}")
    if not Path(args.bag).exists():
        raise CliError(f"ros2 bag play: no bag at {args.bag}")

    def log(text: str) -> None:
        if text.startswith("dock replay: "):
            print(
                "ros2 bag play: " + text.removeprefix("dock replay: "), file=sys.stderr, flush=True
            )
        else:
            print(text, flush=True)

    return play(PlayOptions.from_args(args, log=log))


def _info(args: argparse.Namespace) -> int:
    from dock_bag import BagError, describe_bag, repair_bag

    try:
        if args.verb == "info":
            print(describe_bag(args.bag))
            return 0
        report = repair_bag(args.bag)
    except BagError as exc:
        raise CliError(f"ros2 bag {args.verb}: {exc}") from None
    print(report.summary())
    if report.data_lost:  # what could be recovered is written; the rest is gone
        raise CliError(f"ros2 bag reindex: {args.bag}: some data was not recoverable")
    return 0
