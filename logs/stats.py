"""Per-topic statistics of a log: how many messages, how regular, where they went missing.

For each topic :func:`topic_stats` gives the message count, the mean rate, the first and last log
time, the largest gap between consecutive log times and the number of gaps longer than
:data:`GAP_FACTOR` times the median period: a run of lost packets shows up as such a gap. It
works the same on truncated files (their topics just end early).

Notes
-----
The periods are the intervals between *distinct* log times. ``/ctl/timing`` logs each
controller tick at the simulated time of the latest state received, so several ticks share a
log time; counting their zero intervals would make the median period 0 and every interval a gap.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from logs.reader import LogData

__all__ = ["GAP_FACTOR", "format_topic_stats", "topic_stats"]

#: A gap is an interval longer than this multiple of the topic's median period.
GAP_FACTOR = 2.0


def _one_topic(log_time_ns: np.ndarray) -> dict[str, Any]:
    n = len(log_time_ns)
    stats: dict[str, Any] = {
        "count": n,
        "rate_hz": None,
        "first_s": None,
        "last_s": None,
        "median_period_s": None,
        "max_gap_s": None,
        "max_gap_at_s": None,
        "gaps": 0,
    }
    if n == 0:
        return stats
    t_ns = log_time_ns.astype(np.int64)
    stats["first_s"] = int(t_ns[0]) * 1e-9
    stats["last_s"] = int(t_ns[-1]) * 1e-9
    span_ns = int(t_ns[-1] - t_ns[0])
    if n >= 2 and span_ns > 0:
        stats["rate_hz"] = (n - 1) / (span_ns * 1e-9)
    distinct = np.unique(t_ns)
    if len(distinct) < 2:
        return stats
    periods_ns = np.diff(distinct)
    median_ns = float(np.median(periods_ns))
    k = int(np.argmax(periods_ns))
    stats["median_period_s"] = median_ns * 1e-9
    stats["max_gap_s"] = int(periods_ns[k]) * 1e-9
    stats["max_gap_at_s"] = int(distinct[k]) * 1e-9  # the gap starts after this message
    stats["gaps"] = int(np.count_nonzero(periods_ns > GAP_FACTOR * median_ns))
    return stats


def topic_stats(log: LogData) -> dict[str, dict[str, Any]]:
    """Statistics of every topic of the log (also those without messages), by topic name.

    Returns
    -------
    dict
        ``{topic: {count, rate_hz, first_s, last_s, median_period_s, max_gap_s, max_gap_at_s,
        gaps}}``: message count; mean rate ``(count - 1) / (last - first)`` [Hz]; first and
        last log time [s]; median interval between distinct log times [s]; the largest such
        interval [s] and the log time of the message before it [s]; the number of intervals
        longer than ``GAP_FACTOR`` times the median. None where a topic has too few messages.
    """
    return {name: _one_topic(data.log_time_ns) for name, data in log.topics.items()}


def _cell(x: Any, fmt: str) -> str:
    """``x`` formatted with ``fmt`` (width first, e.g. ``"10.2f"``), or ``-`` at that width."""
    width = int(fmt.split(".")[0])
    return f"{'-':>{width}}" if x is None else f"{x:{fmt}}"


def format_topic_stats(stats: dict[str, dict[str, Any]]) -> str:
    """A fixed-width text table of :func:`topic_stats` (one line per topic)."""
    header = (
        f"  {'topic':<20} {'count':>7} {'rate [Hz]':>10} {'first [s]':>10} {'last [s]':>10}"
        f" {'max gap [s]':>12} {'at [s]':>9} {'gaps > ' + f'{GAP_FACTOR:g}' + 'x median':>17}"
    )
    lines = [header]
    for name, s in stats.items():
        lines.append(
            f"  {name:<20} {s['count']:>7d} {_cell(s['rate_hz'], '10.2f')}"
            f" {_cell(s['first_s'], '10.3f')} {_cell(s['last_s'], '10.3f')}"
            f" {_cell(s['max_gap_s'], '12.4f')} {_cell(s['max_gap_at_s'], '9.3f')}"
            f" {s['gaps']:>17d}"
        )
    return "\n".join(lines)
