"""Play a rosbag2 (MCAP) bag back on its topics: ``dock replay BAG``.

- The timing core (:func:`timeline`, :func:`bag_time_at`) is plain Python: recorded
  receive times, scaled by ``rate``, become wall-clock deadlines.
- :class:`PlayerNode` is the thin rclpy shell: one publisher per topic, of the
  recorded type and with a QoS derived from the recorded offered profiles, that
  publishes the recorded serialized bytes as they are (``Publisher.publish(bytes)``
  is rclpy's raw publish, no deserialise/serialise round trip), and an optional
  ``/clock`` publisher driven by the bag's timestamps, so that nodes with
  ``use_sim_time`` follow the replay.
- Topics whose Python message classes are not installed (for example ``test_msgs``
  in rosbag2's own test bags) cannot get a publisher in rclpy; they are skipped with
  a message that names the missing package.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from dock_common import teardown

from .reader import BagError, BagMessage, BagReader, TopicInfo
from .schema import import_message_class, split_type_name

CLOCK_TOPIC = "/clock"
DEFAULT_CLOCK_HZ = 100.0
#: After every publisher has a subscriber: time for the readers to match back [s].
SETTLE_S = 0.3
#: The playback speed factors ``--rate`` takes: 1/1000 (a 10 s bag in under 3 h) to 10^6.
MIN_RATE, MAX_RATE = 1e-3, 1e6
#: Fastest ``--clock`` rate [Hz].
MAX_CLOCK_HZ = 1e4
#: Longest ``--wait`` / ``--delay`` [s] (one day).
MAX_WAIT_S = 86_400.0
#: After the last message: how long every reliable subscriber has to acknowledge what was
#: played before the player leaves the graph [s]. A reader acknowledges on the writer's
#: periodic heartbeat (Fast DDS: every 3 s; 2.2-3.0 s measured here), and a sample lost on
#: the way (a transport buffer full on a loaded machine) is sent again only then: a player
#: that left earlier (it used to wait a fixed 0.2 s) lost it for good.
ACK_WAIT_S = 5.0


# ------------------------------------------------------------------ timing core
def timeline(
    messages: Iterable[BagMessage], rate: float, start_wall: float
) -> Iterator[tuple[float, BagMessage]]:
    """``(wall deadline [s], message)``: each message at ``start_wall + (t - t0) / rate``.

    ``t0`` is the first message's timestamp; times that go backwards (a multi-file bag
    or clock steps) are played at once rather than waited for.
    """
    if rate <= 0:
        raise ValueError(f"rate must be > 0, got {rate}")
    t0: int | None = None
    for msg in messages:
        if t0 is None:
            t0 = msg.timestamp_ns
        yield start_wall + max(0, msg.timestamp_ns - t0) / 1e9 / rate, msg


def bag_time_at(wall: float, start_wall: float, t0_ns: int, rate: float) -> int:
    """The bag time [ns] that playback has reached at ``wall`` (never before ``t0_ns``)."""
    return t0_ns + int(max(0.0, wall - start_wall) * rate * 1e9)


def missing_package_hint(type_name: str) -> str:
    """What to install for a type whose Python class is missing (the PyPI wheel name)."""
    try:
        pkg = split_type_name(type_name)[0]
    except ValueError:
        return ""
    return f"pip install ros-jazzy-{pkg.replace('_', '-')}"


@dataclass
class PlayOptions:
    """What ``dock replay`` asks for."""

    bag: str
    rate: float = 1.0
    loop: bool = False
    topics: Sequence[str] | None = None
    clock_hz: float | None = None  #: publish /clock at this rate; None = no /clock
    wait_for_subscribers: float = 3.0  #: up to this long [s] before the first message
    start_paused: float = 0.0  #: extra delay [s] before playing
    log: Callable[[str], None] = field(default=lambda text: print(text, flush=True))

    @classmethod
    def from_args(cls, args: Any, **more: Any) -> PlayOptions:
        """The options of ``dock replay`` / ``ros2 bag play`` (negative waits count as 0;
        NaN stays, for :meth:`problem` to refuse)."""
        return cls(
            bag=args.bag,
            rate=args.rate,
            loop=args.loop,
            topics=args.topics,
            clock_hz=args.clock,
            wait_for_subscribers=args.wait if math.isnan(args.wait) else max(0.0, args.wait),
            start_paused=args.delay if math.isnan(args.delay) else max(0.0, args.delay),
            **more,
        )

    def problem(self) -> str | None:
        """Why these options cannot play, naming the option ("--rate: ..."), or None."""
        if not (math.isfinite(self.rate) and MIN_RATE <= self.rate <= MAX_RATE):
            return f"--rate: must be a number in [{MIN_RATE:g}, {MAX_RATE:g}], got {self.rate:g}"
        if self.clock_hz is not None and not (
            math.isfinite(self.clock_hz) and 0.0 < self.clock_hz <= MAX_CLOCK_HZ
        ):
            return f"--clock: HZ must be in (0, {MAX_CLOCK_HZ:g}], got {self.clock_hz:g}"
        for flag, value in (("--wait", self.wait_for_subscribers), ("--delay", self.start_paused)):
            if not (math.isfinite(value) and value <= MAX_WAIT_S):
                return f"{flag}: must be a number of seconds <= {MAX_WAIT_S:g}, got {value:g}"
        return None


@dataclass
class PlayResult:
    """What a playback did."""

    published: int = 0
    skipped_topics: dict[str, str] = field(default_factory=dict)  #: topic → reason
    loops: int = 0
    clock_messages: int = 0


# ------------------------------------------------------------------ rclpy shell
def _qos_for(info: TopicInfo) -> QoSProfile:
    """Replay QoS: best effort / transient local only when every recorded publisher offered
    it (reliable publishers also serve best-effort readers), depth >= 100."""
    profiles = info.offered_qos_profiles
    best_effort = bool(profiles) and all(p["reliability"] == "best_effort" for p in profiles)
    latched = bool(profiles) and all(p["durability"] == "transient_local" for p in profiles)
    depth = max([100] + [int(p.get("depth", 0)) for p in profiles])
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class PlayerNode(Node):
    """Publishers for a bag's playable topics (and /clock); the play loop drives them."""

    def __init__(
        self,
        reader: BagReader,
        topics: Sequence[str],
        clock: bool,
        result: PlayResult,
        log: Callable[[str], None],
    ) -> None:
        super().__init__("dock_player")
        self.publishers_by_topic: dict[str, Any] = {}
        for name in topics:
            info = reader.topics[name]
            reason = self._add_publisher(name, info, clock)
            if reason:
                result.skipped_topics[name] = reason
                log(f"skipping {name} [{info.type}]: {reason}")
        self.clock_publisher = None
        if clock:
            self.clock_publisher = self.create_publisher(
                Clock, CLOCK_TOPIC, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
            )

    def _add_publisher(self, name: str, info: TopicInfo, clock: bool) -> str:
        """Create the topic's publisher; return why it cannot be played ("" if it can)."""
        if clock and name == CLOCK_TOPIC:
            return "replaced by the player's own /clock (--clock)"
        if info.serialization_format != "cdr":
            return f"serialization {info.serialization_format} is not cdr"
        try:
            msg_class = import_message_class(info.type)
        except (ImportError, ValueError) as exc:
            hint = missing_package_hint(info.type)
            return f"{exc}" + (f"; to play it: {hint}" if hint else "")
        self.publishers_by_topic[name] = self.create_publisher(msg_class, name, _qos_for(info))
        return ""


