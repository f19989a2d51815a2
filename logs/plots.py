"""PNG figures of a run (or of two runs overlaid), starting with Figs. 1-3 of Casau et al.

* ``fig1_omega_error.png``: ``|omega - omega0|`` against time (Fig. 1);
* ``fig2_position_error.png``: ``|p - pd|`` against time (Fig. 2);
* ``fig3_trajectory_3d.png``: the vehicle's path in 3D with the reference (Fig. 3), beside the
  height ``z`` and ``zd`` against time, where the height loss is easiest to read;
* ``fig4_thrust_torque.png``: thrust ``T`` and the three torques ``M`` against time, commanded
  (solid) and after the actuator limits (dashed, where they differ);
* ``fig5_h_V2.png``: the logic variable ``h`` and the hybrid Lyapunov function ``V2`` (eq. 10a
  plus ``|omega1|^2 / 2``) against time, jumps of ``h`` (eq. 13) marked;
* ``fig6_timing.png``: histograms of the latency (``/sitl/timing``) and of the loop jitter
  (``/ctl/timing``) of a real-time pair run; not written, with a note, when the log has neither
  (a lockstep or single-process run).

Figs. 1 and 2 keep the paper's linear axis on top and add a logarithmic panel below it, where
the slow final convergence (and the settling thresholds of ``hytrack review``) are visible.
Jumps of ``h`` (from ``/events/jump``) are vertical lines. With two runs every figure overlays
them, one colour per run, labelled by file name.

Notes
-----
The figures are drawn on ``matplotlib.figure.Figure`` objects with the Agg canvas, without
``pyplot``: no global backend switch, no figure registry, safe in tests and threads.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from logs import schemas
from logs.reader import LogData
from logs.runs import RUN_COLORS, Run
from logs.summary import OMEGA_THRESHOLDS_RAD_S, POSITION_THRESHOLDS_M, summarize

__all__ = [
    "FIGURE_NAMES",
    "TIMING_FIGURE",
    "build_figures",
    "timing_note",
    "write_figures",
    "write_plots",
]

FIGURE_NAMES = (
    "fig1_omega_error.png",
    "fig2_position_error.png",
    "fig3_trajectory_3d.png",
    "fig4_thrust_torque.png",
    "fig5_h_V2.png",
)
#: Written only for logs with real-time timing topics.
TIMING_FIGURE = "fig6_timing.png"

_VEHICLE_COLOR = "tab:blue"
_REFERENCE_COLOR = "tab:orange"
_JUMP_COLOR = "tab:red"


def jump_times(log: LogData) -> np.ndarray:
    """Times of the jumps of ``h`` [s], from ``/events/jump``."""
    if log.count(schemas.JUMP_EVENT) == 0:
        return np.empty(0)
    t, _ = log.series(schemas.JUMP_EVENT, "t_s")
    return t


def has_timing(log: LogData) -> bool:
    """True if the log has real-time timing messages (``/sitl/timing`` or ``/ctl/timing``)."""
    return log.count(schemas.VEHICLE_TIMING) > 0 or log.count(schemas.CONTROLLER_TIMING) > 0


def timing_note(runs: Sequence[Run]) -> str | None:
    """Why the timing histograms are skipped (None if some run has timing messages)."""
    if any(has_timing(r.log) for r in runs):
        return None
    return (
        f"{TIMING_FIGURE} skipped: no /sitl/timing or /ctl/timing messages"
        " (lockstep or single-process runs have no latency or jitter to show)"
    )


def _run_color(runs: Sequence[Run], i: int) -> str:
    return _VEHICLE_COLOR if len(runs) == 1 else RUN_COLORS[i % len(RUN_COLORS)]


def _jump_color(runs: Sequence[Run], i: int) -> str:
    return _JUMP_COLOR if len(runs) == 1 else RUN_COLORS[i % len(RUN_COLORS)]


def _mark_jumps(
    ax: Any, jumps: np.ndarray, *, label: bool, color: str = _JUMP_COLOR, name: str = ""
) -> None:
    """Vertical lines at the jumps; with ``label``, a legend entry and (few jumps) a tag each."""
    what = "jump of h" if len(jumps) == 1 else f"jumps of h ({len(jumps)})"
    for i, tj in enumerate(jumps):
        ax.axvline(
            tj,
            color=color,
            linestyle="--",
            linewidth=1.0,
            alpha=0.8,
            label=(f"{what}{name}" if label and i == 0 else None),
        )
        if label and len(jumps) <= 5:
            ax.annotate(
                "jump",
                xy=(tj, 0.0),
                xycoords=("data", "axes fraction"),
                xytext=(3, 4),
                textcoords="offset points",
                fontsize=8,
                color=color,
            )


def _mark_all_jumps(ax: Any, runs: Sequence[Run], *, label: bool) -> None:
    for i, run in enumerate(runs):
        name = "" if len(runs) == 1 else f" ({run.label})"
        _mark_jumps(ax, jump_times(run.log), label=label, color=_jump_color(runs, i), name=name)


def _set_time_limits(ax: Any, runs: Sequence[Run]) -> None:
    """x range of the runs (their selected windows) with a small margin, so that a jump at
    the window's start stays visible."""
    spans = [r.window_s or r.log.time_range_s() for r in runs]
    spans = [s for s in spans if s is not None]
    if spans:
        t0, t1 = min(s[0] for s in spans), max(s[1] for s in spans)
        margin = 0.01 * max(t1 - t0, 1e-9)
        ax.set_xlim(t0 - margin, t1 + margin)


