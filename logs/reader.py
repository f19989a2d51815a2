"""Read a hytrack MCAP log, complete or truncated, into plain Python and numpy.

A run that crashed leaves a file without summary and footer: ``make_reader(...).get_summary()``
raises on it and ``NonSeekingReader`` with its default ``log_time_order=True`` yields nothing.
:func:`read_log` therefore streams the records in file order with mcap's ``StreamReader``
(what ``NonSeekingReader(log_time_order=False)`` does underneath, but also keeping the metadata
and attachment records) and stops at the first incomplete record, flagging the log as
truncated. Messages of a topic are returned sorted by log time.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from base.errors import HytrackError
from logs.logfile import LogInfoError, log_info
from logs.runrecords import RunRecords
from logs.scan import Batch, ScanError, ScanResult, scan

__all__ = ["LogData", "LogReadError", "TopicData", "read_log", "summary_message_counts"]


class LogReadError(HytrackError):
    """The file cannot be read as a hytrack log (missing, not MCAP, unreadable)."""


@dataclass
class TopicData:
    """All messages of one topic, in log-time order.

    Attributes
    ----------
    log_time_ns : ndarray of int64, shape (N,)
        MCAP log time of each message: simulated time [ns].
    publish_time_ns : ndarray of int64, shape (N,)
        MCAP publish time of each message [ns] (hytrack writes ``publish_time = log_time``).
    sequence : ndarray of int64, shape (N,)
        MCAP sequence numbers (1, 2, ... per channel as written by ``logs.writer``).
    messages : list of dict
        The decoded JSON messages.
    schema_name : str
        MCAP schema name of the channel, e.g. ``"hytrack.VehicleState"``.
    file_index : ndarray of int64, shape (N,)
        Position of each message among all messages of the file, in file order (0, 1, ...
        over every topic): the order the writer wrote them in. It tells a file's own order
        among messages of equal log time (the messages above are sorted by log time, stably).
    """

    log_time_ns: np.ndarray
    publish_time_ns: np.ndarray
    sequence: np.ndarray
    messages: list[dict[str, Any]]
    schema_name: str = ""
    file_index: np.ndarray = field(default_factory=lambda: np.empty(0, np.int64))

    def __len__(self) -> int:
        return len(self.messages)

    @property
    def t_s(self) -> np.ndarray:
        """Log time of each message as simulated time [s]."""
        return self.log_time_ns.astype(np.float64) * 1e-9


@dataclass
class LogData(RunRecords):
    """The content of a hytrack MCAP log.

    Attributes
    ----------
    path : Path
        The file read.
    topics : dict[str, TopicData]
        Every channel found, including those without messages.
    metadata : dict[str, dict[str, str]]
        Metadata records by name (hytrack writes one, ``"hytrack.run"``).
    attachments : dict[str, bytes]
        Attachment data by name (hytrack writes one, ``"config.toml"``).
    truncated : bool
        True if the file has no footer (the writing process did not finish it), ends in an
        incomplete or corrupt record, or lacks its closing magic; the messages read are those
        before that point.
    stop_reason : str or None
        Why reading stopped before the footer, for truncated logs.
    library : str
        The writer's library string from the MCAP header.
    """

    path: Path
    topics: dict[str, TopicData]
    metadata: dict[str, dict[str, str]]
    attachments: dict[str, bytes]
    truncated: bool
    stop_reason: str | None = None
    library: str = ""
    _series_cache: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]] = field(
        default_factory=dict, repr=False
    )

    # -- convenience -----------------------------------------------------------------------
    def messages(self, topic: str) -> list[dict[str, Any]]:
        """Decoded messages of ``topic`` in log-time order (empty if the topic is absent)."""
        data = self.topics.get(topic)
        return [] if data is None else data.messages

    def count(self, topic: str) -> int:
        """Number of messages of ``topic`` (0 if absent)."""
        data = self.topics.get(topic)
        return 0 if data is None else len(data)

    def time_range_s(self) -> tuple[float, float] | None:
        """(first, last) log time over all messages [s]; None if the log has no messages."""
        firsts = [d.log_time_ns[0] for d in self.topics.values() if len(d)]
        lasts = [d.log_time_ns[-1] for d in self.topics.values() if len(d)]
        if not firsts:
            return None
        return int(min(firsts)) * 1e-9, int(max(lasts)) * 1e-9

    def series(self, topic: str, field: str) -> tuple[np.ndarray, np.ndarray]:
        """A field of every message of ``topic`` as a numpy array over log time.

        Parameters
        ----------
        topic : str
            e.g. ``"/tracker"``.
        field : str
            A key, a dotted path into nested objects and optionally an index, in Foxglove's
            notation: ``"position_error_m"``, ``"p_w_m"``, ``"p_w_m[2]"``,
            ``"pose.position.z"``.

        Returns
        -------
        t_s : ndarray, shape (N,)
            Log time of each message [s].
        values : ndarray, shape (N,) or (N, k)
            The field's values (float for numbers, bool for booleans; arrays give a column per
            element).

        Raises
        ------
        KeyError
            If the topic is absent or a message lacks the field.
        """
        key = (topic, field)
        cached = self._series_cache.get(key)
        if cached is not None:
            return cached
        if topic not in self.topics:
            raise KeyError(f"topic {topic!r} not in log {self.path}; topics: {list(self.topics)}")
        data = self.topics[topic]
        getter = _field_getter(field)
        try:
            values = [getter(m) for m in data.messages]
        except (KeyError, IndexError, TypeError) as e:
            raise KeyError(f"{topic}: field {field!r} not found in a message ({e})") from None
        if values and all(isinstance(v, bool) for v in values):
            arr = np.asarray(values, dtype=bool)
        elif values:
            arr = np.asarray(values, dtype=np.float64)
        else:
            arr = np.empty((0,), dtype=np.float64)
        result = (data.t_s, arr)
        self._series_cache[key] = result
        return result


_loads = orjson.loads
"""JSON decoder of the messages: ``orjson`` (~2.5x faster than ``json.loads`` here, same
values; it refuses the non-standard ``NaN``/``Infinity`` that hytrack never writes)."""

_PART = re.compile(r"^([^.\[\]]+)((?:\[\d+\])*)$")


def _field_getter(path: str) -> Any:
    """Compile ``"a.b[1]"`` into a function of a message."""
    steps: list[str | int] = []
    for part in path.split("."):
        m = _PART.match(part)
        if m is None:
            raise KeyError(f"malformed field path {path!r}")
        steps.append(m.group(1))
        steps += [int(i) for i in re.findall(r"\[(\d+)\]", m.group(2))]

    def get(message: Any) -> Any:
        for s in steps:
            message = message[s]
        return message

    return get


def _dicts(values: Any, topic: str) -> list[dict[str, Any]]:
    """A batch's messages as dicts (CDR structured arrays converted field by field)."""
    if not isinstance(values, np.ndarray):
        return list(values)
    names = values.dtype.names or ()
    columns = [values[name].tolist() for name in names]
    return [dict(zip(names, row, strict=True)) for row in zip(*columns, strict=True)]


