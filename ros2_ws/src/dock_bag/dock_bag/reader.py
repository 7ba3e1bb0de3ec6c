"""Read rosbag2 bags with MCAP storage, ours or rosbag2's own (metadata versions 4..9).

:class:`BagReader` opens a bag folder (``metadata.yaml`` + ``*.mcap``) or a single
``.mcap`` file and yields :class:`BagMessage` tuples ``(topic, type, timestamp_ns,
data)`` with the raw CDR bytes, in time order. A storage file without its summary
(the writer was killed) is still read, record by record, up to the last complete
chunk; :func:`scan_mcap` is that salvaging scan, shared with
:mod:`dock_bag.repair`.
"""

from __future__ import annotations

import heapq
import io
import os
import struct
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, NamedTuple

import yaml
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import MAGIC_SIZE, StreamReader, breakup_chunk
from mcap.summary import Summary

from .writer import PROVISIONAL_KEY, normalize_qos_profiles

MCAP_MAGIC = b"\x89MCAP0\r\n"


class BagError(RuntimeError):
    """The path is no readable bag; the message says why and what to do."""


class BagMessage(NamedTuple):
    """One recorded message: topic, type (``pkg/msg/Name``), receive time [ns], CDR bytes."""

    topic: str
    type: str
    timestamp_ns: int
    data: bytes


@dataclass
class TopicInfo:
    """A topic of a bag: what metadata.yaml (or the MCAP channel) says about it."""

    name: str
    type: str
    message_count: int = 0
    serialization_format: str = "cdr"
    offered_qos_profiles: list[dict[str, Any]] = field(default_factory=list)
    type_description_hash: str = ""
    schema_encoding: str = ""
    schema_text: str = ""


