"""The MCAP bytes hytrack builds itself, all in this module: records appended in one
``struct.pack``, chunks indexed.

mcap's Python ``Writer`` spends 5-7 us per message building records and statistics field by
field, and again per message when it writes the message index (two ``write8`` calls each). A
controller step logs four to seven messages, and the run's log is written while the pair
flies, on the same two CPUs. So the records of the data section are built here: the Schema and
Channel records (:func:`schema_record`, :func:`channel_record`), Message records
(:data:`MESSAGE_HEADER`, :func:`message_header`; many at once as numpy rows:
:class:`MessageBlock`), the Chunk record (:func:`chunk_record`) and the Message Index records
(:func:`message_index_record`). :class:`ChunkBuilder` appends Message records to a
``bytearray`` and their ``(log_time, offset)`` to a flat list per channel; when the chunk is
full (or flushed) it compresses it, writes the Chunk record and one Message Index record per
channel, and hands mcap's ``Writer`` the chunk index and the statistics, so
``Writer.finish()`` writes the summary section (schemas, channels, statistics, chunk, metadata
and attachment indexes) and the footer as it always does. The header, metadata and attachment
records are mcap's. :mod:`logs.scan` reads the records with the opcodes and the magic defined
here.

The first chunk starts with the Schema and Channel records of every topic, so a reader that
streams the file (a crashed one has no summary) knows every channel before its messages.

Record layouts: MCAP specification, "Records". This module reaches into
``mcap.writer.Writer``'s private state (mcap 1.6: the chunk index list, the statistics record
and the record buffer's flush); :func:`check_writer` refuses to start when they are not there.
``tests/unit/test_chunks.py`` reads what it builds back with mcap's own readers.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, BinaryIO

import numpy as np
import zstandard
from mcap.records import ChunkIndex

if TYPE_CHECKING:
    from mcap.writer import Writer

__all__ = [
    "MAGIC",
    "MESSAGE_HEADER",
    "ChunkBuilder",
    "MessageBlock",
    "channel_record",
    "check_writer",
    "chunk_record",
    "message_header",
    "message_index_record",
    "schema_record",
]

MAGIC = b"\x89MCAP0\r\n"
"""The magic at the start and at the end of an MCAP file."""
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = (
    0x01,
    0x02,
    0x03,
    0x04,
    0x05,
    0x06,
)
OP_MESSAGE_INDEX, OP_ATTACHMENT, OP_METADATA, OP_DATA_END = 0x07, 0x09, 0x0C, 0x0F
"""Record opcodes (MCAP specification, "Records")."""
RECORD_HEAD = struct.Struct("<BQ")
"""Every record's start: opcode, length of the rest."""
MESSAGE_HEADER = struct.Struct("<BQHIQQ")
"""Message record header: opcode 0x05, length (22 + the data's), channel, sequence, log time,
publish time."""
MESSAGE_HEADER_BYTES = MESSAGE_HEADER.size
_HEADER_FIELDS = (  # MESSAGE_HEADER's fields as a numpy structured type: (name, type, offset)
    ("op", "u1", 0), ("length", "<u8", 1), ("channel", "<u2", 9), ("sequence", "<u4", 11),
    ("log_time", "<u8", 15), ("publish_time", "<u8", 23),
)  # fmt: skip
_CHUNK_HEAD = struct.Struct("<BQQQQI")
"""Chunk record up to its compression: opcode 0x06, length, start, end, size, CRC."""
_INDEX_HEAD = struct.Struct("<BQHI")
"""Message Index record header: opcode 0x07, length, channel, byte length of the entries."""
ZSTD_LEVEL = 1
"""zstd level of the chunks: on hytrack's float64 messages level 1 compresses as well as
mcap's default 3 (1.77:1 against 1.74:1) at 2.5 times the speed (measured on a pair log)."""


def _string(text: str) -> bytes:
    data = text.encode()
    return struct.pack("<I", len(data)) + data


def schema_record(schema_id: int, name: str, encoding: str, data: bytes) -> bytes:
    """A Schema record."""
    body = struct.pack("<H", schema_id) + _string(name) + _string(encoding)
    body += struct.pack("<I", len(data)) + data
    return RECORD_HEAD.pack(OP_SCHEMA, len(body)) + body


