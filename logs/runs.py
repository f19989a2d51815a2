"""A reviewed run: its label, its (possibly time-windowed) log and its summary.

The figures, the HTML report and the A/B comparison all take a list of :class:`Run`: one run
for ``hytrack review LOG.mcap``, two for ``hytrack review A.mcap B.mcap``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from logs.reader import LogData

__all__ = ["RUN_COLORS", "Run", "run_labels"]

#: Line colour of each run in overlays (matplotlib's and plotly's default cycle agree on these).
RUN_COLORS = ("#1f77b4", "#2ca02c")


@dataclass
class Run:
    """One log under review.

    Attributes
    ----------
    label : str
        Its name in legends and tables (from the file name, see :func:`run_labels`).
    log : LogData
        The log, already restricted to the selected time range.
    summary : dict
        :func:`logs.summary.summarize` of ``log`` (plus ``topic_stats`` and ``selection_s``).
    window_s : (float, float) or None
        The selected time range [s], None for the whole log.
    """

    label: str
    log: LogData
    summary: dict[str, Any]
    window_s: tuple[float, float] | None = None


def run_labels(paths: Sequence[Path]) -> list[str]:
    """Short distinct labels of log files: their names, with parent folders where names clash.

    ``a.mcap, b.mcap`` -> ``a.mcap, b.mcap``; ``runs/x/run.mcap, runs/y/run.mcap`` ->
    ``x/run.mcap, y/run.mcap``; the same file twice: ``run.mcap (A), run.mcap (B)``.
    """
    parts = [Path(p).resolve().parts for p in paths]
    depth = 1
    while True:
        labels = ["/".join(ps[-depth:]) for ps in parts]
        if len(set(labels)) == len(labels):
            return labels
        if depth >= max(len(ps) for ps in parts):  # the same file twice
            names = [ps[-1] for ps in parts]
            return [f"{name} ({'AB'[i] if i < 2 else i + 1})" for i, name in enumerate(names)]
        depth += 1