def _gains_text(summary: dict[str, Any]) -> str:
    params = summary.get("params") or {}
    tracker = params.get("tracker") if isinstance(params.get("tracker"), dict) else params
    parts = []
    for key in ("K", "delta", "k", "kp", "kv"):
        if isinstance(tracker, dict) and isinstance(tracker.get(key), int | float):
            parts.append(f"{key} = {tracker[key]:g}")
    if isinstance(tracker, dict) and isinstance(tracker.get("rate_hz"), int | float):
        parts.append(f"{tracker['rate_hz']:g} Hz")
    if isinstance(tracker, dict) and isinstance(tracker.get("compensation"), str):
        parts.append(f"compensation {tracker['compensation']}")
    return ", ".join(parts)


def _subtitle(runs: Sequence[Run]) -> str:
    lines = []
    for run in runs:
        parts = [run.label, _gains_text(run.summary)]
        if run.window_s is not None:
            parts.append(f"t in [{run.window_s[0]:g}, {run.window_s[1]:g}] s")
        if run.summary.get("truncated"):
            parts.append("TRUNCATED LOG")
        lines.append(", ".join(p for p in parts if p))
    return "\n".join(lines)


def _new_figure(width_in: float, height_in: float) -> Figure:
    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _series_or_empty(log: LogData, topic: str, name: str) -> tuple[np.ndarray, np.ndarray]:
    if log.count(topic) == 0:
        return np.empty(0), np.empty(0)
    return log.series(topic, name)


def _error_figure(
    runs: Sequence[Run],
    field: str,
    *,
    title: str,
    ylabel: str,
    unit: str,
    thresholds: tuple[float, ...],
    summary_key: str,
) -> Figure:
    fig = _new_figure(8.0, 6.0 + 0.3 * (len(runs) - 1))
    lin, log_ax = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    top = 1e-12
    any_positive = False
    for i, run in enumerate(runs):
        t, e = _series_or_empty(run.log, schemas.TRACKER, field)
        color = _run_color(runs, i)
        lin.plot(t, e, color=color, linewidth=1.5, label=ylabel if len(runs) == 1 else run.label)
        positive = e > 0
        any_positive |= bool(positive.any())
        log_ax.semilogy(t[positive], e[positive], color=color, linewidth=1.2)
        if len(e):
            top = max(top, float(e.max()))
        settle = run.summary[summary_key]
        for thr in thresholds if positive.any() else ():
            when = settle.get(f"t_below_{thr:g}")
            if when is not None:
                log_ax.plot([when], [thr], marker="o", color=color, markersize=4)
    _mark_all_jumps(lin, runs, label=True)
    _mark_all_jumps(log_ax, runs, label=False)
    lin.set_ylabel(f"{ylabel} [{unit}]")
    if top > 1e-12:
        lin.set_ylim(0.0, 1.05 * top)
    else:
        lin.text(0.5, 0.5, "no /tracker messages in this log", ha="center", transform=lin.transAxes)
    lin.grid(True, alpha=0.3)
    lin.legend(loc="upper right", fontsize=8 if len(runs) > 1 else None)
    lin.set_title(f"{title}\n{_subtitle(runs)}", fontsize=11)

    for thr in thresholds if any_positive else ():  # a log axis needs data
        if len(runs) == 1:
            when = runs[0].summary[summary_key].get(f"t_below_{thr:g}")
            text = f"{thr:g} {unit}: " + (
                "not settled" if when is None else f"stays below after {when:.2f} s"
            )
        else:
            text = f"{thr:g} {unit}"
        log_ax.axhline(thr, color="0.4", linestyle=":", linewidth=1.0)
        log_ax.annotate(
            text,
            xy=(1.0, thr),
            xycoords=("axes fraction", "data"),
            xytext=(-4, 2),
            textcoords="offset points",
            ha="right",
            va="bottom",
            fontsize=8,
            color="0.3",
        )
    log_ax.set_ylabel(f"{ylabel} [{unit}]\n(log scale)")
    log_ax.set_xlabel("t [s]")
    log_ax.grid(True, which="both", alpha=0.2)
    _set_time_limits(lin, runs)
    return fig


