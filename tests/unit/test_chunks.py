"""The MCAP bytes ``logs.chunks`` builds itself, read back with the ``mcap`` library.

Each record builder gives, byte for byte, what mcap's own record classes write; a file of
those records (and one written through :class:`ChunkBuilder`, mcap's ``Writer`` writing the
header and the summary) reads back through mcap's streaming and seeking readers, its chunk
indexes and message indexes pointing at the records they name.
"""

from __future__ import annotations

import io
import zlib

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.reader import make_reader
from mcap.records import (
    Channel,
    Chunk,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Message,
    MessageIndex,
    Schema,
)
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from logs import schemas
from logs.chunks import (
    MAGIC,
    MESSAGE_HEADER_BYTES,
    OP_CHUNK,
    OP_MESSAGE_INDEX,
    ChunkBuilder,
    MessageBlock,
    channel_record,
    chunk_record,
    message_header,
    message_index_record,
    schema_record,
)


def _mcap_bytes(*records: McapRecord) -> bytes:
    """What mcap's own record classes write for ``records``."""
    builder = RecordBuilder()
    for record in records:
        record.write(builder)
    return bytes(builder.end())


def test_each_record_is_what_mcap_writes() -> None:
    schema = schema_record(3, "hytrack.X", "jsonschema", b'{"type": "object"}')
    assert schema == _mcap_bytes(
        Schema(id=3, name="hytrack.X", encoding="jsonschema", data=b'{"type": "object"}')
    )
    channel = channel_record(7, 3, "/x", "json")
    assert channel == _mcap_bytes(Channel(7, "/x", "json", {}, 3))
    data = b'{"a": 1}'
    message = message_header(7, 42, 1_500_000_000, len(data)) + data
    assert len(message) == MESSAGE_HEADER_BYTES + len(data)
    assert message == _mcap_bytes(Message(7, 1_500_000_000, data, 1_500_000_000, 42))
    records = schema + channel + message
    for compression, stored in ((b"", records), (b"zstd", zstandard.compress(records))):
        chunk = chunk_record(1_500_000_000, 1_500_000_000, records, compression, stored)
        expected = Chunk(
            compression=compression.decode(),
            data=stored,
            message_end_time=1_500_000_000,
            message_start_time=1_500_000_000,
            uncompressed_crc=zlib.crc32(records),
            uncompressed_size=len(records),
        )
        assert chunk == _mcap_bytes(expected)
    entries = [1_500_000_000, len(schema + channel), 1_600_000_000, 99]
    index = message_index_record(7, entries)
    assert index == _mcap_bytes(MessageIndex(7, [(1_500_000_000, len(schema + channel)),
                                                 (1_600_000_000, 99)]))  # fmt: skip


def test_a_file_of_our_records_reads_back_through_mcaps_stream_reader() -> None:
    """Header and footer from mcap, every record between them ours: mcap reads them all
    (CRCs checked), and its message iterator gives back what was written."""
    data = [b'{"k": %d}' % k for k in range(5)]
    messages = b"".join(message_header(1, k + 1, 1_000 * k, len(d)) + d for k, d in enumerate(data))
    first = schema_record(1, "s", "jsonschema", b"{}") + channel_record(1, 1, "/t", "json")
    records = first + messages
    body = (
        _mcap_bytes(Header("", "test"))
        + chunk_record(0, 4_000, records, b"zstd", zstandard.compress(records))
        + schema_record(1, "s", "jsonschema", b"{}")  # the same records outside a chunk, too
        + channel_record(2, 1, "/u", "json")
        + message_header(2, 1, 5_000, 2)
        + b"{}"
        + _mcap_bytes(DataEnd(0), Footer(0, 0, 0))
    )
    stream = io.BytesIO(MAGIC + body + MAGIC)
    read = list(StreamReader(stream, validate_crcs=True).records)
    kinds = [type(r).__name__ for r in read]
    assert kinds[:2] == ["Header", "Schema"] and kinds[-2:] == ["DataEnd", "Footer"]
    got = [(r.channel_id, r.sequence, r.log_time, r.publish_time, r.data)
           for r in read if isinstance(r, Message)]  # fmt: skip
    assert got == [(1, k + 1, 1_000 * k, 1_000 * k, d) for k, d in enumerate(data)] + [
        (2, 1, 5_000, 5_000, b"{}")
    ]
    channels = {r.id: (r.topic, r.message_encoding, r.schema_id) for r in read
                if isinstance(r, Channel)}  # fmt: skip
    assert channels == {1: ("/t", "json", 1), 2: ("/u", "json", 1)}


