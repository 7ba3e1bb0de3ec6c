"""foxglove_bridge: the live ROS 2 graph in the Foxglove app (Foxglove WebSocket protocol).

A thin rclpy shell around :class:`dock_foxglove.server.BridgeServer`:

- polls the graph every ``graph_poll_period`` s and advertises every topic that has a
  publisher (in ``topic_namespace`` when one is given), topics that appear later too,
  each as a channel with its ROS 2 message definition as the schema (``ros2msg``, the
  text the bags carry) and ``cdr`` as the message encoding; a topic that goes away is
  unadvertised;
- subscribes to a topic (``raw=True``: the serialized CDR bytes, untouched) when the
  first client subscribes to its channel and unsubscribes when the last one leaves;
  each message goes out as it arrives, stamped with its receive time (as the recorder
  stamps the bag), to the clients subscribed to it and only to them;
- never waits on a client: each client has a bounded queue (``client_queue_depth``
  messages); a client that reads too slowly loses the oldest messages, counted and
  logged every ``drop_report_period`` s; a client that vanishes (or stops answering the
  keep-alive ping for ``client_timeout`` s) is removed with its subscriptions;
- offers the connection graph (topics with their publishers and subscribers, services
  with the nodes that provide them) to clients that ask for it.

It binds to 127.0.0.1:8765 by default and prints the URL to open. Run:
``ros2 run dock_foxglove foxglove_bridge`` or ``dock up --foxglove``.
"""

from __future__ import annotations

import ipaddress
import queue
import re
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from dock_bag.schema import import_message_class
from dock_common.node import DockNode
from dock_common.node import main as run_node
from dock_common.params import ParameterSet, custom, integer, param, scalar
from dock_foxglove.channels import ChannelTable, OfferedQos, in_namespace, subscription_qos
from dock_foxglove.protocol import GraphSnapshot
from dock_foxglove.server import BridgeServer

NODE_NAME = "foxglove_bridge"
_NAMESPACE = re.compile(r"^(/[A-Za-z_][A-Za-z0-9_]*)+/?$")


def _address_problem(value: Any) -> str | None:
    if value == "localhost":
        return None
    try:
        ipaddress.ip_address(str(value))
    except ValueError:
        return f"must be an IP address (127.0.0.1, ::1, 0.0.0.0) or localhost, got {value!r}"
    return None


def _namespace_problem(value: Any) -> str | None:
    if value == "" or (isinstance(value, str) and _NAMESPACE.match(value)):
        return None
    return f"must be '' (every topic) or an absolute namespace such as /chaser, got {value!r}"


@dataclass(frozen=True)
class BridgeSettings:
    """Every foxglove_bridge parameter (read-only: fixed when the server starts)."""

    address: str = param(
        "127.0.0.1",
        "address to listen on (127.0.0.1: this host only; 0.0.0.0: every interface)",
        custom(_address_problem, "an IP address or localhost"),
        read_only=True,
    )
    port: int = param(
        8765, "TCP port to listen on (0: a free port, printed at start)", integer(0, 65535),
        read_only=True,
    )  # fmt: skip
    client_queue_depth: int = param(
        256,
        "most messages waiting per client; beyond it the oldest are dropped (and counted)",
        integer(1, 1_000_000),
        read_only=True,
    )
    graph_poll_period: float = param(
        0.5, "how often the graph is polled for new and vanished topics [s]", scalar(0.05, 60.0),
        read_only=True,
    )  # fmt: skip
    topic_namespace: str = param(
        "",
        "advertise only the topics in this namespace, e.g. /chaser ('' = every topic)",
        custom(_namespace_problem, "'' or an absolute namespace"),
        read_only=True,
    )
    drop_report_period: float = param(
        5.0, "how often a slow client's new drops are logged [s]", scalar(0.1, 3600.0),
        read_only=True,
    )  # fmt: skip
    client_timeout: float = param(
        10.0,
        "a client that answers no keep-alive ping for this long is removed [s]",
        scalar(1.0, 600.0),
        read_only=True,
    )
    subscription_depth: int = param(
        10,
        "history depth of the bridge's own ROS subscriptions (deeper for latched topics)",
        integer(1, 10_000),
        read_only=True,
    )
    send_buffer_bytes: int = param(
        0,
        "kernel send buffer of each client socket [bytes] (0: the system's, autotuned)",
        integer(0, 64 * 1024 * 1024),
        read_only=True,
    )


