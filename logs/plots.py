"""PNG figures of a run, equivalent to Figs. 1-3 of Casau et al. (Section V).

* ``fig1_omega_error.png``: ``|omega - omega0|`` against time (Fig. 1);
* ``fig2_position_error.png``: ``|p - pd|`` against time (Fig. 2);
* ``fig3_trajectory_3d.png``: the vehicle's path in 3D with the reference (Fig. 3), beside the
  height ``z`` and ``zd`` against time, where the height loss is easiest to read.

Figs. 1 and 2 keep the paper's linear axis on top and add a logarithmic panel below it, where
the slow final convergence (and the settling thresholds of ``hytrack review``) are visible.
Jumps of ``h`` (from ``/events/jump``) are vertical lines.

Notes
-----
The figures are drawn on ``matplotlib.figure.Figure`` objects with the Agg canvas, without
``pyplot``: no global backend switch, no figure registry, safe in tests and threads.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from logs import schemas
from logs.reader import LogData
from logs.review import OMEGA_THRESHOLDS_RAD_S, POSITION_THRESHOLDS_M, summarize

__all__ = ["FIGURE_NAMES", "write_plots"]

FIGURE_NAMES = ("fig1_omega_error.png", "fig2_position_error.png", "fig3_trajectory_3d.png")

_VEHICLE_COLOR = "tab:blue"
_REFERENCE_COLOR = "tab:orange"
_JUMP_COLOR = "tab:red"


def _jump_times(log: LogData) -> np.ndarray:
    if log.count(schemas.JUMP_EVENT) == 0:
        return np.empty(0)
    t, _ = log.series(schemas.JUMP_EVENT, "t_s")
    return t


def _mark_jumps(ax: Any, jumps: np.ndarray, *, label: bool) -> None:
    """Vertical lines at the jumps; with ``label``, a legend entry and (few jumps) a tag each."""
    for i, tj in enumerate(jumps):
        ax.axvline(
            tj,
            color=_JUMP_COLOR,
            linestyle="--",
            linewidth=1.0,
            alpha=0.8,
            label=("jump of h" if len(jumps) == 1 else f"jumps of h ({len(jumps)})")
            if label and i == 0
            else None,
        )
        if label and len(jumps) <= 5:
            ax.annotate(
                "jump",
                xy=(tj, 0.0),
                xycoords=("data", "axes fraction"),
                xytext=(3, 4),
                textcoords="offset points",
                fontsize=8,
                color=_JUMP_COLOR,
            )


def _set_time_limits(ax: Any, t: np.ndarray) -> None:
    """x range of the run with a small margin, so that a jump at t = 0 stays visible."""
    if len(t):
        t0, t1 = float(t[0]), float(t[-1])
        margin = 0.01 * max(t1 - t0, 1e-9)
        ax.set_xlim(t0 - margin, t1 + margin)


def _subtitle(log: LogData, summary: dict[str, Any]) -> str:
    parts = [f"{Path(log.path).name}"]
    params = summary.get("params") or {}
    tracker = params.get("tracker") if isinstance(params.get("tracker"), dict) else params
    for key in ("K", "delta", "k", "kp", "kv"):
        if isinstance(tracker, dict) and key in tracker:
            parts.append(
                f"{key} = {tracker[key]:g}" if isinstance(tracker[key], int | float) else ""
            )
    if summary.get("truncated"):
        parts.append("TRUNCATED LOG")
    return ", ".join(p for p in parts if p)


def _error_figure(
    t: np.ndarray,
    e: np.ndarray,
    jumps: np.ndarray,
    *,
    title: str,
    ylabel: str,
    unit: str,
    thresholds: tuple[float, ...],
    settle: dict[str, Any],
    subtitle: str,
) -> Figure:
    fig = Figure(figsize=(8.0, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    lin, log_ax = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    lin.plot(t, e, color=_VEHICLE_COLOR, linewidth=1.5, label=ylabel)
    _mark_jumps(lin, jumps, label=True)
    lin.set_ylabel(f"{ylabel} [{unit}]")
    if len(e):
        lin.set_ylim(0.0, 1.05 * max(float(e.max()), 1e-12))
    else:
        lin.text(0.5, 0.5, "no /tracker messages in this log", ha="center", transform=lin.transAxes)
    lin.grid(True, alpha=0.3)
    lin.legend(loc="upper right")
    lin.set_title(f"{title}\n{subtitle}", fontsize=11)

    positive = e > 0
    log_ax.semilogy(t[positive], e[positive], color=_VEHICLE_COLOR, linewidth=1.2)
    _mark_jumps(log_ax, jumps, label=False)
    for thr in thresholds if positive.any() else ():  # a log axis needs data
        when = settle.get(f"t_below_{thr:g}")
        text = f"{thr:g} {unit}: " + (
            "not settled" if when is None else f"stays below after {when:.2f} s"
        )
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
        if when is not None:
            log_ax.plot([when], [thr], marker="o", color="0.3", markersize=4)
    log_ax.set_ylabel(f"{ylabel} [{unit}]\n(log scale)")
    log_ax.set_xlabel("t [s]")
    log_ax.grid(True, which="both", alpha=0.2)
    _set_time_limits(lin, t)
    return fig


def _trajectory_figure(
    log: LogData, jumps: np.ndarray, subtitle: str, summary: dict[str, Any]
) -> Figure:
    fig = Figure(figsize=(11.0, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(1, 3)
    ax = fig.add_subplot(grid[0, :2], projection="3d")
    side = fig.add_subplot(grid[0, 2])

    height_loss_m = summary.get("height_loss_m")
    height_loss_t_s = summary.get("height_loss_t_s")
    have_v = log.count(schemas.VEHICLE_STATE) > 0
    have_r = log.count(schemas.REFERENCE) > 0
    points = []
    if have_r:
        tr, pd = log.series(schemas.REFERENCE, "p_w_m")
        ax.plot(
            *pd.T, color=_REFERENCE_COLOR, linestyle="--", linewidth=1.5, label=r"reference $p_d$"
        )
        ax.scatter(*pd[0], color=_REFERENCE_COLOR, marker="s", s=50, label="reference start")
        side.plot(tr, pd[:, 2], color=_REFERENCE_COLOR, linestyle="--", label=r"$z_d$ (reference)")
        points.append(pd)
    if have_v:
        tv, p = log.series(schemas.VEHICLE_STATE, "p_w_m")
        ax.plot(*p.T, color=_VEHICLE_COLOR, linewidth=1.5, label=r"vehicle $p$")
        if len(jumps):
            idx = np.clip(np.searchsorted(tv, jumps), 0, len(tv) - 1)
            ax.scatter(*p[idx].T, color=_JUMP_COLOR, marker="x", s=25, label="jump of h")
        ax.scatter(
            *p[0], facecolor="none", edgecolor="k", marker="o", s=90, linewidths=1.5,
            label="vehicle start",
        )  # fmt: skip
        ax.scatter(*p[-1], color=_VEHICLE_COLOR, marker="^", s=30, label="vehicle end")
        side.plot(tv, p[:, 2], color=_VEHICLE_COLOR, label=r"$z$ (vehicle)")
        if height_loss_m:
            side.annotate(
                f"height loss {height_loss_m:.3g} m\nat t = {height_loss_t_s:.2f} s",
                xy=(height_loss_t_s, float(np.interp(height_loss_t_s, tv, p[:, 2]))),
                xytext=(14, 4),
                textcoords="offset points",
                fontsize=8,
                va="bottom",
                arrowprops={"arrowstyle": "-", "color": "0.4", "linewidth": 0.8},
            )
            side.plot(
                [height_loss_t_s], [np.interp(height_loss_t_s, tv, p[:, 2])], "o", color="0.3", ms=4
            )
        points.append(p)
    if points:
        allp = np.vstack(points)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        span = np.maximum(hi - lo, 1e-3)
        ax.set_box_aspect(tuple(span))  # equal scale on the three axes
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    ax.set_zlabel("z (up) [m]")
    ax.set_title(f"Fig. 3: trajectory in 3D (world frame, ENU)\n{subtitle}", fontsize=11)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", fontsize=8)
    else:
        ax.text2D(0.5, 0.5, "no /vehicle/state or /reference messages", ha="center",
                  transform=ax.transAxes)  # fmt: skip

    _mark_jumps(side, jumps, label=True)
    if have_v:
        _set_time_limits(side, tv)
    side.set_xlabel("t [s]")
    side.set_ylabel("height z [m]")
    side.set_title("height against time", fontsize=10)
    side.grid(True, alpha=0.3)
    if side.get_legend_handles_labels()[0]:
        side.legend(loc="upper right", fontsize=8)
    return fig


def write_plots(
    log: LogData,
    out_dir: str | os.PathLike[str],
    *,
    summary: dict[str, Any] | None = None,
    dpi: int = 120,
) -> list[Path]:
    """Write the three figures of a run as PNG files.

    Parameters
    ----------
    log : LogData
        The run, from :func:`logs.reader.read_log`.
    out_dir : str or Path
        Directory for the PNGs; created if missing.
    summary : dict, optional
        :func:`logs.review.summarize` of the log, computed if not given.
    dpi : int
        Resolution of the PNGs [dots per inch].

    Returns
    -------
    list of Path
        The files written, in the order of :data:`FIGURE_NAMES`.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if summary is None:
        summary = summarize(log)
    subtitle = _subtitle(log, summary)
    jumps = _jump_times(log)
    if log.count(schemas.TRACKER):
        t, we = log.series(schemas.TRACKER, "omega_error_rad_s")
        _, pe = log.series(schemas.TRACKER, "position_error_m")
    else:
        t = we = pe = np.empty(0)

    figures = {
        FIGURE_NAMES[0]: _error_figure(
            t,
            we,
            jumps,
            title=r"Fig. 1: angular velocity error $\|\omega - \omega_0\|$",
            ylabel=r"$\|\omega - \omega_0\|$",
            unit="rad/s",
            thresholds=OMEGA_THRESHOLDS_RAD_S,
            settle=summary["omega_error_rad_s"],
            subtitle=subtitle,
        ),
        FIGURE_NAMES[1]: _error_figure(
            t,
            pe,
            jumps,
            title=r"Fig. 2: position error $\|p - p_d\|$",
            ylabel=r"$\|p - p_d\|$",
            unit="m",
            thresholds=POSITION_THRESHOLDS_M,
            settle=summary["position_error_m"],
            subtitle=subtitle,
        ),
        FIGURE_NAMES[2]: _trajectory_figure(log, jumps, subtitle, summary),
    }
    paths = []
    for name, fig in figures.items():
        path = out / name
        fig.savefig(path, dpi=dpi)
        paths.append(path)
    return paths
