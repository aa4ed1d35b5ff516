"""
Read a bag directory in the rosbag2 Jazzy MCAP layout, or a single ``.mcap`` file.

Complete files are read through their summary (indexes, statistics) in log-time order. A file
without its footer, as a killed recorder leaves it, is scanned record by record up to the last
complete one: every message in a complete chunk is recovered, the chunk being written when the
process died is lost, and :attr:`BagReader.recoveries` says what was kept. Corrupt input (a bad
magic, a CRC mismatch, a chunk that does not decompress, a ``metadata.yaml`` that is not one)
raises :class:`BagError` naming the file and what is wrong. ROS-free: decoding to message
objects is in :mod:`platoon_ros.bag.decode`.
"""
from dataclasses import dataclass
import heapq
import io
from pathlib import Path
import re
import struct
from types import TracebackType
from typing import Any, Iterable, Iterator

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk, CRCValidationError
from platoon_ros.bag._metadata import qos_profiles_from_yaml, QosProfile
from platoon_ros.bag.errors import BagError
import yaml
import zstandard

__all__ = ['BagError', 'BagMessage', 'BagReader', 'Recovery', 'TopicInfo']

MAGIC = b'\x89MCAP0\r\n'
_RECORD_HEAD = struct.Struct('<BQ')  # opcode, length
_SPLIT_INDEX = re.compile(r'_(\d+)\.mcap$')
# Errors the mcap library and the decompressors (lz4 raises RuntimeError) raise on damaged data.
_DATA_ERRORS = (McapError, CRCValidationError, zstandard.ZstdError, ValueError, struct.error,
                RuntimeError, UnicodeDecodeError, KeyError, EOFError)


@dataclass(frozen=True)
class BagMessage:
    """
    One recorded message.

    :param topic: topic name.
    :param type: ``pkg/msg/Name``.
    :param log_time_ns: receive time, ns since the epoch.
    :param data: the serialized (CDR) bytes.
    :param publish_time_ns: send time, ns since the epoch (equal to the log time if unknown).
    """

    topic: str
    type: str  # noqa: A003
    log_time_ns: int
    data: bytes
    publish_time_ns: int


@dataclass(frozen=True)
class TopicInfo:
    """
    A recorded topic, from the MCAP channels of all files.

    :param message_count: messages present in the files (recovered ones for a truncated file).
    :param offered_qos_profiles: the publishers' QoS mappings, as rosbag2 9 stores them.
    """

    name: str
    type: str  # noqa: A003
    serialization_format: str
    offered_qos_profiles: list[QosProfile]
    type_description_hash: str
    message_count: int


@dataclass(frozen=True)
class Recovery:
    """
    What was kept of a file that ends without its MCAP footer.

    :param path: the file.
    :param messages: messages recovered (all in complete chunks).
    :param chunks: complete chunks read.
    :param valid_bytes: length of the readable prefix; bytes after it are lost.
    :param file_bytes: length of the file.
    """

    path: Path
    messages: int
    chunks: int
    valid_bytes: int
    file_bytes: int

    def __str__(self) -> str:
        return (f'{self.path}: truncated, recovered {self.messages} messages in {self.chunks} '
                f'complete chunks ({self.valid_bytes} of {self.file_bytes} bytes readable)')


