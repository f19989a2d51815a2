"""``hytrack review LOG.mcap [B.mcap] [options]``: what a run did, in numbers and figures.

:func:`review_log` reads a log, selects a time range and adds the per-topic statistics to its
summary (:mod:`logs.summary`); :func:`run` runs the subcommand on the arguments
``hytrack.cli`` parsed, like the others (one log: summary, figures, CSV, HTML; two logs: an A/B
comparison, ``logs.compare``). What cannot be reviewed as asked raises an error of the
``base.errors.HytrackError`` family, which the command line prints as one line (exit 2).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from base.errors import HytrackError
from logs.display import DisplayLog
from logs.runs import Run, run_labels
from logs.select import check_time_range
from logs.summary import (
    _info,
    format_outputs,
    format_summary,
    format_topic_stats,
    summarize_file,
)

__all__ = ["ReviewError", "review_log", "run"]


class ReviewError(HytrackError):
    """A review that cannot be done as asked: options that do not go together, a topic the
    log lacks, an output that cannot be written (the message says which)."""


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
def _folder_name(label: str) -> str:
    return label.replace("/", "_").removesuffix(".mcap")


def run(args: argparse.Namespace) -> int:
    """Run ``hytrack review`` on its parsed arguments (``hytrack.cli``); 0 when done.

    Raises
    ------
    ReviewError, LogReadError, TimeRangeError
        What cannot be reviewed as asked (nothing is printed to stdout then).
    """
    if len(args.logs) > 2:
        raise ReviewError(f"LOG.mcap: give one log, or two to compare, not {len(args.logs)}")
    if args.csv_topics and args.csv is None:
        raise ReviewError("--topic needs --csv DIR")
    labels = run_labels(args.logs)
    runs: list[Run] = []
    for path, label in zip(args.logs, labels, strict=True):
        runs.append(
            review_log(
                path,
                label=label,
                t_from_s=args.t_from_s,
                t_to_s=args.t_to_s,
                display=args.plot is not None or args.html is not None,
            )
        )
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
            raise ReviewError(
                f"--topic: no topic {missing[0]!r} in {run.label}; topics: " + ", ".join(known)
            )
    outputs = _write_outputs(args, runs)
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


def _write_outputs(args: argparse.Namespace, runs: list[Run]) -> dict[str, Any]:
    """Write the PNGs, CSVs and HTML asked for; what was written. Raises :class:`ReviewError`
    when one cannot be written."""
    outputs: dict[str, Any] = {}
    notes: list[str] = []
    if args.plot is not None:
        from logs.plots import write_figures  # matplotlib is slow to import: only when asked

        try:
            paths, plot_notes = write_figures(runs, args.plot)
        except OSError as e:
            raise ReviewError(f"--plot: cannot write plots to {args.plot}: {e}") from None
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
                raise ReviewError(str(e.args[0])) from None
            except OSError as e:
                raise ReviewError(f"--csv: cannot write CSV files to {folder}: {e}") from None
        outputs["csv"] = written
    if args.html is not None:
        from logs.report_html import write_html  # plotly is slow to import: only when asked

        comparison = _comparison(runs) if len(runs) == 2 else None
        try:
            outputs["html"] = str(write_html(runs, args.html, comparison=comparison))
        except OSError as e:
            raise ReviewError(f"--html: cannot write {args.html}: {e}") from None
    if notes:
        outputs["notes"] = notes
    return outputs