def channel_record(channel_id: int, schema_id: int, topic: str, encoding: str) -> bytes:
    """A Channel record without channel metadata."""
    body = struct.pack("<HH", channel_id, schema_id) + _string(topic) + _string(encoding)
    body += struct.pack("<I", 0)
    return RECORD_HEAD.pack(OP_CHANNEL, len(body)) + body


def message_header(channel_id: int, sequence: int, t_ns: int, size: int) -> bytes:
    """The header of a Message record of ``size`` bytes of data at log time = publish time =
    ``t_ns``: the record is this and the data."""
    return MESSAGE_HEADER.pack(OP_MESSAGE, 22 + size, channel_id, sequence, t_ns, t_ns)


def chunk_record(start: int, end: int, data: bytes, compression: bytes, compressed: bytes) -> bytes:
    """A Chunk record of the records ``data`` (message times ``start`` .. ``end`` [ns]),
    stored as ``compressed`` (``compression``: ``b"zstd"``, or ``b""`` with ``compressed``
    the records as they are)."""
    length = 8 + 8 + 8 + 4 + 4 + len(compression) + 8 + len(compressed)
    head = _CHUNK_HEAD.pack(OP_CHUNK, length, start, end, len(data), zlib.crc32(data))
    return b"".join(
        (
            head,
            struct.pack("<I", len(compression)),
            compression,
            struct.pack("<Q", len(compressed)),
            compressed,
        )
    )


def message_index_record(channel_id: int, entries: Sequence[int]) -> bytes:
    """A Message Index record of one channel: ``entries`` flat, ``(log_time, offset)`` of each
    of its messages in the chunk's records."""
    n = len(entries)
    head = _INDEX_HEAD.pack(OP_MESSAGE_INDEX, 2 + 4 + 8 * n, channel_id, 8 * n)
    return head + struct.pack(f"<{n}Q", *entries)


def _private(writer: Writer, name: str) -> Any:
    return getattr(writer, f"_Writer__{name}")


def check_writer(writer: Writer) -> None:
    """Raise ``RuntimeError`` if this mcap ``Writer`` lacks the state :class:`ChunkBuilder`
    hands its chunks to (another mcap release)."""
    for name in ("chunk_indices", "statistics", "flush", "stream"):
        if not hasattr(writer, f"_Writer__{name}"):
            raise RuntimeError(f"mcap Writer without _Writer__{name}: unsupported mcap release")


