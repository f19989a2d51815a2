"""The review summary of a run, kept as the messages go by: constant memory, one pass.

:class:`RunStats` takes the messages of a log in batches (:meth:`RunStats.feed`: one topic's
log times and values, in log-time order per topic) and holds only what the summary prints:
first and last samples, running extrema and where they happened, the settling times, the
nearest samples to the times of ``series``, counters, and the per-topic statistics. The log
writer feeds it the messages it writes (so the summary is in the file when the flight ends,
the ``hytrack.summary`` metadata record), and ``hytrack review`` feeds it the messages it
streams when it must (a time window, a truncated file): one implementation, the same numbers.

Why one file of just over 600 lines: each section of the summary has its accumulator here
(settling, errors, series, height loss, compensation, topics), fed by the one loop of
:class:`RunStats` and read by its one :meth:`~RunStats.summary`; split, each piece would
import the others' layout of the summary.

Exact, except the timing percentiles: latency and jitter go into a histogram with 2^16
logarithmic buckets per octave (:class:`LogHistogram`; only the buckets hit are stored), so a
percentile is within 2^-17 (8 ppm) of numpy's linear-interpolation percentile; the maximum and
the count are exact.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from logs import schemas

__all__ = [
    "GAP_FACTOR",
    "LATE_WINDOW_S",
    "OMEGA_THRESHOLDS_RAD_S",
    "POSITION_THRESHOLDS_M",
    "SERIES_TIMES_S",
    "LogHistogram",
    "RunStats",
]

#: Times at which ``summary["series"]`` samples the errors [s] (those within the run).
SERIES_TIMES_S: tuple[float, ...] = (0.0, 1.0, 2.0, 5.0, 10.0, 15.0, 20.0)
#: Thresholds of the settling times ``t_below_<threshold>``: position [m], rate [rad/s].
POSITION_THRESHOLDS_M: tuple[float, ...] = (0.1, 0.01)
OMEGA_THRESHOLDS_RAD_S: tuple[float, ...] = (0.1, 0.01)
MAX_JUMPS_LISTED = 1000
"""The summary lists the first jumps (``jump_count`` counts them all)."""
JOIN_HORIZON_S = 2.0
"""How long a sample waits for the other topics' samples of its time (:class:`_Joined`)."""
LATE_WINDOW_S = 5.0
"""``late_max`` of the error statistics: the largest error over the run's last seconds, what
tells a slow growth or a limit cycle (sampled-data effects) from convergence."""
GAP_FACTOR = 2.0
"""A gap is an interval longer than this multiple of the topic's median period."""
_EPS = 1e-9


def _f(x: Any) -> float | None:
    """A finite Python float, or None."""
    if x is None:
        return None
    v = float(x)
    return v if math.isfinite(v) else None


_ENDED_EARLY = ("ended without closing its log", "stopped keeping its telemetry", "ends here")
"""What the ``/log`` error lines of a log written from spools say when the run's telemetry
stops before its end (:meth:`logs.runlog.RecordLog.ended`)."""


