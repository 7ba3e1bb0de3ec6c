"""``ros2 param list|get|set|describe|dump NODE ...`` through rclpy's AsyncParameterClient."""

from __future__ import annotations

import argparse
import sys
from typing import Any

import yaml
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import get_parameter_value, parameter_value_to_python

from .cli import CliError
from .message_yaml import array_to_list
from .options import add_verbs, add_wait_option

#: ParameterType → (``ros2 param describe`` name, ``ros2 param get`` label).
TYPES: dict[int, tuple[str, str]] = {
    ParameterType.PARAMETER_NOT_SET: ("not set", "Parameter not set."),
    ParameterType.PARAMETER_BOOL: ("boolean", "Boolean value is:"),
    ParameterType.PARAMETER_INTEGER: ("integer", "Integer value is:"),
    ParameterType.PARAMETER_DOUBLE: ("double", "Double value is:"),
    ParameterType.PARAMETER_STRING: ("string", "String value is:"),
    ParameterType.PARAMETER_BYTE_ARRAY: ("byte array", "Byte values are:"),
    ParameterType.PARAMETER_BOOL_ARRAY: ("boolean array", "Boolean values are:"),
    ParameterType.PARAMETER_INTEGER_ARRAY: ("integer array", "Integer values are:"),
    ParameterType.PARAMETER_DOUBLE_ARRAY: ("double array", "Double values are:"),
    ParameterType.PARAMETER_STRING_ARRAY: ("string array", "String values are:"),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = add_verbs(parser)

    def verb(name: str, help_text: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_text)
        p.add_argument("node_name", metavar="NODE", help="node name, e.g. /dock_sim")
        add_wait_option(p, "the node and each answer")
        return p

    ls = verb("list", "names of the node's parameters")
    ls.add_argument("--param-type", action="store_true", help="print each type too")
    ls.add_argument("--param-prefixes", nargs="+", default=[], metavar="PREFIX")
    get = verb("get", "the value of a parameter")
    get.add_argument("parameter_name", metavar="NAME")
    get.add_argument("--hide-type", action="store_true", help="print the value only")
    st = verb("set", "set a parameter; VALUE is YAML (2.0 is a double, 2 an integer)")
    st.add_argument("parameter_name", metavar="NAME")
    st.add_argument("value", metavar="VALUE")
    de = verb("describe", "type, description and constraints of parameters")
    de.add_argument("parameter_names", nargs="+", metavar="NAME")
    dump = verb("dump", "every parameter of the node as a parameter YAML file (to stdout)")
    dump.add_argument(
        "--output-dir",
        metavar="DIR",
        default=None,
        help="write DIR/<node>.yaml instead of printing",
    )


def main(args: argparse.Namespace) -> int:
    from rclpy.parameter_client import AsyncParameterClient

    from .graph import cli_node, require_node

    with cli_node() as node:
        full = require_node(node, args.node_name, args.timeout, f"ros2 param {args.verb}")
        client = AsyncParameterClient(node, full)
        if not client.wait_for_services(timeout_sec=args.timeout):
            raise CliError(
                f"ros2 param {args.verb}: node {full} offers no parameter services "
                f"(waited {args.timeout:g} s)"
            )
        return {"list": _list, "get": _get, "set": _set, "describe": _describe, "dump": _dump}[
            args.verb
        ](node, client, full, args)


def _answer(node, future, args: argparse.Namespace, full: str) -> Any:
    from .graph import spin_until_done

    return spin_until_done(node, future, args.timeout, f"ros2 param {args.verb} {full}")


def _names(node, client, full: str, args: argparse.Namespace) -> list[str]:
    prefixes = getattr(args, "param_prefixes", None) or None
    return sorted(_answer(node, client.list_parameters(prefixes), args, full).result.names)


def _list(node, client, full: str, args: argparse.Namespace) -> int:
    names = _names(node, client, full, args)
    types: dict[str, str] = {}
    if args.param_type and names:
        described = _answer(node, client.describe_parameters(names), args, full).descriptors
        types = {d.name: TYPES.get(d.type, ("unknown", ""))[0] for d in described}
    for name in names:
        print(f"  {name} (type: {types[name]})" if args.param_type else f"  {name}")
    return 0


def _get(node, client, full: str, args: argparse.Namespace) -> int:
    values = _answer(node, client.get_parameters([args.parameter_name]), args, full).values
    if not values or values[0].type == ParameterType.PARAMETER_NOT_SET:
        raise CliError(
            f"Parameter not set: {full} has no parameter {args.parameter_name!r} "
            f"(see 'ros2 param list {full}')"
        )
    value = array_to_list(parameter_value_to_python(values[0]))
    label = TYPES.get(values[0].type, ("", "Value is:"))[1]
    print(value if args.hide_type else f"{label} {value}")
    return 0


def _set(node, client, full: str, args: argparse.Namespace) -> int:
    parameter = ParameterMsg(
        name=args.parameter_name, value=get_parameter_value(string_value=args.value)
    )
    results = _answer(node, client.set_parameters([parameter]), args, full).results
    result = results[0]
    if not result.successful:
        reason = f": {result.reason}" if result.reason else ""
        print(f"Setting parameter failed{reason}", file=sys.stderr)
        return 1
    print("Set parameter successful" + (f": {result.reason}" if result.reason else ""))
    return 0


def _describe(node, client, full: str, args: argparse.Namespace) -> int:
    known = set(_names(node, client, full, args))
    missing = [n for n in args.parameter_names if n not in known]
    if missing:
        raise CliError(
            f"ros2 param describe: {full} has no parameter {missing[0]!r} "
            f"(see 'ros2 param list {full}')"
        )
    described = _answer(node, client.describe_parameters(args.parameter_names), args, full)
    for d in described.descriptors:
        print("Parameter name:", d.name)
        print("  Type:", TYPES.get(d.type, ("unknown", ""))[0])
        if d.description:
            print("  Description:", d.description)
        print("  Constraints:")
        if d.read_only:
            print("    Read only: true")
        ranges = list(d.floating_point_range) + list(d.integer_range)
        if ranges:
            print("    Min value:", ranges[0].from_value)
            print("    Max value:", ranges[0].to_value)
            if ranges[0].step:
                print("    Step:", ranges[0].step)
        if d.additional_constraints:
            print("    Additional constraints:", d.additional_constraints)
    return 0


def _dump(node, client, full: str, args: argparse.Namespace) -> int:
    names = _names(node, client, full, args)
    values = _answer(node, client.get_parameters(names), args, full).values if names else []
    tree: dict[str, Any] = {}
    for name, value in zip(names, values, strict=True):
        *parents, leaf = name.split(".")
        branch = tree
        for part in parents:
            branch = branch.setdefault(part, {})
        branch[leaf] = array_to_list(parameter_value_to_python(value))
    text = yaml.safe_dump(
        {full: {"ros__parameters": tree}}, sort_keys=False, default_flow_style=False
    )
    if args.output_dir:
        from pathlib import Path

        path = Path(args.output_dir) / (full.lstrip("/").replace("/", "__") + ".yaml")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        print(f"Saved {full} parameters to {path}")
    else:
        print(text, end="")
    return 0
