"""
A lean MCAP file writer: chunked, indexed, with a summary; the hot path packs by hand.

``mcap.writer.Writer`` builds a dataclass and several small writes per message (about 7 us
here); this writer appends one packed header and the payload to a ``bytearray`` and one
(log time, offset) pair to an ``array`` (about 1 us). Records other than messages and message
indexes are serialized with the ``mcap`` library's record classes. Layout, as in the MCAP
specification: magic, Header, then Schema, Channel and Metadata records written straight to
the file as they come, Chunk records each followed by its MessageIndex records, DataEnd, the
summary (schemas, channels, statistics, chunk and metadata indexes, summary offsets), Footer,
magic. Nothing leaves memory until :meth:`McapFileWriter.flush_chunk` or :meth:`finish`.
"""
from array import array
import struct
from typing import BinaryIO
import zlib

import lz4.frame
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, ChunkIndex, DataEnd, Footer, Header, McapRecord, Metadata,
                          MetadataIndex, Schema, Statistics, SummaryOffset)
import zstandard

MAGIC = b'\x89MCAP0\r\n'
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')  # opcode, length, channel, sequence, log, publish
_MESSAGE_FIXED = _MESSAGE_HEAD.size - 9   # record body bytes before the payload
_CHUNK_HEAD = struct.Struct('<BQQQQI')    # opcode, length, start, end, uncompressed size, crc
_INDEX_HEAD = struct.Struct('<BQHI')      # opcode, length, channel, records byte length
_ZSTD_LEVEL = 1                           # zstd's fastest standard level


def _record(record: McapRecord) -> bytes:
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


