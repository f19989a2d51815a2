"""CSV export of a log: one file per topic, nested fields flattened to columns.

``hytrack review LOG.mcap --csv DIR [--topic T ...]`` writes ``DIR/<topic>.csv`` (the topic name
with ``/`` replaced by ``_`` and the leading one dropped: ``/vehicle/state`` ->
``vehicle_state.csv``). Columns:

* ``t_s``: simulated time [s], the message's own ``t_s`` where its schema has one (every hytrack
  topic), else the MCAP log time;
* ``log_time_ns``: the MCAP log time [ns] (an integer, exact, to join topics on);
* every field of the message, flattened in Foxglove's path notation, the same that
  :meth:`logs.reader.LogData.series` accepts: ``p_w_m[0]``, ``pose.position.z``.

Numbers are written as shortest round-trip decimals (reading them back gives the logged
doubles exactly), booleans as ``1``/``0``, strings as they are (quoted by the CSV rules).
"""

from __future__ import annotations

import csv
import os
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from logs import schemas
from logs.reader import LogData

__all__ = ["csv_file_name", "flatten", "numeric_topics", "write_csv"]


def flatten(message: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    """(path, leaf value) pairs of a decoded JSON message, in field order.

    ``{"p": [1, 2], "pose": {"x": 3}}`` gives ``("p[0]", 1), ("p[1]", 2), ("pose.x", 3)``.
    """
    if isinstance(message, dict):
        for key, value in message.items():
            yield from flatten(value, f"{prefix}.{key}" if prefix else str(key))
    elif isinstance(message, list):
        for i, value in enumerate(message):
            yield from flatten(value, f"{prefix}[{i}]")
    else:
        yield prefix, message


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float)  # bool is an int


def numeric_topics(log: LogData) -> list[str]:
    """Topics with messages whose every field is a number or a boolean (the CSV default).

    Topics that carry text (``/log``, ``/link``, ``/events/jump`` with its rule name) are left
    out of the default; name them with ``--topic`` to export them too.
    """
    chosen = []
    for name, data in log.topics.items():
        if data.messages and all(_is_number(v) for _, v in flatten(data.messages[0])):
            chosen.append(name)
    return chosen


def csv_file_name(topic: str) -> str:
    """``/vehicle/state`` -> ``vehicle_state.csv``."""
    return topic.strip("/").replace("/", "_") + ".csv"


def _cell(value: Any) -> str | int:
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, float):
        return repr(value)  # shortest round-trip decimal
    return "" if value is None else value


def write_csv(
    log: LogData, out_dir: str | os.PathLike[str], topics: Iterable[str] | None = None
) -> list[Path]:
    """Write one CSV per topic into ``out_dir`` (created if missing).

    Parameters
    ----------
    log : LogData
        The run (possibly a time window of it, :func:`logs.select.select_time_range`).
    out_dir : str or Path
        Directory of the CSV files.
    topics : iterable of str, optional
        Topics to export; default :func:`numeric_topics`.

    Returns
    -------
    list of Path
        The files written, in the order of ``topics``.

    Raises
    ------
    KeyError
        A topic that is not in the log.
    """
    chosen = numeric_topics(log) if topics is None else list(topics)
    missing = [t for t in chosen if t not in log.topics]
    if missing:
        raise KeyError(
            f"--topic: no topic {missing[0]!r} in {log.path.name}; topics: " + ", ".join(log.topics)
        )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for topic in chosen:
        data = log.topics[topic]
        rows = [dict(flatten(m)) for m in data.messages]
        columns: dict[str, None] = {}  # ordered union of the fields of every message
        for row in rows:
            columns.update(dict.fromkeys(row))
        columns.pop("t_s", None)
        path = out / csv_file_name(topic)
        with open(path, "w", newline="", encoding="utf-8") as f:
            writer = csv.writer(f)
            writer.writerow(["t_s", "log_time_ns", *columns])
            for row, t_ns in zip(rows, data.log_time_ns.tolist(), strict=True):
                t_s = row.get("t_s", t_ns * 1e-9)
                writer.writerow([_cell(t_s), t_ns, *(_cell(row.get(c)) for c in columns)])
        paths.append(path)
    return paths


def _layout_columns(topic: str) -> list[str] | None:
    """The flattened column names of a CDR topic, in field order (None for a JSON topic)."""
    spec = schemas.TOPICS.get(topic)
    if spec is None or spec.layout is None:
        return None
    return [
        f"{f.name}[{i}]" if f.count else f.name
        for f in spec.layout.fields
        for i in range(max(f.count, 1))
    ]


def write_csv_file(
    path: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    topics: Iterable[str] | None = None,
    window_s: tuple[float, float] | None = None,
) -> list[Path]:
    """:func:`write_csv` of a log file, streamed chunk by chunk (constant memory): the same
    files, the same numbers. ``topics`` default: every numeric (CDR) topic with messages;
    ``window_s``: only messages with log time in it [s]."""
    from logs.scan import ScanResult, scan

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    chosen = None if topics is None else list(topics)
    files: dict[str, Any] = {}
    writers: dict[str, Any] = {}
    columns: dict[str, list[str]] = {}
    result = ScanResult()
    lo = None if window_s is None else round(window_s[0] * 1e9)
    hi = None if window_s is None else round(window_s[1] * 1e9)
    wanted = None if chosen is None else set(chosen)
    try:
        for batch in scan(path, result, topics=wanted, start_ns=lo, end_ns=hi):
            topic = batch.topic
            names = _layout_columns(topic)
            if chosen is None and names is None:
                continue
            if topic not in writers:
                f = open(out / csv_file_name(topic), "w", newline="", encoding="utf-8")  # noqa: SIM115
                files[topic], writers[topic] = f, csv.writer(f)
                if names is not None:
                    columns[topic] = [c for c in names if c != "t_s"]
                else:
                    columns[topic] = [k for k, _ in flatten(batch.values[0]) if k != "t_s"]
                writers[topic].writerow(["t_s", "log_time_ns", *columns[topic]])
            times = batch.log_time_ns.tolist()
            if names is not None:
                rows = _structured_rows(batch.values)
                for t_ns, row in zip(times, rows, strict=True):
                    cells = dict(zip(names, row, strict=True))
                    t_s = cells.pop("t_s", t_ns * 1e-9)
                    writers[topic].writerow(
                        [_cell(t_s), t_ns, *(_cell(cells[c]) for c in columns[topic])]
                    )
            else:
                for t_ns, message in zip(times, batch.values, strict=True):
                    row = dict(flatten(message))
                    t_s = row.get("t_s", t_ns * 1e-9)
                    writers[topic].writerow(
                        [_cell(t_s), t_ns, *(_cell(row.get(c)) for c in columns[topic])]
                    )
    finally:
        for f in files.values():
            f.close()
    order = chosen if chosen is not None else list(files)
    for topic in order:  # a chosen topic without messages still gets its header
        if topic not in files:
            names = _layout_columns(topic) or ["t_s"]
            with open(out / csv_file_name(topic), "w", newline="", encoding="utf-8") as f:
                csv.writer(f).writerow(["t_s", "log_time_ns", *[c for c in names if c != "t_s"]])
    return [out / csv_file_name(t) for t in order]


def _structured_rows(values: Any) -> list[list[Any]]:
    """Rows of flat Python values of a CDR batch (arrays spread, field order)."""
    cols: list[list[Any]] = []
    for name in values.dtype.names:
        column = values[name]
        if column.ndim == 1:
            cols.append(column.tolist())
        else:
            cols += [column[:, i].tolist() for i in range(column.shape[1])]
    return [list(r) for r in zip(*cols, strict=True)]
