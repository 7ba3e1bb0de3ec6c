"""``ros2 topic list [-t] | echo TOPIC [TYPE] [--once] | hz TOPIC | info TOPIC | pub ...``."""

from __future__ import annotations

import argparse
import math
import time
from collections import deque

from .cli import CliError
from .message_yaml import (
    InterfaceTypeError,
    MessageFieldError,
    interface_class,
    message_to_yaml,
    parse_yaml_values,
    set_message_fields,
)
from .options import add_list_verb, add_verbs, add_wait_option, hidden_help


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = add_verbs(parser)
    add_list_verb(sub, "topics", ("--include-hidden-topics", hidden_help("topics")))

    echo = sub.add_parser("echo", help="print the messages of a topic as YAML")
    echo.add_argument("topic_name", metavar="TOPIC")
    echo.add_argument(
        "message_type",
        nargs="?",
        metavar="TYPE",
        help="message type (default: the one the graph announces)",
    )
    echo.add_argument("--once", action="store_true", help="print one message and exit")
    echo.add_argument(
        "--truncate-length",
        "-l",
        type=int,
        default=128,
        metavar="N",
        help="arrays and strings longer than N end in '...' (default 128)",
    )
    echo.add_argument("--full-length", "-f", action="store_true", help="never truncate")
    add_wait_option(echo, "the topic to appear")

    hz = sub.add_parser("hz", help="print the average publishing rate of a topic every second")
    hz.add_argument("topic_name", metavar="TOPIC")
    hz.add_argument(
        "-w",
        "--window",
        type=int,
        default=10000,
        metavar="N",
        help="messages in the rolling window (default 10000)",
    )
    add_wait_option(hz, "the topic to appear")

    info = sub.add_parser("info", help="type and publisher / subscription counts of a topic")
    info.add_argument("topic_name", metavar="TOPIC")
    add_wait_option(info, "the topic to appear")

    pub = sub.add_parser("pub", help="publish a message given in YAML")
    pub.add_argument("topic_name", metavar="TOPIC")
    pub.add_argument("message_type", metavar="TYPE", help="e.g. dock_msgs/msg/DamperCommand")
    pub.add_argument(
        "values",
        nargs="?",
        default="{}",
        metavar="YAML",
        help="message fields in YAML (default {}: every field at its default)",
    )
    pub.add_argument("-1", "--once", action="store_true", help="publish one message and exit")
    pub.add_argument(
        "-t",
        "--times",
        type=int,
        default=0,
        metavar="N",
        help="publish N messages and exit (default: until Ctrl-C)",
    )
    pub.add_argument(
        "-r", "--rate", type=float, default=1.0, metavar="HZ", help="publishing rate (default 1 Hz)"
    )
    pub.add_argument(
        "-w",
        "--wait-matching-subscriptions",
        type=int,
        default=None,
        metavar="N",
        help="first wait for N matching subscriptions (default 1 with --once or --times, else 0)",
    )
    pub.add_argument(
        "--keep-alive",
        type=float,
        default=0.1,
        metavar="S",
        help="stay this long after the last message (default 0.1 s)",
    )


def main(args: argparse.Namespace) -> int:
    from .graph import cli_node

    if args.verb == "pub":
        return _pub(args)
    with cli_node() as node:
        return {"list": _list, "echo": _echo, "hz": _hz, "info": _info}[args.verb](node, args)


def _list(node, args: argparse.Namespace) -> int:
    from .graph import print_list

    # /parameter_events and /rosout exist as soon as this node does: wait for more than those.
    return print_list(
        node,
        node.get_topic_names_and_types,
        args,
        args.include_hidden_topics,
        lambda found: len(found) > 2,
    )


def _message_class(node, args: argparse.Namespace) -> tuple[str, type]:
    from .graph import resolve, topic_types

    full = resolve(node, args.topic_name, "topic", f"ros2 topic {args.verb}")
    type_name = args.message_type if getattr(args, "message_type", None) else None
    if type_name is None:
        types = topic_types(node, full, args.timeout)
        type_name = types[0]
    try:
        return full, interface_class(type_name, "msg")
    except InterfaceTypeError as exc:
        raise CliError(f"ros2 topic {args.verb}: {exc}") from None


def _subscribe(node, full: str, cls: type, callback, timeout: float):
    from .graph import qos_for_publishers, wait_until

    infos = wait_until(lambda: node.get_publishers_info_by_topic(full), min(timeout, 2.0)) or []
    return node.create_subscription(cls, full, callback, qos_for_publishers(infos))


