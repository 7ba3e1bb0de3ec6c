"""The ``dock`` command line: the suite's entry point where no ``ros2`` command exists.

Each sub-command lives in its own module under :mod:`dock_tools.commands` with two
functions, ``add_arguments(parser)`` and ``main(args) -> int``; it is imported only
when it runs, so ``dock --help`` stays fast and one command's dependencies never
break another.
"""

from __future__ import annotations

import argparse
import sys
from typing import NoReturn

from dock_common.lazy_commands import add_commands, parse_command

#: name → (module, one-line help). The order is the order of ``dock --help``.
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("dock_tools.commands.demo", "run the main job: sim_node + Section 5.1 collision"),
    "up": (
        "dock_tools.commands.up",
        "sim, controller, optimizer and recorder together; Ctrl-C stops all",
    ),
    "sim": ("dock_tools.commands.sim", "run sim_node (= ros2 run dock_sim sim_node)"),
    "simulate": ("dock_tools.commands.simulate", "one offline scenario, no ROS graph"),
    "tables": ("dock_tools.commands.tables", "the paper's Table 5 beside ours"),
    "record": ("dock_tools.commands.record", "record all topics (or some) to a rosbag2 bag"),
    "replay": ("dock_tools.commands.replay", "play a rosbag2 (MCAP) bag back on its topics"),
    "bag": ("dock_tools.commands.bag", "inspect or repair a recorded bag"),
    "report": ("dock_tools.commands.report", "plots and a summary from a bag"),
    "optimize": ("dock_tools.commands.optimize", "call /optimize_stiffness with a progress bar"),
    "study": ("dock_tools.commands.study", "the paper's 100-run PSO study (Figs. 9 to 14)"),
    "tune": (
        "dock_tools.commands.tune",
        "Pareto front of a controller mode's capture settings (offline closed loop)",
    ),  # noqa: E501
    "campaign": ("dock_tools.commands.campaign", "Monte Carlo capture campaign from a YAML config"),  # noqa: E501
    "design": (
        "dock_tools.commands.design",
        "springs, dampers, locks and controller chosen for the capture rate over an envelope",
    ),
    "evaluate": (
        "dock_tools.commands.evaluate",
        "controller modes through the real nodes: peaks, capture, base motion",
    ),  # noqa: E501
}


class OneLineErrors(argparse.ArgumentParser):
    """argparse whose usage errors are one line, ``dock CMD: error: ...`` and exit 2, as
    every other refusal of the dock commands (the usage is one ``--help`` away)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """Top-level parser; fills in the arguments of ``command`` only (lazy import)."""
    parser = OneLineErrors(
        prog="dock", description="Bionic soft-docking mechanism suite (ROS 2 Jazzy)."
    )
    return add_commands(parser, COMMANDS, command)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    command = next((a for a in argv if not a.startswith("-")), None)
    if command is not None and command not in COMMANDS:
        build_parser().error(f"unknown command {command!r}; see 'dock --help'")
    if command == "sim":
        # `dock sim --ros-args ...` as `ros2 run dock_sim sim_node --ros-args ...`: everything
        # after "sim" goes to the node (argparse would take --ros-args for an option of ours).
        at = argv.index("sim") + 1
        if at < len(argv) and argv[at] not in ("--", "-h", "--help"):
            argv = [*argv[:at], "--", *argv[at:]]
    parsed = parse_command(build_parser(command), COMMANDS, argv)
    if parsed is None:
        return 0
    module, args = parsed
    try:
        return int(module.main(args) or 0)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # output piped into head, less, ...: stop quietly
        sys.stderr.close()
        return 141


if __name__ == "__main__":
    sys.exit(main())