class LogHistogram:
    """Counts of non-negative values in logarithmic buckets of relative width 2^-16.

    Only the buckets hit are stored (a dict), so memory is bounded by the spread of the
    values, not their number: a flight's latencies span a few octaves, some thousands of
    buckets. Zero has its own bucket. ``max`` and ``count`` are exact.
    """

    SUB_BITS = 16

    def __init__(self) -> None:
        self.counts: dict[int, int] = {}
        self.count = 0
        self.max = -math.inf
        self.min = math.inf

    def add(self, values: np.ndarray) -> None:
        v = np.asarray(values, dtype=np.float64)
        if not len(v):
            return
        self.count += len(v)
        self.max = max(self.max, float(v.max()))
        self.min = min(self.min, float(v.min()))
        m, e = np.frexp(v)  # v = m 2^e, m in [0.5, 1)
        sub = np.floor((m - 0.5) * (2 << self.SUB_BITS)).astype(np.int64)
        ids = np.where(
            v > 0, e.astype(np.int64) * (2 << self.SUB_BITS) + sub, np.iinfo(np.int64).min
        )
        keys, n = np.unique(ids, return_counts=True)
        counts = self.counts
        for key, c in zip(keys.tolist(), n.tolist(), strict=True):
            counts[key] = counts.get(key, 0) + c

    def _value(self, key: int) -> float:
        if key == np.iinfo(np.int64).min:
            return 0.0
        scale = 2 << self.SUB_BITS
        e, sub = divmod(key, scale)
        return math.ldexp(0.5 + (sub + 0.5) / scale, e)

    def buckets(self) -> tuple[np.ndarray, np.ndarray]:
        """(representative value, count) of every bucket hit, by increasing value."""
        keys = sorted(self.counts)
        return (
            np.array([self._value(k) for k in keys], dtype=np.float64),
            np.array([self.counts[k] for k in keys], dtype=np.int64),
        )

    def percentile(self, q: float) -> float | None:
        """numpy's default (linear) percentile, each order statistic read from its bucket."""
        if self.count == 0:
            return None
        values, counts = self.buckets()
        cum = np.cumsum(counts)
        rank = q / 100.0 * (self.count - 1)
        lo, hi = math.floor(rank), math.ceil(rank)

        def order_stat(k: int) -> float:
            return float(values[int(np.searchsorted(cum, k + 1))])

        a, b = order_stat(lo), order_stat(hi)
        v = a + (b - a) * (rank - lo)
        return min(max(v, self.min), self.max)


class _Settle:
    """First time after which a series stays below ``threshold`` to its end (streamed)."""

    def __init__(self, threshold: float) -> None:
        self.threshold = threshold
        self.any_above = False
        self.pending = False  # the last sample seen was at or above the threshold
        self.t_after: float | None = None

    def feed(self, t: np.ndarray, e: np.ndarray) -> None:
        above = np.flatnonzero(e >= self.threshold)
        if len(above):
            self.any_above = True
            last = int(above[-1])
            self.pending = last == len(e) - 1
            self.t_after = None if self.pending else float(t[last + 1])
        elif self.pending:
            self.pending, self.t_after = False, float(t[0])

    def result(self, t_first: float | None) -> float | None:
        if t_first is None or self.pending:
            return None
        return t_first if not self.any_above else self.t_after


class _ErrorStats:
    """``initial``, ``final``, ``max``, ``t_max_s`` and settling times of one error series."""

    def __init__(self, thresholds: Sequence[float]) -> None:
        self.first: float | None = None
        self.t_first: float | None = None
        self.last: float | None = None
        self.max = -math.inf
        self.t_max: float | None = None
        self.settle = [_Settle(thr) for thr in thresholds]
        self.late_t = np.empty(0)  # the samples of the last LATE_WINDOW_S seen
        self.late_e = np.empty(0)

    def feed(self, t: np.ndarray, e: np.ndarray) -> None:
        if not len(e):
            return
        if self.first is None:
            self.first, self.t_first = float(e[0]), float(t[0])
        self.last = float(e[-1])
        late_t = np.concatenate((self.late_t, t))
        late_e = np.concatenate((self.late_e, e))
        keep = late_t >= float(t[-1]) - LATE_WINDOW_S
        self.late_t, self.late_e = late_t[keep], late_e[keep]
        k = int(np.argmax(e))
        if e[k] > self.max:
            self.max, self.t_max = float(e[k]), float(t[k])
        for s in self.settle:
            s.feed(t, e)

    def result(self) -> dict[str, float | None]:
        if self.first is None or self.t_first is None:
            keys = ("initial", "final", "max", "t_max_s", "late_max", "late_from_s")
            out: dict[str, float | None] = dict.fromkeys(keys)
        else:
            late_from = max(self.t_first, float(self.late_t[-1]) - LATE_WINDOW_S)
            out = {
                "initial": _f(self.first),
                "final": _f(self.last),
                "max": _f(self.max),
                "t_max_s": _f(self.t_max),
                "late_max": _f(np.max(self.late_e[self.late_t >= late_from])),
                "late_from_s": _f(late_from),
            }
        for s in self.settle:
            out[f"t_below_{s.threshold:g}"] = s.result(self.t_first)
        return out