def read_log(path: str | os.PathLike[str]) -> LogData:
    """Read every message, the metadata and the attachments of a hytrack MCAP log.

    Works on complete files and on files whose writer died (no summary, no footer, possibly a
    partial last record): those are read up to the last complete record and flagged
    ``truncated``. Holds the whole log in memory: for tests and short logs; ``hytrack review``
    streams (:mod:`logs.scan`).

    Parameters
    ----------
    path : str or Path
        The ``.mcap`` file.

    Returns
    -------
    LogData

    Raises
    ------
    LogReadError
        If the file is missing, unreadable, not an MCAP file, or breaks before its header.
    """
    p = Path(path)
    result = ScanResult()
    parts: dict[str, list[Batch]] = {}
    try:
        for batch in scan(p, result):
            parts.setdefault(batch.topic, []).append(batch)
    except ScanError as e:
        raise LogReadError(str(e)) from None
    except OSError as e:
        raise LogReadError(f"cannot read {p}: {e.strerror or e}") from None
    topics: dict[str, TopicData] = {}
    for topic, schema_name in result.topics.items():
        batches = parts.get(topic, [])

        def cat(name: str, batches: list[Batch] = batches) -> np.ndarray:
            if not batches:
                return np.empty(0, np.int64)
            return np.concatenate([getattr(b, name) for b in batches])

        log_t, pub_t, seq, index = (
            cat(n) for n in ("log_time_ns", "publish_time_ns", "sequence", "file_index")
        )
        messages = [m for b in batches for m in _dicts(b.values, topic)]
        order = np.argsort(log_t, kind="stable")  # file order among equal times
        topics[topic] = TopicData(
            log_time_ns=log_t[order],
            publish_time_ns=pub_t[order],
            sequence=seq[order],
            messages=[messages[i] for i in order.tolist()],
            schema_name=schema_name,
            file_index=index[order],
        )
    return LogData(
        path=p,
        topics=topics,
        metadata=result.metadata,
        attachments=result.attachments,
        truncated=result.truncated,
        stop_reason=result.stop_reason,
        library=result.library,
    )


def summary_message_counts(path: str | os.PathLike[str]) -> dict[str, int]:
    """Message count per topic from the file's summary section (its Statistics record).

    This is what seeking readers (Foxglove, PlotJuggler, ``mcap info``) rely on; a file the
    writer did not finish has no summary. Read by :func:`logs.logfile.log_info`.

    Raises
    ------
    LogReadError
        If the file is missing or has no readable summary or statistics (a truncated log).
    """
    p = Path(path)
    try:
        counts = log_info(p).counts
    except LogInfoError as e:
        raise LogReadError(str(e)) from None
    if counts is None:
        raise LogReadError(f"{p}: the file has no summary statistics")
    return counts