def _same_reference(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.allclose(a, b, atol=1e-9))


def _trajectory_figure(runs: Sequence[Run]) -> Figure:
    fig = _new_figure(11.0, 6.0)
    grid = fig.add_gridspec(1, 3)
    ax = fig.add_subplot(grid[0, :2], projection="3d")
    side = fig.add_subplot(grid[0, 2])
    single = len(runs) == 1
    points = []
    drawn_refs: list[np.ndarray] = []
    for i, run in enumerate(runs):
        log, summary = run.log, run.summary
        suffix = "" if single else f" ({run.label})"
        color = _run_color(runs, i)
        if log.count(schemas.REFERENCE):
            tr, pd = log.series(schemas.REFERENCE, "p_w_m")
            if not any(_same_reference(pd, other) for other in drawn_refs):
                ref_color = _REFERENCE_COLOR if not drawn_refs else "tab:purple"
                ref_suffix = suffix if i > 0 else ""
                ax.plot(*pd.T, color=ref_color, linestyle="--", linewidth=1.5,
                        label=rf"reference $p_d${ref_suffix}")  # fmt: skip
                ax.scatter(*pd[0], color=ref_color, marker="s", s=50, label="reference start")
                side.plot(tr, pd[:, 2], color=ref_color, linestyle="--",
                          label=rf"$z_d$ (reference){ref_suffix}")  # fmt: skip
                drawn_refs.append(pd)
            points.append(pd)
        if log.count(schemas.VEHICLE_STATE) == 0:
            continue
        tv, p = log.series(schemas.VEHICLE_STATE, "p_w_m")
        ax.plot(*p.T, color=color, linewidth=1.5, label=rf"vehicle $p${suffix}")
        jumps = jump_times(log)
        if len(jumps):
            idx = np.clip(np.searchsorted(tv, jumps), 0, len(tv) - 1)
            ax.scatter(*p[idx].T, color=_jump_color(runs, i), marker="x", s=25,
                       label=f"jump of h{suffix}")  # fmt: skip
        ax.scatter(
            *p[0], facecolor="none", edgecolor="k", marker="o", s=90, linewidths=1.5,
            label="vehicle start" if i == 0 else None,
        )  # fmt: skip
        ax.scatter(*p[-1], color=color, marker="^", s=30, label=f"vehicle end{suffix}")
        side.plot(tv, p[:, 2], color=color, label=rf"$z$ (vehicle){suffix}")
        loss, when = summary.get("height_loss_m"), summary.get("height_loss_t_s")
        if loss and when is not None:
            z_at = float(np.interp(when, tv, p[:, 2]))
            side.annotate(
                f"height loss {loss:.3g} m\nat t = {when:.2f} s",
                xy=(when, z_at),
                xytext=(-10, 8 + 26 * i),
                textcoords="offset points",
                fontsize=8,
                ha="right",
                va="bottom",
                arrowprops={"arrowstyle": "-", "color": "0.4", "linewidth": 0.8},
            )
            side.plot([when], [z_at], "o", color="0.3", ms=4)
        points.append(p)
    if points:
        allp = np.vstack(points)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        span = np.maximum(hi - lo, 1e-3)
        ax.set_box_aspect(tuple(span))  # equal scale on the three axes
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    ax.set_zlabel("z (up) [m]")
    ax.set_title(f"Fig. 3: trajectory in 3D (world frame, ENU)\n{_subtitle(runs)}", fontsize=11)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", fontsize=8)
    else:
        ax.text2D(0.5, 0.5, "no /vehicle/state or /reference messages", ha="center",
                  transform=ax.transAxes)  # fmt: skip

    _mark_all_jumps(side, runs, label=True)
    _set_time_limits(side, runs)
    side.set_xlabel("t [s]")
    side.set_ylabel("height z [m]")
    side.set_title("height against time", fontsize=10)
    side.grid(True, alpha=0.3)
    if side.get_legend_handles_labels()[0]:
        side.legend(loc="upper right", fontsize=8)
    return fig


def _no_data(ax: Any, what: str) -> None:
    ax.text(0.5, 0.5, f"no {what} messages", ha="center", va="center", transform=ax.transAxes)


