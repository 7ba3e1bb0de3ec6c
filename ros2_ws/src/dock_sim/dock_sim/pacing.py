"""When sim_node's ticks run in wall time (pure, no rclpy).

Each tick advances the model by dt = 1/``sensor_rate`` of simulated time.
``real_time_factor`` k > 0 paces them at k simulated seconds per wall second on the
steady clock, from an anchor (wall, simulated time) set at the first tick: every
callback runs the ticks that are due, at most MAX_CATCH_UP_TICKS of them; a node that
cannot keep up re-anchors (runs slower) rather than bursting. With k = 0 ticks run
back to back. With ``step_mode: lockstep`` the commands drive the ticks and the timer
only paces them and times out the wait (dock_sim.lockstep).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

#: At most this many ticks are caught up in one callback; beyond it the pace is
#: re-anchored (the node cannot keep up) and a warning said. Small, so that damper
#: commands arriving meanwhile apply within 50 ms of sim time even when the machine
#: is loaded (a closed loop degrades more from late commands than from a slower pace).
MAX_CATCH_UP_TICKS = 5
#: Shortest tick timer period [s] (at most 1 kHz of callbacks).
MIN_TIMER_PERIOD_S = 1e-3
#: A "cannot keep up" warning at most this often [s of wall time].
BEHIND_WARNING_PERIOD_S = 10.0


def timer_period(dt: float, rtf: float, lockstep_timeout: float | None = None) -> float:
    """The tick timer's period [s] for tick length ``dt`` [s] and real_time_factor
    ``rtf``: one tick per period (0: always ready when rtf is 0); in lock-step
    (``lockstep_timeout`` given) at most a tenth of the timeout and 10 ms, so that the
    gate is polled often enough to time out on time."""
    period = 0.0 if rtf == 0 else max(dt / rtf, MIN_TIMER_PERIOD_S)
    if lockstep_timeout is not None:
        wait = min(0.1 * lockstep_timeout, 0.01)
        period = max(min(period, wait) if rtf > 0 else wait, MIN_TIMER_PERIOD_S)
    return period


@dataclass
class RealTimePacer:
    """Free-running ticks at ``rtf`` (> 0) times wall-clock pace, tick length ``dt`` [s]."""

    dt: float
    rtf: float
    anchor: tuple[float, float] | None = None  #: (wall, simulated) times of the pace
    behind_warned: float = 0.0  #: wall time of the last "cannot keep up" warning

    def __post_init__(self) -> None:
        if not (self.rtf > 0 and self.dt > 0):
            raise ValueError(f"RealTimePacer needs rtf > 0 and dt > 0, got {self.rtf}, {self.dt}")

    def run_due(self, wall: float, t: float, step: Callable[[], float | None]) -> str | None:
        """Run the ticks due at wall time ``wall`` [s], the model being at simulated time
        ``t`` [s]: ``step()`` advances one tick and returns the new simulated time, or
        None when the integrator stopped. Returns a warning when it could not keep up."""
        if self.anchor is None:  # the first tick is due at once
            self.anchor = (wall - self.dt / self.rtf, t)
        wall0, sim0 = self.anchor
        due = sim0 + (wall - wall0) * self.rtf
        n = 0
        while t + 0.5 * self.dt <= due and n < MAX_CATCH_UP_TICKS:
            t_next = step()
            if t_next is None:
                return None
            t, n = t_next, n + 1
        if n == MAX_CATCH_UP_TICKS and t + self.dt <= due:
            self.anchor = (wall, t)
            if wall - self.behind_warned > BEHIND_WARNING_PERIOD_S:
                self.behind_warned = wall
                return f"cannot keep up with real_time_factor {self.rtf:g}; running slower"
        return None
