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
import sys
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from logs import schemas
from logs.display import DisplayLog
from logs.logfile import LogInfo, LogInfoError, log_info
from logs.reader import LogData, LogReadError
from logs.runs import Run, run_labels
from logs.runstats import (
    LATE_WINDOW_S,
    OMEGA_THRESHOLDS_RAD_S,
    POSITION_THRESHOLDS_M,
    SERIES_TIMES_S,
    RunStats,
    messages_to_batch,
)
from logs.scan import ScanError, ScanResult, scan
from logs.select import TimeRangeError, check_time_range
from logs.stats import format_topic_stats

__all__ = [
    "LATE_WINDOW_S",
    "OMEGA_THRESHOLDS_RAD_S",
    "POSITION_THRESHOLDS_M",
    "SERIES_TIMES_S",
    "format_outputs",
    "format_summary",
    "main",
    "review_log",
    "settle_time",
    "summarize",
    "summarize_file",
]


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


def _file_keys(
    path: Path,
    *,
    truncated: bool,
    stop_reason: str | None,
    config: dict[str, Any] | None,
    run_metadata: dict[str, str],
) -> dict[str, Any]:
    meta = dict(run_metadata)
    meta.pop("config_json", None)
    return {
        "file": str(path),
        "truncated": truncated,
        "stop_reason": stop_reason,
        "params": config,
        "versions": meta,
    }


def _ordered(file_keys: dict[str, Any], stats: dict[str, Any]) -> dict[str, Any]:
    """The summary with its keys in the documented order (docs/telemetry.md)."""
    out = {k: file_keys[k] for k in ("file", "truncated", "stop_reason")}
    out["ended_early"] = stats.get("ended_early")
    out["params"], out["versions"] = file_keys["params"], file_keys["versions"]
    out.update({k: v for k, v in stats.items() if k not in out})
    return out


def summarize(log: LogData) -> dict[str, Any]:
    """The review summary of a log read whole (JSON-serialisable; see docs/telemetry.md).

    Keys: ``file``, ``truncated``, ``stop_reason``, ``ended_early`` (the log process's ``/log``
    error when the process it logged for died without closing the log, e.g. ``kill -9``: the
    file is complete but the run's telemetry stops there; None otherwise), ``params`` (the
    resolved config from ``config_json``, None if absent), ``versions``, ``t_start_s``,
    ``t_end_s``, ``duration_s``, ``jumps`` (``[{t_s, h_before, h_after, V2_before, V2_after,
    eta1, rule}]``, the first :data:`logs.runstats.MAX_JUMPS_LISTED`), ``jump_count``,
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

    The numbers are those of :class:`logs.runstats.RunStats`, which the log writer keeps as
    it writes and ``hytrack review`` uses on a stream (:func:`summarize_file`).
    """
    stats = RunStats()
    for topic, data in log.topics.items():
        if len(data):
            stats.feed(topic, data.log_time_ns, messages_to_batch(topic, data.messages))
    computed = stats.summary()
    computed.pop("topic_stats")
    keys = _file_keys(
        log.path,
        truncated=log.truncated,
        stop_reason=log.stop_reason,
        config=log.config,
        run_metadata=log.run_metadata,
    )
    summary = _ordered(keys, computed)
    counts = dict.fromkeys(schemas.TOPICS, 0)
    counts.update({topic: len(data) for topic, data in log.topics.items()})
    summary["messages"] = counts
    return summary


def summarize_file(
    path: Path,
    *,
    window_s: tuple[float, float] | None = None,
    info: LogInfo | None = None,
    display: DisplayLog | None = None,
) -> dict[str, Any]:
    """The summary of a log file (keys of :func:`summarize`, plus ``topic_stats``).

    A finished file written with its statistics (``hytrack.summary``) is not read again: its
    summary is the writer's. Otherwise (a ``window_s`` of simulated time [s], a truncated
    file, ``display`` asked for) the file is streamed once, chunk by chunk, into
    :class:`logs.runstats.RunStats` (and ``display``), in constant memory.

    Raises :class:`LogReadError` for a file that cannot be read.
    """
    if info is None:
        info = _info(path)
    keys = _file_keys(
        path,
        truncated=info.truncated,
        stop_reason=info.stop_reason,
        config=info.config,
        run_metadata=info.run_metadata,
    )
    if window_s is None and info.summary is not None and display is None:
        return _ordered(keys, info.summary)
    stats = RunStats()
    result = ScanResult()
    lo = None if window_s is None else round(window_s[0] * 1e9)
    hi = None if window_s is None else round(window_s[1] * 1e9)
    try:
        for batch in scan(path, result, start_ns=lo, end_ns=hi):
            stats.feed(batch.topic, batch.log_time_ns, batch.values)
            if display is not None:
                display.feed(batch.topic, batch.log_time_ns, batch.values)
    except ScanError as e:
        raise LogReadError(str(e)) from None
    except OSError as e:
        raise LogReadError(f"cannot read {path}: {e.strerror or e}") from None
    return _ordered(keys, stats.summary())


