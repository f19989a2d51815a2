"""``hytrack review LOG.mcap [B.mcap] [options]``: what a run did, in numbers and figures.

:func:`summarize` reduces a log to the quantities of the paper's Section V (errors over time,
jumps, height loss, thrust range) plus the run's parameters; :func:`format_summary` prints them;
:func:`review_log` reads a log, selects a time range and adds the per-topic statistics;
:func:`main` is the command line (one log: summary, figures, CSV, HTML; two logs: an A/B
comparison, ``logs.compare``). Sources: ``/tracker`` for the errors and ``omega0``,
``/vehicle/state`` and ``/reference`` for the height loss, ``/command`` for the thrust,
``/events/jump`` for the jumps; for runs of the two-process pair also ``/sitl/timing`` (latency),
``/ctl/timing`` (loop jitter) and ``/link`` (link and process events).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from logs import schemas
from logs.reader import LogData, LogReadError, read_log
from logs.runs import Run, run_labels
from logs.select import TimeRangeError, check_time_range, select_time_range
from logs.stats import format_topic_stats, topic_stats

__all__ = [
    "SERIES_TIMES_S",
    "format_outputs",
    "format_summary",
    "main",
    "review_log",
    "settle_time",
    "summarize",
]

#: Times at which ``summary["series"]`` samples the errors [s] (those within the run).
SERIES_TIMES_S: tuple[float, ...] = (0.0, 1.0, 2.0, 5.0, 10.0, 15.0, 20.0)
#: Thresholds of the settling times ``t_below_<threshold>``: position [m], rate [rad/s].
POSITION_THRESHOLDS_M: tuple[float, ...] = (0.1, 0.01)
OMEGA_THRESHOLDS_RAD_S: tuple[float, ...] = (0.1, 0.01)


def settle_time(t_s: np.ndarray, error: np.ndarray, threshold: float) -> float | None:
    """First logged time after which ``error`` stays below ``threshold`` to the end of the log.

    Parameters
    ----------
    t_s : ndarray, shape (N,)
        Sample times [s], increasing.
    error : ndarray, shape (N,)
        Error samples (any unit, the threshold's).
    threshold : float
        Strict upper bound the error must stay under.

    Returns
    -------
    float or None
        ``t_s[k]`` of the first sample of the final run of samples below the threshold
        (``t_s[0]`` if all are); None if the last sample is not below it or there are none.
    """
    if len(error) == 0:
        return None
    above = np.flatnonzero(error >= threshold)
    if len(above) == 0:
        return float(t_s[0])
    last = int(above[-1])
    if last == len(error) - 1:
        return None
    return float(t_s[last + 1])


def _f(x: Any) -> float | None:
    """A finite Python float, or None."""
    if x is None:
        return None
    v = float(x)
    return v if math.isfinite(v) else None


LATE_WINDOW_S = 5.0
"""``late_max`` of the error statistics: the largest error over the run's last seconds, what
tells a slow growth or a limit cycle (sampled-data effects) from convergence."""


def _error_stats(
    t: np.ndarray, e: np.ndarray, thresholds: Sequence[float]
) -> dict[str, float | None]:
    if len(e) == 0:
        keys = ("initial", "final", "max", "t_max_s", "late_max", "late_from_s")
        stats: dict[str, float | None] = dict.fromkeys(keys)
    else:
        k = int(np.argmax(e))
        stats = {"initial": _f(e[0]), "final": _f(e[-1]), "max": _f(e[k]), "t_max_s": _f(t[k])}
        late_from = max(float(t[0]), float(t[-1]) - LATE_WINDOW_S)
        stats["late_max"] = _f(np.max(e[t >= late_from]))
        stats["late_from_s"] = _f(late_from)
    for thr in thresholds:
        stats[f"t_below_{thr:g}"] = settle_time(t, e, thr)
    return stats


def _nearest_index(t: np.ndarray, when: float) -> int:
    k = int(np.searchsorted(t, when))
    if k == 0:
        return 0
    if k == len(t):
        return len(t) - 1
    return k if t[k] - when < when - t[k - 1] else k - 1


def _series(log: LogData) -> list[dict[str, float | None]]:
    if log.count(schemas.TRACKER) == 0:
        return []
    t, pe = log.series(schemas.TRACKER, "position_error_m")
    _, we = log.series(schemas.TRACKER, "omega_error_rad_s")
    t0, t1 = float(t[0]), float(t[-1])
    wanted = [w for w in SERIES_TIMES_S if t0 - 1e-9 <= w <= t1 + 1e-9]
    if not wanted or wanted[0] > t0 + 1e-9:  # a window (--from) that starts between them
        wanted.insert(0, t0)
    if not wanted or abs(wanted[-1] - t1) > 1e-9:
        wanted.append(t1)
    rows = []
    for w in wanted:
        k = _nearest_index(t, w)
        rows.append(
            {
                "t_s": _f(w),
                "t_logged_s": _f(t[k]),
                "position_error_m": _f(pe[k]),
                "omega_error_rad_s": _f(we[k]),
            }
        )
    return rows


def _height_loss(log: LogData) -> tuple[float | None, float | None]:
    """max over t of (pd_z - p_z), floored at 0 [m], and when it happened [s]."""
    if log.count(schemas.VEHICLE_STATE) == 0 or log.count(schemas.REFERENCE) == 0:
        return None, None
    ts, pz = log.series(schemas.VEHICLE_STATE, "p_w_m[2]")
    tr, pdz = log.series(schemas.REFERENCE, "p_w_m[2]")
    inside = (ts >= tr[0]) & (ts <= tr[-1])  # compare where the reference is known
    if not inside.any():
        return None, None
    ts, pz = ts[inside], pz[inside]
    drop = np.interp(ts, tr, pdz) - pz  # the reference is logged at the same steps
    k = int(np.argmax(drop))
    if drop[k] <= 0.0:
        return 0.0, None
    return _f(drop[k]), _f(ts[k])


def _ended_early(log: LogData) -> str | None:
    """The log process's word that its producer died without closing the log, if any."""
    for m in log.messages(schemas.LOG):
        if m.get("name") == "logsink" and "ended without closing its log" in m.get("message", ""):
            return str(m["message"])
    return None


def summarize(log: LogData) -> dict[str, Any]:
    """The review summary of a log (JSON-serialisable; see docs/telemetry.md).

    Keys: ``file``, ``truncated``, ``stop_reason``, ``ended_early`` (the log process's ``/log``
    error when the process it logged for died without closing the log, e.g. ``kill -9``: the
    file is complete but the run's telemetry stops there; None otherwise), ``params`` (the
    resolved config from ``config_json``, None if absent), ``versions``, ``t_start_s``,
    ``t_end_s``, ``duration_s``, ``jumps`` (``[{t_s, h_before, h_after, V2_before, V2_after,
    eta1, rule}]``), ``jump_count``,
    ``tracker_jump_flags`` (steps with ``/tracker.jump`` set, a cross-check),
    ``position_error_m`` and ``omega_error_rad_s`` (``initial``, ``final``, ``max``,
    ``t_max_s``, ``t_below_0.1``, ``t_below_0.01``: the time after which the error stays below
    the threshold, None if it never settles), ``max_abs_e3_omega0`` [rad/s], ``thrust_n``
    (``min``, ``max`` commanded; ``applied_min``, ``applied_max``; ``saturated_steps``),
    ``height_loss_m`` (max of ``pd_z - p_z``, floored at 0) and ``height_loss_t_s``,
    ``series`` (errors at ``SERIES_TIMES_S`` within the run and at its end, each the logged step
    nearest that time), ``messages`` (count per topic) and ``link_events`` (count per event
    name on ``/link``; empty for a single-process run). Values absent from the log are None.
    Runs of the pair with real-time timing (messages on ``/sitl/timing`` or ``/ctl/timing``) also
    get ``timing``: ``latency_ms`` (``p50``, ``p99``, ``max``, ``count`` of ``latency_s``) and
    ``jitter_ms`` (``p50``, ``p99``, ``max`` of ``|jitter_s|``, ``count``), in ms.
    """
    rng = log.time_range_s()
    meta = dict(log.run_metadata)
    meta.pop("config_json", None)
    summary: dict[str, Any] = {
        "file": str(log.path),
        "truncated": log.truncated,
        "stop_reason": log.stop_reason,
        "ended_early": _ended_early(log),
        "params": log.config,
        "versions": meta,
        "t_start_s": None if rng is None else _f(rng[0]),
        "t_end_s": None if rng is None else _f(rng[1]),
        "duration_s": None if rng is None else _f(rng[1] - rng[0]),
    }

    jumps = [
        {
            "t_s": _f(m.get("t_s")),
            "h_before": m.get("h_before"),
            "h_after": m.get("h_after"),
            "V2_before": _f(m.get("V2_before")),
            "V2_after": _f(m.get("V2_after")),
            "eta1": _f(m.get("eta1")),
            "rule": m.get("rule"),
        }
        for m in log.messages(schemas.JUMP_EVENT)
    ]
    summary["jumps"] = jumps
    summary["jump_count"] = len(jumps)

    if log.count(schemas.TRACKER):
        t, pe = log.series(schemas.TRACKER, "position_error_m")
        _, we = log.series(schemas.TRACKER, "omega_error_rad_s")
        _, w0z = log.series(schemas.TRACKER, "omega0_b_rad_s[2]")
        _, flags = log.series(schemas.TRACKER, "jump")
        summary["tracker_jump_flags"] = int(np.count_nonzero(flags))
        summary["position_error_m"] = _error_stats(t, pe, POSITION_THRESHOLDS_M)
        summary["omega_error_rad_s"] = _error_stats(t, we, OMEGA_THRESHOLDS_RAD_S)
        summary["max_abs_e3_omega0"] = _f(np.max(np.abs(w0z)))
    else:
        empty = np.empty(0)
        summary["tracker_jump_flags"] = 0
        summary["position_error_m"] = _error_stats(empty, empty, POSITION_THRESHOLDS_M)
        summary["omega_error_rad_s"] = _error_stats(empty, empty, OMEGA_THRESHOLDS_RAD_S)
        summary["max_abs_e3_omega0"] = None

    if log.count(schemas.COMMAND):
        _, thrust = log.series(schemas.COMMAND, "thrust_n")
        _, applied = log.series(schemas.COMMAND, "thrust_applied_n")
        _, sat = log.series(schemas.COMMAND, "saturated")
        summary["thrust_n"] = {
            "min": _f(thrust.min()),
            "max": _f(thrust.max()),
            "applied_min": _f(applied.min()),
            "applied_max": _f(applied.max()),
            "saturated_steps": int(np.count_nonzero(sat)),
        }
    else:
        summary["thrust_n"] = {
            "min": None,
            "max": None,
            "applied_min": None,
            "applied_max": None,
            "saturated_steps": 0,
        }

    summary["height_loss_m"], summary["height_loss_t_s"] = _height_loss(log)
    summary["series"] = _series(log)
    counts = dict.fromkeys(schemas.TOPICS, 0)
    counts.update({topic: len(data) for topic, data in log.topics.items()})
    summary["messages"] = counts
    timing = _timing(log)
    if timing is not None:
        summary["timing"] = timing
    summary["compensation"] = _compensation(log)
    events: dict[str, int] = {}
    for m in log.messages(schemas.LINK_EVENT):
        name = str(m.get("event"))
        events[name] = events.get(name, 0) + 1
    summary["link_events"] = events
    return summary


def _percentiles_ms(values_s: np.ndarray) -> dict[str, float | int | None]:
    """``p50``, ``p99``, ``max`` [ms] and ``count`` of a sample in seconds."""
    if len(values_s) == 0:
        return {"p50": None, "p99": None, "max": None, "count": 0}
    ms = values_s * 1e3
    p50, p99 = np.percentile(ms, [50.0, 99.0])
    return {"p50": _f(p50), "p99": _f(p99), "max": _f(ms.max()), "count": len(ms)}


def _compensation(log: LogData) -> dict[str, Any] | None:
    """What the sampled-data compensation did (``flightctl.tracker.sampled``): the share of
    steps per horizon level, the horizon and the latency it covered; None for logs without
    the fields (written before it existed)."""
    topic = log.topics.get(schemas.TRACKER)
    if not topic or "compensation_level" not in topic.messages[0]:
        return None
    _, level = log.series(schemas.TRACKER, "compensation_level")
    _, horizon = log.series(schemas.TRACKER, "horizon_s")
    _, latency = log.series(schemas.TRACKER, "latency_s")
    n = len(level)
    mode = "none" if np.all(level == -2) else "predictive"
    return {
        "mode": mode,
        "steps": n,
        "full_horizon_share": _f(np.count_nonzero(level == 0) / n),
        "shortened_steps": int(np.count_nonzero(level > 0)),
        "base_point_steps": int(np.count_nonzero(level == -1)),
        "horizon_ms": _percentiles_ms(horizon),
        "latency_estimate_ms": _percentiles_ms(latency),
    }


def _timing(log: LogData) -> dict[str, Any] | None:
    """Latency and loop jitter of a real-time pair run; None without timing messages."""
    if log.count(schemas.VEHICLE_TIMING) == 0 and log.count(schemas.CONTROLLER_TIMING) == 0:
        return None
    empty = np.empty(0)
    latency = (
        log.series(schemas.VEHICLE_TIMING, "latency_s")[1]
        if log.count(schemas.VEHICLE_TIMING)
        else empty
    )
    jitter = (
        log.series(schemas.CONTROLLER_TIMING, "jitter_s")[1]
        if log.count(schemas.CONTROLLER_TIMING)
        else empty
    )
    return {"latency_ms": _percentiles_ms(latency), "jitter_ms": _percentiles_ms(np.abs(jitter))}


# ---------------------------------------------------------------------------------------------
# Text
# ---------------------------------------------------------------------------------------------
def _num(x: Any, fmt: str = ".4g", unit: str = "") -> str:
    if x is None:
        return "-"
    return f"{x:{fmt}}{(' ' + unit) if unit else ''}"


def _settle(stats: dict[str, Any], unit: str) -> str:
    if stats.get("final") is None:
        return "no data"
    parts = []
    for key, value in stats.items():
        if key.startswith("t_below_"):
            thr = key.removeprefix("t_below_")
            when = "never" if value is None else f"after {value:.3f} s"
            parts.append(f"< {thr} {unit} {when}")
    return ", ".join(parts)


def _compensation_text(comp: dict[str, Any]) -> str:
    if comp["mode"] == "none":
        return "none (the law at the measured state, sampled and held)"
    share = comp["full_horizon_share"]
    text = (
        f"predictive: {100 * share:.1f} % of steps at the middle of the hold"
        f" (horizon p50 {_num(comp['horizon_ms']['p50'], '.3f', 'ms')}),"
        f" {comp['shortened_steps']} shortened, {comp['base_point_steps']} at the base point"
    )
    lat = comp["latency_estimate_ms"]
    if lat["max"]:
        text += f"; latency predicted through {_pct_ms(lat)}"
    return text


def _pct_ms(stats: dict[str, Any]) -> str:
    return ", ".join(f"{k} {_num(stats[k], '.3f', 'ms')}" for k in ("p50", "p99", "max"))


def format_outputs(outputs: dict[str, Any]) -> list[str]:
    """Lines naming the files written (``plots``, ``csv``, ``html``) and the ``notes``."""
    lines = []
    for key in ("plots", "csv", "html"):
        if outputs.get(key):
            shown = outputs[key] if isinstance(outputs[key], list) else [outputs[key]]
            lines.append(f"  {key:<12} " + ", ".join(shown))
    lines += [f"  note         {note}" for note in outputs.get("notes", [])]
    return lines


def format_summary(summary: dict[str, Any], *, topics: bool = False) -> str:
    """A readable multi-line text of a :func:`summarize` result.

    With ``topics``, the per-topic statistics table (``summary["topic_stats"]``) follows.
    """
    lines: list[str] = [f"hytrack review: {summary.get('file', '?')}"]
    if summary["truncated"]:
        state = "TRUNCATED: " + str(summary.get("stop_reason"))
    elif summary.get("ended_early"):
        state = "ENDED EARLY (truncated run, complete file): " + str(summary["ended_early"])
    else:
        state = "complete"
    lines.append(
        f"  run          {_num(summary['duration_s'], '.3f', 's')} of simulated time"
        f" (t = {_num(summary['t_start_s'], '.3f')} .. {_num(summary['t_end_s'], '.3f')} s),"
        f" {state}"
    )
    sel = summary.get("selection_s")
    if sel is not None:
        lines.append(
            f"  selection    t in [{sel['from']:g}, {sel['to']:g}] s of the log's"
            f" [{sel['log_t_start_s']:g}, {sel['log_t_end_s']:g}] s (--from/--to): every figure"
            " below is of this window"
        )
    versions = summary.get("versions") or {}
    if versions:
        shown = {k: v for k, v in versions.items() if k != "merged_from"}
        lines.append("  versions     " + ", ".join(f"{k} {v}" for k, v in shown.items()))
    params = summary.get("params")
    if params:
        # The figures a reader compares runs by; --json has the whole configuration.
        t, v = params.get("tracker", {}), params.get("vehicle", {})
        keys = [("kp", t), ("kv", t), ("k", t), ("K", t), ("delta", t), ("jump_rule", t)]
        gains = ", ".join(f"{k} {src[k]}" for k, src in keys if k in src)
        gamma = t.get("Gamma")
        if isinstance(gamma, list) and gamma and isinstance(gamma[0], list):
            gains += f", Gamma diag {[row[i] for i, row in enumerate(gamma)]}"
        lines.append(f"  scenario     {params.get('scenario', '?')}; {gains}")
        lines.append(
            f"  rates        controller {t.get('rate_hz', '?')} Hz, physics"
            f" {v.get('physics_rate_hz', '?')} Hz; mass {v.get('mass_kg', '?')} kg"
        )
    else:
        lines.append("  params       (no config_json in the log)")

    jumps = summary["jumps"]
    lines.append(f"  jumps        {len(jumps)}")
    for j in jumps[:20]:
        lines.append(
            f"    t = {_num(j['t_s'], '.4f')} s  h {j['h_before']} -> {j['h_after']}"
            f"  V2 {_num(j['V2_before'])} -> {_num(j['V2_after'])}"
            f"  eta1 {_num(j['eta1'])}  ({j['rule']})"
        )
    if len(jumps) > 20:
        lines.append(f"    ... {len(jumps) - 20} more")

    pe, we = summary["position_error_m"], summary["omega_error_rad_s"]
    lines.append(
        f"  |p - pd|     initial {_num(pe['initial'], unit='m')}, max {_num(pe['max'], unit='m')}"
        f", final {_num(pe['final'], unit='m')}; {_settle(pe, 'm')}"
    )
    lines.append(
        f"  |w - w0|     initial {_num(we['initial'], unit='rad/s')}, max "
        f"{_num(we['max'], unit='rad/s')}, final {_num(we['final'], unit='rad/s')}; "
        f"{_settle(we, 'rad/s')}"
    )
    if pe.get("late_max") is not None:
        lines.append(
            f"  late max     from t = {_num(pe['late_from_s'], '.3f')} s: |p - pd| "
            f"{_num(pe['late_max'], unit='m')}, |w - w0| {_num(we['late_max'], unit='rad/s')}"
        )
    comp = summary.get("compensation")
    if comp is not None:
        lines.append("  compensation " + _compensation_text(comp))
    lines.append(f"  max|e3.w0|   {_num(summary['max_abs_e3_omega0'], unit='rad/s')}")
    th = summary["thrust_n"]
    lines.append(
        f"  thrust       commanded {_num(th['min'], unit='N')} .. {_num(th['max'], unit='N')},"
        f" applied {_num(th['applied_min'], unit='N')} .. {_num(th['applied_max'], unit='N')},"
        f" saturated at {th['saturated_steps']} steps"
    )
    when = summary.get("height_loss_t_s")
    lines.append(
        f"  height loss  {_num(summary['height_loss_m'], unit='m')}"
        + ("" if when is None else f" (at t = {when:.3f} s)")
    )
    if summary["series"]:
        lines.append("  errors over time")
        lines.append("       t [s]     |p - pd| [m]   |w - w0| [rad/s]")
        for row in summary["series"]:
            lines.append(
                f"    {row['t_logged_s']:8.3f}   {_num(row['position_error_m'], '12.4e')}"
                f"   {_num(row['omega_error_rad_s'], '12.4e')}"
            )
    timing = summary.get("timing")
    if timing is not None:
        lat, jit = timing["latency_ms"], timing["jitter_ms"]
        lines.append(
            f"  latency      {_pct_ms(lat)} ({lat['count']} commands; state sent -> command"
            " applied, wall time)"
        )
        lines.append(f"  |jitter|     {_pct_ms(jit)} ({jit['count']} controller ticks)")
    events = summary.get("link_events")
    if events:
        lines.append("  link events  " + ", ".join(f"{k} {v}" for k, v in events.items()))
    lines.append("  messages     " + ", ".join(f"{k} {v}" for k, v in summary["messages"].items()))
    lines += format_outputs(summary)
    if topics and summary.get("topic_stats"):
        lines.append("  topics")
        lines.append(format_topic_stats(summary["topic_stats"]))
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# Reading a run
# ---------------------------------------------------------------------------------------------
def review_log(
    path: Path,
    *,
    label: str | None = None,
    t_from_s: float | None = None,
    t_to_s: float | None = None,
) -> Run:
    """Read a log, select ``[t_from_s, t_to_s]`` of it and summarise that window.

    The summary (:func:`summarize`) gains ``topic_stats`` (``logs.stats.topic_stats``) and
    ``selection_s``: None for the whole log, else ``{from, to, log_t_start_s, log_t_end_s}``.

    Raises
    ------
    LogReadError
        The file cannot be read.
    TimeRangeError
        A bound outside the log's time span, or ``t_from_s`` not before ``t_to_s``.
    """
    log = read_log(path)
    label = label or Path(path).name
    span = log.time_range_s()
    window = check_time_range(span, t_from_s, t_to_s, where=label)
    selection: dict[str, float] | None = None
    if window is not None and span is not None:  # a window implies a span (checked above)
        log = select_time_range(log, *window)
        selection = {"from": window[0], "to": window[1]}
        selection |= {"log_t_start_s": span[0], "log_t_end_s": span[1]}
    summary = summarize(log)
    summary["selection_s"] = selection
    summary["topic_stats"] = topic_stats(log)
    return Run(label=label, log=log, summary=summary, window_s=window)


# ---------------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------------
class _Parser(argparse.ArgumentParser):
    """Argument errors end with one line (and ``--help`` for the rest), not a usage dump."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"hytrack review: error: {message} (see hytrack review --help)\n")


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be a time in seconds of simulated time (a number), got {text!r}"
        ) from None
    return value


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="hytrack review",
        description="Summarise a hytrack MCAP log (errors, jumps, height loss, thrust, topics),"
        " plot it, export it as CSV or as one interactive HTML file; with two logs, compare them.",
    )
    parser.add_argument(
        "logs",
        metavar="LOG.mcap",
        type=Path,
        nargs="+",
        help="the run's MCAP log; give two (A B) to compare them",
    )
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument(
        "--from", dest="t_from_s", metavar="S", type=_seconds,
        help="start of the time range to review [s of simulated time] (default: the log's start)",
    )  # fmt: skip
    parser.add_argument(
        "--to", dest="t_to_s", metavar="S", type=_seconds,
        help="end of the time range to review [s] (default: the log's end)",
    )  # fmt: skip
    parser.add_argument(
        "--topics", action="store_true",
        help="print per-topic statistics: count, rate, first/last time, gaps",
    )  # fmt: skip
    parser.add_argument(
        "--plot", metavar="DIR", type=Path, help="write the figures as PNG files into DIR"
    )
    parser.add_argument(
        "--html", metavar="FILE", type=Path,
        help="write one self-contained interactive HTML report (opens offline)",
    )  # fmt: skip
    parser.add_argument(
        "--csv", metavar="DIR", type=Path,
        help="write one CSV per topic into DIR (default: every numeric topic)",
    )  # fmt: skip
    parser.add_argument(
        "--topic", metavar="T", action="append", dest="csv_topics",
        help="with --csv: export this topic (repeatable), e.g. --topic /tracker",
    )  # fmt: skip
    return parser


def _fail(message: str) -> int:
    print(f"hytrack review: error: {message}", file=sys.stderr)
    return 2


def _folder_name(label: str) -> str:
    return label.replace("/", "_").removesuffix(".mcap")


def main(argv: list[str] | None = None) -> int:
    """Run ``hytrack review``; returns the exit status (0 ok, 2 usage or unreadable log)."""
    try:
        args = _parser().parse_args(argv)
    except SystemExit as e:  # the parser already printed its one line
        return e.code if isinstance(e.code, int) else 2
    if len(args.logs) > 2:
        return _fail(f"LOG.mcap: give one log, or two to compare, not {len(args.logs)}")
    if args.csv_topics and args.csv is None:
        return _fail("--topic needs --csv DIR")
    labels = run_labels(args.logs)
    runs: list[Run] = []
    for path, label in zip(args.logs, labels, strict=True):
        try:
            runs.append(review_log(path, label=label, t_from_s=args.t_from_s, t_to_s=args.t_to_s))
        except (LogReadError, TimeRangeError) as e:
            return _fail(str(e))
    for path, run in zip(args.logs, runs, strict=True):
        if run.log.truncated:
            print(
                f"hytrack review: warning: {path} is truncated: {run.log.stop_reason}",
                file=sys.stderr,
            )
        elif run.summary.get("ended_early"):
            print(
                f"hytrack review: warning: {path} is truncated at the run's end:"
                f" {run.summary['ended_early']}",
                file=sys.stderr,
            )
    for run in runs:  # before anything is written
        missing = [t for t in args.csv_topics or () if t not in run.log.topics]
        if missing:
            return _fail(
                f"--topic: no topic {missing[0]!r} in {run.label}; topics: "
                + ", ".join(run.log.topics)
            )
    outputs = _write_outputs(args, runs)
    if isinstance(outputs, int):
        return outputs
    if len(runs) == 1:
        summary = runs[0].summary
        summary.update(outputs)
        if args.json:
            print(json.dumps(summary, indent=2, allow_nan=False))
        else:
            print(format_summary(summary, topics=args.topics))
        return 0
    from logs.compare import format_compare

    comparison = _comparison(runs)
    if args.json:
        comparison["runs"] = [r.summary for r in runs]
        comparison.update(outputs)
        print(json.dumps(comparison, indent=2, allow_nan=False))
        return 0
    print(format_compare(comparison))
    if args.topics:
        for run in runs:
            print(f"  topics of {run.label}")
            print(format_topic_stats(run.summary["topic_stats"]))
    for line in format_outputs(outputs):
        print(line)
    return 0


def _comparison(runs: list[Run]) -> dict[str, Any]:
    from logs.compare import compare

    return compare(runs[0].summary, runs[1].summary, runs[0].label, runs[1].label)


def _write_outputs(args: argparse.Namespace, runs: list[Run]) -> dict[str, Any] | int:
    """Write the PNGs, CSVs and HTML asked for; what was written, or an exit status."""
    outputs: dict[str, Any] = {}
    notes: list[str] = []
    if args.plot is not None:
        from logs.plots import write_figures  # matplotlib is slow to import: only when asked

        try:
            paths, plot_notes = write_figures(runs, args.plot)
        except OSError as e:
            return _fail(f"--plot: cannot write plots to {args.plot}: {e}")
        outputs["plots"] = [str(p) for p in paths]
        notes += plot_notes
    if args.csv is not None:
        from logs.export_csv import write_csv

        written: list[str] = []
        for run in runs:
            folder = args.csv if len(runs) == 1 else args.csv / _folder_name(run.label)
            try:
                written += [str(p) for p in write_csv(run.log, folder, args.csv_topics)]
            except KeyError as e:
                return _fail(str(e.args[0]))
            except OSError as e:
                return _fail(f"--csv: cannot write CSV files to {folder}: {e}")
        outputs["csv"] = written
    if args.html is not None:
        from logs.report_html import write_html  # plotly is slow to import: only when asked

        comparison = _comparison(runs) if len(runs) == 2 else None
        try:
            outputs["html"] = str(write_html(runs, args.html, comparison=comparison))
        except OSError as e:
            return _fail(f"--html: cannot write {args.html}: {e}")
    if notes:
        outputs["notes"] = notes
    return outputs


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
