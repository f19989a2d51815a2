"""MCAP logs from the pair's spools, in one streaming pass: a process's log or the run's.

The pair's processes hand their telemetry to a log process (:mod:`logs.logsink`) that
spools the compact records to ``<log>.spool``. This module turns spools into MCAP:

* :class:`SpoolRecords` reads a spool's records, also while it is still being written
  (``follow``: a record not yet complete is left for the next read);
* :class:`RecordLog` writes one record as its MCAP messages: a controller step record (the
  flat floats of :func:`tracking.flat.controller_step`) becomes ``/vehicle/state``,
  ``/reference``, ``/command``, ``/tracker`` with one ``struct.pack`` each (CDR,
  :mod:`logs.cdr`), and the viewing topics (``/vehicle/pose``, ``/reference/pose``, ``/tf``) at
  most every :data:`logs.steplog.VIEW_PERIOD_US` of simulated time;
* :func:`write_log` merges any number of spools by log time into one MCAP file, in constant
  memory (one record of each spool at a time). ``hytrack fly`` runs it in a process while the
  flight goes on (:class:`RunLogWriter`): ``run.mcap`` is written once, flushed every wall
  second, and finished (summary, indexes, the ``hytrack.summary`` statistics) when both
  spools have ended; then the spools are removed.

A spool ends with the log process's end record (``E``); before it, the producer's close record
(``C``) when it closed its log, none when it died (``kill -9``): the log then says so in a
``/log`` error line. A spool without an end record (its log process itself died) is read as
far as it goes once the writer is told the flight is over.

``python -m logs.runlog --recover RUN_DIR`` writes ``RUN_DIR/run.mcap`` from the spools a
killed ``hytrack fly`` left behind.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import pickle
import select
import signal
import struct
import sys
import time
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from operator import itemgetter
from pathlib import Path
from typing import IO, Any

import numpy as np

from base.errors import HytrackError
from base.loop import Command, ReferenceSample, VehicleState
from base.records import RecordLayout
from logs import logsink, schemas, telemetry
from logs.cdr import ENCAPSULATION
from logs.chunks import MESSAGE_HEADER_BYTES, MessageBlock, message_header
from logs.live import LiveServer, LiveServerError
from logs.logstream import LogWriteError
from logs.spool import CUT, END, HEADER, NEARLY_FULL, read_exact, stay_out_of_the_way
from logs.steplog import VIEW_PERIOD_US, view_due
from logs.writer import TelemetryWriter
from tracking import flat
from tracking.core import Diagnostics

__all__ = ["RecordLog", "RunLogWriter", "SpoolRecords", "spool_extent", "write_log"]

RUN_CHUNK_BYTES = 1 << 20
"""Chunk size of a log written from spools (no real-time loop waits on its compression)."""
SOURCES_METADATA_NAME = "hytrack.sources"
"""Metadata record of a log written from spools: ``spools``, a JSON list of ``{file, records,
ended}`` (``ended``: ``closed``, ``producer died``, ``log process died`` or ``disk nearly
full``)."""
_FOLLOW_SLEEP_S = 0.02
_READ_BYTES = 1 << 16
DRAIN_QUIET_S = 0.25
"""After the flight, a spool its log process has not ended yet is waited for while it grows:
until it ends, or has not grown for this long [s] (the log process of a producer killed -9
drains the pipe it was left, then ends the spool)."""
DRAIN_MAX_S = 10.0
"""... at most this long in all [s]."""


class SpoolRecords:
    """The records of one spool file, read in blocks: :attr:`queue` holds the complete
    records read so far as ``(t_ns, kind, payload)`` in the spool's order (``t_ns``: the log
    time of the record's messages, the merge key)."""

    def __init__(self, path: Path, name: str) -> None:
        self.path = path
        self.name = name
        self._file: IO[bytes] = open(path, "rb")  # noqa: SIM115 (closed by close())
        self._buffer = b""
        self.queue: deque[tuple[int, int, bytes]] = deque()
        self.ended = False
        """The end record was read."""
        self.closed_by_producer = False
        self.cut: str | None = None
        """Why the log process stopped keeping records with room left (its cut record)."""
        self.records = 0
        self.open_payload: tuple[Any, ...] | None = None

    def fill(self) -> bool:
        """Read what the spool holds now; True if a record was queued."""
        data = self._file.read(_READ_BYTES)
        if not data:
            return False
        buf = self._buffer + data if self._buffer else data
        pos, n = 0, len(buf)
        queue = self.queue
        before = len(queue)
        unpack, size_h = HEADER.unpack_from, HEADER.size
        time_of = _TIME.unpack_from
        while n - pos >= size_h:
            size, kind = unpack(buf, pos)
            end = pos + size_h + size
            if end > n:
                break
            payload = buf[pos + size_h : end]
            pos = end
            if kind == logsink.STEP or kind == logsink.STATE:
                queue.append((time_of(payload)[0] * 1000, kind, payload))
            elif kind == END:
                self.ended = True
            elif kind == CUT:
                self.cut = payload.decode(errors="replace")
            elif kind == logsink.CLOSE:
                self.closed_by_producer = True
            elif kind == logsink.OPEN:
                self.open_payload = pickle.loads(payload)
            else:
                queue.append((logsink.record_time_ns(kind, payload), kind, payload))
        self._buffer = buf[pos:]
        self.records += len(queue) - before
        return len(queue) > before

    @property
    def finished(self) -> bool:
        """Its log process wrote the spool's end (or cut it at a full disk): nothing follows."""
        return self.ended or self.cut is not None

    @property
    def position(self) -> int:
        """How far the spool has been read [bytes]."""
        return self._file.tell()

    def how_it_ended(self) -> str:
        if self.closed_by_producer:
            return "closed"
        if self.cut is not None:
            return "disk nearly full"
        return "producer died" if self.ended else "log process died"

    def close(self) -> None:
        self._file.close()


