"""A chunked MCAP writer whose per-message cost is one ``struct.pack`` and two appends.

The ``mcap`` library's :class:`mcap.writer.Writer` builds a ``Message`` dataclass per message and
writes its fields one ``struct.pack`` and one ``BytesIO.write`` at a time: 11.4 us a message here,
a third of the recorder's own work at 2500 messages/s (issue 14).  This writer produces the same
file layout for what :class:`heli_bag.storage.BagWriter` needs (MCAP spec, mcap.dev/spec):

- magic, Header; Schema and Channel records in the data section, outside the chunks (as mcap's
  C++ writer does, which rosbag2 uses), so every chunk reads with the schemas before it;
- Message records packed into the chunk in progress, each channel's ``(log_time, offset)`` pairs
  appended to an ``array('Q')``; a full chunk (``chunk_size`` uncompressed bytes) or :meth:`flush`
  writes the Chunk (zstd, lz4 or none, with its uncompressed CRC) and one MessageIndex per channel
  after it;
- Metadata records with their index; on :meth:`finish`: DataEnd, the summary (schemas, channels,
  statistics, chunk indexes, metadata indexes, each group with its SummaryOffset), Footer (with the
  summary CRC) and the closing magic.

Everything but the messages, their indexes and the chunk records (written field by field, so the
compressed bytes are not copied once more) is written with the ``mcap`` library's own record
classes, so the records are the library's and readers (``mcap``, rosbag2's mcap storage) see an
ordinary file.  The data section's CRC is not computed (0: allowed by the spec; rosbag2 writes none).

Memory is taken once, at construction: the chunk buffer (a ``bytearray`` that is reused, never
shrunk: grown only by a chunk larger than any before) and the compressor, whose context is made
by compressing that buffer once.  Writing a chunk then allocates only its compressed bytes.  Before
(a new buffer per chunk, its copy, a compressor per chunk), the recorder's resident memory grew by
5 MiB in its first seconds of recording — glibc keeps freed blocks of that size in the heap once
its mmap threshold has risen — and the soak's 5 % growth target was missed (issue 14).
"""

from __future__ import annotations

import struct
import sys
import zlib
from array import array

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, ChunkIndex, DataEnd, Footer, Header, Metadata, MetadataIndex, Schema, Statistics,
                          SummaryOffset)
from mcap.writer import MCAP0_MAGIC

__all__ = ["ChunkedWriter", "COMPRESSIONS"]

#: Chunk compressions: the name written in the Chunk record (mcap spec) for each choice.
COMPRESSIONS = {"zstd": "zstd", "lz4": "lz4", "none": ""}

_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, record length, channel id, sequence, log time, publish time
_MESSAGE_FIELDS = 2 + 4 + 8 + 8
_OP_MESSAGE = int(Opcode.MESSAGE)
_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, record length, channel id, byte length of the pairs
_CHUNK_HEAD = struct.Struct("<BQQQQI")  # opcode, record length, start, end, uncompressed size and CRC
_LITTLE = sys.byteorder == "little"
#: The chunk buffer's room past ``chunk_size`` (the message that fills a chunk ends there) and the most
#: it is made with at the start (a larger ``chunk_size`` grows it as chunks need).
_SLACK = 64 * 1024
_MOST_AT_START = 4 * 1024 * 1024


def _compressor(name: str):
    """``bytes -> bytes`` for the chunk compression; one context for the writer's life."""
    if name == "zstd":
        import zstandard
        return zstandard.ZstdCompressor(level=3).compress  # zstandard.compress's level
    if name == "lz4":
        import lz4.frame
        return lz4.frame.compress
    return bytes


