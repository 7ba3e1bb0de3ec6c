"""dock_sim.pacing: when sim_node's ticks run in wall time (real_time_factor), pure."""

from __future__ import annotations

import pytest

from dock_sim.pacing import MAX_CATCH_UP_TICKS, MIN_TIMER_PERIOD_S, RealTimePacer, timer_period


class Model:
    """Ticks of dt simulated seconds; stops (None) after ``stop_after`` ticks."""

    def __init__(self, dt: float, stop_after: int | None = None) -> None:
        self.dt, self.n, self.stop_after = dt, 0, stop_after

    def step(self) -> float | None:
        if self.stop_after is not None and self.n >= self.stop_after:
            return None
        self.n += 1
        return self.n * self.dt

    @property
    def t(self) -> float:
        return self.n * self.dt


def test_timer_period_one_tick_per_period_bounded_and_lockstep_polls_the_gate() -> None:
    assert timer_period(0.01, 1.0) == pytest.approx(0.01)
    assert timer_period(0.01, 2.0) == pytest.approx(0.005)
    assert timer_period(0.001, 10.0) == MIN_TIMER_PERIOD_S  # at most 1 kHz of callbacks
    assert timer_period(0.01, 0.0) == 0.0  # as fast as possible: always ready
    assert timer_period(0.01, 0.0, lockstep_timeout=5.0) == pytest.approx(0.01)
    assert timer_period(0.01, 1.0, lockstep_timeout=0.02) == pytest.approx(0.002)
    assert timer_period(0.01, 1.0, lockstep_timeout=1e-4) == MIN_TIMER_PERIOD_S


def test_ticks_follow_wall_time_times_the_real_time_factor() -> None:
    model, pacer = Model(0.01), RealTimePacer(0.01, 2.0)
    assert pacer.run_due(100.0, model.t, model.step) is None
    assert model.n == 1  # the first tick at once
    for k in range(1, 21):  # every 5 ms of wall time, 10 ms of simulated time
        assert pacer.run_due(100.0 + 0.005 * k, model.t, model.step) is None
    assert model.t == pytest.approx(0.21)
    pacer.run_due(100.1024, model.t, model.step)  # not yet due
    assert model.t == pytest.approx(0.21)


def test_a_node_that_falls_behind_catches_up_a_little_then_runs_slower_and_says_so() -> None:
    model, pacer = Model(0.01), RealTimePacer(0.01, 1.0)
    w0 = 100.0  # steady-clock time of the first tick
    pacer.run_due(w0, model.t, model.step)
    warning = pacer.run_due(w0 + 1.0, model.t, model.step)  # 100 ticks late
    assert model.n == 1 + MAX_CATCH_UP_TICKS
    assert warning is not None and "real_time_factor 1" in warning
    assert pacer.run_due(w0 + 1.0, model.t, model.step) is None
    assert model.n == 1 + MAX_CATCH_UP_TICKS  # re-anchored: nothing more is due now
    pacer.run_due(w0 + 1.011, model.t, model.step)  # the new anchor: one tick per period
    assert model.n == 2 + MAX_CATCH_UP_TICKS
    assert pacer.run_due(w0 + 5.0, model.t, model.step) is None  # warned at most every 10 s
    assert pacer.run_due(w0 + 11.5, model.t, model.step) is not None


def test_pacing_stops_when_the_integrator_stops() -> None:
    model, pacer = Model(0.01, stop_after=2), RealTimePacer(0.01, 1.0)
    pacer.run_due(0.0, model.t, model.step)
    assert pacer.run_due(1.0, model.t, model.step) is None and model.n == 2
    with pytest.raises(ValueError, match="rtf > 0"):
        RealTimePacer(0.01, 0.0)
