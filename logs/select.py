"""Time-range selection of a log: ``hytrack review --from S --to S``.

:func:`select_time_range` returns a :class:`~logs.reader.LogData` holding only the messages whose
log time (simulated time) lies in ``[t_from_s, t_to_s]``, so that everything computed from it
(summary, per-topic statistics, figures, CSV, HTML) sees the same window. The metadata, the
attachments and the truncation flag of the file are kept as they are.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from base.errors import HytrackError
from logs.reader import LogData, TopicData

__all__ = ["TimeRangeError", "check_time_range", "select_time_range"]


class TimeRangeError(HytrackError, ValueError):
    """``--from``/``--to`` outside the log's time span or in the wrong order."""


def _span_text(span: tuple[float, float]) -> str:
    return f"[{span[0]:.6g}, {span[1]:.6g}] s"


def check_time_range(
    span_s: tuple[float, float] | None,
    t_from_s: float | None,
    t_to_s: float | None,
    *,
    where: str = "the log",
) -> tuple[float, float] | None:
    """Validate a requested window against the log's span; the window to select, or None.

    Parameters
    ----------
    span_s : (float, float) or None
        First and last log time of the log [s] (:meth:`LogData.time_range_s`); None for a log
        without messages.
    t_from_s, t_to_s : float or None
        Requested start and end [s] of simulated time; None for the log's own start or end.
    where : str
        How to name the log in an error (its file name when several logs are reviewed).

    Returns
    -------
    (float, float) or None
        The window ``(t_from_s, t_to_s)``; None if neither bound was given.

    Raises
    ------
    TimeRangeError
        With one line naming the option and the allowed range: a bound that is not finite or
        lies outside the span, or ``--from`` not before ``--to``.
    """
    if t_from_s is None and t_to_s is None:
        return None
    if span_s is None:
        raise TimeRangeError(f"--from/--to: {where} has no messages, so no time range to select")
    lo, hi = span_s
    for option, value in (("--from", t_from_s), ("--to", t_to_s)):
        if value is not None and not (math.isfinite(value) and lo <= value <= hi):
            raise TimeRangeError(
                f"{option} must be a time in {_span_text(span_s)} (the span of {where}),"
                f" got {value:g}"
            )
    start = lo if t_from_s is None else float(t_from_s)
    end = hi if t_to_s is None else float(t_to_s)
    if not start < end:
        raise TimeRangeError(
            f"--from must be before --to (both in {_span_text(span_s)}), got --from {start:g}"
            f" --to {end:g}"
        )
    return start, end


def _slice(data: TopicData, lo_ns: int, hi_ns: int) -> TopicData:
    keep = (data.log_time_ns >= lo_ns) & (data.log_time_ns <= hi_ns)
    idx = np.flatnonzero(keep)
    return replace(
        data,
        log_time_ns=data.log_time_ns[idx],
        publish_time_ns=data.publish_time_ns[idx],
        sequence=data.sequence[idx],
        messages=[data.messages[i] for i in idx],
        file_index=data.file_index[idx] if len(data.file_index) == len(data) else data.file_index,
    )


def select_time_range(log: LogData, t_from_s: float, t_to_s: float) -> LogData:
    """The messages of ``log`` with ``t_from_s <= log time <= t_to_s`` [s], as a new LogData.

    Bounds are rounded to whole nanoseconds, the unit of MCAP log time. Every topic is kept,
    possibly with no messages; metadata, attachments, ``truncated`` and ``stop_reason`` are
    those of the file.
    """
    lo_ns, hi_ns = round(t_from_s * 1e9), round(t_to_s * 1e9)
    topics = {name: _slice(data, lo_ns, hi_ns) for name, data in log.topics.items()}
    return replace(log, topics=topics, _series_cache={})
