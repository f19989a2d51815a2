"""What the figures of ``hytrack review`` draw, decimated for display with exact extrema.

A one-hour flight has 900 000 steps per topic; a figure is some thousand pixels wide. The
review streams the log (:mod:`logs.scan`) into a :class:`DisplayLog`, which keeps per topic at
most a fixed number of time buckets and, in each, the first and last sample and the samples
where each plotted value is smallest and largest (:class:`MinMaxDecimator`, the "M4" idea
generalised to several values). A line through the kept samples touches every extremum the
full series has, at its time: a spike, a jump or a settling threshold crossing is never
smoothed away. Buckets start narrow and double in width as the series grows (so the length
need not be known in advance: a truncated log is read the same way), which keeps memory
fixed. Samples are kept whole (every field), so series of one topic share their times.

The timing histograms (real-time runs) come from :class:`logs.runstats.LogHistogram` buckets
(value and count), not from samples.

:class:`DisplayLog` answers the calls the figures make of a :class:`logs.reader.LogData`
(``count``, ``series``, ``time_range_s``, ``config_toml``), so the same figure code draws a
short log read whole and a long one decimated.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from logs import schemas
from logs.reader import _field_getter
from logs.runstats import MAX_JUMPS_LISTED, LogHistogram

__all__ = ["DISPLAY_BUCKETS", "DisplayLog", "MinMaxDecimator"]

#: Time buckets per topic, and the values whose extrema each bucket keeps.
DISPLAY_BUCKETS: dict[str, tuple[int, Callable[[np.ndarray], np.ndarray]]] = {
    schemas.TRACKER: (
        800,
        lambda v: np.column_stack(
            (v["position_error_m"], v["omega_error_rad_s"], v["V2"], v["h"].astype(np.float64))
        ),
    ),
    schemas.COMMAND: (
        400,
        lambda v: np.column_stack(
            (v["thrust_n"], v["thrust_applied_n"], v["torque_b_nm"], v["torque_applied_b_nm"])
        ),
    ),
    schemas.VEHICLE_STATE: (800, lambda v: np.asarray(v["p_w_m"], dtype=np.float64)),
    schemas.REFERENCE: (800, lambda v: np.asarray(v["p_w_m"], dtype=np.float64)),
}


def _first_per_segment(segment: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Index of the first True of ``mask`` in each segment (segments numbered, sorted)."""
    idx = np.flatnonzero(mask)
    _, first = np.unique(segment[idx], return_index=True)
    return idx[first]


