"""One self-contained interactive HTML report of a run, or of two runs overlaid.

``hytrack review LOG.mcap --html FILE`` writes a single file that opens offline in any browser:
the plotly.js library is inlined (no CDN, no network), and so are the data. It holds

* the summary table (or, for two runs, the A/B comparison table);
* the figures of ``logs.plots`` as interactive plots (zoom, pan, hover values): ``|omega -
  omega0|`` and ``|p - pd|`` (Figs. 1-2, linear and log axes), the 3D trajectory (Fig. 3), the
  height, thrust and torques, ``h`` and ``V2`` with the jumps marked, and the latency and jitter
  histograms of a real-time run;
* the per-topic statistics table of each run;
* the run configuration (``config.toml`` as attached to the log) and the versions;
* the machine-readable summary as JSON in ``<script type="application/json"
  id="hytrack-summary">``.

A log reviewed from its file is decimated for display first (:mod:`logs.display`: a fixed
number of time buckets, each keeping its first, last, smallest and largest samples, so every
extremum is drawn): the page stays some megabytes at any flight length. Series still longer
than :data:`MAX_POINTS` samples (a log read whole) are thinned to that many by taking every
n-th sample (the CSV keeps every sample).
"""

from __future__ import annotations

import html
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.offline import get_plotlyjs
from plotly.subplots import make_subplots

from logs import schemas
from logs.compare import QUANTITIES, summary_value
from logs.plots import jump_times, timing_note, timing_samples_ms
from logs.runs import RUN_COLORS, Run
from logs.runstats import GAP_FACTOR
from logs.summary import format_summary

__all__ = ["MAX_POINTS", "write_html"]

#: Largest number of samples per trace in the HTML report.
MAX_POINTS = 20_000
_REFERENCE_COLOR = "#ff7f0e"
_JUMP_COLOR = "#d62728"
_PLOT_CONFIG = {"displaylogo": False, "responsive": True, "scrollZoom": True}


