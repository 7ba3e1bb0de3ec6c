"""``ros2``: the dock suite's own subset of ros2cli, for the pip install (no upstream ros2cli).

Each command lives in a module of this package with ``add_arguments(parser)`` (its verbs
as sub-parsers) and ``main(args) -> int``; it is imported only when it runs. A verb
signals bad input by raising :class:`CliError`: one line on stderr, exit code 1, no
traceback (argparse's own usage errors exit with 2, as upstream).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from dock_common.lazy_commands import add_commands, parse_command

#: command → (module, one-line help, verbs). The order is the order of ``ros2 --help``.
COMMANDS: dict[str, tuple[str, str, str]] = {
    "run": ("dock_ros2cli.run", "run an executable of a package", "PKG EXE [args]"),
    "pkg": (
        "dock_ros2cli.pkg",
        "packages and their executables",
        "executables [PKG] | list | prefix PKG",
    ),
    "node": ("dock_ros2cli.node", "nodes of the graph", "list | info NODE"),
    "topic": (
        "dock_ros2cli.topic",
        "topics of the graph",
        "list [-t] | echo TOPIC [--once] | hz TOPIC | info TOPIC | pub [--once] TOPIC TYPE 'YAML'",
    ),
    "service": (
        "dock_ros2cli.service",
        "services of the graph",
        "list [-t] | type SRV | call SRV TYPE 'YAML'",
    ),
    "param": (
        "dock_ros2cli.param",
        "parameters of a node",
        "list NODE | get NODE NAME | set NODE NAME VALUE | describe NODE NAME... | dump NODE",
    ),
    "interface": ("dock_ros2cli.interface", "message and service definitions", "show TYPE"),
    "bag": (
        "dock_ros2cli.bag",
        "record and play rosbag2 (MCAP) bags with the suite's recorder and player",
        "record -a|TOPIC... [-o BAG] | play BAG [--rate R] [--loop] "
        "[--topics T...] [--clock [HZ]] | info BAG | reindex BAG",
    ),
}

DESCRIPTION = """\
ros2: the dock suite's own subset of ros2cli, for the pip-installed ROS 2 Jazzy that has no
ros2cli. Same syntax and output shapes as upstream for the verbs below; on a full ROS 2
install the upstream ros2 command is used instead.

commands and verbs:
""" + "\n".join(f"  {name:<10} {verbs}" for name, (_m, _h, verbs) in COMMANDS.items())


class CliError(Exception):
    """Bad input or an unavailable graph entity: printed as one line, exit code 1."""


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """Top-level parser; fills in the verbs of ``command`` only (lazy import)."""
    parser = argparse.ArgumentParser(
        prog="ros2", description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    return add_commands(parser, COMMANDS, command)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    if command is not None and command not in COMMANDS:
        build_parser().error(f"invalid choice: {command!r} (see 'ros2 --help')")
    if command == "run":
        # ros2 run passes everything after EXE to the executable, --ros-args included.
        module = importlib.import_module(COMMANDS["run"][0])
        return _guarded(lambda: module.run_from_argv(argv[argv.index("run") + 1 :]))
    parsed = parse_command(build_parser(command), COMMANDS, argv)
    if parsed is None:
        return 0
    module, args = parsed
    return _guarded(lambda: module.main(args))


def _guarded(call) -> int:
    from rclpy.executors import ExternalShutdownException

    try:
        return int(call() or 0)
    except ExternalShutdownException:  # Ctrl-C while spinning: rclpy shut the context down
        return 0
    except CliError as exc:
        print(str(exc), file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0
    except BrokenPipeError:  # `ros2 ... | head`: the reader has gone, nothing to say
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
