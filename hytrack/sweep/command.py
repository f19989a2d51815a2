"""The ``hytrack sweep`` command: fly the grid, then write and print what it found."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from hytrack import __version__
from hytrack.sweep import report, run
from hytrack.sweep.figures import Painters, draw_here
from hytrack.sweep.spec import SweepSpec


def sweep(
    spec: SweepSpec,
    out_dir: Path,
    *,
    dask: str | None = None,
    progress: bool = True,
    painters: Painters | None = None,
) -> dict[str, Any]:
    """Fly ``spec`` into ``out_dir`` (``trials.parquet``, ``summary.json``, ``claims.md``,
    ``figures/*.png``, ``report.html``): the summary. ``painters`` draw the figures (without
    them, this process draws them)."""
    started = time.perf_counter()
    duration_s = spec.run_config(spec.controllers[0], spec.noise_levels_rad[0]).duration_s
    bar = Progress(
        TextColumn("[bold]sweep[/]"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("flights  {task.fields[rate]:>7.0f}/s"),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        disable=not progress,
    )
    with bar:
        job = bar.add_task("sweep", total=spec.flights, rate=0.0)
        done = 0

        def advance(count: int) -> None:
            nonlocal done
            done += count
            rate = done / max(time.perf_counter() - started, 1e-9)
            bar.update(job, advance=count, rate=rate)

        engine = run.run(spec, out_dir, dask=dask, on_task=advance)
    flown = time.perf_counter()
    cols = report.load(out_dir / "trials.parquet")
    cells = report.summarize(cols, spec.cells)
    controllers, levels = list(spec.controllers), list(spec.noise_levels_rad)
    if painters is None:
        pngs = draw_here(cols, controllers, levels, out_dir / "figures")
    else:
        pngs = painters.draw(cols, controllers, levels, out_dir / "figures")
    summary: dict[str, Any] = {
        "hytrack": __version__,
        "spec": spec.to_dict(),
        "duration_s": duration_s,
        "flights": spec.flights,
        "engine": engine.name,
        "workers": engine.workers,
        "cells": cells,
        "timing": {"flights_s": flown - started},
    }
    (out_dir / "claims.md").write_text(report.claims_table(cells))
    report.write_report(out_dir, summary, pngs)
    summary["timing"]["whole_s"] = time.perf_counter() - started
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def format_summary(summary: dict[str, Any], out_dir: Path) -> str:
    """What the command prints at the end: the claims table and where the files are."""
    t = summary["timing"]
    lines = [
        f"{summary['flights']} flights of {summary['duration_s']:g} s"
        f" ({summary['engine']}, {summary['workers']} workers):"
        f" flights {t['flights_s']:.1f} s, with the report {t['whole_s']:.1f} s",
        "",
        report.terminal_table(summary["cells"]),
        "",
        f"rows     {out_dir / 'trials.parquet'}",
        f"table    {out_dir / 'claims.md'} (every column)",
        f"summary  {out_dir / 'summary.json'}",
        f"report   {out_dir / 'report.html'}",
    ]
    return "\n".join(lines)
