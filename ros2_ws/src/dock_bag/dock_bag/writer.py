"""A rosbag2 bag writer (MCAP storage) in pure Python: no rclpy, no ROS graph.

The layout is the one rosbag2 Jazzy writes and reads::

    <bag>/metadata.yaml          rosbag2_bagfile_information, version 9
    <bag>/<bag-name>_0.mcap      profile ros2, schemas ros2msg, messages cdr

MCAP details follow rosbag2's storage plugin: one schema per type (named like the
type, ``pkg/msg/Name``), one channel per topic whose metadata holds
``offered_qos_profiles`` (YAML text) and ``topic_type_hash``; message ``log_time``
is the receive time and ``publish_time`` the send time; a ``rosbag2`` metadata
record with the serialised bag metadata at the start (provisional) and the end.

Crash safety: messages are gathered in chunks; a chunk is closed and handed to the
operating system whenever it is full or ``flush_interval`` seconds have passed
since the last flush (checked on every write and by :meth:`BagWriter.maybe_flush`,
which a recorder calls from a timer). A SIGKILL therefore loses at most the last
``flush_interval`` seconds; :mod:`dock_bag.repair` turns the remains into a
complete bag. ``metadata.yaml`` exists from :meth:`BagWriter.open` on, is rewritten
(still marked as provisional in ``custom_data``) on every new topic and every flush,
and gets its final content on :meth:`BagWriter.close`.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from .schema import MessageDefinition, message_definition, normalize_type_name

#: rosbag2 Jazzy writes metadata version 9 (QoS profiles as a YAML list with policy
#: names); rosbags reads versions up to 9.
METADATA_VERSION = 9
STORAGE_IDENTIFIER = "mcap"
ROS_DISTRO = "jazzy"
#: rosbag2's default MCAP chunk size (its "none"/default storage preset).
DEFAULT_CHUNK_SIZE = 786_432
DEFAULT_FLUSH_INTERVAL_S = 1.0
#: Infinite duration as rmw spells it (RMW_DURATION_INFINITE).
INFINITE_NS = 9_223_372_036_854_775_807
#: ``starting_time`` of a bag with no messages, as rosbag2 writes it.
NO_MESSAGES_START_NS = INFINITE_NS
#: custom_data key that marks a metadata.yaml written while recording.
PROVISIONAL_KEY = "dock_recording_state"
PROVISIONAL_VALUE = "incomplete: the recorder has not closed this bag; if it is not running, "

LIBRARY = "dock_bag writer (mcap-python)"

_COMPRESSION = {
    "none": CompressionType.NONE,
    "": CompressionType.NONE,
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
}


class BagWriteError(RuntimeError):
    """The bag cannot be created or written (bad path, closed writer, unknown topic)."""


# --------------------------------------------------------------------------- QoS
# Policy values as rmw numbers them; names as rosbag2 v9 (and rosbags) spell them.
HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
RELIABILITY = {
    0: "system_default",
    1: "reliable",
    2: "best_effort",
    3: "unknown",
    4: "best_available",
}
DURABILITY = {
    0: "system_default",
    1: "transient_local",
    2: "volatile",
    3: "unknown",
    4: "best_available",
}
LIVELINESS = {
    0: "system_default",
    1: "automatic",
    2: "manual_by_node",
    3: "manual_by_topic",
    4: "unknown",
    5: "best_available",
}
_POLICIES = {
    "history": HISTORY,
    "reliability": RELIABILITY,
    "durability": DURABILITY,
    "liveliness": LIVELINESS,
}
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")


def _policy_name(policy: str, value: int | str) -> str:
    table = _POLICIES[policy]
    if isinstance(value, str):
        name = value.strip().lower()
        if name.isdigit():
            return table.get(int(name), "unknown")
        return name if name in table.values() else "unknown"
    return table.get(int(value), "unknown")


def _duration(value: Any) -> dict[str, int]:
    """``{sec, nsec}`` from nanoseconds (int), a ``{sec, nsec}`` dict, or None (= infinite)."""
    if value is None:
        value = INFINITE_NS
    if isinstance(value, Mapping):
        return {"sec": int(value.get("sec", 0)), "nsec": int(value.get("nsec", 0))}
    ns = int(value)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def qos_profile(
    *,
    history: int | str = "keep_last",
    depth: int = 10,
    reliability: int | str = "reliable",
    durability: int | str = "volatile",
    deadline: Any = 0,
    lifespan: Any = 0,
    liveliness: int | str = "system_default",
    liveliness_lease_duration: Any = 0,
    avoid_ros_namespace_conventions: bool = False,
) -> dict[str, Any]:
    """One QoS profile in rosbag2 metadata v9 form (policy names, ``{sec, nsec}`` durations).

    Policies may be given as rmw numbers (what ``rclpy`` reports) or names; durations as
    nanoseconds or ``{sec, nsec}``.
    """
    return {
        "history": _policy_name("history", history),
        "depth": int(depth),
        "reliability": _policy_name("reliability", reliability),
        "durability": _policy_name("durability", durability),
        "deadline": _duration(deadline),
        "lifespan": _duration(lifespan),
        "liveliness": _policy_name("liveliness", liveliness),
        "liveliness_lease_duration": _duration(liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions),
    }


def normalize_qos_profiles(value: Any) -> list[dict[str, Any]]:
    """Offered QoS profiles from any rosbag2 version: YAML text (v4..v8) or a list (v9).

    Returns v9-form dicts; unparseable input gives an empty list (QoS is advisory).
    """
    if value is None or value == "":
        return []
    if isinstance(value, str):
        try:
            value = yaml.safe_load(value)
        except yaml.YAMLError:
            return []
    if not isinstance(value, list):
        return []
    profiles = []
    for item in value:
        if not isinstance(item, Mapping):
            continue
        profiles.append(
            qos_profile(
                history=item.get("history", "unknown"),
                depth=item.get("depth", 0),
                reliability=item.get("reliability", "unknown"),
                durability=item.get("durability", "unknown"),
                deadline=item.get("deadline", 0),
                lifespan=item.get("lifespan", 0),
                liveliness=item.get("liveliness", "unknown"),
                liveliness_lease_duration=item.get("liveliness_lease_duration", 0),
                avoid_ros_namespace_conventions=item.get("avoid_ros_namespace_conventions", False),
            )
        )
    return profiles


#: libyaml's emitter when PyYAML was built with it (the PyPI wheels are): the same text
#: as the pure-Python SafeDumper (compared on 87 metadata files) in a quarter of the time,
#: which matters because the recorder rewrites the provisional metadata.yaml at every
#: flush and every new topic, in the middle of a run.
_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def dump_yaml(data: Any) -> str:
    """YAML in rosbag2's key order (no sorting), block style."""
    return yaml.dump(
        data,
        Dumper=_DUMPER,
        sort_keys=False,
        default_flow_style=False,
        allow_unicode=True,
        width=1_000_000,
    )


