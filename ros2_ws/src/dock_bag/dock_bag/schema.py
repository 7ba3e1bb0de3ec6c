"""Message definitions as rosbag2 stores them in MCAP schemas, and type discovery.

rosbag2 (``LocalMessageDefinitionSource``) stores, for every recorded type, the
``.msg`` text of the type followed by the text of every nested type it uses,
each introduced by a line of 80 ``=`` and a ``MSG: pkg/Name`` line. The
definitions come from the installed share folders (``<prefix>/share/<pkg>/msg``),
found through the ament resource index on ``AMENT_PREFIX_PATH``; this module does
the same without rclpy, so the bag writer stays a pure core.

Service events (``pkg/srv/Name_Event``, the topics ``<service>/_service_event``)
have no ``.msg`` file. rosbag2 Jazzy stores the raw ``.srv`` text for them, which
no decoder can use (ros2/rosbag2#2365); here they get the message rosidl really
generates: ``service_msgs/ServiceEventInfo info``, ``pkg/Name_Request[<=1] request``,
``pkg/Name_Response[<=1] response`` with both halves of the ``.srv`` as nested types
(``MSG: pkg/Name_Request``: the two-part form that mcap_ros2 and rosbags both parse).

Type hashes (RIHS01) are read from the ``.json`` type descriptions rosidl installs
beside every interface, so they match what the publishers announce.
"""

from __future__ import annotations

import importlib
import json
import os
import re
from dataclasses import dataclass
from functools import cache, lru_cache
from pathlib import Path

#: The delimiter line rosbag2 writes between concatenated definitions.
DELIMITER = "=" * 80

PRIMITIVE_TYPES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    }
)

# A field's type at the start of a line, as rosbag2 matches it ("foo_msgs/Bar" in
# "foo_msgs/Bar[] bar", "string<=22" in "string<=22 name").
_FIELD_TYPE = re.compile(r"^\s*([A-Za-z][A-Za-z0-9_/]*)(?:<=\d+)?(?:\[[^\]]*\])?\s+\S", re.M)
_TYPE_NAME = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:(msg|srv|action)/)?([A-Za-z][A-Za-z0-9_]*)$")
_SERVICE_PARTS = ("_Request", "_Response", "_Event")


class DefinitionNotFoundError(LookupError):
    """No installed definition exists for a message type."""


@dataclass(frozen=True)
class MessageDefinition:
    """A type's schema as stored in a rosbag2 MCAP file."""

    type_name: str  #: normalised ``pkg/msg/Name`` (or ``pkg/srv/Name_Event``)
    encoding: str  #: ``ros2msg``
    text: str  #: full definition, nested types appended
    type_hash: str  #: ``RIHS01_...`` or ``""`` when unknown


def normalize_type_name(type_name: str) -> str:
    """``pkg/Name`` → ``pkg/msg/Name``; ``pkg/msg/Name`` and ``pkg/srv/Name_X`` unchanged.

    Raises:
        ValueError: the name is not of the form ``pkg/Name`` or ``pkg/(msg|srv|action)/Name``.
    """
    match = _TYPE_NAME.match(type_name.strip())
    if not match:
        raise ValueError(f"not a ROS 2 interface type name: {type_name!r}")
    pkg, ns, name = match.groups()
    return f"{pkg}/{ns or 'msg'}/{name}"


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """``pkg/ns/Name`` parts of a (normalised) type name."""
    pkg, ns, name = normalize_type_name(type_name).split("/")
    return pkg, ns, name


def _prefixes() -> list[Path]:
    return [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]


@cache
def package_share_dir(package: str) -> Path:
    """The share folder of an installed ROS package (the ament resource index, no rclpy).

    Raises:
        DefinitionNotFoundError: the package is on no prefix of ``AMENT_PREFIX_PATH``.
    """
    for prefix in _prefixes():
        if (prefix / "share/ament_index/resource_index/packages" / package).is_file():
            return prefix / "share" / package
    raise DefinitionNotFoundError(
        f"package {package!r} is not installed on AMENT_PREFIX_PATH "
        "(source scripts/env.sh, or install the package that defines it)"
    )


def _read_interface_file(package: str, ns: str, name: str, ext: str) -> str:
    path = package_share_dir(package) / ns / f"{name}.{ext}"
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DefinitionNotFoundError(f"no definition file {path}") from None


def _split_srv(text: str) -> tuple[str, str]:
    """Request and response halves of a ``.srv`` text (split at the ``---`` line)."""
    parts = re.split(r"^---[ \t]*\r?$\n?", text, maxsplit=1, flags=re.M)
    if len(parts) != 2:
        raise ValueError("a .srv definition needs a '---' line between request and response")
    return parts[0], parts[1]


def _service_of(name: str) -> tuple[str, str] | None:
    for suffix in _SERVICE_PARTS:
        if name.endswith(suffix) and len(name) > len(suffix):
            return name[: -len(suffix)], suffix
    return None