def _wait_for_subscribers(publishers: Iterable[Any], timeout: float) -> bool:
    """Give discovery up to ``timeout`` s to match every publisher with a subscriber.

    Matching is not symmetric: a publisher can see a subscription before that reader has
    matched the publisher, and what is sent in between is lost for a volatile reader. So
    after the last match the player waits a little longer. True if all matched.
    """
    deadline = time.monotonic() + timeout
    pubs = list(publishers)
    while rclpy.ok() and time.monotonic() < deadline:
        if all(p.get_subscription_count() > 0 for p in pubs):
            time.sleep(SETTLE_S)
            return True
        time.sleep(0.02)
    return False


def _wait_for_acks(publishers: Iterable[Any], timeout: float) -> bool:
    """Wait up to ``timeout`` s in all until every reliable subscriber of every publisher
    acknowledged all it was sent (best-effort publishers count as done). True if so.
    Waits in 0.1 s pieces, so that Ctrl-C (rclpy's handler shuts the context down) ends it
    at once."""
    deadline = time.monotonic() + timeout
    piece = Duration(nanoseconds=100_000_000)
    for pub in publishers:
        while not pub.wait_for_all_acked(piece):
            if not rclpy.ok() or time.monotonic() > deadline:
                return False
    return True


def play(options: PlayOptions) -> int:
    """Play a bag (rclpy init to shutdown); returns the exit code: 0 played every message,
    1 nothing to play, 2 bad input or no message could be read, 3 the bag is damaged and
    only part of it was played (the WARN line gives the counts). Stops early on
    SIGINT/SIGTERM."""
    log = options.log
    opened = _open_bag(options)
    if isinstance(opened, int):
        return opened
    reader, topics = opened
    rclpy.init()
    result = PlayResult()
    node = None
    code = 0
    interrupted = False
    try:
        node = PlayerNode(reader, topics, options.clock_hz is not None, result, log)
        publishers, clock_pub = node.publishers_by_topic, node.clock_publisher
        if not publishers and clock_pub is None:
            log("dock replay: nothing to play (every topic was skipped)")
            return 1
        count = sum(reader.topics[t].message_count for t in publishers)
        _announce(reader, publishers, clock_pub, count, options)
        try:
            _play_loop(reader, publishers, clock_pub, options, result)
        except KeyboardInterrupt:
            log("stopped (Ctrl-C)")
            interrupted = True
        except RCLError:
            if rclpy.ok():
                raise
            # SIGINT shut the context down between the loop's rclpy.ok() and a publish
            log("stopped (Ctrl-C)")
            interrupted = True
        log(
            f"played {result.published} messages"
            + (f" in {result.loops} loops" if options.loop else "")
            + (f", {result.clock_messages} /clock messages" if clock_pub is not None else "")
        )
        if not interrupted and rclpy.ok():
            code = _shortfall_code(reader, publishers, clock_pub, result, count, log)
    finally:
        if node is not None and not interrupted and rclpy.ok():
            _wait_for_last_acks(node, log)
        with teardown.bounded(code, what="dock replay"):
            if node is not None:
                node.destroy_node()
            if rclpy.ok():
                rclpy.shutdown()
    return code


