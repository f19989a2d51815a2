"""What a run kept of its log when writing it failed, and the one line that says so.

The flight never waits for its log (a full disk, a killed or crashed writer): ``hytrack fly``
flies on and, at its end, says in one line which file failed, how far in simulated time each
of ``run.mcap`` and the spools goes, from which time nothing was kept, and how to write
``run.mcap`` again from the spools when they hold more than it does. The command then exits
with :data:`LOG_INCOMPLETE` (docs/pair.md, "Exit codes").
"""

from __future__ import annotations

import errno
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from logs.logfile import LogInfoError, log_info
from logs.runlog import spool_extent

__all__ = ["LOG_INCOMPLETE", "LogLoss", "log_loss"]

LOG_INCOMPLETE = 5
"""Exit code of ``hytrack fly`` when the flight flew to its end but its log is incomplete."""
_FULL = os.strerror(errno.ENOSPC)
_WHO = {"controller.mcap.spool": "controller", "vehicle.mcap.spool": "vehicle"}


@dataclass(frozen=True)
class LogLoss:
    """What the run's log lost: :attr:`line` to print; :attr:`keep_spools`: ``run.mcap`` was
    not finished and the spools are its recovery (the command in :attr:`line`)."""

    line: str
    keep_spools: bool


def _t(ns: int | None) -> str:
    return "t = 0 (no message)" if ns is None else f"t = {ns * 1e-9:.3f} s"


def log_loss(
    run_dir: Path,
    merged: Path,
    spools: list[Path],
    *,
    writer_error: str | None,
    writer_kept_ns: int | None,
    reports: dict[str, dict[str, Any]],
    flight_end_ns: int | None,
) -> LogLoss | None:
    """The :class:`LogLoss` of a run, None when its log is whole.

    ``writer_error``: what stopped the run's log writer (None: ``run.mcap`` was finished);
    ``writer_kept_ns``: the log time [ns] of the last message it kept, if it knew;
    ``reports``: the children's reports (their ``log_error``: a spool that failed);
    ``flight_end_ns``: the simulated time the vehicle flew to [ns], if known."""
    causes = [] if writer_error is None else [writer_error]
    for name in ("ctl", "sitl"):
        error = reports.get(name, {}).get("log_error")
        if error:
            causes.append(str(error))
    extents = {p.name: spool_extent(p) for p in spools if p.exists()}
    cut = {name for name, (_, _, how) in extents.items() if how != "closed"}
    if writer_error is None and not cut and len(causes) == 0:
        return None
    for name in sorted(cut):
        if not any(name in c for c in causes):
            how = extents[name][2]
            causes.append(f"{name}: {'its log process died' if how != 'producer died' else how}")
    spool_ends = {name: end for name, (_, end, _) in extents.items()}
    parts = [f"the run's log is incomplete: {_grouped(causes)}"]
    flown = "" if flight_end_ns is None else f" (of the {flight_end_ns * 1e-9:.3f} s flown)"
    if writer_error is None:  # run.mcap was finished from the spools: it holds what they held
        lost = _and(
            f"nothing of the {_WHO.get(n, n)}'s telemetry after {_t(spool_ends[n])}"
            for n in sorted(cut)
        )
        parts.append(f"{merged} holds all that was kept" + (f": {lost}{flown}" if lost else ""))
        return LogLoss(line="; ".join(parts), keep_spools=False)
    run_end = writer_kept_ns if writer_kept_ns is not None else _log_end_ns(merged)
    spools_text = _and(f"the {_WHO.get(n, n)}'s to {_t(e)}" for n, e in spool_ends.items())
    held = "all of it" if extents and not cut else spools_text or "nothing (no spool)"
    parts.append(f"{merged} holds the flight to {_t(run_end)}, the spools in {run_dir} {held}")
    kept = [e for e in (run_end, *spool_ends.values()) if e is not None]
    latest = max(kept) if kept else None
    if flight_end_ns is not None and (latest is None or latest < flight_end_ns):
        parts.append(f"nothing was kept after {_t(latest)}{flown}")
    if extents:  # the spools are run.mcap's recovery
        room = " (once there is room)" if any(_FULL in c for c in causes) else ""
        parts.append(
            f"to write {merged.name} from the spools{room}:"
            f" python -m logs.runlog --recover {run_dir}"
        )
    return LogLoss(line="; ".join(parts), keep_spools=bool(extents))


def _and(items: Iterable[str]) -> str:
    words = list(items)
    return ", ".join(words[:-1]) + " and " + words[-1] if len(words) > 1 else "".join(words)


def _grouped(causes: list[str]) -> str:
    """``a: why; b: why`` as ``a and b: why`` (a full disk fails every file alike)."""
    by_reason: dict[str, list[str]] = {}
    for cause in causes:
        where, sep, why = cause.partition(": ")
        if sep and " " not in where:  # "FILE: reason"
            by_reason.setdefault(why, []).append(where)
        else:
            by_reason.setdefault(cause, [])
    return "; ".join(f"{_and(files)}: {why}" if files else why for why, files in by_reason.items())


def _log_end_ns(path: Path) -> int | None:
    """The log time of the last message of a log (finished or not) [ns], None without any."""
    try:
        span = log_info(path).span_s
    except (LogInfoError, OSError):
        return None
    return None if span is None else round(span[1] * 1e9)
