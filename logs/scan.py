"""Stream a hytrack MCAP log chunk by chunk, in constant memory, complete or truncated.

:func:`scan` walks the file's records in file order (the way a crashed log must be read: a
file without footer has no index), decompresses one chunk at a time and yields its messages
as :class:`Batch` es, one per topic: the log times and, for a CDR topic, one numpy
structured array of the whole batch (decoded without a Python loop over fields, see
:mod:`logs.cdr`); for a JSON topic the decoded dicts. Chunks that end before ``start_ns`` or
begin after ``end_ns`` are skipped without being decompressed (their headers carry their
time span), so a ``--from/--to`` window reads only its own chunks.

Reading stops at the first incomplete or corrupt record; :class:`ScanResult` then says the file
is truncated and why. Summary-section records after ``DataEnd`` are not read.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import orjson
import zstandard

from base.errors import HytrackError
from logs import schemas
from logs.chunks import (
    MAGIC,
    OP_ATTACHMENT,
    OP_CHANNEL,
    OP_CHUNK,
    OP_DATA_END,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE,
    OP_METADATA,
    OP_SCHEMA,
    RECORD_HEAD,
)

__all__ = ["Batch", "ScanResult", "scan"]

_MESSAGE_CHANNEL = struct.Struct("<H")
_CHUNK_HEAD = struct.Struct("<QQQI")
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_MESSAGE_DATA_AT = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel, sequence, log, publish time


class ScanError(HytrackError):
    """The file cannot be read at all (missing, not MCAP, no header)."""


@dataclass
class Batch:
    """Messages of one topic from one chunk (or one unchunked record), in file order.

    ``log_time_ns``, ``publish_time_ns``, ``sequence``: int64 arrays; ``values``: a numpy
    structured array (CDR topics, fields named as in the schema) or a list of dicts (JSON).
    ``file_index``: each message's position among all messages of the file.
    """

    topic: str
    log_time_ns: np.ndarray
    publish_time_ns: np.ndarray
    sequence: np.ndarray
    values: Any
    file_index: np.ndarray

    def __len__(self) -> int:
        return len(self.log_time_ns)

    def select(self, keep: np.ndarray) -> Batch:
        idx = np.flatnonzero(keep)
        values = (
            self.values[idx]
            if isinstance(self.values, np.ndarray)
            else [self.values[i] for i in idx.tolist()]
        )
        return Batch(self.topic, self.log_time_ns[idx], self.publish_time_ns[idx],
                     self.sequence[idx], values, self.file_index[idx])  # fmt: skip


@dataclass
class ScanResult:
    """What the scan found besides the messages (filled in as it goes)."""

    library: str = ""
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    topics: dict[str, str] = field(default_factory=dict)
    """Every channel's topic and its schema name (also the channels without messages)."""
    truncated: bool = False
    stop_reason: str | None = None
    messages: int = 0
    chunk_span_ns: tuple[int, int] | None = None
    """Earliest start and latest end of the complete chunks' message times [ns]."""


@dataclass
class _Channel:
    topic: str
    encoding: str
    layout: Any  # CdrLayout | None


