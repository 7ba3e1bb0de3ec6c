"""The rclpy side shared by the graph verbs: one hidden node, discovery waits, name rules."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from .cli import CliError

T = TypeVar("T")

#: A list is printed once it has not changed for this long [s].
STABLE_S = 2.0


@contextmanager
def cli_node() -> Iterator[Node]:
    """rclpy initialised (no ROS arguments) with one hidden node, torn down on exit."""
    rclpy.init(args=[])
    node = rclpy.create_node(
        f"_ros2cli_{os.getpid()}", start_parameter_services=False, enable_rosout=False
    )
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def absolute_name(name: str) -> str:
    """``/name`` for ``name`` (node, topic and service names on the command line)."""
    return name if name.startswith("/") else "/" + name


def is_hidden(name: str) -> bool:
    """A name with a part starting with ``_`` (hidden in lists unless asked for)."""
    return any(part.startswith("_") for part in name.split("/") if part)


def settled(read: Callable[[], T], spin_time: float, nonempty: Callable[[T], bool]) -> T:
    """``read()`` once it has been non-empty and unchanged for STABLE_S, or at spin_time."""
    deadline = time.monotonic() + spin_time
    last = read()
    stable_since = time.monotonic()
    while time.monotonic() < deadline:
        time.sleep(0.1)
        now = read()
        if now != last:
            last, stable_since = now, time.monotonic()
        elif nonempty(now) and time.monotonic() - stable_since >= STABLE_S:
            break
    return last


def print_list(
    query: Callable[[], list[tuple[str, list[str]]]],
    args: Any,
    include_hidden: bool,
    nonempty: Callable[[list], bool] = bool,
) -> int:
    """``ros2 topic|service list``: the settled (name, types) of ``query``, one per line.

    Hidden names only with ``include_hidden``; types in brackets with ``args.show_types``.
    """

    def read() -> list[tuple[str, list[str]]]:
        return sorted((n, t) for n, t in query() if include_hidden or not is_hidden(n))

    for name, types in settled(read, args.spin_time, nonempty):
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def wait_until(predicate: Callable[[], T], timeout: float) -> T | None:
    """Poll ``predicate`` every 50 ms until it returns something truthy, or None at timeout."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() >= deadline:
            return None
        time.sleep(0.05)


def node_names(node: Node, include_hidden: bool = False) -> list[str]:
    """Full names of the other nodes in the graph, sorted."""
    names = {(ns.rstrip("/") + "/" + name) for name, ns in node.get_node_names_and_namespaces()}
    names.discard(node.get_fully_qualified_name())
    return sorted(n for n in names if include_hidden or not is_hidden(n))


def require_node(node: Node, name: str, timeout: float) -> str:
    """The full name of a node that is in the graph (waits up to ``timeout``)."""
    full = absolute_name(name)
    if wait_until(lambda: full in node_names(node, include_hidden=True), timeout) is None:
        raise CliError(
            f"Node not found: {full} (no such node in the graph after {timeout:g} s; "
            "see 'ros2 node list')"
        )
    return full


def topic_types(node: Node, topic: str, timeout: float) -> list[str]:
    """The types announced for a topic (waits up to ``timeout`` for it to appear)."""
    full = node.resolve_topic_name(topic)

    def types() -> list[str]:
        return dict(node.get_topic_names_and_types()).get(full, [])

    found = wait_until(types, timeout)
    if not found:
        raise CliError(
            f"topic {full} does not appear in the graph within {timeout:g} s "
            "(see 'ros2 topic list')"
        )
    return found


def qos_for_publishers(infos: list[Any], depth: int = 10) -> QoSProfile:
    """A subscription QoS that matches every publisher (reliable / transient local if all are)."""
    qos = QoSProfile(depth=depth)
    if infos and all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos):
        qos.reliability = ReliabilityPolicy.RELIABLE
    else:
        qos.reliability = ReliabilityPolicy.BEST_EFFORT if infos else ReliabilityPolicy.RELIABLE
    if infos and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos):
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    else:
        qos.durability = DurabilityPolicy.VOLATILE
    return qos


def spin_until_done(node: Node, future: Any, timeout: float | None, what: str) -> Any:
    """Spin ``node`` until ``future`` completes; its result (CliError on timeout or failure)."""
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        executor.spin_until_future_complete(future, timeout_sec=timeout)
    finally:
        executor.remove_node(node)
        executor.shutdown()
    if not future.done():
        raise CliError(f"{what}: no answer within {timeout or 0:g} s")
    if future.exception() is not None:
        raise CliError(f"{what}: {future.exception()}")
    return future.result()