_TIME = struct.Struct("<q")


def spool_extent(path: Path) -> tuple[int, int | None, str]:
    """What a spool holds, read once in constant memory: its records, the latest log time of
    their messages [ns] (None without any) and how it ended (:meth:`SpoolRecords.how_it_ended`;
    a spool cut by a full disk ended as ``log process died``)."""
    reader = SpoolRecords(path, path.name)
    latest: int | None = None
    try:
        size = os.fstat(reader._file.fileno()).st_size
        while True:
            reader.fill()
            if reader.queue:
                t = max(t for t, _, _ in reader.queue)
                latest = t if latest is None else max(latest, t)
                reader.queue.clear()
            elif reader._file.tell() >= size:
                break
    finally:
        reader.close()
    return reader.records, latest, reader.how_it_ended()


def _probe(layout: RecordLayout, cls: Callable[..., Any], start: int = 0) -> Any:
    """A ``cls`` whose fields hold their own offsets in a record (ints, tuples of ints; the
    rows of ``layout``, from offset ``start``): fed to the message builders of
    :mod:`logs.telemetry`, it tells where each message field comes from."""
    offsets = [
        tuple(range(start + at, start + stop)) if stop - at > 1 else start + at
        for _, _, at, stop in layout.top()
    ]
    return cls(*offsets)


def _step_probe(section: str, cls: Callable[..., Any]) -> Any:
    """:func:`_probe` of a section of the step record
    (:data:`tracking.flat.STEP_LAYOUT`)."""
    return _probe(flat.STEP_LAYOUT.section(section), cls, flat.STEP_LAYOUT.at(section))


class _T:
    """Marker of the message time ``t_s`` in a probed message."""


def _sources(topic: str, message: dict[str, Any]) -> list[tuple[Any, str]]:
    """``(source, kind)`` of each flat value of ``topic``'s CDR message (schema order, arrays
    spread): the offset in the step record the probed ``message`` holds there (or
    :class:`_T`, the message time), and the field's CDR type."""
    layout = schemas.TOPICS[topic].layout
    assert layout is not None
    kinds = [f.kind for f in layout.fields for _ in range(f.width)]
    return list(zip(layout.flatten(message), kinds, strict=True))


def _offsets(topic: str, message: dict[str, Any]) -> list[int]:
    """The offsets in the record of the values of ``topic``'s CDR message after its time, as
    the probed ``message`` holds them (every step topic's schema starts with ``t_s``)."""
    sources = _sources(topic, message)
    if sources[0][0] is not _T or any(source is _T for source, _ in sources[1:]):
        raise TypeError(f"{topic}: a step topic's message starts with its time, once")
    return [source for source, _ in sources[1:]]


def _take(
    topic: str, message: dict[str, Any], width: int
) -> Callable[[Sequence[Any]], tuple[Any, ...]]:
    """``take(values)``: the arguments of the ``struct`` pack of ``topic``'s CDR message from a
    record's ``width`` floats followed by the encapsulation header and the message time
    ``t_s`` (``pack(*take(values))``: one tuple, handed over as it is)."""
    return itemgetter(width, width + 1, *_offsets(topic, message))


def _packer(topic: str, message: dict[str, Any]) -> Callable[[float, Sequence[float]], bytes]:
    """``pack(t_s, floats)``: the CDR message of ``topic`` whose fields the probed ``message``
    maps to offsets of the step record (:func:`_offsets`). Integer fields are converted with
    ``int`` (a NaN refused as ``int`` refuses it); booleans go to ``struct`` as the floats
    they are (nonzero is true, as ``f != 0.0``)."""
    layout = schemas.TOPICS[topic].layout
    assert layout is not None
    take = itemgetter(*_offsets(topic, message))
    kinds = [kind for _, kind in _sources(topic, message)[1:]]
    ints = [i for i, kind in enumerate(kinds) if kind in _INT_KINDS]
    pack_struct, enc = layout.struct.pack, ENCAPSULATION

    def pack(t: float, f: Sequence[float]) -> bytes:
        values = list(take(f))
        for i in ints:
            values[i] = int(values[i])
        return pack_struct(enc, t, *values)

    return pack


_INT_KINDS = ("int8", "int32")