class _File:
    """One MCAP file: its schemas, channels, counts and a way to iterate its messages."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.size = path.stat().st_size
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.counts: dict[int, int] = {}
        self.bag_metadata: dict[str, str] | None = None
        self.recovery: Recovery | None = None
        with open(path, 'rb') as stream:
            head = stream.read(len(MAGIC))
            if head != MAGIC:
                raise BagError(f'{path}: not an MCAP file (starts with {head[:8]!r}, '
                               f'expected {MAGIC!r})')
            stream.seek(max(0, self.size - len(MAGIC)))
            complete = self.size >= 2 * len(MAGIC) and stream.read() == MAGIC
        if complete:
            self._read_summary()
        else:
            self._prescan()

    def _read_summary(self) -> None:
        try:
            with open(self.path, 'rb') as stream:
                reader = SeekingReader(stream, validate_crcs=True)
                summary = reader.get_summary()
                metadata = list(reader.iter_metadata())
        except _DATA_ERRORS as exc:
            raise BagError(
                f'{self.path}: corrupt MCAP summary or footer ({_describe(exc)})') from exc
        if summary is None or summary.statistics is None:
            self._prescan()
            if self.recovery is not None and self.recovery.valid_bytes < self.size:
                raise BagError(f'{self.path}: ends with the MCAP magic but its records stop '
                               f'at byte {self.recovery.valid_bytes} of {self.size}')
            self.recovery = None
            return
        self.schemas = dict(summary.schemas)
        self.channels = dict(summary.channels)
        self.counts = dict(summary.statistics.channel_message_counts)
        self._take_metadata(metadata)

    def _take_metadata(self, records: Iterable[Metadata]) -> None:
        for record in records:
            if record.name == 'rosbag2':
                self.bag_metadata = dict(record.metadata)  # the last one wins, as in rosbag2

    def _scan(self) -> Iterator[Schema | Channel | Message | Metadata | Chunk]:
        """
        Complete records in file order, the contents of chunks after each chunk.

        Stops at the first incomplete record and leaves its offset in ``self._valid_bytes``.
        """
        with open(self.path, 'rb') as stream:
            stream.seek(len(MAGIC))
            offset = len(MAGIC)
            self._valid_bytes = offset
            while True:
                head = stream.read(_RECORD_HEAD.size)
                if len(head) < _RECORD_HEAD.size:
                    return
                opcode, length = _RECORD_HEAD.unpack(head)
                if offset + _RECORD_HEAD.size + length > self.size:
                    return
                body = stream.read(length)
                try:
                    records = self._parse(opcode, body, length)
                except _DATA_ERRORS as exc:
                    raise BagError(f'{self.path}: corrupt record (opcode {opcode:#04x}, '
                                   f'{length} bytes) at byte {offset} ({_describe(exc)})') from exc
                offset += _RECORD_HEAD.size + length
                self._valid_bytes = offset
                yield from records
                if opcode == Opcode.FOOTER:
                    return

    @staticmethod
    def _parse(opcode: int, body: bytes, length: int) -> list:
        data = ReadDataStream(io.BytesIO(body))
        if opcode == Opcode.CHUNK:
            chunk = Chunk.read(data)
            return [chunk, *breakup_chunk(chunk, validate_crc=True)]
        if opcode == Opcode.MESSAGE:
            return [Message.read(data, length)]
        if opcode == Opcode.SCHEMA:
            return [Schema.read(data)]
        if opcode == Opcode.CHANNEL:
            return [Channel.read(data)]
        if opcode == Opcode.METADATA:
            return [Metadata.read(data)]
        return []

    def _prescan(self) -> None:
        chunks = 0
        metadata = []
        for record in self._scan():
            if isinstance(record, Chunk):
                chunks += 1
            elif isinstance(record, Schema):
                self.schemas[record.id] = record
            elif isinstance(record, Channel):
                self.channels[record.id] = record
            elif isinstance(record, Message):
                self.counts[record.channel_id] = self.counts.get(record.channel_id, 0) + 1
            elif isinstance(record, Metadata):
                metadata.append(record)
        self._take_metadata(metadata)
        self.recovery = Recovery(self.path, sum(self.counts.values()), chunks,
                                 self._valid_bytes, self.size)

    def messages(self, topics: set[str] | None, start_ns: int | None = None
                 ) -> Iterator[BagMessage]:
        """
        Yield this file's messages in log-time order (file order for a truncated file).

        :param start_ns: leave out the messages logged before this time (ns); a complete file
            skips the chunks that end before it unread (its chunk index).
        """
        if self.recovery is None:
            yield from self._indexed_messages(topics, start_ns)
            return
        for record in self._scan():
            if isinstance(record, Message):
                message = self._message(record)
                if (topics is None or message.topic in topics) and (
                        start_ns is None or message.log_time_ns >= start_ns):
                    yield message

    def _indexed_messages(self, topics: set[str] | None, start_ns: int | None
                          ) -> Iterator[BagMessage]:
        with open(self.path, 'rb') as stream:
            reader = SeekingReader(stream, validate_crcs=True)
            iterator = reader.iter_messages(topics=topics, starting_at=start_ns,
                                            log_time_order=True)
            while True:
                try:
                    _, _, record = next(iterator)
                except StopIteration:
                    return
                except _DATA_ERRORS as exc:
                    raise BagError(f'{self.path}: corrupt chunk ({_describe(exc)})') from exc
                yield self._message(record)

    def _message(self, record: Message) -> BagMessage:
        channel = self.channels.get(record.channel_id)
        if channel is None:
            raise BagError(f'{self.path}: message on unknown channel {record.channel_id}')
        schema = self.schemas.get(channel.schema_id)
        return BagMessage(channel.topic, schema.name if schema else '', record.log_time,
                          record.data, record.publish_time)


class BagReader:
    """
    Reads a bag: a rosbag2 directory (with or without ``metadata.yaml``) or one ``.mcap``.

    :param path: the bag directory or an ``.mcap`` file.
    :raises BagError: if the path is not a bag, or a file in it is corrupt.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.metadata: dict[str, Any] | None = None
        """``rosbag2_bagfile_information`` from ``metadata.yaml``; None if there is none."""
        self._files = [_File(p) for p in self._resolve_files()]
        self.topics: dict[str, TopicInfo] = self._collect_topics()
        """Recorded topics by name."""

    @property
    def files(self) -> list[Path]:
        """Return the ``.mcap`` files of the bag, in order."""
        return [f.path for f in self._files]

    @property
    def message_count(self) -> int:
        """Messages in the files (recovered ones for truncated files)."""
        return sum(t.message_count for t in self.topics.values())

    @property
    def recoveries(self) -> list[Recovery]:
        """One entry per file that ended without its footer (empty for a complete bag)."""
        return [f.recovery for f in self._files if f.recovery is not None]

    @property
    def truncated(self) -> bool:
        """Return True when a file was cut short: what the recoveries list is all that was read."""
        return bool(self.recoveries)

    @property
    def bag_metadata_records(self) -> list[dict[str, str]]:
        """Return the ``rosbag2`` MCAP metadata record of each file that has one."""
        return [f.bag_metadata for f in self._files if f.bag_metadata is not None]

    def messages(self, topics: Iterable[str] | None = None,
                 start_ns: int | None = None) -> Iterator[BagMessage]:
        """
        Messages of all files merged in log-time order.

        :param topics: topic names to keep; None keeps all.
        :param start_ns: leave out the messages logged before this log time (ns); None: none.
            What precedes it is skipped by the files' chunk indexes, not read.
        """
        wanted = None if topics is None else set(topics)
        yield from heapq.merge(*(f.messages(wanted, start_ns) for f in self._files),
                               key=lambda m: m.log_time_ns)

    def __enter__(self) -> 'BagReader':
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 traceback: TracebackType | None) -> None:
        """Nothing to release: files are opened only while they are read."""

    def _resolve_files(self) -> list[Path]:
        if self.path.is_file():
            return [self.path]
        if not self.path.is_dir():
            raise BagError(f'{self.path}: no such bag directory or .mcap file')
        metadata_path = self.path / 'metadata.yaml'
        if metadata_path.is_file():
            self.metadata = _read_metadata_yaml(metadata_path)
            files = [self.path / p for p in self.metadata.get('relative_file_paths') or []]
            missing = [str(p) for p in files if not p.is_file()]
            if missing:
                raise BagError(f'{metadata_path}: lists files that are missing: {missing}')
            return files
        files = sorted(self.path.glob('*.mcap'), key=_split_order)
        if not files:
            raise BagError(f'{self.path}: not a bag (no metadata.yaml and no .mcap file)')
        return files

    def _collect_topics(self) -> dict[str, TopicInfo]:
        topics: dict[str, TopicInfo] = {}
        for file in self._files:
            for channel_id, channel in file.channels.items():
                count = file.counts.get(channel_id, 0)
                known = topics.get(channel.topic)
                if known is not None:
                    topics[channel.topic] = TopicInfo(
                        known.name, known.type, known.serialization_format,
                        known.offered_qos_profiles, known.type_description_hash,
                        known.message_count + count)
                    continue
                schema = file.schemas.get(channel.schema_id)
                try:
                    qos = qos_profiles_from_yaml(channel.metadata.get('offered_qos_profiles', ''))
                except (ValueError, yaml.YAMLError) as exc:
                    raise BagError(f'{file.path}: topic {channel.topic}: bad '
                                   f'offered_qos_profiles ({exc})') from exc
                topics[channel.topic] = TopicInfo(
                    channel.topic, schema.name if schema else '', channel.message_encoding, qos,
                    channel.metadata.get('topic_type_hash', ''), count)
        return topics


def _describe(exc: BaseException) -> str:
    return f'{type(exc).__name__}: {exc}'


def _split_order(path: Path) -> tuple[int, str]:
    match = _SPLIT_INDEX.search(path.name)
    return (int(match.group(1)) if match else -1, path.name)


def _read_metadata_yaml(path: Path) -> dict[str, Any]:
    try:
        document = yaml.safe_load(path.read_text(encoding='utf-8'))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise BagError(f'{path}: not readable YAML ({exc})') from exc
    info = document.get('rosbag2_bagfile_information') if isinstance(document, dict) else None
    if not isinstance(info, dict):
        raise BagError(f'{path}: has no rosbag2_bagfile_information mapping')
    storage = info.get('storage_identifier')
    if storage != 'mcap':
        raise BagError(f'{path}: storage_identifier is {storage!r}; only mcap bags are read')
    return info
