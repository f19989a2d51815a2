"""What a log says about itself, without reading its messages: metadata, attachments, span.

A finished file is read through its summary section (the way seeking readers do: statistics,
metadata and attachment indexes), so this costs the same for a 20 s and a one-hour log. A
file the writer did not finish has no summary: its records are walked once, chunk headers
only (:func:`logs.scan.scan` with an empty window decompresses nothing but the first chunk).
"""

from __future__ import annotations

import json
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader

from base.errors import HytrackError
from logs import schemas
from logs.runrecords import RunRecords
from logs.scan import ScanError, ScanResult, scan

__all__ = ["LogInfo", "log_info"]


@dataclass
class LogInfo(RunRecords):
    """The file-level facts of a log.

    ``span_s``: first and last log time [s] (None without messages); ``summary``: the
    ``hytrack.summary`` statistics the writer stored (None for a truncated file or one
    written without them); ``counts``: messages per topic (from the statistics record of a
    finished file, None otherwise).
    """

    path: Path
    library: str = ""
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    truncated: bool = False
    stop_reason: str | None = None
    span_s: tuple[float, float] | None = None
    summary: dict[str, Any] | None = None
    counts: dict[str, int] | None = None


class LogInfoError(HytrackError):
    """The file cannot be read as a log (missing, not MCAP)."""


def log_info(path: str | os.PathLike[str]) -> LogInfo:
    """The :class:`LogInfo` of a log (module docstring). Raises :class:`LogInfoError`."""
    p = Path(path)
    info = _finished(p)
    if info is not None:
        return info
    result = ScanResult()
    try:
        for _ in scan(p, result, start_ns=2**64 - 1, end_ns=2**64 - 1):
            pass
    except ScanError as e:
        raise LogInfoError(str(e)) from None
    except OSError as e:
        raise LogInfoError(f"cannot read {p}: {e.strerror or e}") from None
    span = None
    if result.chunk_span_ns is not None:
        span = (result.chunk_span_ns[0] * 1e-9, result.chunk_span_ns[1] * 1e-9)
    return LogInfo(
        path=p,
        library=result.library,
        metadata=result.metadata,
        attachments=result.attachments,
        truncated=result.truncated,
        stop_reason=result.stop_reason,
        span_s=span,
    )


def _finished(p: Path) -> LogInfo | None:
    """The info of a finished file from its summary section; None if it has none."""
    try:
        with open(p, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                return None
            header = reader.get_header()
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            attachments = {a.name: bytes(a.data) for a in reader.iter_attachments()}
    except FileNotFoundError:
        raise LogInfoError(f"no such file: {p}") from None
    except IsADirectoryError:
        raise LogInfoError(f"is a directory, not an MCAP file: {p}") from None
    except (McapError, ValueError, struct.error, EOFError, OSError):
        return None
    stats = summary.statistics
    span = None
    if stats.message_count:
        span = (stats.message_start_time * 1e-9, stats.message_end_time * 1e-9)
    counts = {
        ch.topic: int(stats.channel_message_counts.get(cid, 0))
        for cid, ch in summary.channels.items()
    }
    stored = metadata.get(schemas.SUMMARY_METADATA_NAME, {}).get("summary_json")
    return LogInfo(
        path=p,
        library=header.library,
        metadata=metadata,
        attachments=attachments,
        truncated=False,
        span_s=span,
        summary=None if stored is None else json.loads(stored),
        counts=counts,
    )
