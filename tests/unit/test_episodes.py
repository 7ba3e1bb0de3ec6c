"""dock_tools.analysis.episodes: contact episodes of a pulse train whose answers are counted
by hand (durations, impulses, a dropped message, noise below the threshold)."""

from __future__ import annotations

import numpy as np
import pytest

from dock_tools.analysis.episodes import contact_episodes, contact_summary


def _pulse_train() -> tuple[np.ndarray, np.ndarray]:
    """100 Hz stamps at the end of each step; 3 pulses: 5, 1 and 20 samples long."""
    t = 0.01 * np.arange(1, 1001)
    w = np.zeros((t.size, 6))
    w[99:104, 0] = 7.0  # stamps 1.00..1.04: covers 0.99..1.04 → 0.05 s
    w[299, 4] = -3.0  # stamp 3.00: covers 2.99..3.00 → 0.01 s
    w[499:519, 2] = 50.0  # stamps 5.00..5.19: covers 4.99..5.19 → 0.20 s
    w[499:519, 3] = 2.0
    return t, w


def test_contact_episodes_of_a_pulse_train() -> None:
    t, w = _pulse_train()
    eps = contact_episodes(t, w)
    assert [e.samples for e in eps] == [5, 1, 20]
    assert [e.start for e in eps] == pytest.approx([0.99, 2.99, 4.99])
    assert [e.end for e in eps] == pytest.approx([1.04, 3.00, 5.19])
    assert [e.duration for e in eps] == pytest.approx([0.05, 0.01, 0.20])
    assert eps[0].impulse[0] == pytest.approx(7.0 * 0.05)
    assert eps[1].impulse[4] == pytest.approx(-3.0 * 0.01)
    assert eps[2].peak_force == pytest.approx(50.0) and eps[2].peak_torque == 2.0
    s = contact_summary(eps)
    assert s["present"] and s["episodes"] == 3
    assert s["total_duration_s"] == pytest.approx(0.26)
    assert s["first_start_s"] == pytest.approx(0.99)
    assert s["last_end_s"] == pytest.approx(5.19)
    assert s["span_s"] == pytest.approx(4.20)


def test_contact_episodes_dropped_message_noise_and_nothing() -> None:
    t, w = _pulse_train()
    keep = np.ones(t.size, dtype=bool)
    keep[509] = False  # one message lost in the middle of the long contact
    eps = contact_episodes(t[keep], w[keep])
    assert [e.samples for e in eps] == [5, 1, 19]
    assert eps[2].duration == pytest.approx(0.20)  # the episode still spans 4.99..5.19
    # a lost message just before an episode does not stretch it
    keep[:] = True
    keep[298] = False
    assert contact_episodes(t[keep], w[keep])[1].duration == pytest.approx(0.01)
    noisy = w + 1e-12
    assert len(contact_episodes(t, noisy)) == 3  # below the threshold
    none = contact_summary(contact_episodes(t, np.zeros_like(w)))
    assert not none["present"] and none["episodes"] == 0 and none["total_duration_s"] == 0
    assert contact_episodes([], np.zeros((0, 6))) == []
