"""MCAP telemetry writer: one JSON message per topic and controller step.

The simulation calls :meth:`TelemetryWriter.write` once per topic and step with plain dicts
(the shapes of :mod:`logs.schemas`). The file is a standard MCAP: zstd-compressed chunks, all
indexes, statistics and summary, one ``hytrack.run`` metadata record and one ``config.toml``
attachment (what ``pymcap-cli doctor`` wants to see).

Crash safety
------------
mcap's Python ``Writer`` keeps the open chunk in memory; a killed process loses it unless
``Writer.flush()`` is called (checked on mcap 1.6.0, which has it; older releases may not, and
the writer refuses to start without it). The writer calls it
whenever ``flush_interval_s`` of *wall* time has passed since the last flush, checked at each
:meth:`~TelemetryWriter.write`, so a crash loses at most about that much telemetry. The
metadata and attachment are written and flushed at the start. Without the summary and footer
(written by :meth:`~TelemetryWriter.close`), ``logs.reader.read_log`` still reads every
complete chunk and flags the log as truncated.

Notes
-----
Serialisation uses ``orjson``: compact JSON with shortest round-trip floats, about twenty times
faster than the standard library's encoder here (whose float formatting costs ~0.6 µs per
number; a controller step writes about a hundred). ``orjson`` writes NaN and infinities as
``null``; no field of any hytrack schema may be null, so a ``null`` in the encoded bytes means a
non-finite number reached the message and the write is refused (the message never lands in the
file). mcap's record building (~4 µs) is the rest; ``python -m logs.writer`` prints the cost per
topic on this machine.
"""

from __future__ import annotations

import json
import math
import operator
import os
import shlex
import struct
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from importlib import metadata as importlib_metadata
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import orjson
from mcap.writer import CompressionType, Writer

from logs import schemas
from logs.chunks import (
    MESSAGE_HEADER_BYTES,
    ChunkBuilder,
    channel_record,
    check_writer,
    schema_record,
)
from logs.logstream import LogStream, LogWriteError
from logs.runstats import STATS_VALUE_TOPICS, RunStats
from logs.scan import ScanResult, _Channel, _Scanner

__all__ = ["TelemetryWriter", "package_versions", "run_metadata"]


_MAX_TIME_NS = 2**64  # MCAP times are uint64 [ns]
CHUNK_SIZE = 1 << 20
"""Bytes of messages per chunk (mcap's default). No control loop writes MCAP itself (the
pair's processes hand their records to a log process, ``logs.logsink``), so a chunk's
compression (~3 ms at zstd level 1) stalls nothing that keeps time; the run's statistics are
fed a chunk at a time, and larger chunks make that cheaper per message."""
_FREE_TEXT_TOPICS = frozenset({schemas.LOG, schemas.LINK_EVENT})
"""Topics whose strings are free text, encoded by the standard library (``allow_nan=False``)."""


def _checked_time(topic: str, log_time_ns: Any) -> int:
    """``log_time_ns`` as an int in [0, 2^64) (numpy integers accepted), else ValueError."""
    try:
        if isinstance(log_time_ns, bool):
            raise TypeError
        t = operator.index(log_time_ns)
    except TypeError:
        raise ValueError(
            f"{topic}: log_time_ns must be an integer [ns], got {log_time_ns!r}"
        ) from None
    if not 0 <= t < _MAX_TIME_NS:
        raise ValueError(f"{topic}: log_time_ns must be in [0, 2^64) ns, got {t}")
    return t


def _strict_json(message: Mapping[str, Any]) -> str:
    return json.dumps(message, separators=(",", ":"), allow_nan=False, default=_to_builtin)


def _builtin_tree(message: Any) -> Any:
    """``message`` with numpy arrays and scalars as lists and Python numbers (for validation)."""
    if isinstance(message, Mapping):
        return {k: _builtin_tree(v) for k, v in message.items()}
    if isinstance(message, list | tuple):
        return [_builtin_tree(v) for v in message]
    tolist = getattr(message, "tolist", None)
    return tolist() if tolist is not None else message


