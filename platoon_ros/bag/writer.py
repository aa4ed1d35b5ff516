"""
Write a bag directory in the rosbag2 Jazzy layout: ``metadata.yaml`` plus ``<name>_N.mcap``.

Each MCAP file has profile ``ros2``, one ``ros2msg`` schema per type (the full text rosbag2
would write, see :mod:`platoon_ros.bag._schemas`), one ``cdr`` channel per topic with the
channel metadata ``offered_qos_profiles`` and ``topic_type_hash``, and a ``rosbag2`` metadata
record (``serialized_metadata`` and ``ROS_DISTRO``) after its header and before its summary.

Messages are grouped in chunks that are written out and flushed to the operating system once
they hold ``chunk_size_bytes`` or are ``chunk_interval_s`` old, so a process killed mid-way
leaves a file whose complete chunks :class:`platoon_ros.bag.reader.BagReader` recovers. The first
message of every topic is flushed at once: latched facts (a run's scenario, the vehicles' models,
the start time), which are published once, survive a kill as soon as they are written.
``metadata.yaml`` and each file's summary section are written by :meth:`BagWriter.close`.
"""
import os
from pathlib import Path
import time
from types import TracebackType
from typing import BinaryIO

from platoon_ros.bag import _metadata, _schemas
from platoon_ros.bag._mcap_file import McapFileWriter
from platoon_ros.bag._metadata import BagSummary, FileRecord, QosProfile, TopicRecord
from platoon_ros.bag.errors import BagError

LIBRARY = 'platoon_ros.bag.writer/0.1.0'
COMPRESSIONS = {'none': '', 'zstd': 'zstd', 'lz4': 'lz4'}


class _Topic:
    """
    A topic's bag record, its channel id in the current file.

    Its count in closed files and whether a message of it has been written.
    """

    __slots__ = ('record', 'channel_id', 'closed_count', 'written')

    def __init__(self, record: TopicRecord) -> None:
        self.record = record
        self.channel_id = -1
        self.closed_count = 0
        self.written = False