# ------------------------------------------------------------------ MCAP salvage
@dataclass
class ScanResult:
    """What a record-by-record scan of one MCAP file found."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: list[Metadata] = field(default_factory=list)
    complete: bool = False  #: the footer was reached
    error: str = ""  #: why the scan stopped early ("" if it did not)
    good_bytes: int = 0  #: file offset after the last record read whole
    damaged_chunks: int = 0  #: chunks skipped because their CRC or content was wrong


def scan_mcap(
    stream: IO[bytes], result: ScanResult | None = None, *, validate_crcs: bool = True
) -> Iterator[tuple[Channel, Message]]:
    """Yield ``(channel, message)`` for every message of every complete record, in file order.

    Works on files without summary or footer (a killed writer): it stops quietly at the
    first truncated or corrupt record and notes why in ``result``. Schemas, channels and
    metadata records seen are collected in ``result`` too.
    """
    result = result if result is not None else ScanResult()
    _known_channels(stream, result)
    if leading_magic_ok(stream):
        reader = StreamReader(stream, emit_chunks=True, validate_crcs=False)
    else:  # the records after it may well be intact
        result.error = "the leading MCAP magic is damaged"
        stream.seek(MAGIC_SIZE)
        result.good_bytes = MAGIC_SIZE
        reader = StreamReader(stream, skip_magic=True, emit_chunks=True, validate_crcs=False)
    try:
        for record in reader.records:
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=validate_crcs)
                except Exception as exc:  # noqa: BLE001 (a damaged chunk: skip it, go on)
                    result.error = f"damaged chunk at offset {result.good_bytes} skipped: {exc}"
                    result.damaged_chunks += 1
                    result.good_bytes = stream.tell()
                    continue
                for item in inner:
                    yield from _take(item, result)
            else:
                yield from _take(record, result)
            result.good_bytes = stream.tell()
            if isinstance(record, (DataEnd, Footer)):
                result.complete = True
                if isinstance(record, Footer):
                    return
    except Exception as exc:  # noqa: BLE001 (EndOfFile, struct.error, ... from a cut record)
        stream.seek(0, os.SEEK_END)
        if stream.tell() == result.good_bytes:
            result.error = "no summary: the writer stopped after its last complete record"
        else:
            stream.seek(result.good_bytes)
            tail = stream.read()
            salvaged = 0
            for record in _partial_chunk_records(tail):
                if isinstance(record, Message):
                    salvaged += 1
                yield from _take(record, result)
            result.error = (
                f"the last {len(tail)} bytes are an incomplete record "
                f"({type(exc).__name__})"
                + (f"; {salvaged} messages recovered from it" if salvaged else ", dropped")
            )


def read_summary(stream: IO[bytes]) -> Summary | None:
    """The summary section of an MCAP file, or None when it has none or it is damaged.

    Works when the leading magic is damaged: SeekingReader checks the magic at the
    stream's current position, so it is given the trailing one (the footer's).
    """
    start = stream.tell()
    try:
        stream.seek(0, os.SEEK_END)
        stream.seek(max(0, stream.tell() - MAGIC_SIZE))
        return SeekingReader(stream).get_summary()
    except Exception:  # noqa: BLE001 (no footer, damaged summary: McapError, struct.error)
        return None
    finally:
        stream.seek(start)


def leading_magic_ok(stream: IO[bytes]) -> bool:
    """True if the stream starts with the MCAP magic (the position is kept)."""
    start = stream.tell()
    try:
        stream.seek(0)
        return stream.read(MAGIC_SIZE) == MCAP_MAGIC
    finally:
        stream.seek(start)


def _known_channels(stream: IO[bytes], result: ScanResult) -> None:
    """Schemas and channels from the file's summary, if it has an intact one: messages in
    chunks after a damaged first chunk (which declared the channels) stay readable."""
    summary = read_summary(stream)
    if summary is not None:
        result.schemas.update(summary.schemas)
        result.channels.update(summary.channels)


def scan_indexed(
    stream: IO[bytes], summary: Summary, result: ScanResult
) -> Iterator[tuple[Channel, Message]]:
    """Yield ``(channel, message)`` of every chunk listed in ``summary`` whose CRC and
    content are intact, chunk by chunk (each read at its indexed offset, so a damaged
    chunk does not hide the ones after it); damaged ones are counted in ``result``."""
    result.schemas.update(summary.schemas)
    result.channels.update(summary.channels)
    for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        try:
            stream.seek(index.chunk_start_offset)
            record = next(StreamReader(stream, skip_magic=True, emit_chunks=True).records)
            if not isinstance(record, Chunk):
                raise McapError(f"found {type(record).__name__}, not a chunk")
            inner = breakup_chunk(record, validate_crc=True)
        except Exception as exc:  # noqa: BLE001 (CRC mismatch, cut or garbled record)
            result.damaged_chunks += 1
            result.error = (
                f"{result.damaged_chunks} damaged chunk(s) skipped, the last at offset "
                f"{index.chunk_start_offset}: {exc}"
            )
            continue
        for item in inner:
            yield from _take(item, result)
    result.complete = True


def _partial_chunk_records(data: bytes) -> Iterator[Any]:
    """The whole records inside a cut, uncompressed chunk (``data`` starts at its opcode):
    what the writer had put in the chunk before it was killed."""
    head = 1 + 8 + 8 + 8 + 8 + 4  # opcode, length, start, end, uncompressed size, crc
    if len(data) < head + 4 or data[0] != Opcode.CHUNK:
        return
    (n,) = struct.unpack_from("<I", data, head)
    compression = data[head + 4 : head + 4 + n]
    pos = head + 4 + n + 8  # records length (u64) follows the compression string
    if compression != b"" or pos > len(data):
        return
    while pos + 9 <= len(data):
        opcode = data[pos]
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        end = pos + 9 + length
        if end > len(data):
            return
        stream = ReadDataStream(io.BytesIO(data[pos + 9 : end]))
        try:
            if opcode == Opcode.MESSAGE:
                yield Message.read(stream, length)
            elif opcode == Opcode.CHANNEL:
                yield Channel.read(stream)
            elif opcode == Opcode.SCHEMA:
                yield Schema.read(stream)
        except Exception:  # noqa: BLE001 (a damaged record: stop here)
            return
        pos = end


def _take(record: Any, result: ScanResult) -> Iterator[tuple[Channel, Message]]:
    if isinstance(record, Message):
        channel = result.channels.get(record.channel_id)
        if channel is not None:
            yield channel, record
    elif isinstance(record, Schema):
        result.schemas[record.id] = record
    elif isinstance(record, Channel):
        result.channels[record.id] = record
    elif isinstance(record, Metadata):
        result.metadata.append(record)


def has_summary(path: Path) -> bool:
    """True if the MCAP file ends in a footer with its magic (it was closed cleanly)."""
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            size = f.tell()
            if size < 2 * MAGIC_SIZE + 29:
                return False
            f.seek(size - MAGIC_SIZE)
            return f.read(MAGIC_SIZE) == MCAP_MAGIC
    except OSError:
        return False


# ------------------------------------------------------------------------ reader
def load_metadata(bag_dir: Path) -> dict[str, Any]:
    """``rosbag2_bagfile_information`` of a bag folder.

    Raises:
        BagError: missing (suggests ``dock bag repair``) or unreadable metadata.yaml.
    """
    path = bag_dir / "metadata.yaml"
    if not path.is_file():
        if any(bag_dir.glob("*.mcap")):
            raise BagError(
                f"{bag_dir} has MCAP data but no metadata.yaml (was the recorder killed?); "
                f"rebuild it with: dock bag repair {bag_dir}"
            )
        raise BagError(f"{bag_dir} is not a bag: it has no metadata.yaml and no .mcap file")
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
        info = doc["rosbag2_bagfile_information"]
        _check_metadata(info)
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        # ValueError: UnicodeDecodeError of a file of random bytes
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise BagError(
            f"{path} is not a rosbag2 metadata file ({reason}); rebuild it with: "
            f"dock bag repair {bag_dir}"
        ) from exc
    return info


def _check_metadata(info: Any) -> None:
    """TypeError naming the key when ``info`` does not have rosbag2's shape."""
    if not isinstance(info, dict):
        raise TypeError("rosbag2_bagfile_information is not a mapping")
    files = info.get("relative_file_paths")
    if files is not None and not (
        isinstance(files, list) and all(isinstance(f, str) for f in files)
    ):
        raise TypeError(f"relative_file_paths must be a list of file names, got {files!r}")
    topics = info.get("topics_with_message_count")
    if topics is None:
        return
    if not isinstance(topics, list):
        raise TypeError(f"topics_with_message_count must be a list, got {topics!r}")
    for item in topics:
        meta = item.get("topic_metadata") if isinstance(item, dict) else None
        if not (
            isinstance(meta, dict)
            and isinstance(meta.get("name"), str)
            and isinstance(meta.get("type", ""), str)
            and isinstance(item.get("message_count", 0), int)
        ):
            raise TypeError(f"topics_with_message_count: malformed entry {item!r}")
    for key in ("starting_time", "duration"):
        value = info.get(key)
        if value is not None and not isinstance(value, dict):
            raise TypeError(f"{key} must be a mapping, got {value!r}")


