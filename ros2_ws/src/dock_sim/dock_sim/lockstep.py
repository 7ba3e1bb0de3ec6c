"""Lock-step co-simulation: when sim_node may advance (pure, no rclpy).

With ``step_mode: lockstep`` sim_node advances one sensor period only once the
controller's command for the current sensor stamp has arrived (the DamperCommand's
``sensor_stamp`` equals the stamp of the samples just published), the way a
simulator with a synchronous controller steps (Webots' ``synchronization``, Gazebo's
stepped world control). The run is then the same whatever the machine load, the
real-time factor or the DDS delivery order.

A controller that falls silent must not freeze the simulation: after ``timeout``
seconds of wall time without the awaited command the step goes ahead with the last
command held (the MR dampers and locks keep what they were told), counted as a
timeout so that the host can warn (sim_node: WARN on /diagnostics). Commands that
answer another stamp (late answers to a step that timed out, a free-running
controller's) are not applied: applying them would make the run depend on timing.

Stamps are integer nanoseconds (builtin_interfaces/Time), compared exactly.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass


class Verdict(enum.Enum):
    """What the host does now."""

    WAIT = "wait"  #: the command for the current stamp has not arrived yet
    ADVANCE = "advance"  #: it has: apply it and advance
    TIMEOUT = "timeout"  #: it did not arrive within the timeout: advance, command held


def stamp_ns(sec: int, nanosec: int) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return int(sec) * 1_000_000_000 + int(nanosec)


@dataclass
class LockStep:
    """The lock-step gate of one simulation.

    Args:
        timeout: wall seconds to wait for the command of a stamp before advancing
            with the last command held (> 0).
    """

    timeout: float
    awaited: int | None = None  #: stamp [ns] of the samples waiting for an answer
    since: float = 0.0  #: wall time at which the wait began [s]
    answered: bool = False  #: the awaited stamp's command has arrived
    timeouts: int = 0  #: steps that went ahead without their command
    consecutive_timeouts: int = 0  #: of those, since the last answered step
    ignored: int = 0  #: commands that answered another stamp

    def __post_init__(self) -> None:
        if not (math.isfinite(self.timeout) and self.timeout > 0.0):
            raise ValueError(f"lockstep_timeout: must be finite and > 0, got {self.timeout}")

    def published(self, stamp: int, wall: float) -> None:
        """The samples of ``stamp`` went out at wall time ``wall``: wait for the answer."""
        self.awaited, self.since, self.answered = int(stamp), float(wall), False

    def command(self, sensor_stamp: int) -> bool:
        """A command answering ``sensor_stamp`` arrived: True when it is to be applied."""
        if self.awaited is not None and int(sensor_stamp) == self.awaited and not self.answered:
            self.answered = True
            return True
        self.ignored += 1
        return False

    def verdict(self, wall: float) -> Verdict:
        """May the simulation advance at wall time ``wall``? (Counts a TIMEOUT once.)"""
        if self.awaited is None or self.answered:
            if self.answered:
                self.consecutive_timeouts = 0
            return Verdict.ADVANCE
        if wall - self.since >= self.timeout:
            self.timeouts += 1
            self.consecutive_timeouts += 1
            self.awaited = None  # the step goes ahead; a late answer is ignored
            return Verdict.TIMEOUT
        return Verdict.WAIT

    def wait_left(self, wall: float) -> float:
        """Wall seconds until the current wait times out (0 when not waiting)."""
        if self.awaited is None or self.answered:
            return 0.0
        return max(self.timeout - (wall - self.since), 0.0)


@dataclass(frozen=True)
class Decision:
    """What a lock-step tick does now."""

    advance: bool  #: advance one tick now
    warning: str | None = None  #: the first timeout of a silence, to be said at once


@dataclass
class LockStepTicks:
    """The per-tick logic of sim_node with ``step_mode: lockstep`` around the gate.

    The simulation runs from the first scenario on (:meth:`begin`); each tick advances
    once the command for the samples just published has arrived, or the wait timed
    out (the last command is held: the devices keep it), and no sooner than
    ``min_interval`` wall seconds after the previous step (real_time_factor as an
    upper bound on the pace).
    """

    gate: LockStep
    running: bool = False  #: a scenario has started
    last_step_wall: float = -math.inf  #: wall time of the last step [s]

    def begin(self) -> None:
        """A scenario starts: run from here, its first tick not yet awaited."""
        self.running = True
        self.gate.awaited = None

    def decide(self, wall: float, t: float, min_interval: float = 0.0) -> Decision:
        """At wall time ``wall`` [s], with the samples of simulated time ``t`` [s] out:
        advance? (A timeout is counted once, and warned of at the first of a silence.)"""
        if not self.running:
            return Decision(False)
        verdict = self.gate.verdict(wall)
        if verdict is Verdict.WAIT:
            return Decision(False)
        warning = None
        if verdict is Verdict.TIMEOUT and self.gate.consecutive_timeouts == 1:
            warning = (
                f"lockstep: no DamperCommand for t = {t:.6f} s within "
                f"{self.gate.timeout:g} s; advancing with the last command held "
                f"({self.gate.timeouts} timeouts so far)"
            )
        if min_interval > 0 and wall - self.last_step_wall < min_interval:
            return Decision(False, warning)
        self.last_step_wall = wall
        return Decision(True, warning)

    def stepped(self, t: float, wall: float) -> None:
        """The samples of simulated time ``t`` [s] went out at wall time ``wall``."""
        self.gate.published(round(t * 1e9), wall)

    def command(self, sensor_stamp: int) -> bool:
        """A command answering ``sensor_stamp`` [ns]: True when it is to be applied."""
        return self.gate.command(sensor_stamp)

    def silence(self) -> str | None:
        """The /diagnostics WARN message while the controller is silent, else None."""
        n = self.gate.consecutive_timeouts
        if not n:
            return None
        return (
            f"lockstep: no DamperCommand within lockstep_timeout {self.gate.timeout:g} s "
            f"for the last {n} ticks; advancing with the last command held"
        )

    def counters(self) -> dict[str, str]:
        """The gate's counters as /diagnostics key/values."""
        g = self.gate
        return {"lockstep_timeouts": str(g.timeouts), "lockstep_ignored_commands": str(g.ignored)}
