"""recorder_node: record topics of the ROS graph to a rosbag2 bag (MCAP storage).

A thin rclpy shell around :class:`dock_bag.writer.BagWriter`:

- discovers topics at run time by polling ``get_topic_names_and_types()`` (so topics
  that appear later are recorded too), every topic (minus ``exclude``) or the chosen
  ``topics``, plus the service event topics ``<service>/_service_event`` of
  ``services`` (the suite's ``/optimize_stiffness`` and ``/dock/start_scenario`` by
  default; they exist while the servers have introspection enabled);
- subscribes with ``raw=True``: the serialized CDR bytes go to the bag untouched;
- reads its subscriptions on a timer (``poll_period``, 10 ms) rather than one executor
  callback per message: the subscriptions sit in a callback group the executor never
  waits on (:class:`PolledGroup`), and the timer takes everything queued on every topic.
  rclpy's SingleThreadedExecutor rebuilds a wait set of every subscription and its
  event handlers for each callback it runs; with ~15 topics at 100 Hz that was 5.6 ms
  of CPU per 10 ms tick of a lock-step run, more than sim_node's (benchmarks/
  bench_closed_loop.py prints the figure). rclpy's EventsExecutor, which would avoid
  the scan, fails on raw subscriptions in rclpy 7.1 ("SystemError: null argument to
  internal routine"). The DDS history (``queue_depth``) holds what arrives between
  two reads. (The subscriptions' QoS event handlers are in that group too, so an
  incompatible QoS is not warned of: the recorder requests one every publisher matches.)
- requests a QoS every publisher is compatible with (reliable / transient local only
  if all publishers offer it, like rosbag2) and re-subscribes if a later publisher
  would not match; the offered profiles go to the bag's metadata;
- keeps a history at least as deep as the deepest publisher's (``queue_depth`` or
  more): a recorder that falls behind a deep reliable writer, such as sim_node's
  lock-step topics, then loses nothing in its own queue either;
- on SIGINT and SIGTERM writes what is still queued in its subscriptions, then closes
  the bag cleanly (complete MCAP, final metadata.yaml).

Run: ``recorder_node --ros-args -p output:=bags/run1`` or ``dock record -o bags/run1``.
"""

from __future__ import annotations

import os
import re
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rclpy.callback_groups import CallbackGroup
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from dock_bag.schema import DefinitionNotFoundError, import_message_class, message_definition
from dock_bag.writer import DEFAULT_FLUSH_INTERVAL_S, BagWriter, qos_profile
from dock_common import topics as dock_topics
from dock_common.node import DockNode
from dock_common.node import main as run_node
from dock_common.params import ParameterSet, one_of, param, positive

NODE_NAME = "dock_recorder"
SERVICE_EVENT_SUFFIX = "/_service_event"
DEFAULT_SERVICES = (dock_topics.OPTIMIZE_STIFFNESS, dock_topics.START_SCENARIO)
#: Not recorded with "all topics" unless asked for: every node's log and parameter chatter.
DEFAULT_EXCLUDE = ("/rosout", "/parameter_events")


def default_bag_path(now: float | None = None) -> Path:
    """``bags/<YYYYmmdd-HHMMSS>`` in the suite's checkout (DOCK_ROOT) or the current folder."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(now))
    root = Path(os.environ.get("DOCK_ROOT") or ".")
    return root / "bags" / stamp


@dataclass(frozen=True)
class RecorderSettings:
    """Every recorder_node parameter (read-only: fixed when the bag is opened)."""

    output: str = param("", "bag folder to create; '' = bags/<YYYYmmdd-HHMMSS>", read_only=True)
    topics: tuple[str, ...] = param(
        [""], "topics to record; empty = every topic in the graph (minus exclude)", read_only=True
    )
    exclude: tuple[str, ...] = param(
        list(DEFAULT_EXCLUDE),
        "regular expressions of topics not to record when recording every topic ([''] = none)",
        read_only=True,
    )
    services: tuple[str, ...] = param(
        list(DEFAULT_SERVICES),
        "services whose introspection events (<service>/_service_event) are recorded ([''] = none)",
        read_only=True,
    )
    discovery_period: float = param(
        0.2, "how often the graph is polled for new topics [s]", positive(), read_only=True
    )
    flush_interval: float = param(
        DEFAULT_FLUSH_INTERVAL_S,
        "longest time a message stays in memory before it is on disk [s]",
        positive(),
        read_only=True,
    )
    poll_period: float = param(
        0.01,
        "how often every subscription's queue is read and written to the bag [s]; "
        "queue_depth must hold what a topic receives in that time",
        positive(),
        read_only=True,
    )
    queue_depth: int = param(
        1000,
        "subscription history depth (KEEP_LAST) per topic; deeper where a publisher's is",
        positive(),
        read_only=True,
    )
    compression: str = param(
        "none",
        "MCAP chunk compression: none, zstd, lz4",
        one_of("none", "zstd", "lz4"),
        read_only=True,
    )


#: Every parameter of the node, declared once.
PARAMETERS: ParameterSet[RecorderSettings] = ParameterSet(RecorderSettings, node=NODE_NAME)


class PolledGroup(CallbackGroup):
    """A callback group the executor never waits on or runs: its subscriptions are read
    by the recorder's poll timer (``take_message`` on the handle), not by callbacks."""

    def can_execute(self, entity: Any) -> bool:
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False

    def ending_execution(self, entity: Any) -> None:
        pass


