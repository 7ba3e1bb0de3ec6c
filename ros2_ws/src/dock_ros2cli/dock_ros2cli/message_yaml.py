"""Messages to and from YAML / plain dicts, from the generated classes alone (no rclpy).

The pip install has no ``rosidl_runtime_py``; this module does the part of it the
``ros2`` verbs need, from what every rosidl-generated Python class carries:
``get_fields_and_field_types()`` (field names in definition order) and
``SLOT_TYPES`` (their ``rosidl_parser.definition`` types, same order).

- :func:`message_to_dict` / :func:`message_to_yaml`: what ``ros2 topic echo`` prints
  (nested messages as mappings, arrays as lists, long arrays optionally truncated).
- :func:`set_message_fields`: fills a message from a mapping the way ``ros2 service
  call`` and ``ros2 topic pub`` do; fields left out keep their defaults; an unknown
  field or a value of the wrong kind raises :class:`MessageFieldError` naming the field.
- :func:`parse_yaml_values` and :func:`interface_class`: the YAML argument and the type
  name (``pkg/msg/Name``, ``pkg/srv/Name`` or the short ``pkg/Name``).
"""

from __future__ import annotations

import array
import importlib
import math
import re
from collections.abc import Mapping
from typing import Any

import yaml
from rosidl_parser import definition as rosidl

_FLOAT_TYPES = frozenset({"float", "double", "long double"})
_INT_RANGES = {
    "int8": (-(2**7), 2**7 - 1),
    "uint8": (0, 2**8 - 1),
    "int16": (-(2**15), 2**15 - 1),
    "uint16": (0, 2**16 - 1),
    "int32": (-(2**31), 2**31 - 1),
    "uint32": (0, 2**32 - 1),
    "int64": (-(2**63), 2**63 - 1),
    "uint64": (0, 2**64 - 1),
}
_TYPE_NAME = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:(msg|srv|action)/)?([A-Za-z][A-Za-z0-9_]*)$")


class MessageFieldError(ValueError):
    """A value cannot go into a message: unknown field, wrong kind, out of range."""


class InterfaceTypeError(LookupError):
    """A type name that names no installed interface (or the wrong kind of one)."""


def interface_class(type_name: str, kind: str = "msg") -> type:
    """The generated class of ``pkg/msg/Name`` (kind ``msg``) or ``pkg/srv/Name`` (``srv``).

    ``pkg/Name`` is read as ``pkg/<kind>/Name``, as ros2cli does.

    Raises:
        InterfaceTypeError: malformed name, package or type not installed, wrong kind.
    """
    match = _TYPE_NAME.match(type_name.strip())
    if not match:
        raise InterfaceTypeError(f"invalid type name {type_name!r} (expected pkg/{kind}/Name)")
    pkg, ns, name = match.groups()
    ns = ns or kind
    if ns != kind:
        what = "service" if kind == "srv" else "message"
        raise InterfaceTypeError(f"{type_name!r} is not a {what} type")
    try:
        module = importlib.import_module(f"{pkg}.{ns}")
    except ImportError:
        raise InterfaceTypeError(
            f"unknown {ns} type {type_name!r}: package {pkg!r} has no Python module {pkg}.{ns} "
            "(is it installed and its workspace sourced?)"
        ) from None
    cls = getattr(module, name, None)
    if not isinstance(cls, type):
        raise InterfaceTypeError(f"unknown {ns} type {type_name!r}: {pkg}.{ns} has no {name}")
    if kind == "srv" and not (hasattr(cls, "Request") and hasattr(cls, "Response")):
        raise InterfaceTypeError(f"{type_name!r} is not a service type")
    if kind == "msg" and not hasattr(cls, "get_fields_and_field_types"):
        raise InterfaceTypeError(f"{type_name!r} is not a message type")
    return cls


def type_name_of(msg_or_class: Any) -> str:
    """``pkg/msg/Name`` of a message instance or class (``pkg/srv/Name_Request`` for services)."""
    cls = msg_or_class if isinstance(msg_or_class, type) else type(msg_or_class)
    pkg, ns = cls.__module__.split(".")[:2]
    return f"{pkg}/{ns}/{cls.__name__}"