class McapFileWriter:
    """
    Writes one MCAP file to ``stream`` (which it does not close).

    :param stream: a binary file opened for writing, positioned at its start.
    :param compression: chunk compression, ``''`` (none), ``'zstd'`` or ``'lz4'``.
    :param profile: the Header profile, e.g. ``ros2``.
    :param library: the Header library string.
    """

    def __init__(self, stream: BinaryIO, compression: str, profile: str, library: str) -> None:
        if compression not in ('', 'zstd', 'lz4'):
            raise ValueError(f"compression {compression!r} is not '', 'zstd' or 'lz4'")
        self._stream = stream
        self._compression = compression
        self._zstd = zstandard.ZstdCompressor(level=_ZSTD_LEVEL) if compression == 'zstd' else None
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._channel_counts: dict[int, int] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._chunk = bytearray()
        self._index: dict[int, array] = {}
        self._chunk_start = 0
        self._chunk_end = 0
        self._start = 0  # log time span (ns) of the chunks written
        self._end = 0
        self.message_count = 0
        """Messages added so far."""
        self._write(MAGIC + _record(Header(profile=profile, library=library)))

    @property
    def pending_bytes(self) -> int:
        """Uncompressed bytes of the chunk in progress."""
        return len(self._chunk)

    @property
    def first_log_time(self) -> int:
        """Smallest log time added (ns), the chunk in progress included; 0 before any."""
        if not self._chunk:
            return self._start
        return min(self._start, self._chunk_start) if self._chunk_indexes else self._chunk_start

    @property
    def last_log_time(self) -> int:
        """Largest log time added (ns), the chunk in progress included; 0 before any."""
        return max(self._end, self._chunk_end) if self._chunk else self._end

    @property
    def written_bytes(self) -> int:
        """Bytes handed to the stream so far."""
        return self._stream.tell()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Write a Schema record and return its id (1, 2, ...)."""
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._write(_record(schema))
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str]) -> int:
        """Write a Channel record and return its id (1, 2, ...)."""
        channel = Channel(id=len(self._channels) + 1, topic=topic,
                          message_encoding=message_encoding, schema_id=schema_id,
                          metadata=metadata)
        self._channels.append(channel)
        self._channel_counts[channel.id] = 0
        self._write(_record(channel))
        return channel.id

    def add_metadata(self, name: str, metadata: dict[str, str]) -> None:
        """Write a Metadata record (between chunks) and index it."""
        data = _record(Metadata(name=name, metadata=metadata))
        self._metadata_indexes.append(
            MetadataIndex(offset=self._stream.tell(), length=len(data), name=name))
        self._write(data)

    def add_message(self, channel_id: int, log_time: int, publish_time: int, data: bytes,
                    sequence: int = 0) -> None:
        """Append a message to the chunk in progress (times in ns)."""
        chunk = self._chunk
        if not chunk:
            self._chunk_start = self._chunk_end = log_time
        elif log_time < self._chunk_start:
            self._chunk_start = log_time
        elif log_time > self._chunk_end:
            self._chunk_end = log_time
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = array('Q')
        index.append(log_time)
        index.append(len(chunk))
        chunk += _MESSAGE_HEAD.pack(Opcode.MESSAGE, _MESSAGE_FIXED + len(data), channel_id,
                                    sequence, log_time, publish_time)
        chunk += data
        self.message_count += 1

    def flush_chunk(self) -> None:
        """Compress and write the chunk in progress with its message indexes; no-op if empty."""
        if not self._chunk:
            return
        raw = bytes(self._chunk)
        if self._compression == 'zstd':
            data = self._zstd.compress(raw)
        elif self._compression == 'lz4':
            data = lz4.frame.compress(raw)
        else:
            data = raw
        compression = self._compression.encode()
        body_length = 8 + 8 + 8 + 4 + 4 + len(compression) + 8 + len(data)
        chunk_offset = self._stream.tell()
        head = _CHUNK_HEAD.pack(Opcode.CHUNK, body_length, self._chunk_start, self._chunk_end,
                                len(raw), zlib.crc32(raw))
        record = b''.join((head, struct.pack('<I', len(compression)), compression,
                           struct.pack('<Q', len(data)), data))
        index_offset = chunk_offset + len(record)
        offsets = {}
        indexes = []
        position = index_offset
        for channel_id, entries in self._index.items():
            payload = entries.tobytes()
            index_record = _INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 2 + 4 + len(payload),
                                            channel_id, len(payload)) + payload
            offsets[channel_id] = position
            position += len(index_record)
            indexes.append(index_record)
            self._channel_counts[channel_id] += len(entries) // 2
        self._write(record + b''.join(indexes))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end,
            chunk_start_offset=chunk_offset, chunk_length=len(record),
            message_index_offsets=offsets, message_index_length=position - index_offset,
            compression=self._compression, compressed_size=len(data),
            uncompressed_size=len(raw)))
        if len(self._chunk_indexes) == 1 or self._chunk_start < self._start:
            self._start = self._chunk_start
        self._end = max(self._end, self._chunk_end)
        self._chunk = bytearray()
        self._index = {}

    def finish(self) -> None:
        """Write the last chunk, DataEnd, the summary section and the footer."""
        self.flush_chunk()
        self._write(_record(DataEnd(data_section_crc=0)))
        summary_start = self._stream.tell()
        groups: list[tuple[int, list[McapRecord]]] = [
            (Opcode.SCHEMA, self._schemas),
            (Opcode.CHANNEL, self._channels),
            (Opcode.STATISTICS, [Statistics(
                message_count=self.message_count, schema_count=len(self._schemas),
                channel_count=len(self._channels), attachment_count=0,
                metadata_count=len(self._metadata_indexes),
                chunk_count=len(self._chunk_indexes),
                message_start_time=self._start, message_end_time=self._end,
                channel_message_counts=dict(self._channel_counts))]),
            (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.METADATA_INDEX, self._metadata_indexes),
        ]
        summary = bytearray()
        offsets = []
        for opcode, records in groups:
            if not records:
                continue
            start = len(summary)
            for record in records:
                summary += _record(record)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=len(summary) - start))
        summary_offset_start = summary_start + len(summary)
        for offset in offsets:
            summary += _record(offset)
        footer_head = struct.pack('<BQQQ', Opcode.FOOTER, 8 + 8 + 4, summary_start,
                                  summary_offset_start)
        crc = zlib.crc32(footer_head, zlib.crc32(summary))
        self._write(bytes(summary) + _record(Footer(
            summary_start=summary_start, summary_offset_start=summary_offset_start,
            summary_crc=crc)) + MAGIC)
        self._stream.flush()

    def flush(self) -> None:
        """Write the chunk in progress and flush the stream to the operating system."""
        self.flush_chunk()
        self._stream.flush()

    def channel_message_count(self, channel_id: int) -> int:
        """Messages of a channel in the chunks written so far plus the chunk in progress."""
        pending = self._index.get(channel_id)
        return self._channel_counts[channel_id] + (len(pending) // 2 if pending else 0)

    def _write(self, data: bytes) -> None:
        self._stream.write(data)