def _open_bag(options: PlayOptions) -> tuple[BagReader, list[str]] | int:
    """The bag's reader and the topics to play, or exit code 2 (bad options or bag)."""
    log = options.log
    if problem := options.problem():
        log(f"dock replay: error: {problem}")
        return 2
    try:
        reader = BagReader(options.bag)
        topics = reader.check_topics(options.topics) if options.topics else sorted(reader.topics)
    except BagError as exc:
        log(f"dock replay: {exc}")
        return 2
    if not reader.complete:
        log(
            f"warning: {reader.path} was not closed cleanly; playing what it holds "
            f"(repair it with: dock bag repair {reader.path})"
        )
    return reader, topics


def _announce(
    reader: BagReader,
    publishers: dict[str, Any],
    clock_pub: Any,
    count: int,
    options: PlayOptions,
) -> None:
    """Say what is played, wait for the subscribers, then the --delay."""
    log = options.log
    log(
        f"playing {count} messages on {len(publishers)} topics from {reader.path} "
        f"at rate {options.rate:g}"
        + (" (looping)" if options.loop else "")
        + (f" with /clock at {options.clock_hz:g} Hz" if clock_pub is not None else "")
    )
    if not _wait_for_subscribers(
        list(publishers.values()) + ([clock_pub] if clock_pub is not None else []),
        options.wait_for_subscribers,
    ):
        log(
            f"not every topic has a subscriber after {options.wait_for_subscribers:g} s; "
            "playing anyway"
        )
    if options.start_paused > 0:
        time.sleep(options.start_paused)


