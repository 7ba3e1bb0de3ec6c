"""The Foxglove WebSocket protocol, version 1 (``foxglove.websocket.v1``), server side.

The messages a server sends and the client requests it understands, as the
specification at https://github.com/foxglove/ws-protocol (docs/spec.md) gives them:
JSON text frames for control (``serverInfo``, ``advertise``, ``unadvertise``,
``status``, ``connectionGraphUpdate``; ``subscribe``, ``unsubscribe``,
``subscribeConnectionGraph``, ``unsubscribeConnectionGraph`` from the client) and
binary frames for data (opcode 1, *Message Data*: subscription id, log time, payload).
Pure functions on bytes and dicts; no sockets, no rclpy.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

#: The WebSocket subprotocol a client asks for (``Sec-WebSocket-Protocol``).
SUBPROTOCOL = "foxglove.websocket.v1"
#: Binary opcode of a server's Message Data frame.
OP_MESSAGE_DATA = 0x01
#: Status levels of a ``status`` message.
STATUS_INFO, STATUS_WARNING, STATUS_ERROR = 0, 1, 2
#: The server capability that lets clients ask for the connection graph (topics,
#: their publishers and subscribers, services and their providers).
CAPABILITY_CONNECTION_GRAPH = "connectionGraph"

_MESSAGE_DATA_HEADER = struct.Struct("<BIQ")


class ProtocolError(ValueError):
    """A client message the server cannot act on; the text says why (sent as status)."""


@dataclass(frozen=True)
class ChannelSpec:
    """An advertised channel: a ROS topic with its type and message definition."""

    id: int
    topic: str
    schema_name: str  #: the ROS type, ``pkg/msg/Name``
    schema: str  #: the ``ros2msg`` text (nested definitions appended, as in MCAP)
    encoding: str = "cdr"
    schema_encoding: str = "ros2msg"

    def as_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "topic": self.topic,
            "encoding": self.encoding,
            "schemaName": self.schema_name,
            "schema": self.schema,
            "schemaEncoding": self.schema_encoding,
        }


@dataclass(frozen=True)
class Subscribe:
    """``subscribe``: subscription id → channel id, as the client numbers them."""

    subscriptions: tuple[tuple[int, int], ...]


@dataclass(frozen=True)
class Unsubscribe:
    """``unsubscribe``: the client's subscription ids."""

    subscription_ids: tuple[int, ...]


@dataclass(frozen=True)
class ConnectionGraphSubscription:
    """``subscribeConnectionGraph`` (``subscribe`` True) or its ``unsubscribe...``."""

    subscribe: bool


@dataclass(frozen=True)
class Unsupported:
    """A valid request of the protocol that this server does not offer (e.g. ``advertise``
    from a client: publishing is not a capability of this bridge)."""

    op: str


ClientRequest = Subscribe | Unsubscribe | ConnectionGraphSubscription | Unsupported

#: Client ops of the specification that need a capability this server does not announce.
_UNSUPPORTED_OPS = frozenset(
    {
        "advertise",
        "unadvertise",
        "getParameters",
        "setParameters",
        "subscribeParameterUpdates",
        "unsubscribeParameterUpdates",
        "fetchAsset",
    }
)


def _json(message: Mapping[str, Any]) -> str:
    return json.dumps(message, separators=(",", ":"))


def server_info(name: str, session_id: str, capabilities: Sequence[str] = ()) -> str:
    """The ``serverInfo`` message sent first to every client."""
    return _json(
        {
            "op": "serverInfo",
            "name": name,
            "capabilities": list(capabilities),
            "supportedEncodings": [],
            "metadata": {},
            "sessionId": session_id,
        }
    )


def advertise(channels: Iterable[ChannelSpec]) -> str:
    """``advertise``: channels that clients may subscribe to."""
    return _json({"op": "advertise", "channels": [c.as_json() for c in channels]})


def unadvertise(channel_ids: Iterable[int]) -> str:
    """``unadvertise``: channels that are gone."""
    return _json({"op": "unadvertise", "channelIds": list(channel_ids)})


def status(level: int, message: str) -> str:
    """``status``: a message the app shows to the user (info, warning or error)."""
    return _json({"op": "status", "level": level, "message": message})


