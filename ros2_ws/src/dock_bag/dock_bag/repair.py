"""Repair a bag whose writer was killed: a readable MCAP file and a true metadata.yaml.

A recorder stopped by SIGKILL (or a power cut) leaves MCAP files without summary
and footer, and a metadata.yaml that is missing or provisional. rosbag2's own tools
(and ``rosbags``) need both complete. :func:`repair_bag`:

1. finds the storage files (from metadata.yaml, else every ``*.mcap`` in the folder);
2. copies every message of every complete chunk of a file without footer, and every
   whole record of the (uncompressed) chunk the kill cut, into a new, complete MCAP
   file (same schemas, channels, times, bytes) and keeps the original beside it as
   ``<file>.orig`` — nothing written before the kill is discarded; a chunk whose CRC
   fails is skipped and the chunks after it are kept;
2b. checks a complete file too: every chunk's CRC (each read at the offset its chunk
   index gives) and the leading magic. A file with damaged chunks is rebuilt from its
   valid chunks like a cut one, and the report says how many chunks and messages (the
   summary's count less those recovered) were lost: :attr:`RepairReport.data_lost`,
   which ``dock bag repair`` and ``ros2 bag reindex`` turn into exit code 1;
3. rebuilds metadata.yaml from what the files really hold (topics, types, offered QoS
   and type hashes from the MCAP channels, counts, start and duration), keeping topics
   that the old metadata listed but that have no message yet.

A bag that is already complete gets only its metadata.yaml rebuilt (like
``ros2 bag reindex``); running repair twice is harmless.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from mcap.reader import SeekingReader
from mcap.records import Channel, Schema
from mcap.summary import Summary
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from .reader import (
    BagError,
    ScanResult,
    has_summary,
    leading_magic_ok,
    load_metadata,
    read_summary,
    scan_indexed,
    scan_mcap,
)
from .writer import (
    DEFAULT_CHUNK_SIZE,
    LIBRARY,
    PROVISIONAL_KEY,
    FileEntry,
    TopicEntry,
    build_metadata,
    mcap_metadata_record,
    normalize_qos_profiles,
    write_metadata_file,
)


@dataclass
class FileRepair:
    """What repair did to one storage file."""

    path: str
    rewritten: bool = False  #: a new complete MCAP file replaced a cut one
    backup: str = ""  #: where the original went
    messages: int = 0
    note: str = ""  #: why the old file ended early, if it did
    damaged_chunks: int = 0  #: chunks whose CRC or content was wrong (not recovered)
    lost_messages: int | None = None  #: messages the summary listed but were not recovered

    @property
    def data_lost(self) -> bool:
        return self.damaged_chunks > 0 or bool(self.lost_messages)

    def loss(self) -> str:
        """What was not recoverable, one phrase ("" when nothing)."""
        if not self.data_lost:
            return ""
        lost = (
            f", {self.lost_messages} messages"
            if self.lost_messages is not None
            else " (message count unknown)"
        )
        return f"NOT RECOVERABLE: {self.damaged_chunks} damaged chunk(s){lost}"


@dataclass
class RepairReport:
    """The outcome of :func:`repair_bag`."""

    bag: Path
    files: list[FileRepair] = field(default_factory=list)
    topics: dict[str, int] = field(default_factory=dict)  #: topic → message count
    metadata_path: Path | None = None

    @property
    def message_count(self) -> int:
        return sum(self.topics.values())

    @property
    def data_lost(self) -> bool:
        """Some recorded data could not be recovered (damaged chunks)."""
        return any(f.data_lost for f in self.files)

    def summary(self) -> str:
        """A few human-readable lines."""
        lines = [f"repaired {self.bag}: {self.message_count} messages on {len(self.topics)} topics"]
        if self.data_lost:
            lines[0] += "; some data was lost (see below)"
        for f in self.files:
            if f.rewritten:
                lines.append(
                    f"  {f.path}: rebuilt a complete MCAP file ({f.messages} messages); "
                    f"original kept as {f.backup}" + (f" [{f.note}]" if f.note else "")
                )
                if f.data_lost:
                    lines.append(f"  {f.path}: {f.loss()}")
            else:
                lines.append(f"  {f.path}: complete ({f.messages} messages)")
        for topic, count in sorted(self.topics.items()):
            lines.append(f"  {topic}: {count}")
        lines.append(f"  wrote {self.metadata_path}")
        return "\n".join(lines)


def _storage_files(bag: Path, old: dict | None) -> list[Path]:
    if old:
        listed = [bag / str(p) for p in old.get("relative_file_paths") or []]
        if listed and all(p.is_file() for p in listed):
            return listed
    found = sorted(p for p in bag.glob("*.mcap") if p.is_file())
    if not found:
        raise BagError(f"{bag}: no .mcap storage file to repair")
    return found


def _topic_from_channel(channel: Channel, schema: Schema | None) -> TopicEntry:
    return TopicEntry(
        name=channel.topic,
        type=schema.name if schema is not None else "",
        offered_qos_profiles=normalize_qos_profiles(channel.metadata.get("offered_qos_profiles")),
        type_description_hash=channel.metadata.get("topic_type_hash", ""),
    )


def _rewrite(
    path: Path,
    report: FileRepair,
    file_entry: FileEntry,
    topics: dict[str, TopicEntry],
    summary: Summary | None = None,
) -> None:
    """Copy the salvageable content of a cut or damaged MCAP file into a complete one:
    with its ``summary``, chunk by chunk from the chunk index; else record by record."""
    tmp = path.with_name(path.name + ".repairing")
    result = ScanResult()
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    with open(path, "rb") as src, open(tmp, "wb") as dst:
        writer = McapWriter(dst, chunk_size=DEFAULT_CHUNK_SIZE, compression=CompressionType.NONE)
        writer.start(profile="ros2", library=LIBRARY + " (repaired)")
        indexed = summary is not None and bool(summary.chunk_indexes)
        records = scan_indexed(src, summary, result) if indexed else scan_mcap(src, result)
        for channel, msg in records:
            if channel.id not in channel_ids:
                schema = result.schemas.get(channel.schema_id)
                if schema is not None and schema.id not in schema_ids:
                    schema_ids[schema.id] = writer.register_schema(
                        schema.name, schema.encoding, schema.data
                    )
                channel_ids[channel.id] = writer.register_channel(
                    channel.topic,
                    channel.message_encoding,
                    schema_ids.get(channel.schema_id, 0),
                    dict(channel.metadata),
                )
                topics.setdefault(channel.topic, _topic_from_channel(channel, schema))
            writer.add_message(
                channel_ids[channel.id], msg.log_time, msg.data, msg.publish_time, msg.sequence
            )
            topics[channel.topic].message_count += 1
            file_entry.message_count += 1
            file_entry.add_time(msg.log_time)
        report.messages = file_entry.message_count
        report.note = result.error
        report.damaged_chunks = result.damaged_chunks
        if summary is not None and summary.statistics is not None:
            report.lost_messages = max(0, summary.statistics.message_count - report.messages)
        info = build_metadata([file_entry], topics.values())
        writer.add_metadata("rosbag2", mcap_metadata_record(info))
        writer.finish()
        dst.flush()
        os.fsync(dst.fileno())
    backup = path.with_name(path.name + ".orig")
    n = 1
    while backup.exists():
        backup = path.with_name(f"{path.name}.orig{n}")
        n += 1
    os.replace(path, backup)
    os.replace(tmp, path)
    report.rewritten = True
    report.backup = backup.name


def _check_complete(path: Path) -> tuple[Summary | None, bool]:
    """(summary, intact) of a file with a footer: intact when the leading magic is right,
    the summary reads and every indexed chunk's CRC and content are right."""
    with open(path, "rb") as f:
        summary = read_summary(f)
        if not leading_magic_ok(f):
            return summary, False
        result = ScanResult()
        if summary is not None and summary.chunk_indexes:
            for _ in scan_indexed(f, summary, result):
                pass
            return summary, result.damaged_chunks == 0
        for _ in scan_mcap(f, result):  # no chunk index: every record in file order
            pass
    return summary, result.complete and not result.damaged_chunks and not result.error