def _int_slots(messages: dict[str, dict[str, Any]]) -> tuple[int, ...]:
    """The offsets in the step record that ``messages`` (probed) write as CDR integers."""
    return tuple(
        sorted(
            {
                source
                for topic, message in messages.items()
                for source, kind in _sources(topic, message)
                if kind in _INT_KINDS
            }
        )
    )


def _step_messages() -> dict[str, dict[str, Any]]:
    """The probed messages of a step record's topics (:func:`_step_probe`)."""
    state = _step_probe("state", VehicleState)
    ref = _step_probe("reference", ReferenceSample)
    command = _step_probe("command", Command)
    applied = _step_probe("applied", _applied)
    diag = _step_probe("diagnostics", Diagnostics)
    return {
        schemas.VEHICLE_STATE: telemetry.vehicle_state_message(_T, state),  # type: ignore[arg-type]
        schemas.REFERENCE: telemetry.reference_message(_T, ref),  # type: ignore[arg-type]
        schemas.COMMAND: telemetry.command_message(_T, command, *applied),  # type: ignore[arg-type]
        schemas.TRACKER: telemetry.tracker_message(_T, diag),  # type: ignore[arg-type]
    }


def _applied(*values: Any) -> tuple[Any, ...]:
    return values


def _step_packers() -> dict[str, Callable[[float, Sequence[float]], bytes]]:
    return {topic: _packer(topic, message) for topic, message in _step_messages().items()}


def _step_takes() -> dict[str, tuple[Callable[..., bytes], Callable[..., tuple[Any, ...]]]]:
    """Per step topic, ``(pack, take)``: ``pack(*take(values))`` is its message when
    ``values`` are the record's floats, their :data:`_INT_SLOTS` made ints (a finite
    record's, once for its four messages), then ``ENCAPSULATION`` and ``t_s``
    (:func:`_take`)."""
    out = {}
    for topic, message in _step_messages().items():
        layout = schemas.TOPICS[topic].layout
        assert layout is not None
        out[topic] = (layout.struct.pack, _take(topic, message, flat.STEP_WIDTH))
    return out


def _step_columns() -> dict[str, np.ndarray]:
    """Per step topic, the column of each flat value in the matrix of :meth:`RecordLog.write_steps`
    (the step record's floats, then the message time ``t_s`` at column ``STEP_WIDTH``)."""
    return {
        topic: np.array(
            [logsink.STEP_WIDTH if source is _T else source for source, _ in _sources(topic, m)],
            dtype=np.intp,
        )
        for topic, m in _step_messages().items()
    }


_STEP_PACKERS = _step_packers()
_STEP_TAKES = _step_takes()
_INT_SLOTS = _int_slots(_step_messages())
_STEP_COLUMNS = _step_columns()
_STATE_PACK = schemas.TOPICS[schemas.VEHICLE_STATE].layout.struct.pack  # type: ignore[union-attr]
_STATE_TAKE = _take(
    schemas.VEHICLE_STATE,
    telemetry.vehicle_state_message(_T, _probe(flat.STATE_LAYOUT, VehicleState)),  # type: ignore[arg-type]
    flat.STATE_LAYOUT.width,
)
"""``_STATE_PACK(*_STATE_TAKE(values))``: the ``/vehicle/state`` message of a state record's
floats followed by ``ENCAPSULATION`` and ``t_s``."""
_VIEW_TOPICS = (schemas.VEHICLE_POSE, schemas.TRANSFORM, schemas.REFERENCE_POSE)
_POSE = (
    b'{"timestamp":{"sec":%d,"nsec":%d},"frame_id":"world","pose":{"position":'
    b'{"x":%r,"y":%r,"z":%r},"orientation":{"x":%r,"y":%r,"z":%r,"w":%r}}}'
)
_TRANSFORM = (
    b'{"timestamp":{"sec":%d,"nsec":%d},"parent_frame_id":"world","child_frame_id":'
    b'"base_link","translation":{"x":%r,"y":%r,"z":%r},"rotation":{"x":%r,"y":%r,"z":%r,'
    b'"w":%r}}'
)


def _view_messages(t_ns: int, f: Sequence[float]) -> tuple[bytes, bytes, bytes]:
    """The JSON of ``/vehicle/pose``, ``/tf`` and ``/reference/pose`` at a step, formatted
    straight from the record's finite floats (``repr``: shortest round-trip, as the writer's
    JSON; the messages of :func:`logs.schemas.pose_in_frame` and ``frame_transform``)."""
    sec, nsec = divmod(t_ns, 1_000_000_000)
    a, q = _STATE_AT, _Q_AT
    p_q = (f[a], f[a + 1], f[a + 2], f[q + 1], f[q + 2], f[q + 3], f[q])
    r, q0 = _REFERENCE_AT, _Q0_AT
    ref = (f[r], f[r + 1], f[r + 2], f[q0 + 1], f[q0 + 2], f[q0 + 3], f[q0])
    return (_POSE % (sec, nsec, *p_q), _TRANSFORM % (sec, nsec, *p_q), _POSE % (sec, nsec, *ref))


