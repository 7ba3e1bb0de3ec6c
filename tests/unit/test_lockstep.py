"""dock_sim.lockstep: the lock-step gate of sim_node (pure, no rclpy)."""

from __future__ import annotations

import math

import pytest

from dock_sim.lockstep import LockStep, Verdict, stamp_ns


def test_advances_only_once_the_awaited_stamp_is_answered() -> None:
    gate = LockStep(timeout=0.5)
    assert gate.verdict(0.0) is Verdict.ADVANCE  # nothing published yet: first tick
    gate.published(stamp_ns(0, 10_000_000), wall=1.0)
    assert gate.verdict(1.1) is Verdict.WAIT
    assert not gate.command(stamp_ns(0, 0))  # an answer to another stamp
    assert gate.ignored == 1
    assert gate.verdict(1.2) is Verdict.WAIT
    assert gate.command(10_000_000)
    assert not gate.command(10_000_000)  # a second answer is not applied
    assert gate.verdict(1.3) is Verdict.ADVANCE
    assert gate.verdict(1.3) is Verdict.ADVANCE  # stays so until the next publish
    assert gate.timeouts == 0


def test_silent_controller_times_out_once_per_tick_and_late_answers_are_ignored() -> None:
    gate = LockStep(timeout=0.5)
    gate.published(20_000_000, wall=10.0)
    assert gate.verdict(10.49) is Verdict.WAIT
    assert math.isclose(gate.wait_left(10.25), 0.25)
    assert gate.verdict(10.5) is Verdict.TIMEOUT
    assert (gate.timeouts, gate.consecutive_timeouts) == (1, 1)
    assert gate.verdict(10.6) is Verdict.ADVANCE  # the tick goes ahead, counted once
    assert not gate.command(20_000_000)  # late: the step already went ahead
    gate.published(30_000_000, wall=10.6)
    assert gate.verdict(11.2) is Verdict.TIMEOUT
    assert gate.consecutive_timeouts == 2
    gate.published(40_000_000, wall=11.2)
    assert gate.command(40_000_000)
    assert gate.verdict(11.3) is Verdict.ADVANCE
    assert (gate.timeouts, gate.consecutive_timeouts) == (2, 0)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_timeout_must_be_positive_and_finite(bad: float) -> None:
    with pytest.raises(ValueError, match="lockstep_timeout"):
        LockStep(timeout=bad)


def test_stamp_ns_is_exact() -> None:
    assert stamp_ns(3, 10_000_000) == 3_010_000_000
    assert stamp_ns(0, 0) == 0