def _count_complete(
    path: Path, report: FileRepair, file_entry: FileEntry, topics: dict[str, TopicEntry]
) -> None:
    """Counts and times of a complete MCAP file from its summary (or a full scan)."""
    with open(path, "rb") as f:
        summary = SeekingReader(f).get_summary()
    if summary is None or summary.statistics is None:
        with open(path, "rb") as f:
            result = ScanResult()
            for channel, msg in scan_mcap(f, result):
                entry = topics.setdefault(
                    channel.topic,
                    _topic_from_channel(channel, result.schemas.get(channel.schema_id)),
                )
                entry.message_count += 1
                file_entry.message_count += 1
                file_entry.add_time(msg.log_time)
        report.messages = file_entry.message_count
        return
    stats = summary.statistics
    for cid, channel in summary.channels.items():
        entry = topics.setdefault(
            channel.topic, _topic_from_channel(channel, summary.schemas.get(channel.schema_id))
        )
        entry.message_count += stats.channel_message_counts.get(cid, 0)
    file_entry.message_count = stats.message_count
    if stats.message_count:
        file_entry.add_time(stats.message_start_time)
        file_entry.add_time(stats.message_end_time)
    report.messages = stats.message_count


def repair_bag(path: str | os.PathLike[str]) -> RepairReport:
    """Make the bag at ``path`` complete and readable by any rosbag2 reader.

    Raises:
        BagError: no such folder, or no MCAP storage file in it.
    """
    bag = Path(path)
    if not bag.is_dir():
        raise BagError(f"no such bag folder: {bag}")
    try:
        old: dict | None = load_metadata(bag)
    except BagError:
        old = None
    report = RepairReport(bag)
    topics: dict[str, TopicEntry] = {}
    files: list[FileEntry] = []
    for storage in _storage_files(bag, old):
        file_report = FileRepair(storage.name)
        entry = FileEntry(storage.name)
        summary, intact = _check_complete(storage) if has_summary(storage) else (None, False)
        if intact:
            _count_complete(storage, file_report, entry, topics)
        else:
            _rewrite(storage, file_report, entry, topics, summary)
        report.files.append(file_report)
        files.append(entry)
    # Topics the old metadata knew (subscribed, no message yet) stay listed.
    for item in (old or {}).get("topics_with_message_count") or []:
        meta = item.get("topic_metadata") or {}
        name = meta.get("name")
        if name and name not in topics:
            topics[name] = TopicEntry(
                name=name,
                type=meta.get("type", ""),
                offered_qos_profiles=normalize_qos_profiles(meta.get("offered_qos_profiles")),
                type_description_hash=meta.get("type_description_hash", "") or "",
                serialization_format=meta.get("serialization_format", "cdr"),
            )
    custom = dict((old or {}).get("custom_data") or {})
    custom.pop(PROVISIONAL_KEY, None)
    info = build_metadata(
        files,
        topics.values(),
        custom_data=custom,
        ros_distro=str((old or {}).get("ros_distro") or "jazzy"),
    )
    report.metadata_path = write_metadata_file(bag, info)
    report.topics = {t.name: t.message_count for t in topics.values()}
    return report


__all__ = ["FileRepair", "RepairReport", "repair_bag"]
