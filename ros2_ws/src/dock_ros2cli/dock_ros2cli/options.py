"""The command-line options the graph verbs share (argparse only; rclpy stays in graph.py)."""

from __future__ import annotations

import argparse

#: How long a list verb watches discovery before it prints (``--spin-time``) [s].
DEFAULT_SPIN_TIME_S = 5.0
#: How long a verb waits for the node, topic or service it names (``--timeout``) [s].
DEFAULT_WAIT_S = 10.0


def add_verbs(parser: argparse.ArgumentParser) -> argparse._SubParsersAction:
    """The sub-parsers of a command's verbs; the verb chosen lands in ``args.verb``."""
    return parser.add_subparsers(dest="verb", metavar="VERB", required=True)


def add_list_verb(
    sub: argparse._SubParsersAction,
    things: str,
    hidden: tuple[str, str],
    *,
    show_types: bool = True,
    count: tuple[str, str, str] | None = None,
) -> argparse.ArgumentParser:
    """The ``list`` verb of ``things``: [-t], -a (hidden too), [a count flag], --spin-time.

    ``hidden`` is (long flag, help) of ``-a``; ``count`` is (short, long, help) of a flag
    that prints the count only.
    """
    ls = sub.add_parser("list", help=f"{things} of the graph")
    if show_types:
        ls.add_argument("-t", "--show-types", action="store_true", help="print each type too")
    ls.add_argument("-a", hidden[0], action="store_true", help=hidden[1])
    if count is not None:
        ls.add_argument(count[0], count[1], action="store_true", help=count[2])
    ls.add_argument(
        "--spin-time",
        type=float,
        default=DEFAULT_SPIN_TIME_S,
        metavar="S",
        help=f"longest time to watch discovery (default {DEFAULT_SPIN_TIME_S:g} s)",
    )
    return ls


def add_wait_option(parser: argparse.ArgumentParser, what: str, flag: str = "--timeout") -> None:
    """``--timeout S`` (or ``flag``): wait for ``what`` this long (default DEFAULT_WAIT_S)."""
    parser.add_argument(
        flag,
        type=float,
        default=DEFAULT_WAIT_S,
        metavar="S",
        help=f"wait for {what} this long (default {DEFAULT_WAIT_S:g} s)",
    )


def hidden_help(things: str) -> str:
    """The help of ``-a`` on a list of topics or services."""
    return f"also hidden {things} (a name part starting with '_')"
