"""The rclpy side shared by the graph verbs: one hidden node, discovery waits, name rules."""

from __future__ import annotations

import os
import re
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.validate_full_topic_name import validate_full_topic_name
from rclpy.validate_namespace import validate_namespace
from rclpy.validate_node_name import validate_node_name

from dock_common import teardown
from dock_common.topics import absolute

from .cli import CliError

T = TypeVar("T")

#: Fast DDS's participant announcement period [s] (rmw_fastrtps keeps the default). A
#: participant whose first announcements a new process missed is seen at its next one,
#: and its endpoints and node name follow within about half a second:
#: ``python docs/discovery_latency.py`` saw nodes already running appear up to 3.4 s after
#: a new process's node was created (ten processes started at once, beside sim_node,
#: optimizer_node and a recorder that had just stopped).
ANNOUNCEMENT_PERIOD_S = 3.0
#: A list waits one announcement period and this long for what follows it [s].
EXCHANGE_S = 1.0
#: ... and until the whole graph has not changed for this long [s]: a node's name (its
#: participant's node info) arrives up to 0.4 s after the node's endpoints.
QUIET_S = 1.0


@contextmanager
def cli_node() -> Iterator[Node]:
    """rclpy initialised (no ROS arguments) with one hidden node, torn down on exit."""
    rclpy.init(args=[])
    node = rclpy.create_node(
        f"_ros2cli_{os.getpid()}", start_parameter_services=False, enable_rosout=False
    )
    code = 0
    try:
        yield node
    except BaseException:
        code = 1  # a CliError (or an interrupt) on its way out
        raise
    finally:
        with teardown.bounded(code, what="ros2"):
            node.destroy_node()
            rclpy.try_shutdown()


def is_hidden(name: str) -> bool:
    """A name with a part starting with ``_`` (hidden in lists unless asked for)."""
    return any(part.startswith("_") for part in name.split("/") if part)


def graph_snapshot(node: Node) -> tuple[frozenset, frozenset, frozenset]:
    """The visible graph as seen by ``node``: node names, (topic, types), (service, types).

    Hidden names are left out: other command-line processes coming and going (each with a
    hidden node and its type-description service) do not make the graph look unsettled.
    """

    def visible(pairs: list[tuple[str, list[str]]]) -> frozenset:
        return frozenset((name, tuple(types)) for name, types in pairs if not is_hidden(name))

    return (
        frozenset(node_names(node)),
        visible(node.get_topic_names_and_types()),
        visible(node.get_service_names_and_types()),
    )


def settled(
    node: Node,
    read: Callable[[], T],
    spin_time: float,
    nonempty: Callable[[T], bool] = bool,
    min_wait: float = ANNOUNCEMENT_PERIOD_S + EXCHANGE_S,
) -> T:
    """``read()`` once discovery has settled, or at ``spin_time`` at the latest.

    Settled: ``min_wait`` has passed (by default an announcement period and the exchange
    that follows it), the whole visible graph (:func:`graph_snapshot`) has not changed for
    QUIET_S, and ``read()`` is non-empty. Waiting on the whole graph rather than on the
    list asked for matters: a late participant's endpoints come before its node name.
    """
    start = time.monotonic()
    last, quiet_since = graph_snapshot(node), start
    while (now := time.monotonic()) < start + spin_time:
        snapshot = graph_snapshot(node)
        if snapshot != last:
            last, quiet_since = snapshot, now
        elif now - start >= min_wait and now - quiet_since >= QUIET_S and nonempty(read()):
            break
        time.sleep(0.1)
    return read()


def print_list(
    node: Node,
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

    for name, types in settled(node, read, args.spin_time, nonempty):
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


def resolve(node: Node, name: str, kind: str, verb: str) -> str:
    """The full name of a topic or service (``kind``) given on the command line; a name
    that rcl refuses is a CliError naming it: "ros2 topic echo: 'bad topic name' is not a
    valid topic name: ..." (rclpy raises a bare RCLError or InvalidTopicNameException)."""
    try:
        full = (node.resolve_service_name if kind == "service" else node.resolve_topic_name)(name)
        validate_full_topic_name(full, is_service=kind == "service")
    except Exception as exc:  # noqa: BLE001 (RCLError, InvalidTopicNameException, ...)
        raise CliError(f"{verb}: {name!r} is not a valid {kind} name: {_reason(exc)}") from None
    return full


def valid_node_name(name: str, verb: str) -> str:
    """``name`` as a full node name; a name rcl refuses is a CliError naming it."""
    full = absolute(name)
    namespace, _, base = full.rpartition("/")
    try:
        validate_namespace(namespace or "/")
        validate_node_name(base)
    except Exception as exc:  # noqa: BLE001 (InvalidNodeNameException, ...)
        raise CliError(f"{verb}: {name!r} is not a valid node name: {_reason(exc)}") from None
    return full


def _reason(exc: BaseException) -> str:
    """rclpy's explanation without the pointer lines it appends (name, then '^')."""
    text = str(exc).strip()
    first = text.splitlines()[0] if text else type(exc).__name__
    first = re.sub(r",? at \S+\.c:\d+.*$", "", first)
    return first.rstrip(":").strip()


def node_names(node: Node, include_hidden: bool = False) -> list[str]:
    """Full names of the other nodes in the graph, sorted."""
    names = {absolute(name, ns) for name, ns in node.get_node_names_and_namespaces()}
    names.discard(node.get_fully_qualified_name())
    return sorted(n for n in names if include_hidden or not is_hidden(n))


def require_node(node: Node, name: str, timeout: float, verb: str = "ros2") -> str:
    """The full name of a node that is in the graph (waits up to ``timeout``)."""
    full = valid_node_name(name, verb)
    if wait_until(lambda: full in node_names(node, include_hidden=True), timeout) is None:
        raise CliError(
            f"Node not found: {full} (no such node in the graph after {timeout:g} s; "
            "see 'ros2 node list')"
        )
    return full


def topic_types(node: Node, topic: str, timeout: float) -> list[str]:
    """The types announced for a topic (waits up to ``timeout`` for it to appear)."""
    full = resolve(node, topic, "topic", "ros2 topic")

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
