"""Which topics the bridge advertises, under which channel ids, with which schemas.

:class:`ChannelTable` follows the ROS graph: given the topics that have publishers now
(name → types, as ``get_topic_names_and_types`` gives them, filtered to those with a
publisher), :meth:`ChannelTable.update` says which channels are new (with their
``ros2msg`` schema) and which are gone. A channel id is never reused, so a client
never confuses a topic that came back with the one it had. The schema text is the one
the bag writer stores (:func:`dock_bag.schema.message_definition`: the type's
``.msg`` text with every nested definition appended, rosbag2-style), so a live view
and a recording carry the same schema. A topic whose type has no installed definition
is refused once, with the reason.

:func:`subscription_qos` is the bridge's QoS rule: reliable and transient local only
when every publisher offers it (so every publisher matches, and latched topics such as
``/robot_description`` arrive). No rclpy here.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

from dock_bag.schema import (
    DefinitionNotFoundError,
    MessageDefinition,
    message_definition,
    normalize_type_name,
)
from dock_foxglove.protocol import ChannelSpec


@dataclass(frozen=True)
class OfferedQos:
    """What one publisher offers (rclpy's QoS reduced to what the rule needs)."""

    reliable: bool
    transient_local: bool
    depth: int  #: KEEP_LAST depth; 0 for KEEP_ALL


@dataclass(frozen=True)
class SubscriptionQos:
    """The bridge's subscription QoS for a topic (KEEP_LAST)."""

    reliable: bool
    transient_local: bool
    depth: int


def subscription_qos(offered: Sequence[OfferedQos], depth: int) -> SubscriptionQos:
    """The strictest QoS every publisher in ``offered`` matches; ``depth`` at least, and as
    deep as the deepest transient-local publisher (so its whole history arrives)."""
    reliable = bool(offered) and all(o.reliable for o in offered)
    latched = bool(offered) and all(o.transient_local for o in offered)
    deepest = max((o.depth for o in offered if o.transient_local), default=0) if latched else 0
    return SubscriptionQos(reliable, latched, max(int(depth), int(deepest)))


def in_namespace(topic: str, namespace: str) -> bool:
    """Whether ``topic`` lies in ``namespace`` ("" or "/": every topic)."""
    ns = namespace.rstrip("/")
    return not ns or topic == ns or topic.startswith(ns + "/")


@dataclass(frozen=True)
class Refusal:
    """A topic that is not advertised, and why."""

    topic: str
    type_name: str
    reason: str


@dataclass
class TableChange:
    """What one :meth:`ChannelTable.update` changed."""

    added: list[ChannelSpec] = field(default_factory=list)
    removed: list[ChannelSpec] = field(default_factory=list)
    refused: list[Refusal] = field(default_factory=list)
    #: topics with more than one type: (topic, types); the first type is advertised
    ambiguous: list[tuple[str, tuple[str, ...]]] = field(default_factory=list)

    def __bool__(self) -> bool:
        return bool(self.added or self.removed or self.refused or self.ambiguous)


class ChannelTable:
    """The advertised channels, kept in step with the graph.

    Args:
        namespace: advertise only topics in this namespace ("" = every topic).
        definition: type name → its schema (the bag writer's, by default).
    """

    def __init__(
        self,
        namespace: str = "",
        definition: Callable[[str], MessageDefinition] = message_definition,
    ) -> None:
        self.namespace = namespace
        self._definition = definition
        self._ids = itertools.count(1)
        self._by_topic: dict[str, ChannelSpec] = {}
        self._by_id: dict[int, ChannelSpec] = {}
        self._refused: set[tuple[str, str]] = set()
        self._warned_ambiguous: set[str] = set()

    def __len__(self) -> int:
        return len(self._by_id)

    def channels(self) -> list[ChannelSpec]:
        """Every advertised channel, by id."""
        return [self._by_id[i] for i in sorted(self._by_id)]

    def by_topic(self, topic: str) -> ChannelSpec | None:
        return self._by_topic.get(topic)

    def by_id(self, channel_id: int) -> ChannelSpec | None:
        return self._by_id.get(channel_id)

    def update(self, graph: Mapping[str, Sequence[str]]) -> TableChange:
        """Bring the table to ``graph`` (topic → types, topics that have a publisher)."""
        change = TableChange()
        wanted = {t: tuple(types) for t, types in graph.items() if types}
        wanted = {t: types for t, types in wanted.items() if in_namespace(t, self.namespace)}
        for topic, spec in list(self._by_topic.items()):
            types = wanted.get(topic)
            if types is None or spec.schema_name != _normalized(types[0]):
                change.removed.append(self._remove(topic))
        for topic in sorted(wanted):
            if topic in self._by_topic:
                continue
            types = wanted[topic]
            if len(types) > 1 and topic not in self._warned_ambiguous:
                self._warned_ambiguous.add(topic)
                change.ambiguous.append((topic, types))
            type_name = types[0]
            if (topic, type_name) in self._refused:
                continue
            try:
                definition = self._definition(type_name)
            except (DefinitionNotFoundError, ValueError) as exc:
                self._refused.add((topic, type_name))
                change.refused.append(Refusal(topic, type_name, str(exc)))
                continue
            spec = ChannelSpec(
                id=next(self._ids),
                topic=topic,
                schema_name=definition.type_name,
                schema=definition.text,
                schema_encoding=definition.encoding,
            )
            self._by_topic[topic] = spec
            self._by_id[spec.id] = spec
            change.added.append(spec)
        return change

    def _remove(self, topic: str) -> ChannelSpec:
        spec = self._by_topic.pop(topic)
        del self._by_id[spec.id]
        return spec


def _normalized(type_name: str) -> str:
    try:
        return normalize_type_name(type_name)
    except ValueError:
        return type_name
