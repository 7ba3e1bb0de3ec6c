"""Option shapes, value rules and the error exit the ``dock`` commands share (argparse only).

Vectors are given in the paper's joint order (Gyro-X, Gyro-Y, Gyro-Z, Slide-Z) or the
inertial axes (x, y, z); durations in seconds.

One rule per kind of value, checked while the command line is parsed so that every
command refuses the same bad value the same way (``dock X: error: argument --flag:
<reason>``, exit 2, before any work):

* a number (:data:`REAL`, every float option): finite (no nan, no inf);
* a time span (:func:`add_seconds`): finite, ``> 0`` (a duration) or ``>= 0`` (a wait),
  and at most the option's own limit;
* a count (:func:`count`): an integer within the option's bounds;
* a seed (:data:`SEED`): an integer in [0, 2^32 - 1] (numpy's and the services' range).
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

#: metavars of the 4-vectors in joint order and the 3-vectors of a pulse load.
STIFFNESS = ("KX", "KY", "KZ", "KS")
DAMPING = ("CX", "CY", "CZ", "CS")
WEIGHTS = ("A1", "A2", "A3", "A4")
FORCE = ("FX", "FY", "FZ")
TORQUE = ("MX", "MY", "MZ")

#: Largest seed (numpy's SeedSequence takes more; the services' fields are uint32).
MAX_SEED = 2**32 - 1
#: Longest wait or time-out an option may ask for [s] (one day).
MAX_WAIT_S = 86_400.0


class Number:
    """An argparse ``type``: a finite number (``integer``: a whole one) in [low, high]
    (``low_open``: low itself excluded); the error text names the bounds and the unit."""

    def __init__(
        self,
        low: float = -math.inf,
        high: float = math.inf,
        *,
        integer: bool = False,
        low_open: bool = False,
        unit: str = "",
    ) -> None:
        self.low, self.high = low, high
        self.integer, self.low_open, self.unit = integer, low_open, unit
        self.__name__ = "integer" if integer else "number"  # argparse's fallback text

    def describe(self) -> str:
        """The rule as text: 'an integer >= 1', 'a number in (0, 3600] s', ..."""
        kind = "an integer" if self.integer else "a finite number"
        unit = f" {self.unit}" if self.unit else ""
        lo, hi = math.isfinite(self.low), math.isfinite(self.high)
        low, high = (self._text(v) for v in (self.low, self.high))
        if lo and hi:
            left = "(" if self.low_open else "["
            return f"{kind} in {left}{low}, {high}]{unit}"
        if lo:
            return f"{kind} {'>' if self.low_open else '>='} {low}{unit}"
        if hi:
            return f"{kind} <= {high}{unit}"
        return kind

    def _text(self, bound: float) -> str:
        return str(int(bound)) if self.integer and math.isfinite(bound) else f"{bound:g}"

    def __call__(self, text: str) -> float | int:
        try:
            value: float | int = int(text) if self.integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {self.describe()}, got {text!r}") from None
        too_low = value <= self.low if self.low_open else value < self.low
        if not math.isfinite(value) or too_low or value > self.high:
            raise argparse.ArgumentTypeError(f"must be {self.describe()}, got {text}")
        return value


#: any finite number (a load component, a tolerance, a coefficient, ...).
REAL = Number()
#: a random seed.
SEED = Number(0, MAX_SEED, integer=True)


def count(low: int = 1, high: float = math.inf) -> Number:
    """An integer in [low, high] (a number of trials, particles, workers, ...)."""
    return Number(low, high, integer=True)


def seconds(high: float = math.inf, *, wait: bool = False) -> Number:
    """A time span [s]: > 0 (a duration) or, with ``wait``, >= 0 (a wait, a time-out),
    at most ``high`` (a wait: at most MAX_WAIT_S)."""
    return Number(0.0, min(high, MAX_WAIT_S) if wait else high, low_open=not wait, unit="s")


def add_vector(
    p: argparse.ArgumentParser, flag: str, components: tuple[str, ...], help_text: str, **more: Any
) -> None:
    """``flag C1 C2 ...``: one finite float per component (default None: the command's
    default)."""
    p.add_argument(
        flag, type=REAL, nargs=len(components), metavar=components, help=help_text, **more
    )


def add_seconds(
    p: argparse.ArgumentParser,
    flag: str,
    default: float | None,
    help_text: str,
    *,
    high: float = math.inf,
    wait: bool = False,
    zero_default: bool = False,
) -> None:
    """``flag SECONDS``: a time span [s] (:func:`seconds`); ``zero_default``: 0 is also
    accepted, meaning the command's default (the services' empty/zero rule)."""
    rule = seconds(high, wait=wait or zero_default)
    p.add_argument(flag, type=rule, default=default, metavar="SECONDS", help=help_text)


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


def add_engine_options(p: argparse.ArgumentParser) -> None:
    """--engine, --scheduler and --workers: where the cases run (dock campaign, dock design)."""
    p.add_argument(
        "--engine",
        choices=["local", "dask"],
        default="local",
        help="local: process pool (default); dask: Dask distributed "
        "(LocalCluster here unless --scheduler)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="Dask scheduler address (tcp://host:8786): run on that cluster",
    )
    p.add_argument(
        "--workers",
        type=count(1, 256),
        default=2,
        help="local pool or LocalCluster worker processes (default 2)",
    )