def _thrust_torque_figure(runs: Sequence[Run]) -> Figure:
    fig = _new_figure(9.0, 8.0)
    axes = fig.subplots(4, 1, sharex=True, height_ratios=(1.4, 1, 1, 1))
    names = (r"thrust $T$ [N]", r"torque $M_x$ [N m]", r"torque $M_y$ [N m]", r"torque $M_z$ [N m]")
    have = False
    for i, run in enumerate(runs):
        log = run.log
        if log.count(schemas.COMMAND) == 0:
            continue
        have = True
        color = _run_color(runs, i)
        prefix = "" if len(runs) == 1 else f"{run.label}: "
        t, thrust = log.series(schemas.COMMAND, "thrust_n")
        _, applied = log.series(schemas.COMMAND, "thrust_applied_n")
        _, torque = log.series(schemas.COMMAND, "torque_b_nm")
        _, torque_applied = log.series(schemas.COMMAND, "torque_applied_b_nm")
        axes[0].plot(t, thrust, color=color, linewidth=1.2, label=f"{prefix}commanded")
        if not np.array_equal(thrust, applied):
            axes[0].plot(t, applied, color=color, linestyle="--", linewidth=1.0,
                         label=f"{prefix}applied (actuator limits)")  # fmt: skip
        for j in range(3):
            axes[j + 1].plot(t, torque[:, j], color=color, linewidth=1.0,
                             label=f"{prefix}commanded")  # fmt: skip
            if not np.array_equal(torque[:, j], torque_applied[:, j]):
                axes[j + 1].plot(t, torque_applied[:, j], color=color, linestyle="--",
                                 linewidth=1.0, label=f"{prefix}applied")  # fmt: skip
    for ax, name in zip(axes, names, strict=True):
        ax.set_ylabel(name, fontsize=9)
        ax.grid(True, alpha=0.3)
        _mark_all_jumps(ax, runs, label=False)
    if not have:
        _no_data(axes[0], "/command")
    else:
        axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(
        f"thrust and torques (body frame FLU; /command)\n{_subtitle(runs)}", fontsize=11
    )
    axes[-1].set_xlabel("t [s]")
    _set_time_limits(axes[0], runs)
    return fig


def _h_v2_figure(runs: Sequence[Run]) -> Figure:
    fig = _new_figure(9.0, 6.0)
    h_ax, v_ax = fig.subplots(2, 1, sharex=True, height_ratios=(1, 2))
    have = False
    for i, run in enumerate(runs):
        log = run.log
        if log.count(schemas.TRACKER) == 0:
            continue
        have = True
        color = _run_color(runs, i)
        name = "" if len(runs) == 1 else f" ({run.label})"
        t, h = log.series(schemas.TRACKER, "h")
        _, v2 = log.series(schemas.TRACKER, "V2")
        h_ax.step(t, h, where="post", color=color, linewidth=1.2, label=f"h{name}")
        positive = v2 > 0
        v_ax.semilogy(t[positive], v2[positive], color=color, linewidth=1.2, label=f"V2{name}")
    h_ax.set_ylim(-1.4, 1.4)
    h_ax.set_yticks([-1, 1])
    h_ax.set_ylabel("h")
    h_ax.grid(True, alpha=0.3)
    v_ax.set_ylabel("V2 (log scale)")
    v_ax.set_xlabel("t [s]")
    v_ax.grid(True, which="both", alpha=0.2)
    _mark_all_jumps(h_ax, runs, label=True)
    _mark_all_jumps(v_ax, runs, label=False)
    if have:
        h_ax.legend(loc="upper right", fontsize=8)
        v_ax.legend(loc="upper right", fontsize=8)
    else:
        _no_data(v_ax, "/tracker")
    h_ax.set_title(
        "logic variable h and hybrid Lyapunov function V2 (eqs. 10a, 13)\n" + _subtitle(runs),
        fontsize=11,
    )
    _set_time_limits(h_ax, runs)
    return fig


def timing_samples_ms(log: Any) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """((latency, weights), (signed jitter, weights)) [ms]: every sample with weight 1 for a
    log read whole, the histogram buckets (value, count) for a :class:`logs.display.DisplayLog`;
    empty arrays where a topic is absent."""
    out = []
    for topic, name in (
        (schemas.VEHICLE_TIMING, "latency_s"),
        (schemas.CONTROLLER_TIMING, "jitter_s"),
    ):
        timing_ms = getattr(log, "timing_ms", None)
        if timing_ms is not None:
            out.append(timing_ms(topic))
        else:
            _, v = _series_or_empty(log, topic, name)
            out.append((v * 1e3, np.ones(len(v))))
    return tuple(out)