def _echo(node, args: argparse.Namespace) -> int:
    full, cls = _message_class(node, args)
    truncate = None if args.full_length else args.truncate_length
    received: list[int] = []

    def on_message(msg) -> None:
        if args.once and received:
            return
        received.append(1)
        print(message_to_yaml(msg, truncate) + "---", flush=True)

    _subscribe(node, full, cls, on_message, args.timeout)
    import rclpy

    while rclpy.ok(context=node.context) and not (args.once and received):
        rclpy.spin_once(node, timeout_sec=0.1)
    return 0


def _hz(node, args: argparse.Namespace) -> int:
    import rclpy

    full, cls = _message_class(node, args)
    stamps: deque[float] = deque(maxlen=max(2, args.window))
    received = [0]

    def on_message(_msg) -> None:
        stamps.append(time.monotonic())
        received[0] += 1

    _subscribe(node, full, cls, on_message, args.timeout)
    next_print = time.monotonic() + 1.0
    printed_at = 0
    while rclpy.ok(context=node.context):
        rclpy.spin_once(node, timeout_sec=0.05)
        if time.monotonic() < next_print:
            continue
        next_print += 1.0
        if len(stamps) < 2:
            continue
        if received[0] == printed_at:
            print("no new messages", flush=True)
            continue
        printed_at = received[0]
        times = list(stamps)
        gaps = [b - a for a, b in zip(times, times[1:], strict=False)]
        mean = sum(gaps) / len(gaps)
        std = math.sqrt(sum((g - mean) ** 2 for g in gaps) / len(gaps))
        print(
            f"average rate: {1.0 / mean:.3f}\n\tmin: {min(gaps):.3f}s max: {max(gaps):.3f}s "
            f"std dev: {std:.5f}s window: {len(times)}",
            flush=True,
        )
    return 0


def _info(node, args: argparse.Namespace) -> int:
    from .graph import resolve, topic_types

    full = resolve(node, args.topic_name, "topic", "ros2 topic info")
    types = topic_types(node, full, args.timeout)
    print(f"Type: {', '.join(types)}")
    print(f"Publisher count: {node.count_publishers(full)}")
    print(f"Subscription count: {node.count_subscribers(full)}")
    return 0


def _pub(args: argparse.Namespace) -> int:
    import rclpy

    from .graph import cli_node, resolve, wait_until

    try:
        cls = interface_class(args.message_type, "msg")
        msg = set_message_fields(cls(), parse_yaml_values(args.values))
    except (InterfaceTypeError, MessageFieldError) as exc:
        raise CliError(f"ros2 topic pub: {exc}") from None
    if args.rate <= 0:
        raise CliError("ros2 topic pub: --rate must be > 0")
    times = 1 if args.once else max(0, args.times)
    wait_for = args.wait_matching_subscriptions
    if wait_for is None:
        wait_for = 1 if times else 0
    with cli_node() as node:
        full = resolve(node, args.topic_name, "topic", "ros2 topic pub")
        publisher = node.create_publisher(cls, full, 10)
        if wait_for > 0 and publisher.get_subscription_count() < wait_for:
            print(f"Waiting for at least {wait_for} matching subscription(s)...", flush=True)
            ours = f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"

            def matched_or_mistyped() -> bool:
                if publisher.get_subscription_count() >= wait_for:
                    return True
                announced = dict(node.get_topic_names_and_types()).get(full, [])
                others = [t for t in announced if t != ours]
                if others:  # a subscriber of another type never matches: say so, stop
                    raise CliError(
                        f"ros2 topic pub: {full} has type {', '.join(others)}, not {ours}; "
                        "no subscription of that type will match (see 'ros2 topic info "
                        f"{full}')"
                    )
                return False

            wait_until(matched_or_mistyped, math.inf)
        print("publisher: beginning loop", flush=True)
        count = 0
        period = 1.0 / args.rate
        next_time = time.monotonic()
        while rclpy.ok(context=node.context):
            count += 1
            publisher.publish(msg)
            print(f"publishing #{count}: {msg!r}\n", flush=True)
            if times and count >= times:
                break
            next_time += period
            time.sleep(max(0.0, next_time - time.monotonic()))
        publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=2.0))
        time.sleep(max(0.0, args.keep_alive))
    return 0