_STATE_AT = flat.STEP_LAYOUT.at("state.p_w")
_Q_AT = flat.STEP_LAYOUT.at("state.q_wb")
_REFERENCE_AT = flat.STEP_LAYOUT.at("reference.p_w")
_Q0_AT = flat.Q0_AT


class RecordLog:
    """Writes spool records as MCAP messages (module docstring); ``name`` is the producer's."""

    def __init__(self, writer: TelemetryWriter, name: str) -> None:
        self.writer = writer
        self.name = name
        self.refused = 0
        self.last_t_ns = 0
        self._next_view_us = 0
        self._step_packers = [(writer.channel_id(t), pack) for t, pack in _STEP_PACKERS.items()]
        self._step_takes = [(writer.channel_id(t), *pack) for t, pack in _STEP_TAKES.items()]
        self._state_ids = [writer.channel_id(t) for t in logsink.STATE_TOPICS]
        self._views = [writer.channel_id(t) for t in _VIEW_TOPICS]
        self._block: MessageBlock | None = None

    def write_steps(
        self, rule: int, t_us: Sequence[int], records: Sequence[Sequence[float]]
    ) -> None:
        """:meth:`write` of the step records ``records`` (the floats of
        :data:`logs.logsink.STEP_RECORD` after ``t_us`` and ``rule``) at the times
        ``t_us`` [us], in order: the same messages, bytes and sequence numbers, with the
        chunks closed where :meth:`write` closes them. A run of steps whose floats are finite
        and hold no jump is packed at once (:class:`logs.chunks.MessageBlock`, about 2 us a
        step against some 35 us one by one); any other step goes through :meth:`write`."""
        n, i = len(records), 0
        jumped_at = flat.JUMPED_AT
        if isinstance(records, np.ndarray):  # an array of rows (runtime.simsteps)
            regular = (records[:, jumped_at] == 0.0) & np.isfinite(records.sum(axis=1))
        else:
            regular = [r[jumped_at] == 0.0 and math.isfinite(sum(r)) for r in records]
        while i < n:
            j = i
            while j < n and regular[j]:
                j += 1
            if j > i:
                self._write_regular(t_us[i:j], records[i:j])
            if j < n:
                self.write(logsink.STEP, logsink.STEP_RECORD.pack(t_us[j], rule, *records[j]))
                j += 1
            i = j

    def _write_regular(self, t_us: Sequence[int], records: Sequence[Sequence[float]]) -> None:
        """:meth:`write_steps` of steps with finite floats and no jump."""
        w = self.writer
        m = len(records)
        if self._block is None:
            self._block = MessageBlock(
                [
                    (cid, schemas.TOPICS[t].layout)
                    for t, (cid, _) in zip(_STEP_PACKERS, self._step_packers, strict=True)
                ]
            )
        block = self._block
        matrix = np.empty((m, logsink.STEP_WIDTH + 1))
        matrix[:, : logsink.STEP_WIDTH] = records
        times_us = np.array(t_us, dtype=np.int64)
        matrix[:, logsink.STEP_WIDTH] = times_us / 1e6  # t_s, as t_us / 1e6 in write()
        t_ns = times_us * 1000
        step_ids = [cid for cid, _ in self._step_packers]
        sequence = [w.reserve_sequence(cid, m) for cid in step_ids]
        rows = block.build(t_ns, sequence, [matrix[:, c] for c in _STEP_COLUMNS.values()])
        self.last_t_ns = int(t_ns[-1])
        # the viewing topics at the steps due, after the step's four messages
        due = []
        next_view_us = self._next_view_us
        for k, t in enumerate(t_us):
            if t >= next_view_us:
                due.append(k)
                next_view_us = t - t % VIEW_PERIOD_US + VIEW_PERIOD_US
        self._next_view_us = next_view_us
        size = block.itemsize
        data_rows = rows.tobytes()
        parts: list[bytes | memoryview] = []
        extra = np.zeros(m + 1, dtype=np.int64)  # view bytes after step k, at k + 1
        view_channel, view_t, view_at = [], [], []
        if due:
            view_seq = [w.reserve_sequence(cid, len(due)) for cid in self._views]
            rows_view = memoryview(data_rows)
            done, written = 0, 0
            rows_due = records[due].tolist() if isinstance(records, np.ndarray) else None
            for n_due, k in enumerate(due):
                t = int(t_ns[k])
                # floats as Python's: their repr is the JSON number (numpy's is not)
                row = records[k] if rows_due is None else rows_due[n_due]
                parts.append(rows_view[done * size : (k + 1) * size])
                done = k + 1
                at = (k + 1) * size + written
                for cid, seq, message in zip(
                    self._views, view_seq, _view_messages(t, row), strict=True
                ):
                    record = message_header(cid, seq + n_due, t, len(message))
                    view_channel.append(cid)
                    view_t.append(t)
                    view_at.append(at)
                    parts += (record, message)
                    at += MESSAGE_HEADER_BYTES + len(message)
                extra[k + 1] = at - (k + 1) * size - written
                written = at - (k + 1) * size
            parts.append(rows_view[done * size :])
            data = b"".join(parts)
        else:
            data = data_rows
        before = np.cumsum(extra)  # view bytes before step k's messages, at k
        row_at = np.arange(m, dtype=np.int64) * size + before[:m]
        part_at = np.array(block.part_offsets, dtype=np.int64)
        channel = np.concatenate(
            (np.tile(np.array(step_ids, dtype=np.int64), m), np.array(view_channel, dtype=np.int64))
        )
        times = np.concatenate((np.repeat(t_ns, len(step_ids)), np.array(view_t, dtype=np.int64)))
        offset = np.concatenate(
            ((row_at[:, None] + part_at).ravel(), np.array(view_at, dtype=np.int64))
        )
        order = np.argsort(offset, kind="stable")
        ends = np.concatenate(
            (row_at + size, row_at[due] + size + extra[np.array(due, dtype=np.intp) + 1])
        )
        w.add_block(data, channel[order], times[order], offset[order], np.sort(ends))

    def write(self, kind: int, payload: bytes, name: str | None = None) -> None:
        """One record; a refused message becomes a ``/log`` error line (at most 100)."""
        try:
            self._write(kind, payload, name or self.name)
        except (ValueError, TypeError) as exc:
            self.refused += 1
            if self.refused <= 100:
                self.writer.write_log(
                    self.last_t_ns, schemas.LogLevel.ERROR, f"refused: {exc}", name="logsink"
                )

    def _write(self, kind: int, payload: bytes, name: str) -> None:
        w = self.writer
        if kind == logsink.STEP:
            t_us, rule, *f = logsink.STEP_RECORD.unpack(payload)
            t_ns = t_us * 1000
            self.last_t_ns = t_ns
            t_s = t_us / 1e6
            finite = math.isfinite(sum(f))
            if finite:  # the usual case: every message packed and appended in one call
                for i in _INT_SLOTS:
                    f[i] = int(f[i])
                f += (ENCAPSULATION, t_s)  # after the record: the arguments of every pack
                w.add_step(t_ns, [(cid, pack(*take(f))) for cid, pack, take in self._step_takes])
            else:  # NaN or inf somewhere: each message checked, the bad ones refused
                for topic, pack in _STEP_PACKERS.items():
                    w.add_packed(topic, t_ns, pack(t_s, f), check=True)
            due, self._next_view_us = view_due(t_us, self._next_view_us)
            if due and finite:
                w.add_step(t_ns, list(zip(self._views, _view_messages(t_ns, f), strict=True)))
            elif due:
                p = f[_STATE_AT : _STATE_AT + 3]
                q = f[_Q_AT : _Q_AT + 4]
                w.write(schemas.VEHICLE_POSE, t_ns, schemas.pose_in_frame(t_ns, p, q))
                w.write(schemas.TRANSFORM, t_ns, schemas.frame_transform(t_ns, p, q))
                pd, q0 = f[_REFERENCE_AT : _REFERENCE_AT + 3], f[_Q0_AT : _Q0_AT + 4]
                w.write(schemas.REFERENCE_POSE, t_ns, schemas.pose_in_frame(t_ns, pd, q0))
            if f[flat.JUMPED_AT] != 0.0:
                diag = logsink.step_objects(f)[4]
                rule_name = logsink.RULES[rule]
                w.write(schemas.JUMP_EVENT, t_ns, telemetry.jump_message(t_s, diag, rule_name))
                w.write_log(
                    t_ns,
                    schemas.LogLevel.INFO,
                    f"jump at t = {t_s:.3f} s: h {diag.h_before:+d} -> {diag.h:+d}"
                    f" (gap {diag.jump_gap:.3f} >= delta)",
                    name="tracker",
                )
        elif kind == logsink.STATE:
            t_us, topic, *x = logsink.STATE_RECORD.unpack(payload)
            t_ns = t_us * 1000
            self.last_t_ns = t_ns
            finite = math.isfinite(sum(x))
            x += (ENCAPSULATION, t_us / 1e6)  # after the record (_STATE_TAKE)
            data = _STATE_PACK(*_STATE_TAKE(x))
            if finite:
                w.add_step(t_ns, [(self._state_ids[topic], data)])
            else:
                w.add_packed(logsink.STATE_TOPICS[topic], t_ns, data, check=True)
        elif kind == logsink.WRITE:
            topic, t_ns, message = pickle.loads(payload)
            self.last_t_ns = max(self.last_t_ns, t_ns)
            w.write(topic, t_ns, message)
        elif kind == logsink.LOG:
            t_ns, level, text, log_name = pickle.loads(payload)
            w.write_log(t_ns, level, text, name=log_name or name)

    def ended(self, how: str, spool: Path, recovered: bool = False) -> None:
        """The ``/log`` error line of a spool that did not end with its producer's close."""
        if recovered:
            text = (
                f"recovered from {spool.name}: the log process of the {self.name} process"
                " did not finish it"
            )
        elif how == "producer died":
            text = (
                f"the {self.name} process ended without closing its log (killed?): the log ends"
                " with the last records it sent"
            )
        elif how == "log process died":
            text = f"the log process of the {self.name} process died: {spool.name} ends here"
        elif how == "disk nearly full":
            text = (
                f"the log of the {self.name} process stopped keeping its telemetry: {NEARLY_FULL}"
            )
        else:
            return
        self.writer.write_log(self.last_t_ns, schemas.LogLevel.ERROR, text, name="logsink")


