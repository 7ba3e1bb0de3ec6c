"""A node's ``--params-file`` checked before rcl reads it (pure, no rclpy).

rcl parses the files of ``--ros-args --params-file FILE`` inside ``rclpy.init`` and
answers a missing file, bytes that are not text, YAML that does not parse or a YAML
list with an RCLError whose text is a traceback plus rcutils' error context.
:func:`problem` says what is wrong in one phrase (the line, where YAML knows it), so
that :func:`dock_common.node.main` and ``dock up`` refuse the file with one line naming
it and exit code 2 before any node starts.

The shape rcl accepts: a mapping of node names (``sim_node``, ``/chaser/sim_node``,
``/**``; namespaces may also nest as mappings) to a mapping with the key
``ros__parameters``, whose value maps parameter names (nested mappings make dotted
names) to values.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

import yaml

PARAMETERS_KEY = "ros__parameters"


def params_files(argv: Iterable[str]) -> list[str]:
    """The FILEs of every ``--params-file FILE`` inside ``--ros-args`` ... [``--``]."""
    files: list[str] = []
    inside = False
    items = list(argv)
    for i, item in enumerate(items):
        if item == "--ros-args":
            inside = True
        elif item == "--":
            inside = False
        elif inside and item == "--params-file" and i + 1 < len(items):
            files.append(items[i + 1])
    return files


def problem(path: str | os.PathLike[str]) -> str | None:
    """Why rcl cannot read ``path`` as a parameter file, in one phrase, or None."""
    p = Path(path)
    if not p.exists():
        return "no such file"
    if p.is_dir():
        return "is a folder, not a YAML file"
    try:
        raw = p.read_bytes()
    except OSError as err:
        return f"cannot be read ({err.strerror})"
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        return f"is not UTF-8 text (byte {err.start} is 0x{raw[err.start]:02x})"
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        what = getattr(err, "problem", None) or type(err).__name__
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        return f"is not valid YAML{where}: {what}"
    if root is None:
        return None  # an empty file sets nothing (rcl accepts it)
    return _nodes(root, "")


def _line(node: yaml.Node) -> str:
    return f"line {node.start_mark.line + 1}"


def _kind(node: yaml.Node) -> str:
    if isinstance(node, yaml.SequenceNode):
        return "a list"
    if isinstance(node, yaml.ScalarNode):
        return f"the value {node.value!r:.40}"
    return "a mapping"


def _nodes(node: yaml.Node, where: str) -> str | None:
    """The node-name level: mappings down to a ``ros__parameters`` key."""
    if not isinstance(node, yaml.MappingNode):
        place = f"{where}: " if where else ""
        return (
            f"{_line(node)}: {place}expected a mapping of node names to "
            f"'{PARAMETERS_KEY}', got {_kind(node)}"
        )
    for key, value in node.value:
        name = key.value if isinstance(key, yaml.ScalarNode) else None
        if not isinstance(name, str) or not name:
            return f"{_line(key)}: {where or 'top level'}: a key must be a node name"
        if name == PARAMETERS_KEY:
            if not where:
                return f"{_line(key)}: {PARAMETERS_KEY} needs a node name above it"
            if isinstance(value, yaml.ScalarNode) and value.value in ("", "~", "null"):
                continue
            if not isinstance(value, yaml.MappingNode):
                return (
                    f"{_line(value)}: {where}: {PARAMETERS_KEY} must map parameter names "
                    f"to values, got {_kind(value)}"
                )
            found = _values(value, where)
        else:
            found = _nodes(value, f"{where}/{name}" if where else name)
        if found is not None:
            return found
    return None


#: rcl's words for booleans (rcl_yaml_param_parser); any other plain scalar is an
#: integer, a double or a string, in that order.
_BOOLS = {w for b in ("true", "false", "yes", "no", "on", "off") for w in (b, b.title(), b.upper())}


def _scalar_type(node: yaml.ScalarNode) -> str:
    """rcl's type of a scalar: quoted → string; plain → bool, integer, double, string."""
    if node.style in ("'", '"'):
        return "string"
    text = node.value
    if text in _BOOLS:
        return "bool"
    for kind, convert in (("integer", int), ("double", float)):
        try:
            convert(text)
            return kind
        except ValueError:
            pass
    return "string"


def _values(node: yaml.MappingNode, where: str) -> str | None:
    """The parameter level: lists of one type (rcl's rule), nested names."""
    for key, value in node.value:
        name = f"{where}: {key.value}" if isinstance(key, yaml.ScalarNode) else where
        if isinstance(value, yaml.MappingNode):
            found = _values(value, name)
            if found is not None:
                return found
        elif isinstance(value, yaml.SequenceNode):
            kinds = [_scalar_type(v) for v in value.value if isinstance(v, yaml.ScalarNode)]
            if len(set(kinds)) > 1:
                hint = " (write 0.0, not 0, in a list of doubles)" if "double" in kinds else ""
                return (
                    f"{_line(value)}: {name}: a list must hold values of one type, got "
                    f"{' '.join(kinds)}{hint}"
                )
    return None
