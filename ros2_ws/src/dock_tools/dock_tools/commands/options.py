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


def fail(command: str, message: str, code: int = 2) -> int:
    """``dock COMMAND: error: MESSAGE`` on stderr; the exit code (2: bad input)."""
    print(f"dock {command}: error: {message}", file=sys.stderr)
    return code