def _timing_figure(runs: Sequence[Run]) -> Figure:
    fig = _new_figure(10.0, 4.5)
    lat_ax, jit_ax = fig.subplots(1, 2)
    samples = [timing_samples_ms(r.log) for r in runs]
    for ax, k, what, topic, key in (
        (lat_ax, 0, "latency: state sent -> command applied [ms]", "/sitl/timing", "latency_ms"),
        (jit_ax, 1, "loop jitter: tick interval - 1/rate [ms]", "/ctl/timing", "jitter_ms"),
    ):
        values = [s[k] for s in samples]
        nonempty = [v for v, _ in values if len(v)]
        if not nonempty:
            _no_data(ax, topic)
        else:
            lo = min(float(v.min()) for v in nonempty)
            hi = max(float(v.max()) for v in nonempty)
            bins = np.linspace(lo, hi if hi > lo else lo + 1e-3, 60)
            for i, (run, (v, w)) in enumerate(zip(runs, values, strict=True)):
                if len(v) == 0:
                    continue
                pct = (run.summary.get("timing") or {}).get(key) or {}
                stat = "" if k == 0 else "|.| "
                label = (
                    f"{run.label}: {stat}p50 {pct.get('p50') or 0:.3f},"
                    f" p99 {pct.get('p99') or 0:.3f} ms (n = {int(w.sum())})"
                )
                ax.hist(v, bins=bins, weights=w, color=_run_color(runs, i), alpha=0.6, label=label)
            ax.set_yscale("log")
            ax.legend(loc="upper right", fontsize=8)
        ax.set_xlabel(what)
        ax.set_ylabel("count (log scale)")
        ax.grid(True, alpha=0.3)
        ax.set_title(topic, fontsize=10)
    fig.suptitle(f"real-time timing (wall clock)\n{_subtitle(runs)}", fontsize=11)
    return fig


def build_figures(runs: Sequence[Run]) -> dict[str, Figure]:
    """The figures of one run, or of two runs overlaid, by file name (nothing written).

    :data:`FIGURE_NAMES` in order, then :data:`TIMING_FIGURE` if any run has timing messages
    (:func:`timing_note` says why it is missing otherwise).
    """
    figures = {
        FIGURE_NAMES[0]: _error_figure(
            runs,
            "omega_error_rad_s",
            title=r"Fig. 1: angular velocity error $\|\omega - \omega_0\|$",
            ylabel=r"$\|\omega - \omega_0\|$",
            unit="rad/s",
            thresholds=OMEGA_THRESHOLDS_RAD_S,
            summary_key="omega_error_rad_s",
        ),
        FIGURE_NAMES[1]: _error_figure(
            runs,
            "position_error_m",
            title=r"Fig. 2: position error $\|p - p_d\|$",
            ylabel=r"$\|p - p_d\|$",
            unit="m",
            thresholds=POSITION_THRESHOLDS_M,
            summary_key="position_error_m",
        ),
        FIGURE_NAMES[2]: _trajectory_figure(runs),
        FIGURE_NAMES[3]: _thrust_torque_figure(runs),
        FIGURE_NAMES[4]: _h_v2_figure(runs),
    }
    if timing_note(runs) is None:
        figures[TIMING_FIGURE] = _timing_figure(runs)
    return figures


def write_figures(
    runs: Sequence[Run], out_dir: str | os.PathLike[str], *, dpi: int = 120
) -> tuple[list[Path], list[str]]:
    """Write the figures of one run, or of two runs overlaid, as PNG files.

    Parameters
    ----------
    runs : sequence of Run
        One or two runs (labels, time-windowed logs, summaries).
    out_dir : str or Path
        Directory for the PNGs; created if missing.
    dpi : int
        Resolution of the PNGs [dots per inch].

    Returns
    -------
    paths : list of Path
        The files written, in the order of :func:`build_figures`.
    notes : list of str
        What was skipped and why.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    note = timing_note(runs)
    paths = []
    for name, fig in build_figures(runs).items():
        path = out / name
        fig.savefig(path, dpi=dpi)
        paths.append(path)
    return paths, [] if note is None else [note]


def write_plots(
    log: LogData,
    out_dir: str | os.PathLike[str],
    *,
    summary: dict[str, Any] | None = None,
    dpi: int = 120,
) -> list[Path]:
    """Write the figures of one whole log as PNG files (:func:`write_figures` for one run).

    Returns the files written, in the order of :data:`FIGURE_NAMES` (then the timing figure).
    """
    if summary is None:
        summary = summarize(log)
    run = Run(label=Path(log.path).name, log=log, summary=summary)
    return write_figures([run], out_dir, dpi=dpi)[0]