def _kept_rows(bucket: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """Indexes of the rows a bucketed, time-ordered batch keeps: per bucket the first and last
    row and the first row where each key column is smallest and largest."""
    n = len(bucket)
    if n == 0:
        return np.empty(0, np.int64)
    starts = np.flatnonzero(np.r_[True, bucket[1:] != bucket[:-1]])
    lengths = np.diff(np.r_[starts, n])
    segment = np.repeat(np.arange(len(starts)), lengths)
    keep = [starts, starts + lengths - 1]
    for j in range(keys.shape[1]):
        col = keys[:, j]
        for reduce in (np.fmin.reduceat, np.fmax.reduceat):
            extreme = reduce(col, starts)
            keep.append(_first_per_segment(segment, col == np.repeat(extreme, lengths)))
    return np.unique(np.concatenate(keep))


class MinMaxDecimator:
    """At most ``buckets`` time buckets of a series, each keeping the rows of
    :func:`_kept_rows` (module docstring). Rows come in time order, in batches."""

    def __init__(self, buckets: int, keys: Callable[[np.ndarray], np.ndarray]) -> None:
        self.buckets = buckets
        self.keys = keys
        self.t0: float | None = None
        self.width = 0.0
        self.t = np.empty(0)
        self.rows: np.ndarray | None = None
        self._done = 0  # kept rows before the last bucket: final

    def feed(self, t: np.ndarray, rows: np.ndarray, span_hint_s: float | None = None) -> None:
        if not len(t):
            return
        if self.t0 is None:
            self.t0 = float(t[0])
            guess = (span_hint_s or 0.0) / self.buckets
            self.width = guess if guess > 0 else 1e-6
            self.rows = rows[:0]
        assert self.rows is not None
        t_all = np.concatenate((self.t[self._done :], t))
        rows_all = np.concatenate((self.rows[self._done :], rows))
        grew = False
        while (float(t_all[-1]) - self.t0) / self.width >= self.buckets:
            self.width *= 2.0
            grew = True
        if grew:  # wider buckets: every kept row is bucketed again
            t_all = np.concatenate((self.t, t))
            rows_all = np.concatenate((self.rows, rows))
            self._done = 0
        bucket = np.floor((t_all - self.t0) / self.width).astype(np.int64)
        keep = _kept_rows(bucket, self.keys(rows_all))
        head_t, head_rows = self.t[: self._done], self.rows[: self._done]
        self.t = np.concatenate((head_t, t_all[keep]))
        self.rows = np.concatenate((head_rows, rows_all[keep]))
        last_bucket = bucket[keep][-1]
        self._done = len(head_t) + int(np.searchsorted(bucket[keep], last_bucket))

    def result(self) -> tuple[np.ndarray, np.ndarray | None]:
        return self.t, self.rows


class DisplayLog:
    """A log as its figures see it, built by :meth:`feed` from a stream of batches.

    Parameters
    ----------
    path, config_toml, truncated
        The file's.
    counts
        Messages per topic of the whole (windowed) log: what ``count`` answers.
    span_hint_s
        The expected time span [s] (sets the first bucket width; None: start narrow).
    """

    def __init__(
        self,
        path: Path,
        *,
        config_toml: str | None = None,
        truncated: bool = False,
        span_hint_s: float | None = None,
    ) -> None:
        self.path = path
        self.config_toml = config_toml
        self.truncated = truncated
        self.span_hint_s = span_hint_s
        self.counts: dict[str, int] = dict.fromkeys(schemas.TOPICS, 0)
        self.decimators = {t: MinMaxDecimator(n, k) for t, (n, k) in DISPLAY_BUCKETS.items()}
        self.jumps: list[dict[str, Any]] = []
        self.latency = LogHistogram()
        self.jitter_positive = LogHistogram()
        self.jitter_negative = LogHistogram()
        self._first: int | None = None
        self._last: int | None = None
        self._cache: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]] = {}

    def feed(self, topic: str, t_ns: np.ndarray, values: Any) -> None:
        n = len(t_ns)
        if not n:
            return
        self.counts[topic] = self.counts.get(topic, 0) + n
        lo, hi = int(t_ns.min()), int(t_ns.max())
        self._first = lo if self._first is None else min(self._first, lo)
        self._last = hi if self._last is None else max(self._last, hi)
        t = t_ns.astype(np.float64) * 1e-9
        decimator = self.decimators.get(topic)
        if decimator is not None:
            if not isinstance(values, np.ndarray):  # a JSON log (written before CDR)
                values = _structured(topic, values)
            decimator.feed(t, values, self.span_hint_s)
        elif topic == schemas.JUMP_EVENT:
            room = MAX_JUMPS_LISTED - len(self.jumps)
            self.jumps += list(values[:room])
        elif topic == schemas.VEHICLE_TIMING:
            self.latency.add(values["latency_s"])
        elif topic == schemas.CONTROLLER_TIMING:
            j = np.asarray(values["jitter_s"], dtype=np.float64)
            self.jitter_positive.add(j[j >= 0])
            self.jitter_negative.add(-j[j < 0])
        self._cache.clear()

    # -- what the figures ask ---------------------------------------------------------------
    def count(self, topic: str) -> int:
        return self.counts.get(topic, 0)

    def time_range_s(self) -> tuple[float, float] | None:
        if self._first is None or self._last is None:
            return None
        return self._first * 1e-9, self._last * 1e-9

    def series(self, topic: str, field: str) -> tuple[np.ndarray, np.ndarray]:
        """(t [s], values) of a field of the kept samples (``LogData.series``' notation)."""
        key = (topic, field)
        if key in self._cache:
            return self._cache[key]
        if topic == schemas.JUMP_EVENT:
            getter = _field_getter(field)
            values = np.asarray([getter(m) for m in self.jumps], dtype=np.float64)
            out = (np.asarray([m["t_s"] for m in self.jumps], dtype=np.float64), values)
        else:
            decimator = self.decimators.get(topic)
            if decimator is None or decimator.rows is None:
                raise KeyError(f"{topic}: not kept for display")
            t, rows = decimator.result()
            assert rows is not None
            name, _, index = field.partition("[")
            column = rows[name]
            if index:
                column = column[:, int(index.rstrip("]"))]
            out = (t, np.asarray(column))
        self._cache[key] = out
        return out

    def timing_ms(self, topic: str) -> tuple[np.ndarray, np.ndarray]:
        """(value [ms], count) of the histogram buckets of the latency (``/sitl/timing``) or
        the signed jitter (``/ctl/timing``)."""
        if topic == schemas.VEHICLE_TIMING:
            v, c = self.latency.buckets()
            return v * 1e3, c
        pv, pc = self.jitter_positive.buckets()
        nv, nc = self.jitter_negative.buckets()
        return np.concatenate((-nv[::-1], pv)) * 1e3, np.concatenate((nc[::-1], pc))


def _structured(topic: str, messages: list[dict[str, Any]]) -> np.ndarray:
    """JSON messages of a numeric topic as the structured array of its CDR layout; a field an
    older log lacks is 0."""
    layout = schemas.TOPICS[topic].layout
    assert layout is not None
    out = np.zeros(len(messages), dtype=layout.dtype)
    for f in layout.fields:
        if messages and f.name in messages[0]:
            out[f.name] = [m[f.name] for m in messages]
    return out


def rows_kept(log: DisplayLog) -> dict[str, int]:
    """Samples kept per decimated topic (what a figure draws at most)."""
    return {t: 0 if d.rows is None else len(d.rows) for t, d in log.decimators.items()}