class _Series:
    """The logged step nearest each of ``SERIES_TIMES_S`` (ties: the earlier), first, last."""

    def __init__(self) -> None:
        self.best: dict[float, tuple[float, float, float, float]] = {}  # w: (dist, t, pe, we)
        self.first: tuple[float, float, float] | None = None
        self.last: tuple[float, float, float] | None = None

    def feed(self, t: np.ndarray, pe: np.ndarray, we: np.ndarray) -> None:
        if not len(t):
            return
        if self.first is None:
            self.first = (float(t[0]), float(pe[0]), float(we[0]))
        self.last = (float(t[-1]), float(pe[-1]), float(we[-1]))
        for w in SERIES_TIMES_S:
            k = int(np.searchsorted(t, w))
            if k == len(t) or (k > 0 and not t[k] - w < w - t[k - 1]):
                k -= 1
            dist = abs(float(t[k]) - w)
            best = self.best.get(w)
            if best is None or dist < best[0]:
                self.best[w] = (dist, float(t[k]), float(pe[k]), float(we[k]))

    def result(self) -> list[dict[str, float | None]]:
        if self.first is None or self.last is None:
            return []
        t0, t1 = self.first[0], self.last[0]
        rows = [(w, self.best[w][1:]) for w in SERIES_TIMES_S if t0 - _EPS <= w <= t1 + _EPS]
        if not rows or rows[0][0] > t0 + _EPS:  # a window (--from) that starts between them
            rows.insert(0, (t0, self.first))
        if abs(rows[-1][0] - t1) > _EPS:
            rows.append((t1, self.last))
        return [
            {
                "t_s": _f(w),
                "t_logged_s": _f(at),
                "position_error_m": _f(pe),
                "omega_error_rad_s": _f(we),
            }
            for w, (at, pe, we) in rows
        ]


class _HeightLoss:
    """max over the states' times of ``pd_z - p_z`` (the reference interpolated where known)."""

    def __init__(self) -> None:
        self.ref_t = np.empty(0)
        self.ref_z = np.empty(0)
        self.pending_t = np.empty(0)
        self.pending_z = np.empty(0)
        self.started = False
        self.best = -math.inf
        self.t_best: float | None = None
        self.compared = False

    def feed_reference(self, t: np.ndarray, z: np.ndarray) -> None:
        if not len(t):
            return
        self.ref_t = np.concatenate((self.ref_t[-1:], t))
        self.ref_z = np.concatenate((self.ref_z[-1:], z))
        self.started = True
        self._compare()

    def feed_state(self, t: np.ndarray, z: np.ndarray) -> None:
        self.pending_t = np.concatenate((self.pending_t, t))
        self.pending_z = np.concatenate((self.pending_z, z))
        self._compare()

    def _compare(self) -> None:
        if not self.started or not len(self.pending_t):
            return
        tr, zr = self.ref_t, self.ref_z
        before = self.pending_t < tr[0]  # before the reference starts: never compared
        ready = (self.pending_t <= tr[-1]) & ~before
        if ready.any():
            ts = self.pending_t[ready]
            drop = np.interp(ts, tr, zr) - self.pending_z[ready]
            k = int(np.argmax(drop))
            self.compared = True
            if drop[k] > self.best:
                self.best, self.t_best = float(drop[k]), float(ts[k])
        keep = ~(ready | before)
        self.pending_t, self.pending_z = self.pending_t[keep], self.pending_z[keep]

    def result(self) -> tuple[float | None, float | None]:
        if not self.compared:
            return None, None
        if self.best <= 0.0:
            return 0.0, None
        return _f(self.best), _f(self.t_best)