class BagReader:
    """A rosbag2 bag with MCAP storage (a folder with metadata.yaml, or one .mcap file).

    Raises (on construction):
        BagError: the path does not exist, is no bag, has no metadata.yaml, uses another
            storage (sqlite3), or names storage files that are missing.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f"no such bag: {self.path}")
        self.metadata: dict[str, Any] = {}
        if self.path.is_file():
            if self.path.suffix != ".mcap":
                raise BagError(f"{self.path} is neither a bag folder nor an .mcap file")
            self.files = [self.path]
        else:
            self.metadata = load_metadata(self.path)
            storage = str(self.metadata.get("storage_identifier", "")) or "mcap"
            if storage != "mcap":
                raise BagError(
                    f"{self.path} uses {storage!r} storage; only MCAP bags are supported"
                )
            names = self.metadata.get("relative_file_paths") or []
            self.files = [self.path / str(n) for n in names]
            missing = [str(f) for f in self.files if not f.is_file()]
            if missing:
                raise BagError(f"{self.path}: storage files missing: {', '.join(missing)}")
            if not self.files:
                raise BagError(f"{self.path}: metadata.yaml lists no storage files")
        self.complete = all(has_summary(f) for f in self.files)
        self.problems: list[str] = []  #: damage met while reading, one sentence each
        self.messages_read = 0  #: messages yielded by the last full pass of messages()
        custom = self.metadata.get("custom_data") or {}
        self.provisional = isinstance(custom, dict) and PROVISIONAL_KEY in custom
        self.topics: dict[str, TopicInfo] = {}
        self._load_topics()

    # -- description ----------------------------------------------------------
    def _load_topics(self) -> None:
        for item in self.metadata.get("topics_with_message_count") or []:
            meta = item.get("topic_metadata", {})
            self.topics[meta["name"]] = TopicInfo(
                name=meta["name"],
                type=meta["type"],
                message_count=int(item.get("message_count", 0)),
                serialization_format=meta.get("serialization_format", "cdr"),
                offered_qos_profiles=normalize_qos_profiles(meta.get("offered_qos_profiles")),
                type_description_hash=meta.get("type_description_hash", "") or "",
            )
        # Schemas (and, for a bare .mcap file, the topics themselves) from the storage.
        for path in self.files:
            for schema, channel, count in self._channels_of(path):
                info = self.topics.get(channel.topic)
                if info is None:
                    info = TopicInfo(
                        name=channel.topic,
                        type=schema.name if schema else "",
                        message_count=count,
                        offered_qos_profiles=normalize_qos_profiles(
                            channel.metadata.get("offered_qos_profiles")
                        ),
                        type_description_hash=channel.metadata.get("topic_type_hash", ""),
                    )
                    self.topics[channel.topic] = info
                elif not self.metadata:
                    info.message_count += count
                if schema is not None and not info.schema_text:
                    info.schema_encoding = schema.encoding
                    info.schema_text = schema.data.decode("utf-8", errors="replace")

    def _channels_of(self, path: Path) -> Iterator[tuple[Schema | None, Channel, int]]:
        if has_summary(path):
            try:
                with open(path, "rb") as f:
                    summary = SeekingReader(f).get_summary()
                if summary is not None:
                    counts = summary.statistics.channel_message_counts if summary.statistics else {}
                    for cid, channel in summary.channels.items():
                        yield summary.schemas.get(channel.schema_id), channel, counts.get(cid, 0)
                    return
            except (McapError, OSError, ValueError):
                pass
        counts: dict[int, int] = {}
        result = ScanResult()
        with open(path, "rb") as f:
            for channel, _ in scan_mcap(f, result):
                counts[channel.id] = counts.get(channel.id, 0) + 1
        for cid, channel in result.channels.items():
            yield result.schemas.get(channel.schema_id), channel, counts.get(cid, 0)

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics.values())

    def listed_count(self, topics: Iterable[str] | None = None) -> int | None:
        """Messages metadata.yaml lists (for ``topics``, if given); None for a bare file."""
        if not self.metadata:
            return None
        wanted = set(self.topics) if topics is None else set(topics)
        return sum(t.message_count for n, t in self.topics.items() if n in wanted)

    def shortfall(self, topics: Iterable[str] | None = None) -> str:
        """After a full pass of :meth:`messages`: "" when every listed message was read,
        else one sentence with the counts and the damage met."""
        listed = self.listed_count(topics)
        damage = "; ".join(dict.fromkeys(self.problems))
        if listed is not None and self.messages_read < listed:
            return (
                f"read {self.messages_read} of the {listed} messages metadata.yaml lists"
                + (f" ({damage})" if damage else "")
                + f"; try: dock bag repair {self.path}"
            )
        if damage:
            return f"read {self.messages_read} messages; damage: {damage}"
        return ""

    @property
    def start_ns(self) -> int | None:
        """Start time [ns] from metadata.yaml (None for a bare or empty file)."""
        start = (self.metadata.get("starting_time") or {}).get("nanoseconds_since_epoch")
        return None if start is None or self.message_count == 0 else int(start)

    @property
    def duration_ns(self) -> int:
        return int((self.metadata.get("duration") or {}).get("nanoseconds", 0))

    def check_topics(self, topics: Iterable[str]) -> list[str]:
        """The given topic names, checked to exist in the bag.

        Raises:
            BagError: names one or more topics the bag does not have.
        """
        wanted = list(topics)
        unknown = [t for t in wanted if t not in self.topics]
        if unknown:
            have = ", ".join(sorted(self.topics)) or "(none)"
            raise BagError(f"{self.path} has no topic {', '.join(unknown)}; its topics are: {have}")
        return wanted

    # -- messages -------------------------------------------------------------
    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Every message (of ``topics``, if given), in receive-time order per file.

        Raises:
            BagError: ``topics`` names a topic the bag does not have.
        """
        selected = set(self.check_topics(topics)) if topics is not None else None
        self.problems = []
        count = 0
        for path in self.files:
            for msg in self._file_messages(path, selected):
                count += 1
                yield msg
        self.messages_read = count

    def _file_messages(self, path: Path, selected: set[str] | None) -> Iterator[BagMessage]:
        types = {name: t.type for name, t in self.topics.items()}
        seen: set[tuple[str, int, int]] = set()
        if has_summary(path):
            try:
                with open(path, "rb") as f:
                    reader = SeekingReader(f, validate_crcs=True)  # damage is found, not read
                    for schema, channel, msg in reader.iter_messages(
                        topics=list(selected) if selected is not None else None,
                        log_time_order=True,
                    ):
                        seen.add((channel.topic, msg.log_time, msg.sequence))
                        yield BagMessage(
                            channel.topic,
                            types.get(channel.topic) or (schema.name if schema else ""),
                            msg.log_time,
                            msg.data,
                        )
                return
            except Exception as exc:  # noqa: BLE001 (McapError, struct.error, zlib, ...)
                # a damaged file: fall back to the salvaging scan below, without repeats
                self.problems.append(f"{path.name} damaged ({type(exc).__name__})")
        # No summary: a recording cut short. Stream it; order messages by time within a
        # window (chunks are written in time order, messages within one nearly so).
        result = ScanResult()
        with open(path, "rb") as f:
            yield from _time_ordered(
                (
                    BagMessage(
                        channel.topic,
                        types.get(channel.topic) or "",
                        msg.log_time,
                        msg.data,
                    )
                    for channel, msg in scan_mcap(f, result)
                    if (selected is None or channel.topic in selected)
                    and (channel.topic, msg.log_time, msg.sequence) not in seen
                ),
                window=4096,
            )
        if result.damaged_chunks or (result.error and not result.complete and seen):
            self.problems.append(f"{path.name}: {result.error}")
        elif not result.complete and result.good_bytes == 0:
            self.problems.append(f"{path.name} holds no readable MCAP data ({result.error})")