def write_log(
    spools: Sequence[Path],
    output: Path,
    *,
    metadata: dict[str, str] | None = None,
    config_toml: str | None = None,
    follow: Callable[[], bool] | None = None,
    recovered: bool = False,
    chunk_size: int = RUN_CHUNK_BYTES,
    space_bytes: int | None = None,
    live: LiveServer | None = None,
) -> dict[str, Any]:
    """Write the MCAP log of ``spools`` merged by log time (equal times: the spools' order).

    ``live``: every message written is also published there (``hytrack fly --foxglove``).

    ``metadata``, ``config_toml``: those of the log; None takes the first spool's (its open
    record). ``follow``: while it returns True, a spool that has not ended is waited for (the
    flight goes on); once it returns False, each spool is read to its end. Returns the sources
    (the ``hytrack.sources`` metadata): per spool its file, records and how it ended.
    ``space_bytes``: the room ``output`` has, for tests (:class:`logs.writer.TelemetryWriter`).

    Raises :class:`logs.logstream.LogWriteError` when ``output`` cannot be written (a full
    disk): the file then holds every chunk written before, without a summary.
    """
    readers = [SpoolRecords(p, "") for p in spools]
    try:
        for r in readers:
            _wait_for_open(r, follow)
        first = next((r.open_payload for r in readers if r.open_payload), None)
        if first is None:
            raise logsink.LogSinkError(f"{spools[0]}: not a hytrack log spool")
        if metadata is None:
            metadata = first[1]
        if config_toml is None:
            config_toml = first[2]
        for r in readers:
            r.name = r.open_payload[3] if r.open_payload else r.path.name
        writer = TelemetryWriter(
            output,
            metadata=metadata,
            config_toml=config_toml,
            chunk_size=chunk_size,
            space_bytes=space_bytes,
            tee=None if live is None else live.tee,
        )
        if live is not None:
            live.bind_ids({t: writer.channel_id(t) for t in schemas.TOPICS})
        with writer:
            logs = [RecordLog(writer, r.name) for r in readers]
            _merge(readers, logs, follow)
            sources = []
            for r, log in zip(readers, logs, strict=True):
                how = r.how_it_ended()
                log.ended(how, r.path, recovered=recovered)
                sources.append({"file": r.path.name, "records": r.records, "ended": how})
            writer.add_metadata(SOURCES_METADATA_NAME, {"spools": json.dumps(sources)})
    finally:
        for r in readers:
            r.close()
    return {"spools": sources}


