"""Option shapes and the error exit the ``dock`` commands share (argparse only).

Vectors are given in the paper's joint order (Gyro-X, Gyro-Y, Gyro-Z, Slide-Z) or the
inertial axes (x, y, z); durations in seconds.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

#: metavars of the 4-vectors in joint order and the 3-vectors of a pulse load.
STIFFNESS = ("KX", "KY", "KZ", "KS")
DAMPING = ("CX", "CY", "CZ", "CS")
WEIGHTS = ("A1", "A2", "A3", "A4")
FORCE = ("FX", "FY", "FZ")
TORQUE = ("MX", "MY", "MZ")


def add_vector(
    p: argparse.ArgumentParser, flag: str, components: tuple[str, ...], help_text: str, **more: Any
) -> None:
    """``flag C1 C2 ...``: one float per component (default None: the command's default)."""
    p.add_argument(
        flag, type=float, nargs=len(components), metavar=components, help=help_text, **more
    )


def add_seconds(
    p: argparse.ArgumentParser, flag: str, default: float | None, help_text: str
) -> None:
    """``flag SECONDS``: a duration [s]."""
    p.add_argument(flag, type=float, default=default, metavar="SECONDS", help=help_text)


def add_mechanism(p: argparse.ArgumentParser) -> None:
    """``--mechanism FILE``: the mechanism's robot description (one definition for every
    command that simulates, optimises, tunes or designs; read by :func:`mechanism`)."""
    p.add_argument(
        "--mechanism",
        metavar="FILE.urdf",
        default=None,
        help="the mechanism's robot description: a URDF with the dock: extension "
        "(docs/mechanism.md; default: the paper's, dock_sim/description/dock_paper.urdf)",
    )


def mechanism(args: argparse.Namespace) -> Any:
    """The :class:`dock_sim.description.Mechanism` of ``--mechanism`` (the paper's if not
    given); MechanismError (one line naming the file and element) if it is refused."""
    from dock_sim.description import PAPER, read_mechanism

    path = getattr(args, "mechanism", None)
    return PAPER if path is None else read_mechanism(path)


def add_target(p: argparse.ArgumentParser) -> None:
    """``--target FILE``: the docking target's description (Table 7; read by :func:`target`)."""
    p.add_argument(
        "--target",
        metavar="FILE.urdf",
        default=None,
        help="docking: the target's description, a one-link URDF with the dock: extension "
        "(docs/mechanism.md; default: Table 7, dock_sim/description/dock_target.urdf)",
    )


def target(args: argparse.Namespace) -> Any:
    """The DockingScenario of ``--target`` (None if not given: the command's default);
    MechanismError (one line naming the file and element) if it is refused."""
    from dock_sim.target_description import read_target

    path = getattr(args, "target", None)
    return None if path is None else read_target(path)


def fail(command: str, message: str, code: int = 2) -> int:
    """``dock COMMAND: error: MESSAGE`` on stderr; the exit code (2: bad input)."""
    print(f"dock {command}: error: {message}", file=sys.stderr)
    return code