class ChunkBuilder:
    """Messages appended to the open chunk, written out by :meth:`finalize`.

    Parameters
    ----------
    writer
        The started mcap ``Writer`` (header, metadata and attachments written by it); it
        finishes the file.
    stream
        The file ``writer`` writes to.
    chunk_size
        Uncompressed bytes after which the chunk is written.
    first_records
        Records that open the first chunk (the schemas and channels).
    on_chunk
        Called with each written chunk's uncompressed bytes and the offsets of its messages
        per channel (what the statistics of the run are computed from).
    """

    def __init__(
        self,
        writer: Writer,
        stream: BinaryIO,
        chunk_size: int,
        first_records: bytes = b"",
        on_chunk: Callable[[bytes, dict[int, list[int]]], None] | None = None,
    ) -> None:
        check_writer(writer)
        self._writer = writer
        self._stream = stream
        self.chunk_size = chunk_size
        self._compressor = zstandard.ZstdCompressor(level=ZSTD_LEVEL)
        self._on_chunk = on_chunk
        self._chunk_indices: list[ChunkIndex] = _private(writer, "chunk_indices")
        self._statistics = _private(writer, "statistics")
        self._flush_records: Callable[[], None] = _private(writer, "flush")
        self.buffer = bytearray(first_records)
        self.index: dict[int, list[int]] = {}
        self.count = 0
        self.start = 2**64 - 1
        self.end = 0
        self._pending_first = bool(first_records)

    def add(self, channel_id: int, t_ns: int, data: bytes, sequence: int) -> None:
        """Append one message (log time = publish time = ``t_ns``)."""
        buffer = self.buffer
        entries = self.index.get(channel_id)
        if entries is None:
            entries = self.index[channel_id] = []
        entries += (t_ns, len(buffer))
        buffer += MESSAGE_HEADER.pack(OP_MESSAGE, 22 + len(data), channel_id, sequence, t_ns, t_ns)
        buffer += data
        self.count += 1
        if t_ns < self.start:
            self.start = t_ns
        if t_ns > self.end:
            self.end = t_ns
        if len(buffer) >= self.chunk_size:
            self.finalize()

    def add_many(
        self, t_ns: int, messages: Sequence[tuple[int, bytes]], sequence: dict[int, int]
    ) -> None:
        """:meth:`add` of several messages at one log time; ``sequence`` holds each channel's
        last sequence number and is advanced."""
        buffer = self.buffer
        index = self.index
        pack, op = MESSAGE_HEADER.pack, OP_MESSAGE
        for channel_id, data in messages:
            seq = sequence[channel_id] + 1
            sequence[channel_id] = seq
            entries = index.get(channel_id)
            if entries is None:
                entries = index[channel_id] = []
            entries += (t_ns, len(buffer))
            buffer += pack(op, 22 + len(data), channel_id, seq, t_ns, t_ns)
            buffer += data
        self.count += len(messages)
        if t_ns < self.start:
            self.start = t_ns
        if t_ns > self.end:
            self.end = t_ns
        if len(buffer) >= self.chunk_size:
            self.finalize()

    def add_block(
        self,
        data: bytes,
        channel: np.ndarray,
        t_ns: np.ndarray,
        offset: np.ndarray,
        unit_ends: np.ndarray,
    ) -> None:
        """Append ``data``, whole Message records already built, as :meth:`add_many` calls
        in a row would: message ``i`` of channel ``channel[i]`` at log time ``t_ns[i]``
        starts at ``offset[i]`` of ``data`` (increasing); ``unit_ends`` (increasing, the last
        ``len(data)``) are where each of those calls would have ended, the only places the
        chunk is closed when it is full. Sequence numbers are the caller's (in ``data``)."""
        pos, total = 0, len(data)
        view = memoryview(data)
        while pos < total:
            room = self.chunk_size - len(self.buffer)
            i = int(np.searchsorted(unit_ends, pos + room, "left"))
            full = i < len(unit_ends)
            cut = int(unit_ends[i]) if full else total
            lo, hi = np.searchsorted(offset, (pos, cut), "left").tolist()
            base = len(self.buffer) - pos
            if hi > lo:
                ch, t, off = channel[lo:hi], t_ns[lo:hi], offset[lo:hi] + base
                ids, first = np.unique(ch, return_index=True)
                index = self.index
                for cid in ids[np.argsort(first)].tolist():  # in order of first appearance
                    keep = ch == cid
                    entries = index.get(cid)
                    if entries is None:
                        entries = index[cid] = []
                    entries += np.column_stack((t[keep], off[keep])).ravel().tolist()
                self.count += hi - lo
                start, end = int(t.min()), int(t.max())
                if start < self.start:
                    self.start = start
                if end > self.end:
                    self.end = end
            self.buffer += view[pos:cut]
            pos = cut
            if full:
                self.finalize()

    def finalize(self) -> None:
        """Write the open chunk (if it holds anything) and its message indexes."""
        if not self.count and not self._pending_first:
            return
        data = bytes(self.buffer)
        compressed = self._compressor.compress(data)
        compression = b"zstd"
        if len(compressed) >= len(data):  # a few bytes (a flush in a quiet second): kept raw
            compressed, compression = data, b""
        start, end = (self.start, self.end) if self.count else (0, 0)
        record = chunk_record(start, end, data, compression, compressed)
        self._flush_records()  # whatever mcap's writer buffered goes first
        stream = self._stream
        chunk_at = stream.tell()
        stream.write(record)
        index_at = chunk_at + len(record)
        offsets: dict[int, int] = {}
        parts = []
        pos = index_at
        for channel_id, entries in self.index.items():
            part = message_index_record(channel_id, entries)
            offsets[channel_id] = pos
            pos += len(part)
            parts.append(part)
        stream.write(b"".join(parts))
        keep = getattr(stream, "keep", None)  # logs.logstream.LogStream: the chunk is whole
        if keep is not None:
            keep(end if self.count else None)
        self._chunk_indices.append(
            ChunkIndex(
                message_start_time=start,
                message_end_time=end,
                chunk_start_offset=chunk_at,
                chunk_length=len(record),
                message_index_offsets=offsets,
                message_index_length=pos - index_at,
                compression=compression.decode(),
                compressed_size=len(compressed),
                uncompressed_size=len(data),
            )
        )
        stats = self._statistics
        stats.chunk_count += 1
        if self.count:
            if stats.message_count == 0:
                stats.message_start_time, stats.message_end_time = start, end
            else:
                stats.message_start_time = min(stats.message_start_time, start)
                stats.message_end_time = max(stats.message_end_time, end)
            stats.message_count += self.count
            for channel_id, entries in self.index.items():
                stats.channel_message_counts[channel_id] += len(entries) // 2
        if self._on_chunk is not None and self.count:
            self._on_chunk(data, {ch: e[1::2] for ch, e in self.index.items()})
        self.buffer = bytearray()
        self.index = {}
        self.count = 0
        self.start, self.end = 2**64 - 1, 0
        self._pending_first = False