def _wait_for_open(reader: SpoolRecords, follow: Callable[[], bool] | None) -> None:
    while reader.open_payload is None and not reader.ended:
        reader.fill()
        if reader.open_payload is not None or reader.queue:
            return
        if follow is None or not follow():
            reader.fill()
            return
        time.sleep(_FOLLOW_SLEEP_S)


def _merge(
    readers: list[SpoolRecords], logs: list[RecordLog], follow: Callable[[], bool] | None
) -> None:
    """Write every record of the readers, the earliest first (equal times: the earlier
    reader); while ``follow()`` holds, a reader with nothing to read yet is waited for."""
    following, draining = follow is not None, False
    n = len(readers)
    while True:
        for r in readers:
            while not r.queue and not r.ended and r.fill() is False:
                break
        waiting = any(not r.queue and not r.ended for r in readers)
        if waiting and following:
            if follow is not None and follow():
                time.sleep(_FOLLOW_SLEEP_S)
                continue
            if follow is not None and not draining:
                draining, follow = True, _still_growing(readers)  # the flight is over
                continue
            following = False  # what is in the spools is all there is
            continue
        live = [i for i in range(n) if readers[i].queue]
        if not live:
            if all(not r.fill() for r in readers):
                return
            continue
        if len(live) == 2 and n == 2:  # the pair's two spools: a tight two-way merge
            _merge_two(readers, logs)
            continue
        i = min(live, key=lambda k: (readers[k].queue[0][0], k))
        others = [(readers[k].queue[0][0], k) for k in live if k != i]
        queue, write = readers[i].queue, logs[i].write
        if not others:
            while queue:  # the only reader with records (the others have ended): no comparison
                _, kind, payload = queue.popleft()
                write(kind, payload)
            continue
        bound_t, bound_k = min(others)
        while queue:
            t = queue[0][0]
            if t > bound_t or (t == bound_t and i > bound_k):
                break
            _, kind, payload = queue.popleft()
            write(kind, payload)