class _Compensation:
    """What the sampled-data compensation did (``tracking.sampled``): steps per
    horizon level, the horizon and the latency it covered (``/tracker``)."""

    def __init__(self) -> None:
        self.steps = 0
        self.off = 0  # level -2: compensation off
        self.full = 0  # level 0: the middle of the hold interval
        self.shortened = 0  # level > 0
        self.base_point = 0  # level -1
        self.horizon = LogHistogram()
        self.latency = LogHistogram()
        self.seen = False

    def feed(self, v: Any) -> None:
        names = v.dtype.names if isinstance(v, np.ndarray) else (v[0].keys() if v else ())
        if "compensation_level" not in names:
            return
        self.seen = True
        level = np.asarray(_column(v, "compensation_level"))
        self.steps += len(level)
        self.off += int(np.count_nonzero(level == -2))
        self.full += int(np.count_nonzero(level == 0))
        self.shortened += int(np.count_nonzero(level > 0))
        self.base_point += int(np.count_nonzero(level == -1))
        self.horizon.add(np.asarray(_column(v, "horizon_s"), dtype=np.float64))
        self.latency.add(np.asarray(_column(v, "latency_s"), dtype=np.float64))

    def result(self) -> dict[str, Any] | None:
        if not self.seen or not self.steps:
            return None
        return {
            "mode": "none" if self.off == self.steps else "predictive",
            "steps": self.steps,
            "full_horizon_share": _f(self.full / self.steps),
            "shortened_steps": self.shortened,
            "base_point_steps": self.base_point,
            "horizon_ms": _percentiles_ms(self.horizon),
            "latency_estimate_ms": _percentiles_ms(self.latency),
        }


class _Estimate:
    """Where the tracker's estimate of what its model misses settled (``/tracker``; the
    estimator: ``tracking.estimator``): the means over the run's last
    :data:`LATE_WINDOW_S` of the mass, the inertia factors and the two accelerations."""

    FIELDS = ("mass_estimate_kg", "inertia_factor_b", "accel_estimate_w_m_s2",
              "alpha_estimate_b_rad_s2")  # fmt: skip

    def __init__(self) -> None:
        self.t = np.empty(0)
        self.values = np.empty((0, 10))

    def feed(self, t: np.ndarray, v: Any) -> None:
        names = v.dtype.names if isinstance(v, np.ndarray) else (v[0].keys() if v else ())
        if not all(f in names for f in self.FIELDS):
            return  # a log from before the estimator
        columns = [np.asarray(_column(v, f), dtype=np.float64) for f in self.FIELDS]
        rows = np.column_stack([c.reshape(len(t), -1) for c in columns])
        tt, vv = np.concatenate((self.t, t)), np.vstack((self.values, rows))
        keep = tt >= float(t[-1]) - LATE_WINDOW_S
        self.t, self.values = tt[keep], vv[keep]

    def result(self) -> dict[str, Any] | None:
        finite = np.all(np.isfinite(self.values), axis=1)
        if not np.any(finite):
            return None
        mean = self.values[finite].mean(axis=0)
        return {
            "from_s": _f(float(self.t[finite][0])),
            "mass_kg": _f(mean[0]),
            "inertia_factor": [_f(x) for x in mean[1:4]],
            "accel_w_m_s2": [_f(x) for x in mean[4:7]],
            "alpha_b_rad_s2": [_f(x) for x in mean[7:10]],
        }


