"""``ros2 node list [-a] | info NODE``."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from .graph import DEFAULT_SPIN_TIME_S, DEFAULT_WAIT_S

    sub = parser.add_subparsers(dest="verb", metavar="VERB", required=True)
    ls = sub.add_parser("list", help="nodes of the graph")
    ls.add_argument("-a", "--all", action="store_true", help="also hidden nodes")
    ls.add_argument("-c", "--count-nodes", action="store_true", help="print the count only")
    ls.add_argument(
        "--spin-time",
        type=float,
        default=DEFAULT_SPIN_TIME_S,
        metavar="S",
        help=f"longest time to watch discovery (default {DEFAULT_SPIN_TIME_S:g} s)",
    )
    info = sub.add_parser("info", help="topics and services of a node")
    info.add_argument("node_name", metavar="NODE")
    info.add_argument(
        "--include-hidden", action="store_true", help="also hidden topics and services"
    )
    info.add_argument(
        "--timeout",
        type=float,
        default=DEFAULT_WAIT_S,
        metavar="S",
        help=f"wait for the node this long (default {DEFAULT_WAIT_S:g} s)",
    )


def main(args: argparse.Namespace) -> int:
    from .graph import cli_node, is_hidden, node_names, require_node, settled

    with cli_node() as node:
        if args.verb == "list":
            names = settled(lambda: node_names(node, args.all), args.spin_time, bool)
            if args.count_nodes:
                print(len(names))
            else:
                print(*names, sep="\n") if names else None
            return 0
        full = require_node(node, args.node_name, args.timeout)
        namespace, _, name = full.rpartition("/")
        namespace = namespace or "/"
        # Give discovery a moment to deliver the node's endpoints as well as its name.
        settled(
            lambda: node.get_publisher_names_and_types_by_node(name, namespace),
            min(args.timeout, 2.0),
            bool,
        )
        sections = (
            ("Subscribers", node.get_subscriber_names_and_types_by_node),
            ("Publishers", node.get_publisher_names_and_types_by_node),
            ("Service Servers", node.get_service_names_and_types_by_node),
            ("Service Clients", node.get_client_names_and_types_by_node),
        )
        print(full)
        for title, query in sections:
            print(f"  {title}:")
            for topic, types in sorted(query(name, namespace)):
                if args.include_hidden or not is_hidden(topic):
                    print(f"    {topic}: {', '.join(types)}")
        print("  Action Servers:")
        print("  Action Clients:")
    return 0