class MessageBlock:
    """Whole MCAP Message records of several CDR messages per row (one row per controller
    step, say), built for many rows at once as one numpy structured array: a row is, for each
    part in order, the Message record header (:data:`MESSAGE_HEADER`) and the CDR message of the
    part's layout (:class:`logs.cdr.CdrLayout`: encapsulation, then its fields). ``bytes`` of
    the array are the records, byte for byte what :meth:`ChunkBuilder.add_many` appends for
    the same messages packed one by one (padding zero, as ``struct`` writes it).

    Parameters
    ----------
    parts
        ``(channel id, layout)`` of each message of a row, in the row's order.
    """

    def __init__(self, parts: Sequence[tuple[int, Any]]) -> None:
        names: list[str] = []
        formats: list[Any] = []
        offsets: list[int] = []
        self.part_offsets: list[int] = []
        """Where each part's record starts in a row [bytes]."""
        self._fields: list[list[tuple[str, int, int]]] = []
        at = 0
        for j, (_, layout) in enumerate(parts):
            self.part_offsets.append(at)
            for name, kind, off in _HEADER_FIELDS:
                names.append(f"{j}.{name}")
                formats.append(kind)
                offsets.append(at + off)
            names.append(f"{j}.encapsulation")
            formats.append("V4")
            offsets.append(at + MESSAGE_HEADER_BYTES)
            fields = []
            k = 0
            for f in layout.fields:
                dtype, off = layout.dtype.fields[f.name][:2]
                names.append(f"{j}:{f.name}")
                formats.append(dtype)
                offsets.append(at + MESSAGE_HEADER_BYTES + off)
                fields.append((f"{j}:{f.name}", k, f.count))
                k += f.width
            self._fields.append(fields)
            at += MESSAGE_HEADER_BYTES + layout.size
        self.parts = [(int(cid), layout) for cid, layout in parts]
        self.dtype = np.dtype(
            {"names": names, "formats": formats, "offsets": offsets, "itemsize": at}
        )
        self.itemsize = at

    def build(
        self, t_ns: np.ndarray, sequence: Sequence[int], values: Sequence[np.ndarray]
    ) -> np.ndarray:
        """The rows at log times ``t_ns`` [ns] (also their publish times): part ``j`` with the
        sequence numbers ``sequence[j]``, ``sequence[j] + 1``, ... and its flat values
        ``values[j]`` (one row per message, the layout's values in schema order, arrays spread:
        :meth:`logs.cdr.CdrLayout.flatten`), cast to each field's type as ``struct`` packs them
        (an ``int8``/``int32`` field takes ``int(x)``, a ``bool`` field ``x != 0``)."""
        n = len(t_ns)
        out = np.zeros(n, self.dtype)
        encapsulation = np.frombuffer(b"\x00\x01\x00\x00", "V4")[0]
        for j, (cid, layout) in enumerate(self.parts):
            out[f"{j}.op"] = OP_MESSAGE
            out[f"{j}.length"] = 22 + layout.size
            out[f"{j}.channel"] = cid
            out[f"{j}.sequence"] = np.arange(sequence[j], sequence[j] + n, dtype=np.uint32)
            out[f"{j}.log_time"] = t_ns
            out[f"{j}.publish_time"] = t_ns
            out[f"{j}.encapsulation"] = encapsulation
            v = values[j]
            for name, k, count in self._fields[j]:
                out[name] = v[:, k : k + count] if count else v[:, k]
        return out
