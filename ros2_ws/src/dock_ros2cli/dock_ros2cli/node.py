"""``ros2 node list [-a] | info NODE``."""

from __future__ import annotations

import argparse

from .options import add_list_verb, add_verbs, add_wait_option


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = add_verbs(parser)
    add_list_verb(
        sub,
        "nodes",
        ("--all", "also hidden nodes"),
        show_types=False,
        count=("-c", "--count-nodes", "print the count only"),
    )
    info = sub.add_parser("info", help="topics and services of a node")
    info.add_argument("node_name", metavar="NODE")
    info.add_argument(
        "--include-hidden", action="store_true", help="also hidden topics and services"
    )
    add_wait_option(info, "the node")


def main(args: argparse.Namespace) -> int:
    from .graph import cli_node, is_hidden, node_names, require_node, settled

    with cli_node() as node:
        if args.verb == "list":
            names = settled(node, lambda: node_names(node, args.all), args.spin_time)
            if args.count_nodes:
                print(len(names))
            else:
                print(*names, sep="\n") if names else None
            return 0
        full = require_node(node, args.node_name, args.timeout, "ros2 node info")
        namespace, _, name = full.rpartition("/")
        namespace = namespace or "/"
        # The node's endpoints come before its name; still, let the graph go quiet first.
        settled(
            node,
            lambda: node.get_publisher_names_and_types_by_node(name, namespace),
            min(args.timeout, 2.0),
            min_wait=0.0,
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