def _thin(*arrays: np.ndarray) -> list[list[Any]]:
    """Every n-th sample so that at most MAX_POINTS remain, as plain lists (JSON numbers)."""
    n = len(arrays[0])
    step = max(1, -(-n // MAX_POINTS))
    return [a[::step].tolist() for a in arrays]


def _color(runs: Sequence[Run], i: int) -> str:
    return RUN_COLORS[i % len(RUN_COLORS)]


def _name(runs: Sequence[Run], i: int, what: str) -> str:
    return what if len(runs) == 1 else f"{what} ({runs[i].label})"


def _mark_jumps(fig: go.Figure, runs: Sequence[Run], rows: Sequence[int]) -> None:
    for i, run in enumerate(runs):
        color = _JUMP_COLOR if len(runs) == 1 else _color(runs, i)
        for tj in jump_times(run.log).tolist():
            for row in rows:
                fig.add_vline(x=tj, line_dash="dash", line_color=color, line_width=1,
                              opacity=0.8, row=row, col=1)  # fmt: skip
        # a legend entry for the jumps of this run (vlines have none)
        if len(jump_times(run.log)):
            fig.add_trace(
                go.Scatter(x=[None], y=[None], mode="lines", name=_name(runs, i, "jumps of h"),
                           line={"color": color, "dash": "dash", "width": 1}),
                row=rows[0], col=1,
            )  # fmt: skip


def _layout(fig: go.Figure, title: str, height: int) -> go.Figure:
    fig.update_layout(
        title={"text": title, "x": 0.01},
        height=height,
        margin={"l": 70, "r": 20, "t": 60, "b": 50},
        hovermode="x unified",
        legend={"orientation": "h", "y": -0.12},
        template="plotly_white",
    )
    return fig


def _error_figure(runs: Sequence[Run], field: str, title: str, unit: str) -> go.Figure:
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, row_heights=[0.65, 0.35],
                        vertical_spacing=0.05)  # fmt: skip
    for i, run in enumerate(runs):
        if run.log.count(schemas.TRACKER) == 0:
            continue
        t, e = run.log.series(schemas.TRACKER, field)
        tt, ee = _thin(t, e)
        for row, show in ((1, True), (2, False)):
            fig.add_trace(
                go.Scatter(x=tt, y=ee, mode="lines", name=_name(runs, i, title),
                           line={"color": _color(runs, i)}, showlegend=show,
                           legendgroup=run.label),
                row=row, col=1,
            )  # fmt: skip
    _mark_jumps(fig, runs, rows=(1, 2))
    fig.update_yaxes(title_text=f"{title} [{unit}]", row=1, col=1)
    fig.update_yaxes(title_text="log scale", type="log", exponentformat="power", row=2, col=1)
    fig.update_xaxes(title_text="t [s]", row=2, col=1)
    return fig


def _trajectory_figure(runs: Sequence[Run]) -> go.Figure:
    fig = go.Figure()
    for i, run in enumerate(runs):
        log = run.log
        if log.count(schemas.REFERENCE) and (i == 0 or len(runs) == 1):
            _, pd = log.series(schemas.REFERENCE, "p_w_m")
            x, y, z = _thin(pd[:, 0], pd[:, 1], pd[:, 2])
            line = {"color": _REFERENCE_COLOR, "dash": "dash"}
            fig.add_trace(go.Scatter3d(x=x, y=y, z=z, mode="lines", name="reference pd", line=line))
        if log.count(schemas.VEHICLE_STATE):
            t, p = log.series(schemas.VEHICLE_STATE, "p_w_m")
            tt, x, y, z = _thin(t, p[:, 0], p[:, 1], p[:, 2])
            fig.add_trace(
                go.Scatter3d(x=x, y=y, z=z, mode="lines", name=_name(runs, i, "vehicle p"),
                             line={"color": _color(runs, i), "width": 4}, customdata=tt,
                             hovertemplate="t %{customdata:.3f} s<br>x %{x:.4f} m<br>"
                             "y %{y:.4f} m<br>z %{z:.4f} m"),
            )  # fmt: skip
            jumps = jump_times(log)
            if len(jumps):
                idx = np.clip(np.searchsorted(t, jumps), 0, len(t) - 1)
                fig.add_trace(
                    go.Scatter3d(x=p[idx, 0].tolist(), y=p[idx, 1].tolist(),
                                 z=p[idx, 2].tolist(), mode="markers",
                                 name=_name(runs, i, "jumps of h"),
                                 marker={"symbol": "x", "size": 4, "color": _JUMP_COLOR}),
                )  # fmt: skip
    fig.update_layout(
        scene={"aspectmode": "data", "xaxis_title": "x (east) [m]",
               "yaxis_title": "y (north) [m]", "zaxis_title": "z (up) [m]"},
    )  # fmt: skip
    _layout(fig, "Fig. 3: trajectory in 3D (world frame, ENU; equal scale)", 600)
    fig.update_layout(hovermode="closest")
    return fig


def _height_figure(runs: Sequence[Run]) -> go.Figure:
    fig = make_subplots(rows=1, cols=1)
    for i, run in enumerate(runs):
        log = run.log
        if log.count(schemas.REFERENCE) and i == 0:
            t, pd = log.series(schemas.REFERENCE, "p_w_m")
            tt, zz = _thin(t, pd[:, 2])
            fig.add_trace(go.Scatter(x=tt, y=zz, mode="lines", name="zd (reference)",
                                     line={"color": _REFERENCE_COLOR, "dash": "dash"}))  # fmt: skip
        if log.count(schemas.VEHICLE_STATE):
            t, p = log.series(schemas.VEHICLE_STATE, "p_w_m")
            tt, zz = _thin(t, p[:, 2])
            fig.add_trace(go.Scatter(x=tt, y=zz, mode="lines", name=_name(runs, i, "z (vehicle)"),
                                     line={"color": _color(runs, i)}))  # fmt: skip
        loss, when = run.summary.get("height_loss_m"), run.summary.get("height_loss_t_s")
        if loss and when is not None and log.count(schemas.VEHICLE_STATE):
            z_at = float(np.interp(when, t, p[:, 2]))
            fig.add_trace(go.Scatter(x=[when], y=[z_at], mode="markers+text",
                                     text=[f"height loss {loss:.3g} m"], textposition="top right",
                                     marker={"color": "#555", "size": 7},
                                     name=_name(runs, i, "height loss")))  # fmt: skip
    _mark_jumps(fig, runs, rows=(1,))
    fig.update_yaxes(title_text="height z [m]")
    fig.update_xaxes(title_text="t [s]")
    return _layout(fig, "height against time (Fig. 3, side panel)", 420)


def _thrust_torque_figure(runs: Sequence[Run]) -> go.Figure:
    fig = make_subplots(rows=4, cols=1, shared_xaxes=True, vertical_spacing=0.03,
                        row_heights=[0.34, 0.22, 0.22, 0.22])  # fmt: skip
    for i, run in enumerate(runs):
        log = run.log
        if log.count(schemas.COMMAND) == 0:
            continue
        t, thrust = log.series(schemas.COMMAND, "thrust_n")
        _, applied = log.series(schemas.COMMAND, "thrust_applied_n")
        _, torque = log.series(schemas.COMMAND, "torque_b_nm")
        _, torque_applied = log.series(schemas.COMMAND, "torque_applied_b_nm")
        color = _color(runs, i)
        pairs = [(thrust, applied, "T [N]")] + [
            (torque[:, j], torque_applied[:, j], f"M{'xyz'[j]} [N m]") for j in range(3)
        ]
        for row, (cmd, app, what) in enumerate(pairs, start=1):
            tt, yy = _thin(t, cmd)
            fig.add_trace(go.Scatter(x=tt, y=yy, mode="lines", line={"color": color, "width": 1.5},
                                     name=_name(runs, i, f"{what} commanded")),
                          row=row, col=1)  # fmt: skip
            if not np.array_equal(cmd, app):
                tt, yy = _thin(t, app)
                fig.add_trace(go.Scatter(x=tt, y=yy, mode="lines",
                                         line={"color": color, "dash": "dash", "width": 1},
                                         name=_name(runs, i, f"{what} applied")),
                              row=row, col=1)  # fmt: skip
    _mark_jumps(fig, runs, rows=(1, 2, 3, 4))
    for row, label in enumerate(("thrust T [N]", "Mx [N m]", "My [N m]", "Mz [N m]"), start=1):
        fig.update_yaxes(title_text=label, row=row, col=1)
    fig.update_xaxes(title_text="t [s]", row=4, col=1)
    return _layout(fig, "thrust and torques (body frame FLU; /command)", 800)


def _h_v2_figure(runs: Sequence[Run]) -> go.Figure:
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, row_heights=[0.3, 0.7],
                        vertical_spacing=0.05)  # fmt: skip
    for i, run in enumerate(runs):
        if run.log.count(schemas.TRACKER) == 0:
            continue
        t, h = run.log.series(schemas.TRACKER, "h")
        _, v2 = run.log.series(schemas.TRACKER, "V2")
        tt, hh, vv = _thin(t, h, v2)
        color = _color(runs, i)
        fig.add_trace(go.Scatter(x=tt, y=hh, mode="lines", line={"color": color, "shape": "hv"},
                                 name=_name(runs, i, "h")), row=1, col=1)  # fmt: skip
        fig.add_trace(go.Scatter(x=tt, y=vv, mode="lines", line={"color": color},
                                 name=_name(runs, i, "V2")), row=2, col=1)  # fmt: skip
    _mark_jumps(fig, runs, rows=(1, 2))
    fig.update_yaxes(title_text="h", range=[-1.4, 1.4], tickvals=[-1, 1], row=1, col=1)
    fig.update_yaxes(title_text="V2 (log scale)", type="log", exponentformat="power", row=2, col=1)
    fig.update_xaxes(title_text="t [s]", row=2, col=1)
    return _layout(fig, "logic variable h and hybrid Lyapunov function V2 (eqs. 10a, 13)", 560)


