"""Decoded bag iteration: the one place that opens a bag, matches types and deserialises.

``dock report`` (:mod:`dock_tools.run_reader`), ``dock evaluate``
(:func:`dock_tools.evaluation.load_run`) and ``dock demo`` read recorded messages through
:class:`DecodedBag`. Deserialisation is rclpy's CDR (imported on first use), the message
classes come from :func:`dock_bag.schema.import_message_class`.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dock_bag.reader import BagReader
from dock_bag.schema import import_message_class


def norm_type(type_name: str) -> str:
    """``pkg/msg/Name`` for ``pkg/Name`` (ROS 1 style) or ``pkg/msg/Name`` (as is)."""
    parts = type_name.split("/")
    return f"{parts[0]}/msg/{parts[-1]}" if len(parts) == 2 else type_name


def header_stamp(msg: Any) -> float:
    """The header stamp of ``msg`` [s] (``msg.header.stamp``)."""
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


@dataclass(frozen=True)
class DecodedMessage:
    """One recorded message, deserialised."""

    topic: str
    type: str  #: normalised type name (``pkg/msg/Name``)
    receive_ns: int  #: the bag's receive time [ns]
    msg: Any

    @property
    def receive_time(self) -> float:
        """The bag's receive time [s]."""
        return self.receive_ns * 1e-9

    @property
    def stamp(self) -> float:
        """The message's header stamp [s] (messages with a ``header`` only)."""
        return header_stamp(self.msg)


class DecodedBag:
    """A bag whose messages come out deserialised.

    Raises:
        dock_bag.BagError: ``path`` is no readable bag (from :class:`BagReader`).
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.reader = BagReader(path)
        self._classes: dict[str, type] = {}
        self.undecodable: dict[str, int] = {}  #: topic → messages whose CDR did not decode

    @property
    def path(self) -> Path:
        return self.reader.path

    @property
    def complete(self) -> bool:
        """The recording was closed cleanly (every file has its summary, none provisional)."""
        return self.reader.complete and not self.reader.provisional

    @property
    def topics(self) -> dict[str, str]:
        """topic → normalised type of every topic in the bag."""
        return {name: norm_type(info.type) for name, info in self.reader.topics.items()}

    def topics_of_type(self, type_name: str) -> list[str]:
        """The bag's topics of ``type_name`` (normalised), sorted."""
        want = norm_type(type_name)
        return sorted(n for n, t in self.topics.items() if t == want)

    def message_class(self, type_name: str) -> type:
        """The Python class of ``type_name`` (imported once per bag)."""
        cls = self._classes.get(type_name)
        if cls is None:
            cls = self._classes[type_name] = import_message_class(type_name)
        return cls

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[DecodedMessage]:
        """The messages of ``topics`` (all if None; topics not in the bag are skipped), in
        the bag's order, deserialised."""
        from rclpy.serialization import deserialize_message

        present = self.reader.topics
        selected = None if topics is None else [t for t in topics if t in present]
        self.undecodable = {}
        for m in self.reader.messages(selected):
            type_name = norm_type(m.type)
            cls = self.message_class(m.type)
            try:
                decoded = deserialize_message(m.data, cls)
            except Exception:  # noqa: BLE001 (rclpy's RMWError on damaged bytes): count, skip
                self.undecodable[m.topic] = self.undecodable.get(m.topic, 0) + 1
                continue
            yield DecodedMessage(m.topic, type_name, m.timestamp_ns, decoded)

    def damage(self, topics: Iterable[str] | None = None) -> str:
        """After a full pass of :meth:`messages`: "" if every listed message was read and
        decoded, else one sentence with the counts."""
        parts = [self.reader.shortfall(topics)]
        if self.undecodable:
            n = sum(self.undecodable.values())
            parts.append(
                f"{n} damaged messages could not be decoded and were skipped ("
                + ", ".join(f"{t}: {c}" for t, c in sorted(self.undecodable.items()))
                + ")"
            )
        return "; ".join(p for p in parts if p)