def _time_ordered(messages: Iterable[BagMessage], window: int) -> Iterator[BagMessage]:
    """Re-order a nearly sorted stream by timestamp with a bounded heap (stable)."""
    heap: list[tuple[int, int, BagMessage]] = []
    for i, msg in enumerate(messages):
        heapq.heappush(heap, (msg.timestamp_ns, i, msg))
        if len(heap) > window:
            yield heapq.heappop(heap)[2]
    while heap:
        yield heapq.heappop(heap)[2]


def _stamp(t_ns: int) -> str:
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    when = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(sec))
    return f"{when}.{nsec:09d} UTC ({sec}.{nsec:09d})"


def describe_bag(path: str | os.PathLike[str]) -> str:
    """``dock bag info``: a human-readable description of a bag (like ``ros2 bag info``)."""
    reader = BagReader(path)
    meta = reader.metadata
    lines = [f"Files:             {', '.join(str(f.name) for f in reader.files)}"]
    size = sum(f.stat().st_size for f in reader.files)
    lines.append(f"Bag size:          {size / 1024:.1f} KiB")
    lines.append(
        f"Storage id:        {meta.get('storage_identifier', 'mcap')}"
        f"   (metadata version {meta.get('version', '-')})"
    )
    duration = reader.duration_ns / 1e9
    lines.append(f"Duration:          {duration:.3f} s")
    if reader.start_ns is not None:
        start = reader.start_ns
        lines.append(f"Start:             {_stamp(start)}")
        lines.append(f"End:               {_stamp(start + reader.duration_ns)}")
    lines.append(f"Messages:          {reader.message_count}")
    lines.append("Topic information:")
    width = max((len(t) for t in reader.topics), default=0)
    for name in sorted(reader.topics):
        t = reader.topics[name]
        lines.append(
            f"  {name:<{width}}  {t.type}  count {t.message_count}  "
            f"serialization {t.serialization_format}"
        )
    if not reader.complete or reader.provisional:
        lines.append(
            "WARNING: this recording was not closed cleanly (the recorder was killed, or is "
            f"still running); counts may be short. Repair it with: dock bag repair {reader.path}"
        )
    if not reader.complete:  # read what a cut or damaged file really holds
        for _ in reader.messages():
            pass
        short = reader.shortfall()
        if short:
            if reader.messages_read == 0 and (reader.listed_count() or 0) > 0:
                raise BagError(f"{reader.path}: no message can be read: {short}")
            lines.append(f"WARNING: {short}")
    return "\n".join(lines)