def _common_bins(samples: Sequence[np.ndarray], n_bins: int = 60) -> np.ndarray | None:
    """One set of histogram bin edges for every run, so that overlaid bars line up."""
    nonempty = [v for v in samples if len(v)]
    if not nonempty:
        return None
    lo = min(float(v.min()) for v in nonempty)
    hi = max(float(v.max()) for v in nonempty)
    size = max(hi - lo, 1e-6) / n_bins
    return lo + size * np.arange(n_bins + 2)


def _timing_figure(runs: Sequence[Run]) -> go.Figure:
    fig = make_subplots(rows=1, cols=2, subplot_titles=(
        "/sitl/timing: latency, state sent -> command applied [ms]",
        "/ctl/timing: loop jitter, tick interval - 1/rate [ms]",
    ))  # fmt: skip
    samples = [timing_samples_ms(run.log) for run in runs]
    for col, what in ((1, "latency"), (2, "jitter")):
        values = [s[col - 1] for s in samples]
        edges = _common_bins([v for v, _ in values])
        for i, (v, w) in enumerate(values):
            if len(v) and edges is not None:
                counts, _ = np.histogram(v, bins=edges, weights=w)
                centers = (edges[:-1] + edges[1:]) / 2
                fig.add_trace(go.Bar(x=centers.tolist(), y=counts.tolist(), opacity=0.6,
                                     width=float(edges[1] - edges[0]),
                                     marker_color=_color(runs, i),
                                     name=_name(runs, i, what)), row=1, col=col)  # fmt: skip
    fig.update_layout(barmode="overlay")
    fig.update_yaxes(title_text="count (log scale)", type="log")
    fig.update_xaxes(title_text="ms")
    _layout(fig, "real-time timing (wall clock)", 450)
    fig.update_layout(hovermode="closest")
    return fig