def _still_growing(readers: list[SpoolRecords]) -> Callable[[], bool]:
    """A ``follow`` for after the flight: holds while a spool not finished yet grew within the
    last :data:`DRAIN_QUIET_S`, at most :data:`DRAIN_MAX_S` (a log process whose producer was
    killed may still be writing what its pipe held)."""
    start = grew = time.monotonic()
    seen = [r.position for r in readers]

    def follow() -> bool:
        nonlocal grew, seen
        now = time.monotonic()
        positions = [r.position for r in readers]
        if positions != seen:
            grew, seen = now, positions
        unfinished = any(not r.finished for r in readers)
        return unfinished and now - grew < DRAIN_QUIET_S and now - start < DRAIN_MAX_S

    return follow


def _merge_two(readers: list[SpoolRecords], logs: list[RecordLog]) -> None:
    """Write from two queues while both hold records, the earlier head first (ties: the
    first reader)."""
    qa, qb = readers[0].queue, readers[1].queue
    wa, wb = logs[0].write, logs[1].write
    while qa and qb:
        if qa[0][0] <= qb[0][0]:
            _, kind, payload = qa.popleft()
            wa(kind, payload)
        else:
            _, kind, payload = qb.popleft()
            wb(kind, payload)


WRITE_FAILED = 3
"""Exit code of the run's log writer when ``run.mcap`` could not be written (its report, on
the result pipe, says which write and how far the file goes)."""
_PR_SET_NAME = 15


class RunLogWriter:
    """``write_log`` of the run's spools in a process of its own, while the flight goes on.

    The process is forked from the launcher (which has every module it needs imported: no
    second interpreter start, no second import of the math) and takes the idle scheduling class
    (``SCHED_IDLE``; nice 19 where there is none, :func:`logs.spool.stay_out_of_the_way`):
    it writes what the spools hold whenever a CPU is free, so it never slows the pair down. A
    lockstep pair keeps both CPUs of a 2-CPU machine busy, so most of ``run.mcap`` is then
    written in the seconds after the flight (~40 us per control step); a real-time flight leaves
    time to spare and the log keeps up with it. The end of a pipe from the launcher says the
    flight is over (:meth:`finish`, or the launcher's death: the log is finished all the same).
    Its process is named ``hytrack-runlog`` (``/proc/PID/comm``).

    Nothing it does can stop the flight: a write that fails (a full disk) cuts ``run.mcap``
    back to its last whole chunk (:class:`logs.logstream.LogStream`) and ends the writer, the
    spools stay as they are. It prints nothing: what went wrong comes back on a pipe,
    :attr:`error` (one sentence) and :attr:`kept_until_ns` (the log time of the last message
    ``run.mcap`` kept [ns], when the writer knew it). ``space_bytes``: the room ``run.mcap``
    has, for tests (:class:`logs.writer.TelemetryWriter`).
    """

    def __init__(
        self,
        spools: Sequence[Path],
        output: Path,
        *,
        metadata: dict[str, str],
        config_toml: str | None,
        space_bytes: int | None = None,
        live: tuple[str, int] | None = None,
    ) -> None:
        self.spools = list(spools)
        self.output = output
        self.live = live
        """``(host, port)`` of ``--foxglove``: the writer also serves what it writes there
        (:class:`logs.live.LiveServer`, started in the writer's process)."""
        self.metadata = metadata
        self.config_toml = config_toml
        self.space_bytes = space_bytes
        self.pid: int | None = None
        self._pipe: int | None = None
        self._result: int | None = None
        self.error: str | None = None
        self.kept_until_ns: int | None = None
        self.finished_at: float | None = None

    def start(self, close: Sequence[int] = ()) -> None:
        """Fork the writer (call before any thread is started in this process); ``close``:
        the launcher's descriptors the writer has no use for (its sockets, its pipes)."""
        read_end, write_end = os.pipe()
        result_read, result_write = os.pipe()
        pid = os.fork()
        if pid == 0:  # the writer
            code = 1
            try:
                os.close(write_end)
                os.close(result_read)
                for fd in close:
                    with contextlib.suppress(OSError):
                        os.close(fd)
                signal.signal(signal.SIGINT, signal.SIG_IGN)  # the launcher says when it ends
                signal.signal(signal.SIGTERM, signal.SIG_IGN)
                _name_process(b"hytrack-runlog")
                stay_out_of_the_way()
                code = _write_following(self, _follow_fd(read_end), result_write)
            except BaseException as exc:
                _report(
                    result_write, {"error": _one_line(exc), "traceback": traceback.format_exc()}
                )
            finally:
                with contextlib.suppress(Exception):
                    sys.stderr.flush()  # --foxglove's notice
                os._exit(code)
        os.close(read_end)
        os.close(result_write)
        self.pid, self._pipe, self._result = pid, write_end, result_read

    def finish(self) -> None:
        """The flight is over: what the spools hold is all there is."""
        if self._pipe is not None:
            with contextlib.suppress(OSError):
                os.close(self._pipe)
            self._pipe = None

    def join(self) -> None:
        """Wait until ``run.mcap`` is finished (or the writer failed: :attr:`error`)."""
        self.finish()
        if self.pid is None:
            self.error = "the run's log writer was not started"
            return
        _, status = os.waitpid(self.pid, 0)
        self.finished_at = time.perf_counter()
        report = self._read_result()
        code = os.waitstatus_to_exitcode(status)
        if code == 0:
            return
        if report.get("error"):
            self.error = str(report["error"])
            self.kept_until_ns = report.get("kept_until_ns")
            if report.get("traceback"):  # a bug: its traceback for the record, not the user
                where = self.output.parent / "runlog.err"
                with contextlib.suppress(OSError):
                    where.write_text(str(report["traceback"]))
                    self.error += f" (the run's log writer failed; its traceback: {where})"
        elif code < 0:
            self.error = f"the run's log writer was killed (signal {-code})"
        else:
            self.error = f"the run's log writer exited with code {code}"

    def _read_result(self) -> dict[str, Any]:
        if self._result is None:
            return {}
        data = b""
        with contextlib.suppress(OSError):
            while part := os.read(self._result, 1 << 16):
                data += part
        os.close(self._result)
        self._result = None
        try:
            report = json.loads(data) if data else {}
        except ValueError:
            return {}
        return report if isinstance(report, dict) else {}


