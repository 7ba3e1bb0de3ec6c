"""dock_common.stamps: one conversion between seconds and builtin_interfaces/Time, so that
sim_node, controller_node and the offline closed loop compare the same floats."""

from __future__ import annotations

from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from std_msgs.msg import Header

from dock_common.stamps import seconds, to_time


def test_a_stamp_in_nanoseconds_reads_as_the_same_time_message_does() -> None:
    for t in (0.0, 0.01, 0.07, 1.0 / 3.0, 2.5, 12345.000000001):
        msg = to_time(t)
        ns = msg.sec * 1_000_000_000 + msg.nanosec
        assert seconds(ns) == seconds(msg) == msg.sec + msg.nanosec * 1e-9
        assert seconds(WrenchStamped(header=Header(stamp=msg))) == seconds(msg)
        assert abs(seconds(msg) - t) <= 0.5e-9 + 1e-12 * t


def test_to_time_rounds_to_the_nearest_nanosecond_and_carries_into_seconds() -> None:
    assert to_time(1.9999999996) == Time(sec=2, nanosec=0)
    assert to_time(0.0000000014) == Time(sec=0, nanosec=1)
    assert seconds(3_000_000_001) == 3.000000001