class BagWriter:
    """
    Writes one bag directory; a context manager whose :meth:`close` is idempotent.

    Not thread-safe: call it from one thread (a ROS executor's callbacks, for instance).

    :param path: the bag directory to create; it must not exist yet (its parent may not either).
    :param compression: MCAP chunk compression, ``none``, ``zstd`` or ``lz4``.
    :param split_size_bytes: start a new file once one holds this many bytes (checked after
        each chunk, as rosbag2 checks the file size); a file exceeds it by at most its last
        chunk, its final metadata record and its summary; 0 never.
    :param split_duration_s: start a new file once a file spans this much log time; 0 never.
    :param chunk_size_bytes: close and flush a chunk once its messages hold this many bytes.
    :param chunk_interval_s: close and flush a chunk this long (monotonic time) after the last
        flush, at the next :meth:`write` or :meth:`flush_if_due`; this bounds what a crash loses.
        A topic's first message is flushed at once, whatever these two say.
    :param custom_data: string pairs for ``custom_data`` in ``metadata.yaml``.
    """

    def __init__(self, path: str | os.PathLike, *, compression: str = 'zstd',
                 split_size_bytes: int = 0, split_duration_s: float = 0.0,
                 chunk_size_bytes: int = 1 << 20, chunk_interval_s: float = 1.0,
                 custom_data: dict[str, str] | None = None) -> None:
        if compression not in COMPRESSIONS:
            raise BagError(f'compression {compression!r} is not one of {sorted(COMPRESSIONS)}')
        if split_size_bytes < 0 or split_duration_s < 0:
            raise BagError('split_size_bytes and split_duration_s must be >= 0 (0 = no split)')
        if chunk_size_bytes <= 0 or chunk_interval_s <= 0:
            raise BagError('chunk_size_bytes and chunk_interval_s must be > 0')
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f'{self.path}: already exists; a bag is written into a new directory')
        self.path.mkdir(parents=True)
        self._compression = COMPRESSIONS[compression]
        self._split_size_bytes = split_size_bytes
        self._split_duration_ns = int(split_duration_s * 1e9)
        self._chunk_size_bytes = chunk_size_bytes
        self._chunk_interval_s = chunk_interval_s
        self._custom_data = dict(custom_data or {})
        self._topics: dict[str, _Topic] = {}
        self._closed_files: list[FileRecord] = []
        self._schema_ids: dict[str, int] = {}
        self._stream: BinaryIO | None = None
        self._mcap: McapFileWriter | None = None
        self._file_name = ''
        self._closed_count = 0
        self._last_flush = time.monotonic()
        self._closed = False
        self._open_file()

    @property
    def message_count(self) -> int:
        """Messages written so far, all files together."""
        return self._closed_count + (0 if self._closed else self._mcap.message_count)

    @property
    def files(self) -> list[Path]:
        """Return the ``.mcap`` files started so far, in order."""
        return [self.path / f.path for f in self._closed_files] + (
            [] if self._closed else [self.path / self._file_name])

    def add_topic(self, name: str, type_name: str,
                  offered_qos_profiles: list[QosProfile] | None = None) -> None:
        """
        Declare a topic before writing to it; declaring it again with its type does nothing.

        :param name: fully qualified topic name, e.g. ``/vehicle_1/gap``.
        :param type_name: ``pkg/msg/Name``; its definition must be installed (AMENT_PREFIX_PATH).
        :param offered_qos_profiles: the publishers' QoS, one mapping each in the form of
            :func:`platoon_ros.bag._metadata.default_qos_profile`; None records none.
        :raises BagError: if the topic was declared with another type, or the type's
            definition is not found.
        """
        self._check_open()
        known = self._topics.get(name)
        if known is not None:
            if known.record.type != type_name:
                raise BagError(f'{self.path}: topic {name} is recorded as {known.record.type}, '
                               f'not {type_name}')
            return
        _schemas.message_definition(type_name)  # raises before anything is registered
        record = TopicRecord(name=name, type=type_name,
                             offered_qos_profiles=list(offered_qos_profiles or []),
                             type_description_hash=_schemas.type_description_hash(type_name))
        topic = _Topic(record)
        self._topics[name] = topic
        self._register(topic)

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None, sequence: int = 0) -> None:
        """
        Append one serialized message.

        :param topic: a topic declared with :meth:`add_topic`.
        :param data: the CDR bytes of the message.
        :param log_time_ns: receive time (rosbag2's ``recv_timestamp``), ns: since the epoch, or
            sim time for a recorder under ``use_sim_time``.
        :param publish_time_ns: send time, ns since the epoch; None uses ``log_time_ns``.
        :param sequence: publisher sequence number, 0 if unknown.
        :raises BagError: if the topic was not declared or the writer is closed.
        """
        if self._closed:
            self._check_open()
        entry = self._topics.get(topic)
        if entry is None:
            raise BagError(f'{self.path}: topic {topic} was not declared with add_topic()')
        mcap = self._mcap
        if self._split_duration_ns and mcap.message_count and (
                log_time_ns - mcap.first_log_time >= self._split_duration_ns):
            self._next_file()
            mcap = self._mcap
        mcap.add_message(entry.channel_id, log_time_ns,
                         log_time_ns if publish_time_ns is None else publish_time_ns,
                         data, sequence)
        if not entry.written:
            entry.written = True
            self.flush()
        elif mcap.pending_bytes >= self._chunk_size_bytes:
            self.flush()
        elif time.monotonic() - self._last_flush >= self._chunk_interval_s:
            self.flush()

    def flush_if_due(self) -> None:
        """
        Flush if messages have waited ``chunk_interval_s`` since the last flush.

        Call it from a timer when messages may stop arriving, so that they reach the disk.
        """
        if (not self._closed and self._mcap.pending_bytes
                and time.monotonic() - self._last_flush >= self._chunk_interval_s):
            self.flush()

    def flush(self) -> None:
        """
        Write the chunk in progress and hand everything to the operating system.

        Then start a new file if the current one has reached ``split_size_bytes``.
        """
        self._check_open()
        self._mcap.flush()
        self._last_flush = time.monotonic()
        if self._split_size_bytes and self._mcap.written_bytes >= self._split_size_bytes:
            self._next_file()

    def close(self) -> None:
        """Finish the current file (summary, footer) and write ``metadata.yaml``; idempotent."""
        if self._closed:
            return
        self._close_file()
        self._closed = True
        partial = self.path / 'metadata.yaml.partial'
        partial.write_text(_metadata.metadata_yaml(self._bag_summary()), encoding='utf-8')
        partial.replace(self.path / 'metadata.yaml')

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f'{self.path}: the bag writer is closed')

    def _current_file(self) -> FileRecord:
        mcap = self._mcap
        if not mcap.message_count:
            return FileRecord(path=self._file_name)
        return FileRecord(path=self._file_name, starting_time_ns=mcap.first_log_time,
                          duration_ns=mcap.last_log_time - mcap.first_log_time,
                          message_count=mcap.message_count)

    def _bag_summary(self) -> BagSummary:
        """Return the whole bag so far: closed files, the current one if open, counts per topic."""
        files = list(self._closed_files)
        if not self._closed:
            files.append(self._current_file())
        with_messages = [f for f in files if f.message_count]
        start = min((f.starting_time_ns for f in with_messages), default=0)
        end = max((f.starting_time_ns + f.duration_ns for f in with_messages), default=0)
        topics = []
        for topic in self._topics.values():
            record = topic.record
            record.message_count = topic.closed_count + (
                0 if self._closed else self._mcap.channel_message_count(topic.channel_id))
            topics.append(record)
        return BagSummary(topics=topics, files=files, starting_time_ns=start,
                          duration_ns=end - start,
                          message_count=sum(f.message_count for f in files),
                          custom_data=self._custom_data)

    def _open_file(self) -> None:
        self._file_name = f'{self.path.name}_{len(self._closed_files)}.mcap'
        self._stream = open(self.path / self._file_name, 'wb')
        self._mcap = McapFileWriter(self._stream, self._compression, 'ros2', LIBRARY)
        self._schema_ids = {}
        for topic in self._topics.values():
            self._register(topic)
        self._write_metadata_record()
        self._mcap.flush()

    def _next_file(self) -> None:
        self._close_file()
        self._open_file()

    def _register(self, topic: _Topic) -> None:
        record = topic.record
        schema_id = self._schema_ids.get(record.type)
        if schema_id is None:
            encoding, text = _schemas.message_definition(record.type)
            schema_id = self._mcap.register_schema(record.type, encoding, text.encode('utf-8'))
            self._schema_ids[record.type] = schema_id
        topic.channel_id = self._mcap.register_channel(
            record.name, record.serialization_format, schema_id,
            {'offered_qos_profiles': _metadata.qos_profiles_to_yaml(record.offered_qos_profiles),
             'topic_type_hash': record.type_description_hash})

    def _write_metadata_record(self) -> None:
        serialized = _metadata.dump_yaml(_metadata.bag_information(self._bag_summary()))
        self._mcap.add_metadata('rosbag2', {'serialized_metadata': serialized,
                                            'ROS_DISTRO': _metadata.ROS_DISTRO})

    def _close_file(self) -> None:
        self._mcap.flush_chunk()
        self._write_metadata_record()
        self._mcap.finish()
        self._stream.close()
        self._closed_files.append(self._current_file())
        self._closed_count += self._mcap.message_count
        for topic in self._topics.values():
            topic.closed_count += self._mcap.channel_message_count(topic.channel_id)