class _Joined:
    """Samples of several topics joined on their log time (a step's messages carry its
    time): what arrives for a time waits here until every topic has it, and what is more
    than :data:`JOIN_HORIZON_S` behind the latest of the topic that is furthest behind is
    given up (a topic that has none for it)."""

    def __init__(self, names: Sequence[str]) -> None:
        self.names = tuple(names)
        self.t = {n: np.empty(0) for n in names}
        self.v = {n: np.empty((0, 3)) for n in names}

    def feed(self, name: str, t: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """Add ``name``'s samples; the times every topic now has, and each topic's values."""
        self.t[name] = np.concatenate((self.t[name], t))
        self.v[name] = np.vstack((self.v[name], v.reshape(len(t), 3)))
        common = self.t[self.names[0]]
        for n in self.names[1:]:
            common = np.intersect1d(common, self.t[n])  # sorted, each time once
        values = []
        latest = [float(self.t[n][-1]) for n in self.names if len(self.t[n])]
        # a topic not seen yet: keep a minute of the others for it
        horizon = min(latest) if len(latest) == len(self.names) else max(latest) - 60.0
        for n in self.names:
            tn = self.t[n]
            order = np.argsort(tn, kind="stable")  # a time logged twice: its first sample
            values.append(self.v[n][order[np.searchsorted(tn[order], common)]])
            keep = ~np.isin(tn, common) & (tn >= horizon - JOIN_HORIZON_S)
            self.t[n], self.v[n] = tn[keep], self.v[n][keep]
        return common, values


class _Rms:
    """Root mean square of a vector's norm over the run's last :data:`LATE_WINDOW_S`."""

    def __init__(self) -> None:
        self.t = np.empty(0)
        self.sq = np.empty(0)

    def feed(self, t: np.ndarray, v: np.ndarray) -> None:
        sq = np.sum(np.asarray(v, dtype=np.float64).reshape(len(t), -1) ** 2, axis=1)
        tt, ss = np.concatenate((self.t, t)), np.concatenate((self.sq, sq))
        keep = tt >= float(tt[-1]) - LATE_WINDOW_S
        self.t, self.sq = tt[keep], ss[keep]

    def result(self) -> float | None:
        finite = self.sq[np.isfinite(self.sq)]
        return _f(math.sqrt(float(finite.mean()))) if finite.size else None


class _Truth:
    """The errors of the vehicle's true state (``/sitl/ground_truth``) against the reference
    and the ``omega0`` the tracker computed at the same step, beside the measured ones of
    ``/tracker``; and the late root mean squares of the true and the measured body rate and
    of the commanded torque: what measurement noise costs."""

    def __init__(self) -> None:
        self.position = _ErrorStats(POSITION_THRESHOLDS_M)
        self.omega = _ErrorStats(OMEGA_THRESHOLDS_RAD_S)
        self.p = _Joined(("truth", "reference"))
        self.w = _Joined(("truth", "tracker"))
        self.rate_true, self.rate_measured, self.torque = _Rms(), _Rms(), _Rms()
        self.seen = False

    def feed_truth(self, t: np.ndarray, v: Any) -> None:
        self.seen = True
        w = np.asarray(_column(v, "omega_b_rad_s"), dtype=np.float64)
        self.rate_true.feed(t, w)
        self._position(self.p.feed("truth", t, np.asarray(_column(v, "p_w_m"), dtype=float)))
        self._omega(self.w.feed("truth", t, w))

    def feed_reference(self, t: np.ndarray, pd: np.ndarray) -> None:
        self._position(self.p.feed("reference", t, pd))

    def feed_tracker(self, t: np.ndarray, omega0: np.ndarray) -> None:
        self._omega(self.w.feed("tracker", t, omega0))

    def _position(self, joined: tuple[np.ndarray, list[np.ndarray]]) -> None:
        t, (p, pd) = joined
        if len(t):
            self.position.feed(t, np.linalg.norm(p - pd, axis=1))

    def _omega(self, joined: tuple[np.ndarray, list[np.ndarray]]) -> None:
        t, (w, w0) = joined
        if len(t):
            self.omega.feed(t, np.linalg.norm(w - w0, axis=1))

    def result(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "rate_rms_measured_rad_s": self.rate_measured.result(),
            "torque_rms_nm": self.torque.result(),
        }
        if self.seen:
            out["rate_rms_true_rad_s"] = self.rate_true.result()
            out["position_error_m"] = self.position.result()
            out["omega_error_rad_s"] = self.omega.result()
        return out


class _TopicStats:
    """Count, rate, first/last, median period, largest gap and gaps of one topic."""

    MAX_PERIODS = 100_000
    """Distinct periods kept for the median (a regular topic has one or a few)."""

    def __init__(self) -> None:
        self.count = 0
        self.first: int | None = None
        self.last: int | None = None
        self.prev: int | None = None  # the last distinct log time
        self.periods: dict[int, int] = {}
        self.max_gap = -1
        self.max_gap_at: int | None = None

    def feed(self, t_ns: np.ndarray) -> None:
        n = len(t_ns)
        if not n:
            return
        self.count += n
        lo, hi = int(t_ns.min()), int(t_ns.max())
        self.first = lo if self.first is None else min(self.first, lo)
        self.last = hi if self.last is None else max(self.last, hi)
        t = t_ns.astype(np.int64)
        if self.prev is not None:
            t = np.concatenate(([self.prev], t))
        distinct = np.unique(t)
        self.prev = int(distinct[-1])
        if len(distinct) < 2:
            return
        periods = np.diff(distinct)
        k = int(np.argmax(periods))
        if periods[k] > self.max_gap:
            self.max_gap, self.max_gap_at = int(periods[k]), int(distinct[k])
        keys, counts = np.unique(periods, return_counts=True)
        table = self.periods
        for key, c in zip(keys.tolist(), counts.tolist(), strict=True):
            if key in table or len(table) < self.MAX_PERIODS:
                table[key] = table.get(key, 0) + c

    def result(self) -> dict[str, Any]:
        stats: dict[str, Any] = {
            "count": self.count,
            "rate_hz": None,
            "first_s": None,
            "last_s": None,
            "median_period_s": None,
            "max_gap_s": None,
            "max_gap_at_s": None,
            "gaps": 0,
        }
        if self.first is None or self.last is None:
            return stats
        stats["first_s"] = self.first * 1e-9
        stats["last_s"] = self.last * 1e-9
        span = self.last - self.first
        if self.count >= 2 and span > 0:
            stats["rate_hz"] = (self.count - 1) / (span * 1e-9)
        if not self.periods:
            return stats
        keys = sorted(self.periods)
        counts = np.array([self.periods[k] for k in keys])
        cum = np.cumsum(counts)
        total = int(cum[-1])

        def at(rank: int) -> int:
            return keys[int(np.searchsorted(cum, rank + 1))]

        median = at(total // 2) if total % 2 else (at(total // 2 - 1) + at(total // 2)) / 2
        stats["median_period_s"] = median * 1e-9
        stats["max_gap_s"] = self.max_gap * 1e-9
        stats["max_gap_at_s"] = None if self.max_gap_at is None else self.max_gap_at * 1e-9
        stats["gaps"] = int(sum(c for k, c in self.periods.items() if k > GAP_FACTOR * median))
        return stats


def _column(values: Any, name: str) -> np.ndarray:
    """A field of a batch: a structured array's column or a list of dicts' values."""
    if isinstance(values, np.ndarray):
        return values[name]
    return np.asarray([m[name] for m in values])


class RunStats:
    """The summary of the messages fed so far (module docstring)."""

    def __init__(self) -> None:
        self.position = _ErrorStats(POSITION_THRESHOLDS_M)
        self.omega = _ErrorStats(OMEGA_THRESHOLDS_RAD_S)
        self.series = _Series()
        self.height = _HeightLoss()
        self.max_e3_omega0 = -math.inf
        self.jump_flags = 0
        self.thrust = [math.inf, -math.inf, math.inf, -math.inf]  # min, max, applied min, max
        self.saturated = 0
        self.jumps: list[dict[str, Any]] = []
        self.jump_count = 0
        self.link_events: dict[str, int] = {}
        self.ended_early: str | None = None
        self.latency = LogHistogram()
        self.jitter = LogHistogram()  # |jitter|
        self.jitter_negative = LogHistogram()  # -jitter where negative, for the figure
        self.compensation = _Compensation()
        self.estimate = _Estimate()
        self.truth = _Truth()
        self.rotors = np.zeros(8, dtype=np.int64)
        """``/sitl/rotors``: periods, rotors 1..4 saturated, yaw reduced, thrust moved,
        roll/pitch reduced."""
        self.topics: dict[str, _TopicStats] = {t: _TopicStats() for t in schemas.TOPICS}

    # -- feeding ---------------------------------------------------------------------------
    def feed(self, topic: str, t_ns: np.ndarray, values: Any) -> None:
        """One batch of ``topic``: log times [ns] and the messages (a numpy structured array
        for a CDR topic, a list of dicts for a JSON one), in log-time order."""
        if not len(t_ns):
            return
        self.topics.setdefault(topic, _TopicStats()).feed(np.asarray(t_ns))
        handler = _HANDLERS.get(topic)
        if handler is not None:
            handler(self, np.asarray(t_ns, dtype=np.int64) * 1e-9, values)

    def _tracker(self, t: np.ndarray, v: Any) -> None:
        pe, we = _column(v, "position_error_m"), _column(v, "omega_error_rad_s")
        self.position.feed(t, pe)
        self.omega.feed(t, we)
        self.series.feed(t, pe, we)
        w0 = np.asarray(_column(v, "omega0_b_rad_s"), dtype=np.float64)
        self.max_e3_omega0 = max(self.max_e3_omega0, float(np.max(np.abs(w0[:, 2]))))
        self.jump_flags += int(np.count_nonzero(_column(v, "jump")))
        self.compensation.feed(v)
        self.estimate.feed(t, v)
        self.truth.feed_tracker(t, w0)

    def _command(self, t: np.ndarray, v: Any) -> None:
        thrust, applied = _column(v, "thrust_n"), _column(v, "thrust_applied_n")
        th = self.thrust
        th[0], th[1] = min(th[0], float(thrust.min())), max(th[1], float(thrust.max()))
        th[2], th[3] = min(th[2], float(applied.min())), max(th[3], float(applied.max()))
        self.saturated += int(np.count_nonzero(_column(v, "saturated")))
        self.truth.torque.feed(t, np.asarray(_column(v, "torque_b_nm"), dtype=np.float64))

    def _rotors(self, t: np.ndarray, v: Any) -> None:
        bits = np.asarray(_column(v, "saturated_rotors"), dtype=np.int64)
        r = self.rotors
        r[0] += len(bits)
        for i in range(4):
            r[1 + i] += int(np.count_nonzero(bits & (1 << i)))
        r[5] += int(np.count_nonzero(_column(v, "yaw_reduced")))
        r[6] += int(np.count_nonzero(_column(v, "thrust_moved")))
        r[7] += int(np.count_nonzero(_column(v, "roll_pitch_reduced")))

    def _state(self, t: np.ndarray, v: Any) -> None:
        self.height.feed_state(t, np.asarray(_column(v, "p_w_m"), dtype=np.float64)[:, 2])
        self.truth.rate_measured.feed(t, np.asarray(_column(v, "omega_b_rad_s"), dtype=float))

    def _reference(self, t: np.ndarray, v: Any) -> None:
        pd = np.asarray(_column(v, "p_w_m"), dtype=np.float64)
        self.height.feed_reference(t, pd[:, 2])
        self.truth.feed_reference(t, pd)

    def _ground_truth(self, t: np.ndarray, v: Any) -> None:
        self.truth.feed_truth(t, v)

    def _jump(self, t: np.ndarray, v: Any) -> None:
        for m in v:
            self.jump_count += 1
            if len(self.jumps) < MAX_JUMPS_LISTED:
                self.jumps.append(
                    {
                        "t_s": _f(m.get("t_s")),
                        "h_before": m.get("h_before"),
                        "h_after": m.get("h_after"),
                        "V2_before": _f(m.get("V2_before")),
                        "V2_after": _f(m.get("V2_after")),
                        "eta1": _f(m.get("eta1")),
                        "rule": m.get("rule"),
                    }
                )

    def _link(self, t: np.ndarray, v: Any) -> None:
        for m in v:
            name = str(m.get("event"))
            self.link_events[name] = self.link_events.get(name, 0) + 1

    def _log(self, t: np.ndarray, v: Any) -> None:
        if self.ended_early is not None:
            return
        for m in v:
            text = m.get("message", "")
            if m.get("name") == "logsink" and any(mark in text for mark in _ENDED_EARLY):
                self.ended_early = str(text)
                return

    def _latency(self, t: np.ndarray, v: Any) -> None:
        self.latency.add(_column(v, "latency_s"))

    def _jitter(self, t: np.ndarray, v: Any) -> None:
        j = np.asarray(_column(v, "jitter_s"), dtype=np.float64)
        self.jitter.add(np.abs(j))
        self.jitter_negative.add(-j[j < 0])

    # -- the summary -----------------------------------------------------------------------
    def time_range_s(self) -> tuple[float, float] | None:
        firsts = [s.first for s in self.topics.values() if s.first is not None]
        lasts = [s.last for s in self.topics.values() if s.last is not None]
        if not firsts:
            return None
        return min(firsts) * 1e-9, max(lasts) * 1e-9

    def summary(self) -> dict[str, Any]:
        """The summary keys computed from the messages (``logs.summary.summarize`` adds the
        file's own: ``file``, ``truncated``, ``params``, ...)."""
        rng = self.time_range_s()
        have_command = self.topics[schemas.COMMAND].count > 0
        th = self.thrust
        height, height_t = self.height.result()
        out: dict[str, Any] = {
            "t_start_s": None if rng is None else _f(rng[0]),
            "t_end_s": None if rng is None else _f(rng[1]),
            "duration_s": None if rng is None else _f(rng[1] - rng[0]),
            "ended_early": self.ended_early,
            "jumps": list(self.jumps),
            "jump_count": self.jump_count,
            "tracker_jump_flags": self.jump_flags,
            "position_error_m": self.position.result(),
            "omega_error_rad_s": self.omega.result(),
            "max_abs_e3_omega0": _f(self.max_e3_omega0)
            if self.topics[schemas.TRACKER].count
            else None,
            "thrust_n": {
                "min": _f(th[0]) if have_command else None,
                "max": _f(th[1]) if have_command else None,
                "applied_min": _f(th[2]) if have_command else None,
                "applied_max": _f(th[3]) if have_command else None,
                "saturated_steps": self.saturated,
            },
            "height_loss_m": height,
            "height_loss_t_s": height_t,
            "series": self.series.result(),
            "messages": {t: s.count for t, s in self.topics.items()},
            "link_events": dict(self.link_events),
            "topic_stats": {t: s.result() for t, s in self.topics.items()},
        }
        if self.latency.count or self.jitter.count:
            out["timing"] = {
                "latency_ms": _percentiles_ms(self.latency),
                "jitter_ms": _percentiles_ms(self.jitter),
            }
        out["compensation"] = self.compensation.result()
        out["estimate"] = self.estimate.result()
        out["truth"] = self.truth.result()
        if self.rotors[0]:
            n = float(self.rotors[0])
            out["rotors"] = {
                "periods": int(self.rotors[0]),
                "saturated_share": [_f(self.rotors[1 + i] / n) for i in range(4)],
                "yaw_reduced_share": _f(self.rotors[5] / n),
                "thrust_moved_share": _f(self.rotors[6] / n),
                "roll_pitch_reduced_share": _f(self.rotors[7] / n),
            }
        return out


def _percentiles_ms(h: LogHistogram) -> dict[str, float | int | None]:
    if h.count == 0:
        return {"p50": None, "p99": None, "max": None, "count": 0}
    p50, p99 = h.percentile(50.0), h.percentile(99.0)
    return {
        "p50": _f(None if p50 is None else p50 * 1e3),
        "p99": _f(None if p99 is None else p99 * 1e3),
        "max": _f(h.max * 1e3),
        "count": h.count,
    }


_HANDLERS = {
    schemas.TRACKER: RunStats._tracker,
    schemas.COMMAND: RunStats._command,
    schemas.VEHICLE_STATE: RunStats._state,
    schemas.REFERENCE: RunStats._reference,
    schemas.JUMP_EVENT: RunStats._jump,
    schemas.LINK_EVENT: RunStats._link,
    schemas.LOG: RunStats._log,
    schemas.VEHICLE_TIMING: RunStats._latency,
    schemas.CONTROLLER_TIMING: RunStats._jitter,
    schemas.ROTORS: RunStats._rotors,
    schemas.GROUND_TRUTH: RunStats._ground_truth,
}
STATS_VALUE_TOPICS = frozenset(_HANDLERS)
"""The topics whose messages :meth:`RunStats.feed` reads; of the others only the times."""


def messages_to_batch(topic: str, messages: Sequence[Mapping[str, Any]]) -> Any:
    """Decoded messages of ``topic`` as :meth:`RunStats.feed` takes them: a structured array
    for a CDR topic (``logs.cdr``), the list itself for a JSON one."""
    layout = schemas.TOPICS[topic].layout if topic in schemas.TOPICS else None
    if layout is None:
        return list(messages)
    out = np.zeros(len(messages), dtype=layout.dtype)
    for f in layout.fields:
        out[f.name] = [m[f.name] for m in messages]
    return out
