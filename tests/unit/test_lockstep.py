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


# ---------------------------------------------------------------- the per-tick logic
def test_lockstep_ticks_wait_for_a_scenario_then_for_each_stamps_command() -> None:
    from dock_sim.lockstep import LockStepTicks

    ticks = LockStepTicks(LockStep(timeout=0.5))
    assert not ticks.decide(0.0, 0.0).advance  # no scenario yet: the run does not start
    ticks.begin()
    assert ticks.decide(0.1, 0.0).advance  # the first tick is not awaited
    ticks.stepped(0.01, wall=0.1)
    assert not ticks.decide(0.2, 0.01).advance  # waiting for the answer to t = 0.01 s
    assert not ticks.command(stamp_ns(0, 20_000_000))  # another stamp: not applied
    assert ticks.command(stamp_ns(0, 10_000_000))
    d = ticks.decide(0.3, 0.01)
    assert d.advance and d.warning is None and ticks.silence() is None
    assert ticks.counters() == {"lockstep_timeouts": "0", "lockstep_ignored_commands": "1"}


def test_a_silent_controller_is_warned_of_once_held_and_reported_until_it_answers() -> None:
    from dock_sim.lockstep import LockStepTicks

    ticks = LockStepTicks(LockStep(timeout=0.5), running=True)
    ticks.stepped(0.01, wall=0.0)
    d = ticks.decide(0.5, 0.01)
    assert d.advance and d.warning is not None and "t = 0.010000 s" in d.warning
    ticks.stepped(0.02, wall=0.5)
    d = ticks.decide(1.0, 0.02)
    assert d.advance and d.warning is None  # the same silence: said once
    assert "for the last 2 ticks" in ticks.silence()
    ticks.stepped(0.03, wall=1.0)
    assert ticks.command(30_000_000)
    assert ticks.decide(1.1, 0.03).advance and ticks.silence() is None  # answered again
    assert ticks.counters()["lockstep_timeouts"] == "2"


def test_lockstep_ticks_go_no_faster_than_the_minimum_interval() -> None:
    """real_time_factor as an upper bound: an answered tick still waits for its slot,
    and a timeout inside the slot is warned of at once though the step waits."""
    from dock_sim.lockstep import LockStepTicks

    ticks = LockStepTicks(LockStep(timeout=0.05), running=True)
    assert ticks.decide(1.0, 0.0, min_interval=0.1).advance
    ticks.stepped(0.01, wall=1.0)
    assert ticks.command(10_000_000)
    assert not ticks.decide(1.05, 0.01, min_interval=0.1).advance
    assert ticks.decide(1.1, 0.01, min_interval=0.1).advance
    ticks.stepped(0.02, wall=1.1)
    d = ticks.decide(1.16, 0.02, min_interval=0.1)  # timed out (0.06 s), slot not yet
    assert not d.advance and d.warning is not None
    assert ticks.decide(1.25, 0.02, min_interval=0.1).advance