def _write_file(chunk_size: int) -> tuple[bytes, list[tuple[str, int, int, bytes]]]:
    """A file written through ChunkBuilder: ``add``, ``add_many`` and ``add_block`` (a
    :class:`MessageBlock` of CDR records), over many chunks; and what was written, in order:
    ``(topic, sequence, log time, data)``."""
    stream = io.BytesIO()
    writer = Writer(stream, compression=CompressionType.ZSTD)
    writer.start(profile="", library="test")
    ids, first = {}, []
    for topic in (schemas.TRACKER, schemas.COMMAND, schemas.LINK_EVENT):
        spec = schemas.TOPICS[topic]
        sid = writer.register_schema(spec.schema_name, spec.schema_encoding, spec.schema_bytes)
        cid = ids[topic] = writer.register_channel(topic, spec.message_encoding, sid)
        first.append(schema_record(sid, spec.schema_name, spec.schema_encoding, spec.schema_bytes))
        first.append(channel_record(cid, sid, topic, spec.message_encoding))
    chunks = ChunkBuilder(writer, stream, chunk_size, first_records=b"".join(first))
    written: list[tuple[str, int, int, bytes]] = []
    sequence = dict.fromkeys(ids.values(), 0)
    link = ids[schemas.LINK_EVENT]
    for k in range(50):
        data = b'{"event": "e%d"}' % k
        sequence[link] += 1
        chunks.add(link, 1_000_000 * k, data, sequence[link])
        written.append((schemas.LINK_EVENT, sequence[link], 1_000_000 * k, data))
        pair = [(link, b'{"event": "a"}'), (link, b'{"event": "b"}')]
        chunks.add_many(1_000_000 * k + 1, pair, sequence)
        written += [(schemas.LINK_EVENT, sequence[link] - 1 + j, 1_000_000 * k + 1, d)
                    for j, (_, d) in enumerate(pair)]  # fmt: skip
    layouts = [(ids[t], schemas.TOPICS[t].layout) for t in (schemas.TRACKER, schemas.COMMAND)]
    block = MessageBlock(layouts)
    n = 40
    t_ns = 100_000_000 + 4_000_000 * np.arange(n, dtype=np.int64)
    rng = np.random.default_rng(1)
    values = [rng.uniform(-1, 1, (n, layout.width)) for _, layout in layouts]
    rows = block.build(t_ns, [1, 1], values)
    data = rows.tobytes()
    size = block.itemsize
    offset = (np.arange(n)[:, None] * size + np.array(block.part_offsets)).ravel()
    channel = np.tile([cid for cid, _ in layouts], n)
    chunks.add_block(data, channel, np.repeat(t_ns, 2), offset, (np.arange(n) + 1) * size)
    for i in range(n):
        for j, (_, layout) in enumerate(layouts):
            at = i * size + block.part_offsets[j]
            payload = data[at + MESSAGE_HEADER_BYTES : at + MESSAGE_HEADER_BYTES + layout.size]
            topic = schemas.TRACKER if j == 0 else schemas.COMMAND
            written.append((topic, i + 1, int(t_ns[i]), payload))
    chunks.finalize()
    writer.finish()
    return stream.getvalue(), written


def test_chunk_builder_files_read_back_with_their_summary_and_indexes() -> None:
    raw, written = _write_file(chunk_size=2048)
    reader = make_reader(io.BytesIO(raw))
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    stats = summary.statistics
    assert stats.message_count == len(written) and stats.chunk_count == len(summary.chunk_indexes)
    assert stats.chunk_count > 5
    by_topic: dict[str, int] = {}
    for topic, *_ in written:
        by_topic[topic] = by_topic.get(topic, 0) + 1
    counts = {summary.channels[c].topic: n for c, n in stats.channel_message_counts.items()}
    assert counts == by_topic
    assert stats.message_start_time == min(t for _, _, t, _ in written)
    assert stats.message_end_time == max(t for _, _, t, _ in written)
    got = [(ch.topic, m.sequence, m.log_time, bytes(m.data))
           for _, ch, m in reader.iter_messages(log_time_order=False)]  # fmt: skip
    assert got == written
    # the chunk indexes point at the chunks, their message index offsets at the indexes,
    # and each index entry at a Message record of its channel and time in its chunk
    indexed = 0
    for ci in summary.chunk_indexes:
        assert raw[ci.chunk_start_offset] == OP_CHUNK
        chunk = _record_at(raw, ci.chunk_start_offset)
        assert isinstance(chunk, Chunk)
        assert (chunk.message_start_time, chunk.message_end_time) == (
            ci.message_start_time, ci.message_end_time,
        )  # fmt: skip
        assert ci.compressed_size == len(chunk.data) and chunk.compression == ci.compression
        inside = breakup_chunk(chunk, validate_crc=True)  # mcap's own reading of the chunk
        records = chunk.data
        if chunk.compression == "zstd":
            records = zstandard.ZstdDecompressor().decompress(
                records, max_output_size=chunk.uncompressed_size
            )
        assert ci.uncompressed_size == len(records)
        messages = [r for r in inside if isinstance(r, Message)]
        for cid, at in ci.message_index_offsets.items():
            assert raw[at] == OP_MESSAGE_INDEX
            index = _record_at(raw, at)
            assert isinstance(index, MessageIndex) and index.channel_id == cid
            assert len(index.records) == sum(m.channel_id == cid for m in messages)
            for t, offset in index.records:
                message = _record_at(records, offset)
                assert isinstance(message, Message)
                assert (message.channel_id, message.log_time) == (cid, t)
                indexed += 1
    assert indexed == len(written)


def _record_at(data: bytes, at: int) -> McapRecord:
    """The record that starts at byte ``at`` of ``data``, as mcap's streaming reader reads it."""
    reader = StreamReader(io.BytesIO(data[at:]), skip_magic=True, emit_chunks=True)
    return next(iter(reader.records))
