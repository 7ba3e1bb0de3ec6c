"""``ros2 interface show TYPE``: a message or service definition, nested types expanded."""

from __future__ import annotations

import argparse
import re

from .cli import CliError
from .options import add_verbs

_FIELD = re.compile(r"^(\s*)([A-Za-z][A-Za-z0-9_/]*)(<=\d+)?(\[[^\]]*\])?\s+[A-Za-z]")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = add_verbs(parser)
    show = sub.add_parser("show", help="the definition of a type (nested types indented)")
    show.add_argument("type_name", metavar="TYPE", help="e.g. dock_msgs/srv/StartScenario")
    show.add_argument(
        "--all-comments", action="store_true", help="keep the comments of nested types too"
    )
    show.add_argument("--no-comments", action="store_true", help="drop every comment")


def _strip_comments(text: str) -> list[str]:
    lines = []
    for line in text.splitlines():
        body = line.split("#", 1)[0].rstrip()
        if body.strip():
            lines.append(body)
    return lines


def _expand(
    lines: list[str], package: str, depth: int, args: argparse.Namespace, out: list[str]
) -> None:
    from dock_bag.schema import PRIMITIVE_TYPES, DefinitionNotFoundError, own_definition

    for line in lines:
        out.append("\t" * depth + line)
        match = _FIELD.match(line)
        if not match or line.lstrip().startswith("#"):
            continue
        field_type = match.group(2)
        if field_type in PRIMITIVE_TYPES or field_type == "---":
            continue
        if "/" not in field_type:
            nested = f"{package}/msg/{field_type}"
        elif field_type.count("/") == 1:
            pkg, name = field_type.split("/")
            nested = f"{pkg}/msg/{name}"
        else:
            nested = field_type
        try:
            text = own_definition(nested)
        except (DefinitionNotFoundError, ValueError):
            continue
        nested_lines = text.splitlines() if args.all_comments else _strip_comments(text)
        _expand(nested_lines, nested.split("/")[0], depth + 1, args, out)


def main(args: argparse.Namespace) -> int:
    from dock_bag.schema import (
        DefinitionNotFoundError,
        normalize_type_name,
        package_share_dir,
    )

    try:
        pkg, ns, name = normalize_type_name(args.type_name).split("/")
        path = package_share_dir(pkg) / ns / f"{name}.{ns}"
        if ns == "msg" and not path.is_file() and "/msg/" not in args.type_name:
            path = package_share_dir(pkg) / "srv" / f"{name}.srv"
        text = path.read_text(encoding="utf-8")
    except (ValueError, DefinitionNotFoundError, OSError):
        raise CliError(
            f"ros2 interface show: unknown interface type {args.type_name!r} "
            "(expected pkg/msg/Name or pkg/srv/Name of an installed package)"
        ) from None
    lines = _strip_comments(text) if args.no_comments else text.rstrip("\n").splitlines()
    out: list[str] = []
    _expand(lines, pkg, 0, args, out)
    print("\n".join(out))
    return 0