def own_definition(type_name: str) -> str:
    """The text of one type only (no nested types), as its package installs it."""
    pkg, ns, name = split_type_name(type_name)
    if ns == "msg":
        try:
            return _read_interface_file(pkg, "msg", name, "msg")
        except DefinitionNotFoundError:
            # A nested service half is named pkg/Name_Request in a definition (the form
            # every ros2msg parser accepts); its text lives in the package's .srv file.
            if _service_of(name) is None:
                raise
            ns = "srv"
    if ns == "srv":
        service = _service_of(name)
        if service is None:
            raise DefinitionNotFoundError(
                f"{type_name}: a service itself is no message; use {type_name}_Request, "
                "_Response or _Event"
            )
        base, part = service
        request, response = _split_srv(_read_interface_file(pkg, "srv", base, "srv"))
        if part == "_Request":
            return request
        if part == "_Response":
            return response
        return (
            "service_msgs/ServiceEventInfo info\n"
            f"{pkg}/{base}_Request[<=1] request\n"
            f"{pkg}/{base}_Response[<=1] response\n"
        )
    raise DefinitionNotFoundError(f"{type_name}: action types are not supported")


def dependencies(text: str, package: str, namespace: str = "msg") -> list[str]:
    """Nested (non-primitive) types used by a definition, normalised, in first-use order.

    A type without a package (``Bar``) belongs to ``package``; with ``namespace`` = srv
    (the halves of a service), a bare ``Bar`` is still a message of that package.
    """
    del namespace  # bare names in a .srv refer to messages of its package as well
    found: list[str] = []
    for line in text.splitlines():
        line = line.split("#", 1)[0]
        match = _FIELD_TYPE.match(line)
        if not match:
            continue
        rest = line[match.end(1) :]
        if re.match(r"\s*(<=\d+)?(\[[^\]]*\])?\s*[A-Za-z_][A-Za-z0-9_]*\s*=", rest):
            continue  # a constant (only primitives can be constants; guard anyway)
        type_ = match.group(1)
        if type_ in PRIMITIVE_TYPES:
            continue
        full = normalize_type_name(type_ if "/" in type_ else f"{package}/{type_}")
        if full not in found:
            found.append(full)
    return found


def _header_name(type_name: str) -> str:
    """The ``MSG:`` name of a nested type: ``pkg/Name``, like rosbag2 (and every parser)."""
    pkg, _, name = split_type_name(type_name)
    return f"{pkg}/{name}"


@lru_cache(maxsize=256)
def full_definition(type_name: str) -> str:
    """The type's text followed by every nested type (depth first, each once), rosbag2-style.

    Raises:
        DefinitionNotFoundError: this type or a nested one is not installed.
    """
    root = normalize_type_name(type_name)
    seen = {root}
    parts: list[str] = []

    def append(current: str, depth: int) -> None:
        if depth > 50:
            raise DefinitionNotFoundError(f"{root}: definitions nest too deeply")
        text = own_definition(current)
        parts.append(text)
        pkg, ns, _ = split_type_name(current)
        for dep in dependencies(text, pkg, ns):
            if dep in seen:
                continue
            seen.add(dep)
            parts.append(f"\n{DELIMITER}\nMSG: {_header_name(dep)}\n")
            append(dep, depth + 1)

    append(root, 0)
    return "".join(parts)


@lru_cache(maxsize=256)
def type_hash(type_name: str) -> str:
    """The RIHS01 hash of a type from its installed ``.json`` description, or ``""``."""
    try:
        pkg, ns, name = split_type_name(type_name)
        base = name
        if ns == "srv" and (service := _service_of(name)) is not None:
            base = service[0]
        path = package_share_dir(pkg) / ns / f"{base}.json"
        hashes = json.loads(path.read_text(encoding="utf-8")).get("type_hashes", [])
    except (OSError, ValueError, DefinitionNotFoundError):
        return ""
    wanted = normalize_type_name(type_name)
    for entry in hashes:
        if entry.get("type_name") == wanted:
            return str(entry.get("hash_string", ""))
    return ""


def message_definition(type_name: str) -> MessageDefinition:
    """The rosbag2 MCAP schema of a type from the installed interfaces.

    Raises:
        DefinitionNotFoundError: the type (or a type it nests) is not installed.
        ValueError: ``type_name`` is not a ROS 2 type name.
    """
    name = normalize_type_name(type_name)
    return MessageDefinition(name, "ros2msg", full_definition(name), type_hash(name))


def import_message_class(type_name: str) -> type:
    """The generated Python class of a message type (service parts included).

    ``pkg/msg/Name`` → ``pkg.msg.Name``; ``pkg/srv/Name_Event`` → ``pkg.srv.Name.Event``.

    Raises:
        ImportError: the type's Python package is not installed (or not on PYTHONPATH).
    """
    pkg, ns, name = split_type_name(type_name)
    try:
        module = importlib.import_module(f"{pkg}.{ns}")
    except ImportError as exc:
        raise ImportError(
            f"no Python module {pkg}.{ns} for {type_name} (is the package {pkg!r} installed "
            "and its workspace sourced?)"
        ) from exc
    cls = getattr(module, name, None)
    if cls is None and ns == "srv" and (service := _service_of(name)) is not None:
        base, part = service
        cls = getattr(getattr(module, base, None), part[1:], None)
    if cls is None:
        raise ImportError(f"module {pkg}.{ns} has no type {name} (for {type_name})")
    return cls