@dataclass
class _Recorded:
    channel_id: int
    type_name: str
    msg_class: type
    qos: QoSProfile
    publishers: int
    subscription: Any = None
    count: int = 0


@dataclass
class RecorderStats:
    """Messages recorded per topic, for the closing summary."""

    counts: dict[str, int] = field(default_factory=dict)

    @property
    def total(self) -> int:
        return sum(self.counts.values())


class RecorderNode(DockNode[RecorderSettings]):
    """Records the graph's topics into one bag; see the module docstring."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(NODE_NAME, PARAMETERS, **node_kwargs)
        p = self.settings
        output = p.output or str(default_bag_path())
        # Relative names (the suite's, or the user's) are this node's namespace's.
        self.topics = [self.resolve_topic_name(t) for t in p.topics if t]
        self.exclude = [re.compile(x) for x in p.exclude if x]
        services = [s for s in p.services if s]
        self.service_topics = {
            self.resolve_topic_name(s.rstrip("/") + SERVICE_EVENT_SUFFIX) for s in services
        }
        self.depth = int(p.queue_depth)
        self.writer = BagWriter(
            output,
            flush_interval=float(p.flush_interval),
            compression=str(p.compression),
        )
        self.writer.open()
        self._recorded: dict[str, _Recorded] = {}
        self._refused: set[str] = set()
        self._closed = False
        self._polled = PolledGroup()
        self.get_logger().info(f"recording to {self.writer.path}")
        self._discover()
        self.create_timer(float(p.discovery_period), self._discover)
        self.create_timer(float(p.poll_period), self._poll)
        # Flushes are triggered by writes; this timer bounds the age of data when idle.
        self.create_timer(min(0.25, self.writer.flush_interval / 4), self.writer.maybe_flush)

    # -- discovery ----------------------------------------------------------
    def wanted(self, topic: str) -> bool:
        """Whether ``topic`` is to be recorded."""
        if topic in self.service_topics:
            return True
        if self.topics:
            return topic in self.topics
        # every topic not excluded, service events included
        return not any(x.fullmatch(topic) for x in self.exclude)

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if not self.wanted(topic):
                continue
            recorded = self._recorded.get(topic)
            if recorded is None:
                if topic not in self._refused:
                    self._start_recording(topic, types)
            else:
                self._check_publishers(topic, recorded)

    def _offered(self, topic: str) -> list[Any]:
        return list(self.get_publishers_info_by_topic(topic))

    def _start_recording(self, topic: str, types: Sequence[str]) -> None:
        infos = self._offered(topic)
        if not infos:
            return  # no publisher yet: wait, to adapt to its QoS
        type_name = types[0]
        if len(types) > 1:
            self.get_logger().warning(
                f"{topic} has several types {list(types)}; recording {type_name} only"
            )
        try:
            msg_class = import_message_class(type_name)
            definition = message_definition(type_name)
        except (ImportError, DefinitionNotFoundError, ValueError) as exc:
            self._refused.add(topic)
            self.get_logger().error(f"not recording {topic} [{type_name}]: {exc}")
            return
        type_hash = next(
            (str(i.topic_type_hash) for i in infos if i.topic_type_hash.version > 0), ""
        )
        channel_id = self.writer.add_topic(
            topic,
            type_name,
            offered_qos_profiles=[_qos_dict(i.qos_profile) for i in infos],
            definition=definition,
            type_hash=type_hash or None,
        )
        recorded = _Recorded(channel_id, type_name, msg_class, self._qos_for(infos), len(infos))
        recorded.subscription = self._subscribe(topic, msg_class, recorded)
        self._recorded[topic] = recorded
        self.get_logger().info(
            f"subscribed to {topic} [{type_name}] "
            f"({_policy(recorded.qos.reliability)}, {_policy(recorded.qos.durability)})"
        )

    def _qos_for(self, infos: Sequence[Any]) -> QoSProfile:
        """The strictest QoS that every offering publisher matches (rosbag2's rule)."""
        reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
        latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
        deepest = max(
            (
                i.qos_profile.depth
                for i in infos
                if i.qos_profile.history == HistoryPolicy.KEEP_LAST
            ),
            default=0,
        )
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=max(self.depth, int(deepest)),
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )

    def _subscribe(self, topic: str, msg_class: type, recorded: _Recorded) -> Any:
        """A raw subscription in the polled group: :meth:`_poll` reads it."""
        return self.create_subscription(
            msg_class, topic, _never_called, recorded.qos, raw=True, callback_group=self._polled
        )

    def _poll(self) -> None:
        """Write every message waiting in every subscription's queue."""
        for recorded in self._recorded.values():
            recorded.count += self._drain(recorded)

    def _drain(self, recorded: _Recorded) -> int:
        """Write every message waiting in the topic's queue; how many."""
        sub = recorded.subscription
        taken = 0
        if sub is None:
            return 0
        with sub.handle:
            while True:
                more = sub.handle.take_message(recorded.msg_class, True)
                if more is None:
                    break
                data, info = more
                received = info.get("received_timestamp") or time.time_ns()
                self.writer.write(
                    recorded.channel_id, received, data, info.get("source_timestamp") or received
                )
                taken += 1
        return taken

    def _check_publishers(self, topic: str, recorded: _Recorded) -> None:
        count = self.count_publishers(topic)
        if count == recorded.publishers:
            return
        recorded.publishers = count
        if count == 0:
            return
        qos = self._qos_for(self._offered(topic))
        looser = (
            recorded.qos.reliability == ReliabilityPolicy.RELIABLE
            and qos.reliability == ReliabilityPolicy.BEST_EFFORT
        ) or (
            recorded.qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
            and qos.durability == DurabilityPolicy.VOLATILE
        )
        if looser and recorded.subscription is not None:
            self.get_logger().warning(
                f"a new publisher of {topic} offers {_policy(qos.reliability)}/"
                f"{_policy(qos.durability)}; re-subscribing to match it"
            )
            self.destroy_subscription(recorded.subscription)
            recorded.qos = qos
            recorded.subscription = self._subscribe(topic, recorded.msg_class, recorded)

    # -- closing ------------------------------------------------------------
    def close(self) -> RecorderStats:
        """Write what is still queued, close the bag (idempotent); what was recorded.

        The executor stops at a signal with messages still in the subscriptions'
        queues (a recorder that fell behind, on a loaded machine): they are taken here.
        """
        if not self._closed:
            self._closed = True
            for topic, recorded in self._recorded.items():
                try:
                    recorded.count += self._drain(recorded)
                except Exception as exc:  # rclpy: a handle already torn down
                    self.get_logger().warning(f"the queue of {topic} was not written: {exc}")
        self.writer.close()
        return RecorderStats({t: r.count for t, r in self._recorded.items()})