def _to_builtin(obj: Any) -> Any:
    """JSON fallback for numpy arrays and scalars (anything with ``tolist``)."""
    tolist = getattr(obj, "tolist", None)
    if tolist is not None:
        return tolist()
    raise TypeError(f"object of type {type(obj).__name__} is not JSON serialisable")


class TelemetryWriter:
    """Write a hytrack MCAP log; a context manager.

    Parameters
    ----------
    path : str or Path
        Output file; overwritten if it exists.
    metadata : dict[str, str]
        The ``hytrack.run`` metadata record: ``config_json`` (the resolved config as JSON) and
        the versions ``hytrack``, ``python``, ``numpy``, ``numba``, ``mcap`` and ``command``
        (see :func:`run_metadata`). MCAP metadata is str -> str; other value types are refused.
    config_toml : str or None
        The resolved config as TOML text, stored as the attachment ``config.toml``.
    flush_interval_s : float
        Maximum wall time between chunk flushes [s]; bounds what a crash can lose.
    chunk_size : int
        Uncompressed bytes per chunk (:data:`CHUNK_SIZE`).
    validate : bool
        Check every message against its schema before writing (slow; for tests and debugging).
    stats : bool
        Keep the review summary of what is written (:class:`logs.runstats.RunStats`, constant
        memory) and store it in the ``hytrack.summary`` metadata record when the file is
        finished, so ``hytrack review`` needs no second read of the log.
    clock : callable
        Wall clock for the flush interval, ``time.monotonic`` by default [s].
    space_bytes : int or None
        Fault injection for tests: the file has room for this many bytes, as on a disk that
        fills (:class:`logs.logstream.LogStream`).
    tee : callable or None
        ``tee(channel_id, log_time_ns, data)`` for every message as it goes into the file
        (its channel, log time and encoded bytes): the live view of a run
        (:class:`logs.live.LiveServer`). None: nothing else sees them.

    A write the OS refuses (a full disk) raises :class:`logs.logstream.LogWriteError` from
    whichever call hit it; the file is then cut back to its last whole chunk (readable, no
    summary), and :meth:`close` only closes it.

    Examples
    --------
    >>> with TelemetryWriter("run.mcap", metadata=run_metadata(cfg), config_toml=text) as w:
    ...     w.write(schemas.VEHICLE_STATE, t_ns, state_dict)  # doctest: +SKIP
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        metadata: Mapping[str, str],
        config_toml: str | None,
        flush_interval_s: float = 1.0,
        chunk_size: int = CHUNK_SIZE,
        validate: bool = False,
        clock: Callable[[], float] = time.monotonic,
        stats: bool = True,
        space_bytes: int | None = None,
        tee: Callable[[int, int, bytes], None] | None = None,
    ) -> None:
        if not callable(getattr(Writer, "flush", None)):  # pragma: no cover - old mcap
            raise RuntimeError(
                f"mcap {_version('mcap')} has no Writer.flush(): a crash would lose the open "
                "chunk; install mcap >= 1.6"
            )
        if not flush_interval_s > 0:
            raise ValueError(f"flush_interval_s must be > 0 s, got {flush_interval_s!r}")
        bad = {k: v for k, v in metadata.items() if not (isinstance(k, str) and isinstance(v, str))}
        if bad:
            raise TypeError(f"MCAP metadata must map str to str; offending entries: {bad!r}")
        self.path = Path(path)
        self._tee = tee
        self.flush_interval_s = float(flush_interval_s)
        self._validate = validate
        self._clock = clock
        self._stats = RunStats() if stats else None
        # the statistics read the values of the topics they have a handler for, the times of all
        self._decoder = _Scanner(ScanResult(), None, values_of=STATS_VALUE_TOPICS)
        self._closed = False
        self._stream = LogStream(self.path, space_bytes=space_bytes)
        try:
            self._writer = Writer(
                self._stream, compression=CompressionType.ZSTD, chunk_size=chunk_size
            )
            self._writer.start(profile="", library=f"hytrack logs.writer; {_mcap_library()}")
            self._writer.add_metadata(schemas.RUN_METADATA_NAME, dict(metadata))
            if config_toml is not None:
                self._writer.add_attachment(
                    create_time=time.time_ns(),  # wall time of the run [ns since Unix epoch]
                    log_time=0,  # simulated time [ns]
                    name=schemas.CONFIG_ATTACHMENT_NAME,
                    media_type=schemas.CONFIG_ATTACHMENT_MEDIA_TYPE,
                    data=config_toml.encode(),
                )
            schema_ids: dict[str, int] = {}
            self._channel_ids: dict[str, int] = {}
            records = []  # the schemas and channels, in the data section before any message
            for spec in schemas.TOPICS.values():
                if spec.schema_name not in schema_ids:
                    sid = schema_ids[spec.schema_name] = self._writer.register_schema(
                        spec.schema_name, spec.schema_encoding, spec.schema_bytes
                    )
                    records.append(
                        schema_record(
                            sid, spec.schema_name, spec.schema_encoding, spec.schema_bytes
                        )
                    )
                sid = schema_ids[spec.schema_name]
                cid = self._channel_ids[spec.topic] = self._writer.register_channel(
                    spec.topic, spec.message_encoding, sid
                )
                records.append(channel_record(cid, sid, spec.topic, spec.message_encoding))
                self._decoder.channels[cid] = _Channel(
                    spec.topic, spec.message_encoding, spec.layout
                )
            check_writer(self._writer)
            self._writer._Writer__flush()  # type: ignore[attr-defined]
            self._stream.write(b"".join(records))
            self._stream.keep()
            self._chunks = ChunkBuilder(
                self._writer,
                self._stream,
                chunk_size,
                on_chunk=None if self._stats is None else self._chunk_stats,
            )
            self._append = self._chunks.add
            # Sequence numbers per channel (MCAP Message.sequence), to spot gaps.
            self._sequence = dict.fromkeys(self._channel_ids.values(), 0)
            self._stream.flush()
        except BaseException:
            self._stream.close()
            raise
        self.message_count = 0
        self.flush_count = 0
        self._next_flush = self._clock() + self.flush_interval_s

    # -- context manager -------------------------------------------------------------------
    def __enter__(self) -> TelemetryWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # -- writing ---------------------------------------------------------------------------
    def write(self, topic: str, log_time_ns: int, message: Mapping[str, Any]) -> None:
        """Append one message.

        Parameters
        ----------
        topic : str
            One of :data:`logs.schemas.TOPICS`.
        log_time_ns : int
            Simulated time of the message [ns], >= 0; also used as publish time.
        message : dict
            The message; numpy arrays and scalars are accepted. Numeric hytrack topics are
            encoded as CDR (:mod:`logs.cdr`), the others as JSON.

        Raises
        ------
        ValueError
            Unknown topic, a non-finite number (NaN or infinity) anywhere in the message, a
            negative or non-integer time, a message that breaks its schema (a missing or extra
            field; anything with ``validate=True``), or a closed writer.
        TypeError
            A value the encoding cannot represent.
        """
        spec = self._check(topic)
        if self._validate:
            problems = schemas.validate_message(topic, _builtin_tree(message))
            if problems:
                raise ValueError(f"{topic}: message breaks its schema: " + "; ".join(problems))
        layout = spec.layout
        if layout is not None:
            try:
                values = layout.flatten(message)
            except ValueError as e:
                raise ValueError(f"{topic}: message breaks its schema: {e}") from None
            self.write_values(topic, log_time_ns, values)
            return
        try:
            if topic in _FREE_TEXT_TOPICS:  # text could hold "null": the strict, slower encoder
                data = _strict_json(message).encode()
            else:
                data = orjson.dumps(message, default=_to_builtin, option=orjson.OPT_SERIALIZE_NUMPY)
                if b"null" in data:  # orjson writes NaN and +-inf as null; no field is nullable
                    raise ValueError("Out of range float values are not JSON compliant")
        except ValueError as e:
            raise ValueError(
                f"{topic} at t = {log_time_ns} ns: non-finite number (NaN or infinity): {e}"
            ) from None
        except TypeError as e:
            raise TypeError(f"{topic} at t = {log_time_ns} ns: {e}") from None
        self._add(topic, log_time_ns, data)

    def write_values(self, topic: str, log_time_ns: int, values: Sequence[Any]) -> None:
        """Append one message of a CDR topic given as its flat values (schema order, arrays
        spread: :attr:`logs.cdr.CdrLayout.fields`): one ``struct.pack``. Same refusals as
        :meth:`write`."""
        spec = self._check(topic)
        layout = spec.layout
        if layout is None:
            raise ValueError(f"{topic} is a JSON topic: write it with write()")
        floats = [v for v in values if v.__class__ is float]
        if not math.isfinite(sum(floats)) and not all(map(math.isfinite, floats)):
            raise ValueError(
                f"{topic} at t = {log_time_ns} ns: non-finite number (NaN or infinity)"
            )
        try:
            data = layout.pack(values)
        except struct.error as e:
            raise TypeError(f"{topic} at t = {log_time_ns} ns: {e}") from None
        self._add(topic, log_time_ns, data)

    def add_packed(self, topic: str, log_time_ns: int, data: bytes, *, check: bool = False) -> None:
        """Append a CDR message already packed (``topic``'s layout); ``check``: refuse it if
        a value is not finite (a caller that knows its values are finite skips the check)."""
        spec = self._check(topic)
        layout = spec.layout
        if layout is None or len(data) != layout.size:
            raise ValueError(f"{topic}: not a packed CDR message of its layout")
        if check:
            floats = [v for v in layout.struct.unpack(data)[1:] if v.__class__ is float]
            if not all(map(math.isfinite, floats)):
                raise ValueError(
                    f"{topic} at t = {log_time_ns} ns: non-finite number (NaN or infinity)"
                )
        self._add(topic, log_time_ns, data)

    def channel_id(self, topic: str) -> int:
        """The MCAP channel id of ``topic`` (for :meth:`add_step`)."""
        self._check(topic)
        return self._channel_ids[topic]

    def add_step(self, log_time_ns: int, messages: Sequence[tuple[int, bytes]]) -> None:
        """Append messages already encoded, all at ``log_time_ns``: ``(channel id, bytes)``
        with the bytes a valid message of the channel's encoding with finite numbers (the
        caller's guarantee: the spool writer packs them from checked floats). The fast path of
        a controller step: no check per message."""
        if self._closed:
            raise ValueError(f"TelemetryWriter for {self.path} is closed")
        if log_time_ns.__class__ is not int or not 0 <= log_time_ns < _MAX_TIME_NS:
            log_time_ns = _checked_time("add_step", log_time_ns)
        self._chunks.add_many(log_time_ns, messages, self._sequence)
        self.message_count += len(messages)
        if self._tee is not None:
            for channel_id, data in messages:
                self._tee(channel_id, log_time_ns, data)
        now = self._clock()
        if now >= self._next_flush:
            self._flush(now)

    def reserve_sequence(self, channel_id: int, n: int) -> int:
        """The sequence number of the next message of ``channel_id``, the counter advanced by
        ``n`` (the caller numbers ``n`` messages it builds itself, :meth:`add_block`)."""
        first = self._sequence[channel_id] + 1
        self._sequence[channel_id] += n
        return first

    def add_block(
        self,
        data: bytes,
        channel: np.ndarray,
        log_time_ns: np.ndarray,
        offset: np.ndarray,
        unit_ends: np.ndarray,
    ) -> None:
        """Append whole Message records built by the caller, as the :meth:`add_step` calls
        that ``unit_ends`` delimit would (:meth:`logs.chunks.ChunkBuilder.add_block`): the
        same guarantee as :meth:`add_step` (valid messages with finite numbers), log times
        in [0, 2^64) ns, sequence numbers taken with :meth:`reserve_sequence`."""
        if self._closed:
            raise ValueError(f"TelemetryWriter for {self.path} is closed")
        if len(channel):
            self._chunks.add_block(data, channel, log_time_ns, offset, unit_ends)
        self.message_count += len(channel)
        if self._tee is not None:
            view = memoryview(data)
            for cid, t, at in zip(
                channel.tolist(), log_time_ns.tolist(), offset.tolist(), strict=True
            ):
                size = int.from_bytes(view[at + 1 : at + 9], "little") - 22  # the record's length
                start = at + MESSAGE_HEADER_BYTES
                self._tee(cid, t, view[start : start + size])
        now = self._clock()
        if now >= self._next_flush:
            self._flush(now)

    def add_metadata(self, name: str, metadata: Mapping[str, str]) -> None:
        """Add a metadata record (str -> str), e.g. what is only known at the end of a run."""
        if self._closed:
            raise ValueError(f"TelemetryWriter for {self.path} is closed")
        self._writer.add_metadata(name, dict(metadata))

    def _check(self, topic: str) -> schemas.TopicSpec:
        spec = schemas.TOPICS.get(topic)
        if spec is None or topic not in self._channel_ids:
            raise ValueError(
                f"unknown telemetry topic {topic!r}; known topics: {', '.join(self._channel_ids)}"
            )
        if self._closed:
            raise ValueError(f"TelemetryWriter for {self.path} is closed")
        return spec

    def _add(self, topic: str, log_time_ns: int, data: bytes) -> None:
        if log_time_ns.__class__ is not int or not 0 <= log_time_ns < _MAX_TIME_NS:
            # checked before mcap sees it: a bad time would corrupt the open chunk
            log_time_ns = _checked_time(topic, log_time_ns)
        channel_id = self._channel_ids[topic]
        seq = self._sequence[channel_id] + 1
        self._sequence[channel_id] = seq
        self._append(channel_id, log_time_ns, data, seq)
        self.message_count += 1
        if self._tee is not None:
            self._tee(channel_id, log_time_ns, data)
        now = self._clock()
        if now >= self._next_flush:
            self._flush(now)

    def _chunk_stats(self, data: bytes, starts: dict[int, list[int]]) -> None:
        """Feed the statistics a written chunk's messages, decoded from its bytes."""
        assert self._stats is not None
        for batch in self._decoder.messages(data, starts):
            self._stats.feed(batch.topic, batch.log_time_ns, batch.values)

    @property
    def stats(self) -> RunStats | None:
        """The statistics of what was written so far (after :meth:`flush_stats`), or None."""
        return self._stats

    def flush_stats(self) -> None:
        """Feed the statistics every message written so far (closes the open chunk)."""
        if not self._closed:
            self._chunks.finalize()

    def write_log(
        self,
        log_time_ns: int,
        level: schemas.LogLevel | int,
        message: str,
        *,
        name: str = "hytrack",
        file: str = "",
        line: int = 0,
    ) -> None:
        """Write a human-readable ``foxglove.Log`` entry on ``/log`` at ``log_time_ns`` [ns]."""
        entry = schemas.log_entry(log_time_ns, level, message, name=name, file=file, line=line)
        self.write(schemas.LOG, log_time_ns, entry)

    def flush(self) -> None:
        """Close the open chunk and push everything to the OS (no fsync)."""
        if not self._closed:
            self._flush(self._clock())

    def _flush(self, now: float) -> None:
        self._chunks.finalize()
        self._writer._Writer__flush()  # type: ignore[attr-defined]
        self._stream.flush()
        self.flush_count += 1
        self._next_flush = now + self.flush_interval_s

    def close(self) -> None:
        """Finish the file (last chunk, summary, footer) and close it. Idempotent. After a
        failed write (:attr:`error`) it only closes the file, as it was cut back."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._stream.error is None:
                self._chunks.finalize()
                if self._stats is not None:
                    summary = json.dumps(self._stats.summary(), allow_nan=False)
                    self._writer.add_metadata(
                        schemas.SUMMARY_METADATA_NAME, {"summary_json": summary}
                    )
                self._writer.finish()
                self._stream.keep()
        finally:
            self._stream.close()

    @property
    def error(self) -> LogWriteError | None:
        """The failed write that cut the file back, None while every write went through."""
        return self._stream.error

    @property
    def closed(self) -> bool:
        """True once :meth:`close` has run."""
        return self._closed


# ---------------------------------------------------------------------------------------------
# Run metadata
# ---------------------------------------------------------------------------------------------
def _version(dist: str) -> str:
    try:
        return importlib_metadata.version(dist)
    except importlib_metadata.PackageNotFoundError:
        return "not installed"


def _mcap_library() -> str:
    return f"mcap-python {_version('mcap')}"


def package_versions() -> dict[str, str]:
    """Versions of hytrack, Python, numpy, numba and mcap as strings."""
    return {
        "hytrack": _version("hytrack"),
        "python": sys.version.split()[0],
        "numpy": _version("numpy"),
        "numba": _version("numba"),
        "mcap": _version("mcap"),
    }


def run_metadata(config: Mapping[str, Any], command: list[str] | None = None) -> dict[str, str]:
    """The ``hytrack.run`` metadata record for a run.

    Parameters
    ----------
    config : mapping
        The resolved config (JSON-serialisable; NaN refused), stored as ``config_json``.
    command : list of str, optional
        The command line, ``sys.argv`` by default; stored as ``shlex.join(command)``.
    """
    argv = sys.argv if command is None else command
    return {
        "config_json": json.dumps(config, sort_keys=True, allow_nan=False, default=_to_builtin),
        **package_versions(),
        "command": shlex.join(argv),
    }


def _benchmark(n: int = 20_000) -> dict[str, float]:
    """Mean cost of :meth:`TelemetryWriter.write` per topic on this machine [µs]."""
    import random
    import tempfile

    rnd = random.Random(1)

    def v(k: int) -> list[float]:
        return [rnd.uniform(-2, 2) for _ in range(k)]

    msgs: dict[str, dict[str, Any]] = {
        schemas.VEHICLE_STATE: {
            "t_s": 0.0, "p_w_m": v(3), "v_w_m_s": v(3), "q_wb": v(4), "omega_b_rad_s": v(3)
        },
        schemas.REFERENCE: {
            "t_s": 0.0, "p_w_m": v(3), "v_w_m_s": v(3), "a_w_m_s2": v(3),
            "jerk_w_m_s3": v(3), "snap_w_m_s4": v(3),
        },
        schemas.COMMAND: {
            "t_s": 0.0, "thrust_n": 9.81, "torque_b_nm": v(3), "thrust_applied_n": 9.81,
            "torque_applied_b_nm": v(3), "saturated": False,
        },
        schemas.TRACKER: {
            "t_s": 0.0, "h": 1, "jump": False, "V0": 1.1, "V1": 2.2, "V2": 3.3,
            "jump_gap": 0.0, "p0_w_m": v(3), "v0_w_m_s": v(3), "position_error_m": 1.2,
            "q0_wb": v(4), "q1": v(4), "omega0_b_rad_s": v(3), "omega0_dot_b_rad_s2": v(3),
            "omega1_star_rad_s": v(3), "omega1_rad_s": v(3), "omega_error_rad_s": 0.3,
            "T0_n": 9.9, "thrust_dir_w": v(3),
        },
        schemas.VEHICLE_POSE: schemas.pose_in_frame(0, v(3), v(4)),
    }  # fmt: skip
    for m in msgs.values():
        for key, val in m.items():
            if isinstance(val, float) and key != "t_s":
                m[key] = rnd.uniform(-2, 2)
    result: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as d:
        with TelemetryWriter(Path(d) / "bench.mcap", metadata={}, config_toml=None) as w:
            for topic, msg in msgs.items():
                t0 = time.perf_counter()
                for i in range(n):
                    msg["t_s"] = i * 1e-3
                    w.write(topic, i * 1_000_000, msg)
                result[topic] = (time.perf_counter() - t0) / n * 1e6
        result["mean"] = sum(result.values()) / len(msgs)
    return result


if __name__ == "__main__":  # pragma: no cover
    for name, us in _benchmark().items():
        print(f"{name:20s} {us:7.2f} µs per write")
