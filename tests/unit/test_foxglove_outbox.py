"""dock_foxglove.outbox: a client's bounded queue, oldest data dropped and counted."""

from __future__ import annotations

import threading

import pytest

from dock_foxglove.outbox import Outbox


def drain(box: Outbox) -> list[bytes | str]:
    out = []
    while (frame := box.take()) is not None:
        out.append(frame)
    return out


def test_keeps_the_newest_depth_messages_and_counts_the_rest() -> None:
    box = Outbox(depth=4)
    dropped = [box.put_data(bytes([i])) for i in range(10)]
    assert dropped == [False] * 4 + [True] * 6
    assert drain(box) == [bytes([i]) for i in range(6, 10)]
    s = box.stats()
    assert (s.queued, s.sent, s.dropped, s.waiting) == (10, 4, 6, 0)


def test_control_goes_first_and_is_never_dropped() -> None:
    box = Outbox(depth=1)
    box.put_data(b"d1")
    box.put_control("advertise")
    box.put_data(b"d2")  # drops d1
    box.put_control("status")
    assert drain(box) == ["advertise", "status", b"d2"]
    assert box.stats().dropped == 1
    assert not box.overflowed


def test_control_overflow_marks_the_client_stuck() -> None:
    box = Outbox(depth=1, control_limit=3)
    for i in range(3):
        box.put_control(str(i))
    assert not box.overflowed
    box.put_control("one too many")
    assert box.overflowed


def test_wake_once_per_wait() -> None:
    wakes = []
    box = Outbox(depth=8, wake=lambda: wakes.append(1))
    box.put_data(b"a")  # nobody waits yet
    assert wakes == []
    assert box.take() == b"a"
    assert box.take() is None  # the sender now waits
    box.put_data(b"b")
    box.put_data(b"c")
    box.put_control("x")
    assert wakes == [1]  # one wake for the wait, not one per message
    assert drain(box) == ["x", b"b", b"c"]
    box.put_data(b"d")
    assert wakes == [1, 1]


def test_closed_outbox_accepts_nothing_and_never_wakes() -> None:
    wakes = []
    box = Outbox(depth=2, wake=lambda: wakes.append(1))
    box.put_data(b"a")
    box.close()
    assert box.take() is None
    box.put_data(b"b")
    box.put_control("c")
    assert box.take() is None
    assert wakes == []


def test_depth_must_be_positive() -> None:
    with pytest.raises(ValueError, match="depth"):
        Outbox(depth=0)


def test_producer_and_consumer_threads_lose_nothing_but_counted_drops() -> None:
    box = Outbox(depth=16)
    n = 20_000
    taken: list[bytes | str] = []
    done = threading.Event()

    def consume() -> None:
        while not done.is_set() or box.stats().waiting:
            frame = box.take()
            if frame is not None:
                taken.append(frame)

    consumer = threading.Thread(target=consume)
    consumer.start()
    for i in range(n):
        box.put_data(i.to_bytes(4, "little"))
    done.set()
    consumer.join(10)
    s = box.stats()
    assert s.queued == n
    assert s.sent == len(taken)
    assert s.sent + s.dropped == n
    values = [int.from_bytes(f, "little") for f in taken]  # type: ignore[arg-type]
    assert values == sorted(values)  # in order, gaps only where counted drops were
    assert values[-1] == n - 1