def _info(path: Path) -> LogInfo:
    try:
        return log_info(path)
    except LogInfoError as e:
        raise LogReadError(str(e)) from None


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
    rotors = summary.get("rotors")
    if rotors:
        shares = ", ".join(f"{100 * x:.1f}" for x in rotors["saturated_share"])
        lines.append(
            f"  rotors       saturated in % of {rotors['periods']} periods: rotors 1-4 {shares};"
            f" mixer gave up yaw {100 * rotors['yaw_reduced_share']:.1f} %, moved thrust"
            f" {100 * rotors['thrust_moved_share']:.1f} %, scaled roll/pitch"
            f" {100 * rotors['roll_pitch_reduced_share']:.1f} %"
        )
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
    display: bool = True,
) -> Run:
    """Summarise ``[t_from_s, t_to_s]`` of a log file, and keep what its figures draw.

        The summary is :func:`summarize_file`'s (with ``topic_stats`` and ``selection_s``: None
        for the whole log, else ``{from, to, log_t_start_s, log_t_end_s}``). With ``display`` the
        log is streamed into a :class:`logs.display.DisplayLog` (decimated, extrema kept), the
        run's ``log`` for the figures and the HTML report; without it (the summary alone: no read
    of a finished file's messages), ``log`` is None.

        Raises
        ------
        LogReadError
            The file cannot be read.
        TimeRangeError
            A bound outside the log's time span, or ``t_from_s`` not before ``t_to_s``.
    """
    info = _info(path)
    label = label or Path(path).name
    span = info.span_s
    window = check_time_range(span, t_from_s, t_to_s, where=label)
    selection: dict[str, float] | None = None
    if window is not None and span is not None:  # a window implies a span (checked above)
        selection = {"from": window[0], "to": window[1]}
        selection |= {"log_t_start_s": span[0], "log_t_end_s": span[1]}
    shown = window or span
    disp = None
    if display:
        disp = DisplayLog(
            Path(path),
            config_toml=info.config_toml,
            truncated=info.truncated,
            span_hint_s=None if shown is None else shown[1] - shown[0],
        )
    summary = summarize_file(Path(path), window_s=window, info=info, display=disp)
    summary["selection_s"] = selection
    return Run(label=label, log=disp, summary=summary, window_s=window)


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
            runs.append(
                review_log(
                    path,
                    label=label,
                    t_from_s=args.t_from_s,
                    t_to_s=args.t_to_s,
                    display=args.plot is not None or args.html is not None,
                )
            )
        except (LogReadError, TimeRangeError) as e:
            return _fail(str(e))
    for path, run in zip(args.logs, runs, strict=True):
        if run.summary["truncated"]:
            print(
                f"hytrack review: warning: {path} is truncated: {run.summary['stop_reason']}",
                file=sys.stderr,
            )
        elif run.summary.get("ended_early"):
            print(
                f"hytrack review: warning: {path} is truncated at the run's end:"
                f" {run.summary['ended_early']}",
                file=sys.stderr,
            )
    for run in runs:  # before anything is written
        known = run.summary["messages"]
        missing = [t for t in args.csv_topics or () if t not in known]
        if missing:
            return _fail(
                f"--topic: no topic {missing[0]!r} in {run.label}; topics: " + ", ".join(known)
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
        from logs.export_csv import write_csv_file

        written: list[str] = []
        for path, run in zip(args.logs, runs, strict=True):
            folder = args.csv if len(runs) == 1 else args.csv / _folder_name(run.label)
            try:
                written += [
                    str(p) for p in write_csv_file(path, folder, args.csv_topics, run.window_s)
                ]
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