def _never_called(msg: Any) -> None:
    """The callback of a polled subscription (the executor never runs it)."""
    raise AssertionError("a polled subscription's callback ran")


def _policy(value: Any) -> str:
    return getattr(value, "name", str(value)).lower()


def _qos_dict(qos: QoSProfile) -> dict[str, Any]:
    """rclpy's offered QoS (from get_publishers_info_by_topic) in rosbag2 v9 form."""
    return qos_profile(
        history=int(qos.history),
        depth=int(qos.depth),
        reliability=int(qos.reliability),
        durability=int(qos.durability),
        deadline=qos.deadline.nanoseconds,
        lifespan=qos.lifespan.nanoseconds,
        liveliness=int(qos.liveliness),
        liveliness_lease_duration=qos.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=bool(qos.avoid_ros_namespace_conventions),
    )


def _summarise(node: RecorderNode) -> None:
    """Close the bag and print what was recorded (before the node is destroyed)."""
    stats = node.close()
    print(
        f"recorded {stats.total} messages on {len(stats.counts)} topics to {node.writer.path}",
        flush=True,
    )
    for topic, count in sorted(stats.counts.items()):
        print(f"  {topic}: {count}", flush=True)


def run(parameter_overrides: Sequence[Parameter] = (), args: list[str] | None = None) -> int:
    """Init rclpy, record until SIGINT/SIGTERM, close the bag, print a summary; exit code.

    SingleThreadedExecutor: rclpy 7.1's experimental EventsExecutor busy-loops here and
    ignores shutdown (no timer fires, SIGINT/SIGTERM are not honoured).
    """
    return run_node(
        lambda: RecorderNode(parameter_overrides=list(parameter_overrides)),
        args,
        name="recorder_node",
        parameters=PARAMETERS,
        startup_errors=(OSError, RuntimeError, re.error),
        on_exit=_summarise,
    )


def main(args: list[str] | None = None) -> int:
    """Console script ``recorder_node`` (parameters via ``--ros-args -p name:=value``)."""
    return run(args=args)


if __name__ == "__main__":
    sys.exit(main())