def _name_process(name: bytes) -> None:
    """``/proc/PID/comm`` of this process (Linux; elsewhere nothing)."""
    if sys.platform.startswith("linux"):
        import ctypes

        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_NAME, ctypes.c_char_p(name))


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{exc.__class__.__name__}: {text[0]}" if text else exc.__class__.__name__


def _report(fd: int, report: dict[str, Any]) -> None:
    """Send the writer's report to the launcher (the result pipe) and close it."""
    data = json.dumps(report).encode()
    with contextlib.suppress(OSError):
        while data:
            data = data[os.write(fd, data) :]
    with contextlib.suppress(OSError):
        os.close(fd)


def _follow_fd(fd: int) -> Callable[[], bool]:
    """A ``follow`` that holds until the pipe ``fd`` ends (polled, never blocking)."""
    flying = [True]

    def follow() -> bool:
        while flying[0] and select.select([fd], [], [], 0.0)[0]:
            if not os.read(fd, 1 << 12):
                flying[0] = False
        return flying[0]

    return follow


def _write_following(writer: RunLogWriter, follow: Callable[[], bool], result: int) -> int:
    while not all(p.exists() for p in writer.spools) and follow():
        time.sleep(_FOLLOW_SLEEP_S)
    present = [p for p in writer.spools if p.exists()]
    if not present:
        # neither process got as far as its log (a port in use, a bad key): nothing was
        # flown, and the launcher says why; no log is not the log's failure
        _report(result, {})
        return 0
    live = None
    if writer.live is not None:
        try:
            live = LiveServer(*writer.live)
        except LiveServerError as exc:
            print(f"hytrack: --foxglove: {exc}; the run goes on without it", file=sys.stderr)
        else:
            print(live.notice("hytrack"), file=sys.stderr, flush=True)  # stdout: fly's --json
    try:
        write_log(
            present,
            writer.output,
            metadata=writer.metadata,
            config_toml=writer.config_toml,
            follow=follow,
            space_bytes=writer.space_bytes,
            live=live,
        )
    except LogWriteError as exc:
        _report(
            result,
            {"error": f"{exc.path.name}: {exc.reason}", "kept_until_ns": exc.kept_until_ns},
        )
        return WRITE_FAILED
    finally:
        if live is not None:
            live.close()
    _report(result, {})
    return 0


def write_log_from_spool(spool: str | os.PathLike[str], *, recovered: bool = False) -> Path:
    """Write the MCAP log that a spool file describes, in one streaming pass (constant
    memory, :func:`write_log`); remove the spool; the log's path.

    ``recovered``: the spool was left by a log process that did not finish (``--recover``).
    """
    spool = Path(spool)
    with open(spool, "rb") as stream:
        header = read_exact(stream, HEADER.size)
        payload = None if header is None else read_exact(stream, HEADER.unpack(header)[0])
    if header is None or header[4] != logsink.OPEN or payload is None:
        raise logsink.LogSinkError(f"{spool}: not a hytrack log spool")
    path = Path(pickle.loads(payload)[0])
    write_log([spool], path, recovered=recovered)
    spool.unlink()
    return path


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2 or args[0] != "--recover":
        print("usage: python -m logs.runlog --recover RUN_DIR", file=sys.stderr)
        return 2
    run_dir = Path(args[1])
    spools = sorted(run_dir.glob("*.spool"))
    if not spools:
        print(f"hytrack runlog: no spools in {run_dir}", file=sys.stderr)
        return 1
    try:
        write_log(spools, run_dir / "run.mcap", recovered=True)
    except (OSError, HytrackError) as exc:
        print(f"hytrack runlog: {exc} (the spools in {run_dir} are kept)", file=sys.stderr)
        return 1
    for p in spools:
        p.unlink()
    print(run_dir / "run.mcap")
    return 0


if __name__ == "__main__":
    sys.exit(main())