def _figures(runs: Sequence[Run]) -> list[tuple[str, go.Figure]]:
    figures = [
        ("fig1", _layout(_error_figure(runs, "omega_error_rad_s", "‖ω - ω0‖", "rad/s"),
                         "Fig. 1: angular velocity error ‖ω - ω0‖", 560)),
        ("fig2", _layout(_error_figure(runs, "position_error_m", "‖p - pd‖", "m"),
                         "Fig. 2: position error ‖p - pd‖", 560)),
        ("fig3", _trajectory_figure(runs)),
        ("height", _height_figure(runs)),
        ("thrust_torque", _thrust_torque_figure(runs)),
        ("h_V2", _h_v2_figure(runs)),
    ]  # fmt: skip
    if timing_note(runs) is None:
        figures.append(("timing", _timing_figure(runs)))
    return figures


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(_cell(c))}</td>" for c in row) + "</tr>" for row in rows
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _cell(x: Any) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.6g}"
    return str(x)


def _stats_table(run: Run) -> str:
    header = ["topic", "count", "rate [Hz]", "first [s]", "last [s]", "median period [s]",
              "max gap [s]", "max gap after [s]", f"gaps > {GAP_FACTOR:g}x median"]  # fmt: skip
    rows = [
        [name, s["count"], s["rate_hz"], s["first_s"], s["last_s"], s["median_period_s"],
         s["max_gap_s"], s["max_gap_at_s"], s["gaps"]]
        for name, s in run.summary["topic_stats"].items()
    ]  # fmt: skip
    return _table(header, rows)


def _json_script(element_id: str, value: Any) -> str:
    text = json.dumps(value, allow_nan=False).replace("</", "<\\/")
    return f'<script type="application/json" id="{element_id}">{text}</script>'


_CSS = """
body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 1200px; color: #222; }
h1 { font-size: 1.4em; } h2 { font-size: 1.15em; margin-top: 1.6em; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; font-size: 0.85em; margin: 0.5em 0; }
th, td { border: 1px solid #ccc; padding: 2px 8px; text-align: right; }
th:first-child, td:first-child { text-align: left; }
pre { background: #f6f6f6; padding: 0.6em; font-size: 0.8em; overflow-x: auto; }
.warn { color: #b00; font-weight: bold; } .note { color: #555; font-style: italic; }
"""