def message_data(subscription_id: int, log_time_ns: int, payload: bytes) -> bytes:
    """A binary Message Data frame: opcode, subscription id (u32), log time (u64 ns), data."""
    return _MESSAGE_DATA_HEADER.pack(OP_MESSAGE_DATA, subscription_id, log_time_ns) + payload


def parse_message_data(frame: bytes) -> tuple[int, int, bytes]:
    """Subscription id, log time [ns] and payload of a Message Data frame (the client's
    side; for tests and tools)."""
    if len(frame) < _MESSAGE_DATA_HEADER.size or frame[0] != OP_MESSAGE_DATA:
        raise ProtocolError("not a Message Data frame")
    _, sub_id, log_time = _MESSAGE_DATA_HEADER.unpack_from(frame)
    return sub_id, log_time, frame[_MESSAGE_DATA_HEADER.size :]


@dataclass(frozen=True)
class GraphSnapshot:
    """The ROS graph as a connection graph: topic → publishers / subscribers (node names),
    service → providers."""

    published: Mapping[str, tuple[str, ...]]
    subscribed: Mapping[str, tuple[str, ...]]
    services: Mapping[str, tuple[str, ...]]


EMPTY_GRAPH = GraphSnapshot({}, {}, {})


def connection_graph_update(before: GraphSnapshot, after: GraphSnapshot) -> str | None:
    """``connectionGraphUpdate`` from ``before`` to ``after`` (None when nothing changed):
    entries that are new or changed, and the names that are gone."""

    def changed(old: Mapping[str, tuple[str, ...]], new: Mapping[str, tuple[str, ...]]) -> list:
        return [(k, v) for k, v in sorted(new.items()) if old.get(k) != v]

    published = changed(before.published, after.published)
    subscribed = changed(before.subscribed, after.subscribed)
    services = changed(before.services, after.services)
    topics_before = set(before.published) | set(before.subscribed)
    topics_after = set(after.published) | set(after.subscribed)
    removed_topics = sorted(topics_before - topics_after)
    removed_services = sorted(set(before.services) - set(after.services))
    if not (published or subscribed or services or removed_topics or removed_services):
        return None
    return _json(
        {
            "op": "connectionGraphUpdate",
            "publishedTopics": [{"name": k, "publisherIds": list(v)} for k, v in published],
            "subscribedTopics": [{"name": k, "subscriberIds": list(v)} for k, v in subscribed],
            "advertisedServices": [{"name": k, "providerIds": list(v)} for k, v in services],
            "removedTopics": removed_topics,
            "removedServices": removed_services,
        }
    )


def _ids(value: Any, what: str) -> tuple[int, ...]:
    if not isinstance(value, list) or not all(
        isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2**32 for v in value
    ):
        raise ProtocolError(f"{what} must be a list of unsigned 32-bit integers")
    return tuple(value)


def parse_client_message(text: str) -> ClientRequest:
    """The request in a client's text frame.

    Raises:
        ProtocolError: not JSON, no ``op``, an unknown op, or fields of the wrong shape.
    """
    try:
        message = json.loads(text)
    except ValueError as exc:
        raise ProtocolError(f"client message is not JSON: {exc}") from None
    if not isinstance(message, dict) or not isinstance(message.get("op"), str):
        raise ProtocolError("client message has no 'op'")
    op = message["op"]
    if op == "subscribe":
        subs = message.get("subscriptions")
        if not isinstance(subs, list) or not all(isinstance(s, dict) for s in subs):
            raise ProtocolError("subscribe: 'subscriptions' must be a list of {id, channelId}")
        ids = _ids([s.get("id") for s in subs], "subscribe: every 'id'")
        channels = _ids([s.get("channelId") for s in subs], "subscribe: every 'channelId'")
        return Subscribe(tuple(zip(ids, channels, strict=True)))
    if op == "unsubscribe":
        return Unsubscribe(_ids(message.get("subscriptionIds"), "unsubscribe: 'subscriptionIds'"))
    if op in ("subscribeConnectionGraph", "unsubscribeConnectionGraph"):
        return ConnectionGraphSubscription(op == "subscribeConnectionGraph")
    if op in _UNSUPPORTED_OPS:
        return Unsupported(op)
    raise ProtocolError(f"unknown op {op!r}")