def _string(buf: bytes | memoryview, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    return bytes(buf[pos + 4 : pos + 4 + n]).decode(), pos + 4 + n


def _bytes(buf: bytes | memoryview, pos: int, size_struct: struct.Struct) -> tuple[bytes, int]:
    (n,) = size_struct.unpack_from(buf, pos)
    start = pos + size_struct.size
    return bytes(buf[start : start + n]), start + n


class _Scanner:
    def __init__(
        self,
        result: ScanResult,
        topics: set[str] | None,
        values_of: frozenset[str] | None = None,
    ) -> None:
        self.result = result
        self.wanted = topics
        self.values_of = values_of
        """The JSON topics whose messages are decoded (None: all); the others' batches hold
        their times and no values."""
        self.schemas: dict[int, str] = {}
        self.channels: dict[int, _Channel] = {}
        self.decompressor = zstandard.ZstdDecompressor()
        self.file_index = 0

    def schema(self, body: bytes | memoryview) -> None:
        (sid,) = _U16.unpack_from(body, 0)
        name, _ = _string(body, 2)
        self.schemas[sid] = name

    def channel(self, body: bytes | memoryview) -> None:
        (cid, sid) = struct.unpack_from("<HH", body, 0)
        topic, pos = _string(body, 4)
        encoding, _ = _string(body, pos)
        spec = schemas.TOPICS.get(topic)
        layout = (
            spec.layout if spec is not None and encoding == schemas.CDR_MESSAGE_ENCODING else None
        )
        if encoding == schemas.CDR_MESSAGE_ENCODING and layout is None:
            raise ValueError(f"topic {topic}: CDR messages of an unknown type")
        self.channels[cid] = _Channel(topic, encoding, layout)
        self.result.topics.setdefault(topic, self.schemas.get(sid, ""))

    def messages(self, buf: bytes, starts_by_channel: dict[int, list[int]]) -> list[Batch]:
        """The batches of the messages whose records start at the given offsets of ``buf``."""
        out: list[Batch] = []
        if not starts_by_channel:
            return out
        raw = np.frombuffer(buf, dtype=np.uint8)
        every = np.sort(
            np.concatenate([np.asarray(v, np.int64) for v in starts_by_channel.values()])
        )
        base = self.file_index
        self.file_index += len(every)
        for cid, starts in starts_by_channel.items():
            channel = self.channels.get(cid)
            index = base + np.searchsorted(every, np.asarray(starts, np.int64))
            if channel is None or (self.wanted is not None and channel.topic not in self.wanted):
                continue
            if channel.layout is not None:
                size = channel.layout.size
                # sequence, log and publish time and the payload of each record, joined: one
                # structured array (the records of a channel are all the same size)
                joined = b"".join([buf[s + 11 : s + _MESSAGE_DATA_AT + size] for s in starts])
                if len(joined) != len(starts) * (20 + size):
                    raise ValueError(f"{channel.topic}: a CDR message of the wrong size")
                rows = np.frombuffer(joined, dtype=_record_dtype(channel.layout))
                seq = rows["sequence"].astype(np.int64)
                log_t = rows["log_time"].astype(np.int64)
                pub_t = rows["publish_time"].astype(np.int64)
                values = rows["message"]
            else:
                at = np.asarray(starts, dtype=np.int64)
                seq = _gather(raw, at + 11, "<u4").astype(np.int64)
                log_t = _gather(raw, at + 15, "<u8").astype(np.int64)
                pub_t = _gather(raw, at + 23, "<u8").astype(np.int64)
                values = []
                skip = self.values_of is not None and channel.topic not in self.values_of
                for s in () if skip else starts:
                    (length,) = _U64.unpack_from(buf, s + 1)
                    values.append(orjson.loads(buf[s + _MESSAGE_DATA_AT : s + 9 + length]))
            out.append(Batch(channel.topic, log_t, pub_t, seq, values, index))
        return out

    def records(self, buf: bytes, limit: int) -> dict[int, list[int]]:
        """Walk the records of a chunk: schemas and channels taken, messages' offsets listed."""
        starts: dict[int, list[int]] = {}
        pos = 0
        while pos < limit:
            op, length = RECORD_HEAD.unpack_from(buf, pos)
            if op == OP_MESSAGE:
                (cid,) = _MESSAGE_CHANNEL.unpack_from(buf, pos + 9)
                lst = starts.get(cid)
                if lst is None:
                    starts[cid] = [pos]
                else:
                    lst.append(pos)
            elif op == OP_SCHEMA:
                self.schema(memoryview(buf)[pos + 9 : pos + 9 + length])
            elif op == OP_CHANNEL:
                self.channel(memoryview(buf)[pos + 9 : pos + 9 + length])
            pos += 9 + length
            if pos > limit:
                raise ValueError("a record runs past the end of its chunk")
        return starts


_RECORD_DTYPES: dict[int, np.dtype] = {}


def _record_dtype(layout: Any) -> np.dtype:
    """A Message record from its sequence on, for a CDR layout: ``sequence`` (u4),
    ``log_time``, ``publish_time`` (u8) and ``message`` (the layout's dtype)."""
    key = id(layout)
    dt = _RECORD_DTYPES.get(key)
    if dt is None:
        dt = _RECORD_DTYPES[key] = np.dtype(
            {
                "names": ["sequence", "log_time", "publish_time", "message"],
                "formats": ["<u4", "<u8", "<u8", layout.dtype],
                "offsets": [0, 4, 12, 20],
                "itemsize": 20 + layout.size,
            }
        )
    return dt


def _gather(raw: np.ndarray, offsets: np.ndarray, dtype: Any) -> np.ndarray:
    """The values of ``dtype`` at byte ``offsets`` of ``raw``, as one array."""
    dt = np.dtype(dtype)
    rows = raw[offsets[:, None] + np.arange(dt.itemsize)]
    return rows.view(dt).reshape(len(offsets))


def scan(
    path: str | os.PathLike[str],
    result: ScanResult,
    *,
    topics: set[str] | None = None,
    start_ns: int | None = None,
    end_ns: int | None = None,
) -> Iterator[Batch]:
    """Yield the batches of the log's messages (module docstring); fills ``result``.

    ``topics``: only these topics' messages are decoded (None: all). ``start_ns``/``end_ns``:
    only messages with ``start_ns <= log_time <= end_ns``.

    Raises :class:`ScanError` for a file that is missing or not MCAP.
    """
    p = Path(path)
    try:
        stream = open(p, "rb")  # noqa: SIM115 (closed below)
    except FileNotFoundError:
        raise ScanError(f"no such file: {p}") from None
    except IsADirectoryError:
        raise ScanError(f"is a directory, not an MCAP file: {p}") from None
    except OSError as e:
        raise ScanError(f"cannot open {p}: {e.strerror or e}") from None
    with stream:
        yield from _scan(stream, p, result, topics, start_ns, end_ns)


def _read(stream: BinaryIO, n: int) -> bytes:
    data = stream.read(n)
    if len(data) != n:
        raise EOFError
    return data


def _scan(
    stream: BinaryIO,
    path: Path,
    result: ScanResult,
    topics: set[str] | None,
    start_ns: int | None,
    end_ns: int | None,
) -> Iterator[Batch]:
    if stream.read(len(MAGIC)) != MAGIC:
        raise ScanError(f"not an MCAP file: {path} (bad magic)")
    scanner = _Scanner(result, topics)
    header_seen = footer_seen = False
    lo = -1 if start_ns is None else start_ns
    hi = 2**64 if end_ns is None else end_ns

    def windowed(batches: list[Batch]) -> Iterator[Batch]:
        for b in batches:
            result.messages += len(b)
            if start_ns is not None or end_ns is not None:
                b = b.select((b.log_time_ns >= lo) & (b.log_time_ns <= hi))
            if len(b):
                yield b

    record_start = stream.tell()
    try:
        while True:
            record_start = stream.tell()
            head = stream.read(9)
            if len(head) != 9:
                raise EOFError
            op, length = RECORD_HEAD.unpack(head)
            if op == OP_CHUNK:
                fixed = _read(stream, _CHUNK_HEAD.size)
                t0, t1, size, crc = _CHUNK_HEAD.unpack(fixed)
                compression_n = _U32.unpack(_read(stream, 4))[0]
                compression = _read(stream, compression_n).decode()
                records_n = _U64.unpack(_read(stream, 8))[0]
                if stream.seek(0, os.SEEK_CUR) + records_n <= os.fstat(stream.fileno()).st_size:
                    span = result.chunk_span_ns
                    result.chunk_span_ns = (
                        (t0, t1) if span is None else (min(span[0], t0), max(span[1], t1))
                    )
                # the first chunk holds the channels (hytrack registers them all before any
                # message): it is always read
                if (t1 < lo or t0 > hi) and scanner.channels:
                    rest = length - _CHUNK_HEAD.size - 4 - compression_n - 8
                    stream.seek(rest, os.SEEK_CUR)
                    continue
                data = _read(stream, records_n)
                rest = length - _CHUNK_HEAD.size - 4 - compression_n - 8 - records_n
                if rest:
                    _read(stream, rest)
                if compression == "zstd":
                    buf = scanner.decompressor.decompress(data, max_output_size=size)
                elif compression == "":
                    buf = data
                else:
                    raise ValueError(f"unsupported chunk compression {compression!r}")
                if len(buf) != size:
                    raise ValueError("chunk shorter than its stated size")
                if crc and zlib.crc32(buf) != crc:
                    raise ValueError("chunk CRC mismatch")
                starts = scanner.records(buf, len(buf))
                yield from windowed(scanner.messages(buf, starts))
                continue
            body = _read(stream, length)
            if op == OP_MESSAGE:
                whole = head + body
                yield from windowed(scanner.messages(whole, scanner.records(whole, len(whole))))
            elif op == OP_SCHEMA:
                scanner.schema(body)
            elif op == OP_CHANNEL:
                scanner.channel(body)
            elif op == OP_HEADER:
                header_seen = True
                _profile, pos = _string(body, 0)
                result.library, _ = _string(body, pos)
            elif op == OP_METADATA:
                name, pos = _string(body, 0)
                (n,) = _U32.unpack_from(body, pos)
                pos += 4
                end = pos + n
                meta: dict[str, str] = {}
                while pos < end:
                    key, pos = _string(body, pos)
                    meta[key], pos = _string(body, pos)
                result.metadata[name] = meta
            elif op == OP_ATTACHMENT:
                pos = 16
                name, pos = _string(body, pos)
                _media, pos = _string(body, pos)
                data, _ = _bytes(body, pos, _U64)
                result.attachments[name] = data
            elif op == OP_DATA_END:
                footer_seen = _has_footer(stream)
                break
            elif op == OP_FOOTER:
                footer_seen = True
                break
    except EOFError:
        at_end = record_start >= os.fstat(stream.fileno()).st_size
        result.stop_reason = (
            "no footer (the writer did not finish the file)"
            if at_end
            else "file ends inside a record (the writer did not finish the file)"
        )
    except (ValueError, struct.error, UnicodeDecodeError, zstandard.ZstdError) as e:
        result.stop_reason = f"corrupt record: {type(e).__name__}: {e}"
    if not header_seen:
        raise ScanError(f"not a readable MCAP file (no header): {path}")
    if result.stop_reason is None and not footer_seen:
        result.stop_reason = "no footer (the writer did not finish the file)"
    result.truncated = result.stop_reason is not None


def _has_footer(stream: BinaryIO) -> bool:
    """After DataEnd: a footer record and the closing magic at the end of the file."""
    size = os.fstat(stream.fileno()).st_size
    if size < 37 + len(MAGIC):
        return False
    stream.seek(size - 37)
    tail = stream.read(37)
    return tail[0] == OP_FOOTER and tail[-8:] == MAGIC