def write_html(
    runs: Sequence[Run],
    path: str | os.PathLike[str],
    *,
    comparison: dict[str, Any] | None = None,
) -> Path:
    """Write the interactive report of one run (or two, with their ``comparison``) to ``path``.

    Parameters
    ----------
    runs : sequence of Run
        One or two runs; each ``summary`` must hold ``topic_stats`` (``logs.review.review_log``).
    path : str or Path
        The HTML file; its folder is created if missing.
    comparison : dict, optional
        :func:`logs.compare.compare` of the two runs, shown as the first table.

    Returns
    -------
    Path
        The file written.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    title = " vs ".join(r.label for r in runs)
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>hytrack review: {html.escape(title)}</title>",
        f"<style>{_CSS}</style>",
        f'<script type="text/javascript">{get_plotlyjs()}</script>',
        "</head><body>",
        f"<h1>hytrack review: {html.escape(title)}</h1>",
    ]
    for run in runs:
        if run.summary.get("truncated"):
            parts.append(
                f'<p class="warn">{html.escape(run.label)} is TRUNCATED:'
                f" {html.escape(str(run.summary.get('stop_reason')))}</p>"
            )
        if run.window_s is not None:
            parts.append(
                f"<p>{html.escape(run.label)}: selected t in [{run.window_s[0]:g},"
                f" {run.window_s[1]:g}] s</p>"
            )
    if comparison is not None:
        parts.append("<h2>A/B comparison</h2>")
        la, lb = comparison["labels"]
        rows = [[r["name"], r["unit"], r["a"], r["b"], r["diff"]] for r in comparison["quantities"]]
        parts.append(_table(["quantity", "unit", f"A: {la}", f"B: {lb}", "B - A"], rows))
        diffs = comparison["config_differences"]
        if diffs:
            parts.append("<p>config keys that differ:</p>")
            parts.append(_table(["key", "A", "B"], [[d["key"], d["a"], d["b"]] for d in diffs]))
        else:
            parts.append("<p>config identical</p>")
    for run in runs:
        parts.append(f"<h2>summary: {html.escape(run.label)}</h2>")
        if comparison is None:
            rows = [
                [name, unit, value]
                for name, unit, key in QUANTITIES
                if (value := summary_value(run.summary, key)) is not None or key[0] != "timing"
            ]
            parts.append(_table(["quantity", "unit", "value"], rows))
        parts.append(
            "<details><summary>as printed by hytrack review</summary>"
            f"<pre>{html.escape(format_summary(run.summary))}</pre></details>"
        )
    parts.append("<h2>figures</h2>")
    note = timing_note(runs)
    if note is not None:
        parts.append(f'<p class="note">{html.escape(note.replace(".png", ""))}</p>')
    for name, fig in _figures(runs):
        parts.append(
            fig.to_html(full_html=False, include_plotlyjs=False, div_id=f"hytrack-{name}",
                        config=_PLOT_CONFIG)
        )  # fmt: skip
    for run in runs:
        parts.append(f"<h2>topics: {html.escape(run.label)}</h2>")
        parts.append(_stats_table(run))
    for run in runs:
        parts.append(f"<h2>run configuration: {html.escape(run.label)}</h2>")
        toml = run.log.config_toml
        parts.append(
            f"<pre>{html.escape(toml)}</pre>" if toml else "<p>(no config.toml attached)</p>"
        )
        versions = run.summary.get("versions") or {}
        if versions:
            parts.append(_table(["key", "value"], list(versions.items())))
    payload: Any = [r.summary for r in runs] if len(runs) > 1 else runs[0].summary
    if comparison is not None:
        payload = {"runs": payload, "comparison": comparison}
    parts.append(_json_script("hytrack-summary", payload))
    parts.append("</body></html>")
    out.write_text("\n".join(parts), encoding="utf-8")
    return out