#: Every parameter of the node, declared once.
PARAMETERS: ParameterSet[BridgeSettings] = ParameterSet(BridgeSettings, node=NODE_NAME)


def _offered(info: Any) -> OfferedQos:
    qos = info.qos_profile
    return OfferedQos(
        reliable=qos.reliability == ReliabilityPolicy.RELIABLE,
        transient_local=qos.durability == DurabilityPolicy.TRANSIENT_LOCAL,
        depth=int(qos.depth) if qos.history == HistoryPolicy.KEEP_LAST else 0,
    )


def _node_name(info: Any) -> str:
    ns = info.node_namespace.rstrip("/")
    return f"{ns}/{info.node_name}"


class FoxgloveBridge(DockNode[BridgeSettings]):
    """Serves the graph's topics to Foxglove clients; see the module docstring."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(NODE_NAME, PARAMETERS, **node_kwargs)
        p = self.settings
        self.table = ChannelTable(p.topic_namespace)
        self._ros_subscriptions: dict[int, Any] = {}
        self._latched: set[int] = set()
        self._requests: queue.SimpleQueue[tuple[bool, int]] = queue.SimpleQueue()
        self._wake = self.create_guard_condition(self._apply_requests)
        self.server = BridgeServer(
            name=f"dock {self.get_fully_qualified_name()}",
            host=p.address,
            port=p.port,
            client_queue_depth=p.client_queue_depth,
            on_first_subscribe=lambda cid: self._request(True, cid),
            on_last_unsubscribe=lambda cid: self._request(False, cid),
            log=self._log,
            drop_report_period=p.drop_report_period,
            send_buffer_bytes=p.send_buffer_bytes,
            ping_interval=p.client_timeout,
            ping_timeout=p.client_timeout,
        )
        self.server.start()
        where = f"topics under {p.topic_namespace}" if p.topic_namespace else "every topic"
        print(
            f"foxglove_bridge: open {self.server.url} in Foxglove "
            f"(Open connection > Foxglove WebSocket); serving {where}",
            flush=True,
        )
        self._poll()
        self.create_timer(p.graph_poll_period, self._poll)

    def _log(self, level: str, text: str) -> None:
        """The server's log lines (from its thread). One call site per severity: rclpy
        refuses a call site that logs at a severity other than its first one."""
        logger = self.get_logger()
        if level == "error":
            logger.error(text)
        elif level == "warning":
            logger.warning(text)
        else:
            logger.info(text)

    # -- graph --------------------------------------------------------------
    def _poll(self) -> None:
        graph = {
            topic: types
            for topic, types in self.get_topic_names_and_types()
            if self.count_publishers(topic) > 0
        }
        change = self.table.update(graph)
        log = self.get_logger()
        for topic, types in change.ambiguous:
            log.warning(f"{topic} has several types {list(types)}; advertising {types[0]} only")
        for refusal in change.refused:
            log.error(f"not advertising {refusal.topic} [{refusal.type_name}]: {refusal.reason}")
        if change.removed:
            for spec in change.removed:
                self._unsubscribe_ros(spec.id, force=True)
            self.server.unadvertise(s.id for s in change.removed)
            log.info("unadvertised " + ", ".join(s.topic for s in change.removed))
        if change.added:
            self.server.advertise(change.added)
            log.info(
                f"advertising {len(change.added)} topics: "
                + ", ".join(s.topic for s in change.added)
            )
        if self.server.graph_wanted:
            self.server.set_graph(self._connection_graph())

    def _connection_graph(self) -> GraphSnapshot:
        ns = self.table.namespace
        published: dict[str, tuple[str, ...]] = {}
        subscribed: dict[str, tuple[str, ...]] = {}
        for topic, _types in self.get_topic_names_and_types():
            if not in_namespace(topic, ns):
                continue
            pubs = {_node_name(i) for i in self.get_publishers_info_by_topic(topic)}
            subs = {_node_name(i) for i in self.get_subscriptions_info_by_topic(topic)}
            if pubs:
                published[topic] = tuple(sorted(pubs))
            if subs:
                subscribed[topic] = tuple(sorted(subs))
        services: dict[str, set[str]] = {}
        for name, node_ns in self.get_node_names_and_namespaces():
            node = f"{node_ns.rstrip('/')}/{name}"
            for service, _types in self.get_service_names_and_types_by_node(name, node_ns):
                if in_namespace(service, ns):
                    services.setdefault(service, set()).add(node)
        return GraphSnapshot(
            published, subscribed, {k: tuple(sorted(v)) for k, v in services.items()}
        )

    # -- subscriptions (asked for by the server's thread, made on the executor's) --
    def _request(self, subscribe: bool, channel_id: int) -> None:
        self._requests.put((subscribe, channel_id))
        self._wake.trigger()

    def _apply_requests(self) -> None:
        while True:
            try:
                subscribe, channel_id = self._requests.get_nowait()
            except queue.Empty:
                return
            try:
                if subscribe:
                    self._subscribe_ros(channel_id)
                else:
                    self._unsubscribe_ros(channel_id, force=False)
            except Exception as exc:  # one topic's failure must not end the bridge
                spec = self.table.by_id(channel_id)
                topic = spec.topic if spec is not None else f"channel {channel_id}"
                what = "subscribe to" if subscribe else "unsubscribe from"
                self.get_logger().error(f"could not {what} {topic}: {exc}")

    def _subscribe_ros(self, channel_id: int) -> None:
        spec = self.table.by_id(channel_id)
        if spec is None or channel_id in self._ros_subscriptions:
            return
        try:
            msg_class = import_message_class(spec.schema_name)
        except ImportError as exc:
            self.get_logger().error(f"cannot subscribe to {spec.topic}: {exc}")
            return
        offered = [_offered(i) for i in self.get_publishers_info_by_topic(spec.topic)]
        rule = subscription_qos(offered, self.settings.subscription_depth)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=rule.depth,
            reliability=(
                ReliabilityPolicy.RELIABLE if rule.reliable else ReliabilityPolicy.BEST_EFFORT
            ),
            durability=(
                DurabilityPolicy.TRANSIENT_LOCAL
                if rule.transient_local
                else DurabilityPolicy.VOLATILE
            ),
        )
        if rule.transient_local:
            # latched: later clients get the cached messages; the subscription stays
            self.server.set_latched(channel_id, rule.depth)
            self._latched.add(channel_id)
        publish = self.server.publish

        def on_message(data: bytes, info: dict[str, Any]) -> None:
            publish(channel_id, info.get("received_timestamp") or time.time_ns(), data)

        self._ros_subscriptions[channel_id] = self.create_subscription(
            msg_class, spec.topic, on_message, qos, raw=True
        )
        self.get_logger().info(
            f"subscribed to {spec.topic} for Foxglove "
            f"({'reliable' if rule.reliable else 'best effort'}"
            f"{', transient local' if rule.transient_local else ''})"
        )

    def _unsubscribe_ros(self, channel_id: int, *, force: bool) -> None:
        if channel_id in self._latched and not force:
            return
        self._latched.discard(channel_id)
        sub = self._ros_subscriptions.pop(channel_id, None)
        if sub is not None:
            topic = sub.topic_name
            self.destroy_subscription(sub)
            why = "the topic is gone" if force else "no client watches it"
            self.get_logger().info(f"unsubscribed from {topic}: {why}")

    def close(self) -> None:
        """Close every client connection and the listening socket."""
        self.server.stop()


def run(parameter_overrides: Sequence[Parameter] = (), args: list[str] | None = None) -> int:
    """Init rclpy, serve until SIGINT/SIGTERM, close the server; the exit code."""
    return run_node(
        lambda: FoxgloveBridge(parameter_overrides=list(parameter_overrides)),
        args,
        name=NODE_NAME,
        parameters=PARAMETERS,
        startup_errors=(OSError,),
        on_exit=FoxgloveBridge.close,
    )


def main(args: list[str] | None = None) -> int:
    """Console script ``foxglove_bridge`` (parameters via ``--ros-args -p name:=value``)."""
    return run(args=args)


if __name__ == "__main__":
    sys.exit(main())