def _shortfall_code(
    reader: BagReader,
    publishers: dict[str, Any],
    clock_pub: Any,
    result: PlayResult,
    count: int,
    log: Callable[[str], None],
) -> int:
    """After a whole play: 0, or 2 when no message could be read, 3 when the bag is damaged
    and only part was played (the messages the reader could not read)."""
    short = reader.shortfall(list(publishers) if clock_pub is None else None)
    if short and result.published == 0 and count > 0:
        log(f"dock replay: error: no message could be read: {short}")
        return 2
    if short:
        log(f"WARN dock replay: the bag is damaged, only part was played: {short}")
        return 3
    return 0


def _wait_for_last_acks(node: PlayerNode, log: Callable[[str], None]) -> None:
    """Wait up to ACK_WAIT_S for the subscribers to acknowledge the last messages."""
    pubs = list(node.publishers_by_topic.values())
    if node.clock_publisher is not None:
        pubs.append(node.clock_publisher)
    try:
        if not _wait_for_acks(pubs, ACK_WAIT_S):
            log(
                f"warning: not every subscriber acknowledged the last messages within "
                f"{ACK_WAIT_S:g} s; a reader that had not received them lost them"
            )
    except KeyboardInterrupt:
        log("stopped (Ctrl-C) while waiting for the subscribers' acknowledgements")


def _play_loop(
    reader: BagReader,
    publishers: dict[str, Any],
    clock_pub: Any,
    options: PlayOptions,
    result: PlayResult,
) -> None:
    period = 1.0 / options.clock_hz if options.clock_hz else 0.0
    clock_msg = Clock()

    def publish_clock(t_ns: int) -> None:
        clock_msg.clock.sec, clock_msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
        clock_pub.publish(clock_msg)
        result.clock_messages += 1

    # With --clock, messages of skipped topics still advance time: iterate all of them.
    wanted = list(publishers) if clock_pub is None else list(reader.topics)
    first = True
    while rclpy.ok() and (first or options.loop):
        first = False
        start = time.monotonic()
        t0: int | None = None
        next_clock = start
        last_t = 0
        for deadline, msg in timeline(reader.messages(wanted), options.rate, start):
            if t0 is None:
                t0 = msg.timestamp_ns
                if clock_pub is not None:
                    publish_clock(t0)
                    next_clock = start + period
            while rclpy.ok():
                now = time.monotonic()
                if clock_pub is not None and now >= next_clock:
                    publish_clock(min(bag_time_at(now, start, t0, options.rate), msg.timestamp_ns))
                    next_clock += period * max(1, int((now - next_clock) / period) + 1)
                if now >= deadline:
                    break
                wake = deadline if clock_pub is None else min(deadline, next_clock)
                time.sleep(min(0.05, max(0.0, wake - now)))
            if not rclpy.ok():
                return
            pub = publishers.get(msg.topic)
            if pub is not None:
                pub.publish(msg.data)
                result.published += 1
            last_t = msg.timestamp_ns
        if clock_pub is not None and t0 is not None:
            publish_clock(last_t)
        result.loops += 1
        if t0 is None:
            return  # an empty bag: nothing to loop over


def main(argv: list[str] | None = None) -> int:
    """``python -m dock_bag.player BAG [RATE]`` (``dock replay`` has every option)."""
    argv = sys.argv[1:] if argv is None else argv
    if not argv:
        print("usage: python -m dock_bag.player BAG [RATE]", file=sys.stderr)
        return 2
    rate = float(argv[1]) if len(argv) > 1 else 1.0
    return play(PlayOptions(bag=argv[0], rate=rate))


if __name__ == "__main__":
    sys.exit(main())
