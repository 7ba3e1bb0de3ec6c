"""The lazy command registry shared by ``dock`` and ``ros2``: a sub-parser per command,
filled in (its module imported) only for the command that runs.

A command module has ``add_arguments(parser)`` and ``main(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Mapping
from types import ModuleType

#: command → (module, one-line help, anything more the caller keeps there).
Registry = Mapping[str, tuple[str, ...]]


def add_commands(
    parser: argparse.ArgumentParser, commands: Registry, command: str | None
) -> argparse.ArgumentParser:
    """``parser`` with one sub-parser per command; only ``command``'s arguments filled in."""
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text, *_rest) in commands.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == command:
            importlib.import_module(module).add_arguments(p)
    return parser


def parse_command(
    parser: argparse.ArgumentParser, commands: Registry, argv: list[str]
) -> tuple[ModuleType, argparse.Namespace] | None:
    """The command's module and the parsed arguments; None (help printed) with no command."""
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return None
    return importlib.import_module(commands[args.command][0]), args