def qos_profiles_text(profiles: Sequence[Mapping[str, Any]]) -> str:
    """The ``offered_qos_profiles`` string of an MCAP channel (YAML of the list)."""
    return dump_yaml(list(profiles)).strip() if profiles else ""


# ---------------------------------------------------------------------- metadata
@dataclass
class TopicEntry:
    """One topic of a bag, as ``topics_with_message_count`` lists it."""

    name: str
    type: str
    offered_qos_profiles: list[dict[str, Any]] = field(default_factory=list)
    type_description_hash: str = ""
    serialization_format: str = "cdr"
    message_count: int = 0

    def to_metadata(self) -> dict[str, Any]:
        return {
            "topic_metadata": {
                "name": self.name,
                "type": self.type,
                "serialization_format": self.serialization_format,
                "offered_qos_profiles": list(self.offered_qos_profiles),
                "type_description_hash": self.type_description_hash,
            },
            "message_count": int(self.message_count),
        }


@dataclass
class FileEntry:
    """One storage file of a bag, as ``files`` lists it."""

    path: str
    start_ns: int | None = None
    end_ns: int | None = None
    message_count: int = 0

    def add_time(self, t_ns: int) -> None:
        self.start_ns = t_ns if self.start_ns is None else min(self.start_ns, t_ns)
        self.end_ns = t_ns if self.end_ns is None else max(self.end_ns, t_ns)


def _start_and_duration(start_ns: int | None, end_ns: int | None) -> tuple[int, int]:
    if start_ns is None or end_ns is None:
        return NO_MESSAGES_START_NS, 0
    return start_ns, max(0, end_ns - start_ns)