class ChunkedWriter:
    """Writes one MCAP file to ``stream`` (binary, seekable or not: offsets are counted here)."""

    def __init__(self, stream, chunk_size: int = 1024 * 768, compression: str = "zstd"):
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {', '.join(COMPRESSIONS)}, got {compression!r}")
        self._stream = stream
        self._chunk_size = chunk_size
        self._compression = COMPRESSIONS[compression]  # as the Chunk record names it
        self._offset = 0  # bytes written to the stream
        self._rb = RecordBuilder()
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._compress = _compressor(compression)
        self._buf = bytearray(min(chunk_size, _MOST_AT_START) + _SLACK)  # the chunk in progress: _buf[:_pos]
        self._pos = 0
        self._compress(self._buf)  # the compressor's context, at its size for a full chunk
        self._index: dict[int, array] = {}  # channel id -> [log_time, offset, log_time, offset, ...]
        self._chunk_start = self._chunk_end = 0  # log times of the chunk in progress
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = {}
        self._start_time: int | None = None
        self._end_time = 0

    # -- the data section ---------------------------------------------------------------------
    def _write(self, data) -> None:
        self._stream.write(data)
        self._offset += len(data)

    def _write_records(self) -> None:
        self._write(self._rb.end())

    def start(self, profile: str, library: str) -> None:
        self._write(MCAP0_MAGIC)
        Header(profile=profile, library=library).write(self._rb)
        self._write_records()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._finish_chunk()  # the schema goes before every chunk that uses it
        schema.write(self._rb)
        self._write_records()
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]) -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding,
                          schema_id=schema_id, metadata=dict(metadata))
        self._channels.append(channel)
        self._counts[channel.id] = 0
        self._finish_chunk()
        channel.write(self._rb)
        self._write_records()
        return channel.id

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int) -> None:
        pos = self._pos
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = array("Q")
        if not pos:
            self._chunk_start = self._chunk_end = log_time
        elif log_time < self._chunk_start:
            self._chunk_start = log_time
        elif log_time > self._chunk_end:
            self._chunk_end = log_time
        index.append(log_time)
        index.append(pos)
        n = len(data)
        body = pos + _MESSAGE.size
        end = body + n
        buf = self._buf
        if end > len(buf):  # a chunk larger than any before: the buffer grows, and stays
            buf.extend(bytes(end - len(buf) + _SLACK))
        _MESSAGE.pack_into(buf, pos, _OP_MESSAGE, _MESSAGE_FIELDS + n, channel_id, 0, log_time, publish_time)
        buf[body:end] = data
        self._pos = end
        self._counts[channel_id] += 1
        if end >= self._chunk_size:
            self._finish_chunk()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._finish_chunk()
        offset = self._offset
        Metadata(name=name, metadata=dict(data)).write(self._rb)
        record = self._rb.end()
        self._write(record)
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=len(record), name=name))

    def _finish_chunk(self) -> None:
        """Write the chunk in progress (if it holds a message) and its message indexes."""
        size = self._pos
        if not size:
            return
        with memoryview(self._buf) as whole, whole[:size] as raw:
            packed = self._compress(raw)
            crc = zlib.crc32(raw)
        name = self._compression.encode()
        # the Chunk record (mcap spec), written as its fields: the compressed bytes are not copied again
        head = _CHUNK_HEAD.pack(Opcode.CHUNK, 8 + 8 + 8 + 4 + 4 + len(name) + 8 + len(packed), self._chunk_start,
                                self._chunk_end, size, crc)
        head += struct.pack("<I", len(name)) + name + struct.pack("<Q", len(packed))
        chunk_offset = self._offset
        self._write(head)
        self._write(packed)
        record_length = len(head) + len(packed)
        index_offsets, parts, at = {}, [], self._offset
        for channel_id, pairs in self._index.items():
            if not _LITTLE:
                pairs.byteswap()
            body = pairs.tobytes()
            index_offsets[channel_id] = at
            head = _INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 2 + 4 + len(body), channel_id, len(body))
            parts += (head, body)
            at += len(head) + len(body)
        indexes = b"".join(parts)
        self._write(indexes)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end, chunk_start_offset=chunk_offset,
            chunk_length=record_length, message_index_offsets=index_offsets, message_index_length=len(indexes),
            compression=self._compression, compressed_size=len(packed), uncompressed_size=size))
        if self._start_time is None or self._chunk_start < self._start_time:
            self._start_time = self._chunk_start
        self._end_time = max(self._end_time, self._chunk_end)
        self._pos = 0
        self._index = {}

    def flush(self) -> None:
        """Write the chunk in progress and push everything to the OS (a later SIGKILL loses none of it)."""
        self._finish_chunk()
        self._stream.flush()

    # -- the summary ----------------------------------------------------------------------------
    def finish(self) -> None:
        """The last chunk, DataEnd, the summary, the footer and the closing magic (the stream stays open)."""
        self._finish_chunk()
        DataEnd(data_section_crc=0).write(self._rb)
        self._write_records()
        summary_start = self._offset
        rb = self._rb
        offsets = []
        stats = Statistics(message_count=sum(self._counts.values()), schema_count=len(self._schemas),
                           channel_count=len(self._channels), attachment_count=0,
                           metadata_count=len(self._metadata_indexes), chunk_count=len(self._chunk_indexes),
                           message_start_time=self._start_time or 0, message_end_time=self._end_time,
                           channel_message_counts=dict(self._counts))
        groups = ((Opcode.SCHEMA, self._schemas), (Opcode.CHANNEL, self._channels), (Opcode.STATISTICS, [stats]),
                  (Opcode.CHUNK_INDEX, self._chunk_indexes), (Opcode.METADATA_INDEX, self._metadata_indexes))
        for opcode, records in groups:
            if not records:
                continue
            start = rb.count
            for r in records:
                r.write(rb)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=rb.count - start))
        summary_offset_start = summary_start + rb.count
        for o in offsets:
            o.write(rb)
        summary = rb.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start), crc)
        self._write(summary)
        Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc).write(rb)
        self._write_records()
        self._write(MCAP0_MAGIC)