def parse_yaml_values(text: str | None) -> dict[str, Any]:
    """The mapping written in a YAML (or flow-style ``{a: 1}``) argument; ``""`` is ``{}``.

    Raises:
        MessageFieldError: the text is not YAML, or is YAML but not a mapping.
    """
    if text is None or not text.strip():
        return {}
    try:
        values = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise MessageFieldError(f"malformed YAML {text!r}: {problem}{where}") from None
    if values is None:
        return {}
    if not isinstance(values, dict):
        raise MessageFieldError(
            f'the values must be a YAML mapping such as "{{field: value}}", got {text!r}'
        )
    return values


def _fields(msg: Any) -> list[tuple[str, Any]]:
    """(field name, rosidl type) pairs in definition order."""
    names = list(msg.get_fields_and_field_types())
    return list(zip(names, msg.SLOT_TYPES, strict=True))


def _class_of(namespaced: rosidl.NamespacedType) -> type:
    module = importlib.import_module(".".join(namespaced.namespaces))
    return getattr(module, namespaced.name)


def _type_text(slot: Any) -> str:
    if isinstance(slot, rosidl.NamespacedType):
        return "/".join((*slot.namespaces, slot.name))
    if isinstance(slot, rosidl.BasicType):
        return slot.typename
    if isinstance(slot, rosidl.AbstractGenericString):
        return "string" if isinstance(slot, rosidl.AbstractString) else "wstring"
    if isinstance(slot, rosidl.AbstractNestedType):
        return f"{_type_text(slot.value_type)}[]"
    return type(slot).__name__


# ------------------------------------------------------------------ message -> dict / YAML


def _plain(value: Any, slot: Any, truncate: int | None) -> Any:
    if isinstance(slot, rosidl.NamespacedType):
        return message_to_dict(value, truncate)
    if isinstance(slot, rosidl.AbstractNestedType):
        items = list(value.tolist() if hasattr(value, "tolist") else value)
        items = [_plain(v, slot.value_type, truncate) for v in items]
        if truncate is not None and len(items) > truncate:
            return [*items[:truncate], "..."]
        return items
    if isinstance(value, bytes):
        return list(value) if len(value) != 1 else value[0]
    if isinstance(value, str) and truncate is not None and len(value) > truncate:
        return value[:truncate] + "..."
    if hasattr(value, "item"):  # a numpy scalar
        return value.item()
    return value


def message_to_dict(msg: Any, truncate: int | None = None) -> dict[str, Any]:
    """The message as a plain dict (definition order): nested mappings and lists.

    ``truncate``: arrays and strings longer than this end in ``"..."`` (``ros2 topic echo``
    truncates at 128); ``None`` keeps everything.
    """
    return {name: _plain(getattr(msg, name), slot, truncate) for name, slot in _fields(msg)}


class _EchoDumper(yaml.SafeDumper):
    """YAML like ``ros2 topic echo``: block style, fields in definition order."""


def _represent_float(dumper: yaml.SafeDumper, value: float) -> yaml.ScalarNode:
    if math.isnan(value):
        text = ".nan"
    elif math.isinf(value):
        text = ".inf" if value > 0 else "-.inf"
    else:
        text = repr(value)
    return dumper.represent_scalar("tag:yaml.org,2002:float", text)


_EchoDumper.add_representer(float, _represent_float)


def message_to_yaml(msg: Any, truncate: int | None = 128) -> str:
    """The YAML text ``ros2 topic echo`` prints for one message (without the ``---``)."""
    return yaml.dump(
        message_to_dict(msg, truncate),
        Dumper=_EchoDumper,
        sort_keys=False,
        default_flow_style=False,
        allow_unicode=True,
        width=10**9,
    )


# ------------------------------------------------------------------ dict -> message


