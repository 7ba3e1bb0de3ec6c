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