def build_metadata(
    files: Sequence[FileEntry],
    topics: Iterable[TopicEntry],
    *,
    custom_data: Mapping[str, str] | None = None,
    ros_distro: str = ROS_DISTRO,
) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping (rosbag2 Jazzy's key order)."""
    starts = [f.start_ns for f in files if f.start_ns is not None]
    ends = [f.end_ns for f in files if f.end_ns is not None]
    start, duration = _start_and_duration(min(starts, default=None), max(ends, default=None))
    file_entries = []
    for f in files:
        f_start, f_duration = _start_and_duration(f.start_ns, f.end_ns)
        file_entries.append(
            {
                "path": f.path,
                "starting_time": {"nanoseconds_since_epoch": f_start},
                "duration": {"nanoseconds": f_duration},
                "message_count": int(f.message_count),
            }
        )
    return {
        "version": METADATA_VERSION,
        "storage_identifier": STORAGE_IDENTIFIER,
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": int(sum(f.message_count for f in files)),
        "topics_with_message_count": [t.to_metadata() for t in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": file_entries,
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": ros_distro,
    }


def write_metadata_file(bag_dir: Path, info: Mapping[str, Any]) -> Path:
    """Write ``<bag>/metadata.yaml`` atomically (temporary file, then rename)."""
    path = Path(bag_dir) / "metadata.yaml"
    tmp = path.with_name(".metadata.yaml.tmp")
    tmp.write_text(dump_yaml({"rosbag2_bagfile_information": dict(info)}), encoding="utf-8")
    os.replace(tmp, path)
    return path


def mcap_metadata_record(info: Mapping[str, Any]) -> dict[str, str]:
    """The ``rosbag2`` MCAP metadata record rosbag2 embeds (``serialized_metadata``)."""
    return {"serialized_metadata": dump_yaml(dict(info)).strip()}


# ------------------------------------------------------------------------ writer
@dataclass
class _Topic:
    entry: TopicEntry
    channel_id: int


class BagWriter:
    """Write one rosbag2 bag (MCAP storage). Use as a context manager or open()/close().

    Args:
        path: the bag folder to create (must not exist, or be an empty folder).
        flush_interval: the longest time [s] a written message may stay in memory.
        chunk_size: MCAP chunk size [bytes] (rosbag2's default).
        compression: MCAP chunk compression, ``none`` (rosbag2's default), ``zstd``, ``lz4``.
        custom_data: the bag's ``custom_data`` (string keys and values).
        clock: monotonic clock [s] that times the flushes (for tests).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        flush_interval: float = DEFAULT_FLUSH_INTERVAL_S,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        compression: str = "none",
        custom_data: Mapping[str, str] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if flush_interval <= 0:
            raise ValueError(f"flush_interval must be > 0 s, got {flush_interval}")
        if compression not in _COMPRESSION:
            raise ValueError(f"compression must be one of none, zstd, lz4; got {compression!r}")
        self.path = Path(path)
        self.flush_interval = float(flush_interval)
        self.chunk_size = int(chunk_size)
        self.compression = compression
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self._clock = clock
        self._lock = threading.Lock()
        self._topics: dict[str, _Topic] = {}
        self._by_channel: dict[int, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._file: FileEntry | None = None
        self._stream: Any = None
        self._mcap: McapWriter | None = None
        self._last_flush = 0.0
        self._closed = False

    # -- lifecycle ------------------------------------------------------------
    @property
    def storage_path(self) -> Path:
        """The MCAP file (``<bag>/<bag-name>_0.mcap``)."""
        return self.path / f"{self.path.name}_0.mcap"

    @property
    def is_open(self) -> bool:
        return self._mcap is not None

    def open(self) -> BagWriter:
        """Create the folder, start the MCAP file, write the provisional metadata.yaml."""
        if self._mcap is not None or self._closed:
            raise BagWriteError(f"bag writer for {self.path} was already opened")
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise BagWriteError(f"{self.path} exists already; choose a new bag name")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            self._stream = open(self.storage_path, "wb")  # noqa: SIM115 (closed in close())
        except OSError as exc:
            raise BagWriteError(f"cannot create bag {self.path}: {exc}") from exc
        self._file = FileEntry(self.storage_path.name)
        self._mcap = McapWriter(
            self._stream,
            chunk_size=self.chunk_size,
            compression=_COMPRESSION[self.compression],
        )
        self._mcap.start(profile="ros2", library=LIBRARY)
        self._mcap.add_metadata("rosbag2", mcap_metadata_record(self._metadata(final=False)))
        self._stream.flush()
        self._write_metadata(final=False)
        self._last_flush = self._clock()
        return self

    def __enter__(self) -> BagWriter:
        return self.open() if self._mcap is None else self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Finish the MCAP file (summary, footer) and write the final metadata.yaml.

        Safe to call twice; after close nothing more can be written.
        """
        with self._lock:
            if self._mcap is None:
                return
            mcap, self._mcap = self._mcap, None
            self._closed = True
            mcap.flush()
            mcap.add_metadata("rosbag2", mcap_metadata_record(self._metadata(final=True)))
            mcap.finish()
            self._stream.close()
            self._write_metadata(final=True)

    # -- topics and messages --------------------------------------------------
    def add_topic(
        self,
        name: str,
        type_name: str,
        *,
        offered_qos_profiles: Sequence[Mapping[str, Any]] = (),
        definition: MessageDefinition | None = None,
        type_hash: str | None = None,
    ) -> int:
        """Register a topic (idempotent); returns its channel id for :meth:`write`.

        The schema comes from ``definition`` or else from the installed interfaces
        (:func:`~dock_bag.schema.message_definition`); ``type_hash`` overrides the
        hash found there (e.g. the one the publisher announces).

        Raises:
            BagWriteError: the writer is not open, or ``name`` has another type already.
            DefinitionNotFoundError: no definition given and none installed.
        """
        with self._lock:
            if self._mcap is None:
                raise BagWriteError("bag writer is not open")
            type_name = normalize_type_name(type_name)
            known = self._topics.get(name)
            if known is not None:
                if known.entry.type != type_name:
                    raise BagWriteError(
                        f"topic {name} is recorded as {known.entry.type}, not {type_name}"
                    )
                return known.channel_id
            if definition is None:
                definition = message_definition(type_name)
            digest = type_hash if type_hash else definition.type_hash
            schema_id = self._schemas.get(type_name)
            if schema_id is None:
                schema_id = self._mcap.register_schema(
                    name=type_name,
                    encoding=definition.encoding,
                    data=definition.text.encode("utf-8"),
                )
                self._schemas[type_name] = schema_id
            profiles = [dict(p) for p in offered_qos_profiles]
            channel_id = self._mcap.register_channel(
                topic=name,
                message_encoding="cdr",
                schema_id=schema_id,
                metadata={
                    "offered_qos_profiles": qos_profiles_text(profiles),
                    "topic_type_hash": digest,
                },
            )
            topic = _Topic(TopicEntry(name, type_name, profiles, digest), channel_id)
            self._topics[name] = topic
            self._by_channel[channel_id] = topic
            self._write_metadata(final=False)
        return channel_id

    def write(
        self,
        channel_id: int,
        log_time_ns: int,
        data: bytes,
        publish_time_ns: int | None = None,
        sequence: int = 0,
    ) -> None:
        """Append one serialized (CDR) message; ``log_time_ns`` is its receive time.

        Raises:
            BagWriteError: the writer is closed or the channel id is unknown.
        """
        with self._lock:
            mcap = self._mcap
            if mcap is None:
                raise BagWriteError("bag writer is not open")
            topic = self._by_channel.get(channel_id)
            if topic is None:
                raise BagWriteError(f"unknown channel id {channel_id}; call add_topic first")
            mcap.add_message(
                channel_id=channel_id,
                log_time=log_time_ns,
                data=data,
                publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
                sequence=sequence & 0xFFFFFFFF,
            )
            topic.entry.message_count += 1
            file = self._file
            assert file is not None
            file.message_count += 1
            file.add_time(log_time_ns)
            if self._clock() - self._last_flush >= self.flush_interval:
                self._flush_locked()

    def flush(self) -> None:
        """Close the chunk in progress and hand everything to the operating system."""
        with self._lock:
            if self._mcap is not None:
                self._flush_locked()

    def maybe_flush(self) -> bool:
        """Flush if ``flush_interval`` has passed since the last flush; True if it did."""
        with self._lock:
            if self._mcap is None or self._clock() - self._last_flush < self.flush_interval:
                return False
            self._flush_locked()
            return True

    def _flush_locked(self) -> None:
        assert self._mcap is not None
        self._mcap.flush()
        # The provisional metadata.yaml follows the data on disk, so that a bag whose
        # recorder was killed already lists what it holds (repair makes it exact).
        self._write_metadata(final=False)
        self._last_flush = self._clock()

    # -- state ----------------------------------------------------------------
    @property
    def topics(self) -> dict[str, TopicEntry]:
        """Recorded topics (name → entry with its running message count)."""
        return {name: t.entry for name, t in self._topics.items()}

    @property
    def message_count(self) -> int:
        return self._file.message_count if self._file else 0

    def _metadata(self, *, final: bool) -> dict[str, Any]:
        custom = dict(self.custom_data)
        if not final:
            custom[PROVISIONAL_KEY] = PROVISIONAL_VALUE + f"run: dock bag repair {self.path}"
        files = [self._file] if self._file else []
        return build_metadata(files, [t.entry for t in self._topics.values()], custom_data=custom)

    def _write_metadata(self, *, final: bool) -> None:
        write_metadata_file(self.path, self._metadata(final=final))