def _convert_basic(value: Any, slot: Any, where: str) -> Any:
    if isinstance(slot, rosidl.AbstractGenericString):
        if not isinstance(value, str):
            raise MessageFieldError(
                f"field '{where}' is a string, got {value!r} (quote it in the YAML)"
            )
        return value
    kind = slot.typename
    if kind == "boolean":
        if not isinstance(value, bool):
            raise MessageFieldError(f"field '{where}' is a boolean, got {value!r}")
        return value
    if isinstance(value, bool):
        raise MessageFieldError(f"field '{where}' is {kind}, got the boolean {value!r}")
    if kind in _FLOAT_TYPES:
        if not isinstance(value, (int, float)):
            raise MessageFieldError(f"field '{where}' is {kind}, got {value!r}")
        return float(value)
    if kind in _INT_RANGES:
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if not isinstance(value, int):
            raise MessageFieldError(f"field '{where}' is {kind}, got {value!r}")
        low, high = _INT_RANGES[kind]
        if not low <= value <= high:
            raise MessageFieldError(f"field '{where}' is {kind}: {value} is out of [{low}, {high}]")
        return value
    if kind == "octet":
        if isinstance(value, int) and 0 <= value <= 255:
            return bytes([value])
        if isinstance(value, bytes) and len(value) == 1:
            return value
        raise MessageFieldError(f"field '{where}' is a byte (0..255), got {value!r}")
    if kind in ("char", "wchar"):
        if isinstance(value, str) and len(value) == 1:
            return value
        raise MessageFieldError(f"field '{where}' is a {kind}, got {value!r}")
    return value


def _convert(value: Any, slot: Any, current: Any, where: str) -> Any:
    if isinstance(slot, rosidl.NamespacedType):
        nested = current if current is not None else _class_of(slot)()
        set_message_fields(nested, value, where)
        return nested
    if isinstance(slot, rosidl.AbstractNestedType):
        if not isinstance(value, (list, tuple)):
            raise MessageFieldError(
                f"field '{where}' is an array ({_type_text(slot)}), got {value!r}"
            )
        if isinstance(slot, rosidl.Array) and len(value) != slot.size:
            raise MessageFieldError(
                f"field '{where}' needs exactly {slot.size} values, got {len(value)}"
            )
        if isinstance(slot, rosidl.BoundedSequence) and len(value) > slot.maximum_size:
            raise MessageFieldError(
                f"field '{where}' takes at most {slot.maximum_size} values, got {len(value)}"
            )
        inner = slot.value_type
        items = [_convert(v, inner, None, f"{where}[{i}]") for i, v in enumerate(value)]
        if isinstance(inner, rosidl.BasicType) and inner.typename == "octet":
            return b"".join(items)
        return items
    return _convert_basic(value, slot, where)


def set_message_fields(msg: Any, values: Mapping[str, Any] | None, prefix: str = "") -> Any:
    """Set the fields named in ``values`` on ``msg`` (recursively); the others keep defaults.

    Returns ``msg``.

    Raises:
        MessageFieldError: a field the type does not have, or a value of the wrong kind,
            named by its full path (``stiffness_lower[2]``, ``header.stamp.sec``).
    """
    if values is None:
        return msg
    where_msg = prefix or type_name_of(msg)
    if not isinstance(values, Mapping):
        raise MessageFieldError(
            f"'{where_msg}' is a {type_name_of(msg)} message: give a "
            f"mapping of its fields, got {values!r}"
        )
    fields = dict(_fields(msg))
    for name, value in values.items():
        where = f"{prefix}.{name}" if prefix else str(name)
        if name not in fields:
            known = ", ".join(fields) or "none"
            raise MessageFieldError(
                f"unknown field '{where}' for {type_name_of(msg)} (its fields: {known})"
            )
        slot = fields[name]
        current = getattr(msg, name) if isinstance(slot, rosidl.NamespacedType) else None
        converted = _convert(value, slot, current, where)
        try:
            setattr(msg, name, converted)
        except (AssertionError, TypeError, ValueError) as exc:
            raise MessageFieldError(f"field '{where}': {exc}") from None
    return msg


def array_to_list(value: Any) -> Any:
    """``array.array`` / numpy arrays as lists (for printing parameters and fields)."""
    if isinstance(value, array.array) or hasattr(value, "tolist"):
        return value.tolist()
    return value
