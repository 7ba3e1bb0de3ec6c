"""Simulated or wall time [s] ↔ builtin_interfaces/Time (the one place they convert)."""

from __future__ import annotations

from typing import Any

from builtin_interfaces.msg import Time

NS_PER_S = 1_000_000_000


def to_time(t: float) -> Time:
    """builtin_interfaces/Time of a time t ≥ 0 [s] (nearest nanosecond)."""
    ns = round(t * 1e9)
    return Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)


def seconds(stamp: Any) -> float:
    """A builtin_interfaces/Time, a message with a header, or a stamp in integer
    nanoseconds, in seconds as a ROS host reads a stamp (sec + nanosec·1e-9): every
    host uses this, so that their timers compare the same floats."""
    if isinstance(stamp, int):
        sec, nanosec = divmod(stamp, NS_PER_S)
        return sec + nanosec * 1e-9
    t = stamp.header.stamp if hasattr(stamp, "header") else stamp
    return t.sec + t.nanosec * 1e-9
