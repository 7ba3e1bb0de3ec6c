"""``ros2 service list [-t] | type SRV | call SRV TYPE ['YAML']``."""

from __future__ import annotations

import argparse
import time

from .cli import CliError
from .message_yaml import (
    InterfaceTypeError,
    MessageFieldError,
    interface_class,
    parse_yaml_values,
    set_message_fields,
)
from .options import add_list_verb, add_verbs, add_wait_option, hidden_help


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = add_verbs(parser)
    add_list_verb(sub, "services", ("--include-hidden-services", hidden_help("services")))
    ty = sub.add_parser("type", help="the type of a service")
    ty.add_argument("service_name", metavar="SRV")
    add_wait_option(ty, "the service")
    call = sub.add_parser(
        "call", help="call a service: the request in YAML, fields left out keep their defaults"
    )
    call.add_argument("service_name", metavar="SRV", help="e.g. /optimize_stiffness")
    call.add_argument("service_type", metavar="TYPE", help="e.g. dock_msgs/srv/OptimizeStiffness")
    call.add_argument(
        "values",
        nargs="?",
        default="{}",
        metavar="YAML",
        help='request fields in YAML, e.g. "{seed: 1}" (default {})',
    )
    call.add_argument(
        "-r",
        "--rate",
        type=float,
        metavar="HZ",
        help="repeat the call at this rate until Ctrl-C (default: once)",
    )
    add_wait_option(call, "the service to appear", "--wait")
    call.add_argument(
        "--timeout",
        type=float,
        default=None,
        metavar="S",
        help="wait for the response this long (default: as long as it takes)",
    )


def main(args: argparse.Namespace) -> int:
    if args.verb == "call":
        return _call(args)
    from .graph import cli_node, print_list, resolve, wait_until

    with cli_node() as node:
        if args.verb == "list":
            query = node.get_service_names_and_types
            return print_list(node, query, args, args.include_hidden_services)
        full = resolve(node, args.service_name, "service", "ros2 service type")
        types = wait_until(lambda: dict(node.get_service_names_and_types()).get(full), args.timeout)
        if not types:
            raise CliError(
                f"service {full} not found in the graph within {args.timeout:g} s "
                "(see 'ros2 service list')"
            )
        for t in types:
            print(t)
    return 0


def _call(args: argparse.Namespace) -> int:
    try:
        srv = interface_class(args.service_type, "srv")
        request = set_message_fields(srv.Request(), parse_yaml_values(args.values))
    except (InterfaceTypeError, MessageFieldError) as exc:
        raise CliError(f"ros2 service call: {exc}") from None
    if args.rate is not None and args.rate <= 0:
        raise CliError("ros2 service call: --rate must be > 0")

    from .graph import cli_node, resolve, spin_until_done

    with cli_node() as node:
        full = resolve(node, args.service_name, "service", "ros2 service call")
        client = node.create_client(srv, full)
        if not client.service_is_ready():
            print("waiting for service to become available...", flush=True)
            if not client.wait_for_service(timeout_sec=args.wait):
                offered = dict(node.get_service_names_and_types()).get(full)
                if offered and args.service_type not in offered:
                    raise CliError(
                        f"ros2 service call: {full} is a {', '.join(offered)} "
                        f"service, not {args.service_type}"
                    )
                raise CliError(
                    f"ros2 service call: service {full} not available after "
                    f"{args.wait:g} s (see 'ros2 service list')"
                )
        period = 1.0 / args.rate if args.rate else None
        while True:
            started = time.monotonic()
            print(f"requester: making request: {request!r}\n", flush=True)
            response = spin_until_done(
                node, client.call_async(request), args.timeout, f"ros2 service call {full}"
            )
            print(f"response:\n{response!r}\n", flush=True)
            if period is None:
                break
            time.sleep(max(0.0, started + period - time.monotonic()))
    return 0
