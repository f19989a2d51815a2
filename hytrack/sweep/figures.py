"""The sweep report's PNG figures (four, and the failure boundary of a sweep over model
errors), drawn on both cores by a process started before the flights.

Drawing is the largest part of a sweep's time after its flights: importing matplotlib and
laying out four figures take about two seconds on one core, while the other core is idle.
:class:`Painters` forks one drawing process when the command starts, before any thread
exists; it imports matplotlib on the other core while this process still imports numba and
loads the kernels (a second importer would compete with this one), then waits. After the
flights it is sent the columns; it forks once more, matplotlib loaded, and the two copies draw
two figures each at the same time. Where no process can be forked (a platform without
``fork``, or threads already running, which a fork would copy in an unknown state) the figures
are drawn here, one after the other: the same files either way.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
import textwrap
import threading
import time
import traceback
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

NO_QUATERNION_STATE = frozenset({"geometric"})
"""Controllers without ``q0``/``h``: their ``q1`` is ``q ⊗ q_d^-1`` with a ``q_d`` of ``eta >= 0``,
so its sheet of the double cover says nothing; they cannot unwind, and their turn is not
counted as such (the unwinding figure leaves them out)."""

MAX_POINTS = 4000
"""Points per controller in the scatter figure (a seeded sample of larger sweeps)."""

Columns = dict[str, np.ndarray]


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path


def _model(cols: Columns) -> np.ndarray:
    """The trials' model errors (the tracker's mass as a factor of the vehicle's; 1 where the
    columns have none)."""
    if "model_mass_factor" in cols:
        return cols["model_mass_factor"]
    return np.ones(len(cols["controller"]))


def _factors(cols: Columns) -> list[float]:
    """The model errors the sweep flew."""
    return sorted({float(f) for f in np.unique(_model(cols))})


def _reference_factor(cols: Columns) -> float:
    """The model error the one-model figures show: the one nearest the exact model."""
    return min(_factors(cols), key=lambda f: (abs(f - 1.0), f))


def _cell(cols: Columns, controller: str, level: float, factor: float | None = None) -> np.ndarray:
    """The trials of one cell; ``factor`` None: at :func:`_reference_factor`."""
    f = _reference_factor(cols) if factor is None else factor
    return (
        (cols["controller"] == controller)
        & (cols["attitude_noise_rad"] == level)
        & (_model(cols) == f)
    )


def _model_note(cols: Columns) -> str:
    f = _reference_factor(cols)
    return "" if f == 1.0 else f", model mass x{f:g}"


def success(cols: Columns, controllers: list[str], levels: list[float], path: Path) -> Path:
    """Success rate per controller, a bar per noise level."""
    fig, ax = _pyplot().subplots(figsize=(7, 3.6))
    width = 0.8 / len(levels)
    for j, level in enumerate(levels):
        rates = []
        for c in controllers:
            m = _cell(cols, c, level)
            rates.append(100.0 * cols["success"][m].mean() if m.any() else 0.0)
        x = np.arange(len(controllers)) + (j - (len(levels) - 1) / 2) * width
        bars = ax.bar(x, rates, width, label=f"noise {level:g} rad")
        ax.bar_label(bars, fmt="%.1f", fontsize=7, padding=1)
    ax.set_xticks(np.arange(len(controllers)), controllers)
    ax.set_ylabel("success [%]")
    ax.set_ylim(0, 110)
    ax.set_title("Trials that end near the reference" + _model_note(cols))
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=len(levels))
    return _save(fig, path)


def settling(cols: Columns, controllers: list[str], levels: list[float], path: Path) -> Path:
    """Empirical distributions of the time to 0.1 m and 0.01 m, at the lowest noise level."""
    fig, axes = _pyplot().subplots(1, 2, figsize=(10, 3.6), sharey=True)
    low = min(levels)
    for ax, name, label in zip(
        axes, ("t_to_0_1_m_s", "t_to_0_01_m_s"), ("0.1 m", "0.01 m"), strict=True
    ):
        for i, c in enumerate(controllers):
            t = np.sort(cols[name][_cell(cols, c, low)])
            if not t.size:
                continue
            share = np.arange(1, t.size + 1) / t.size
            ok = np.isfinite(t)
            ax.step(t[ok], 100.0 * share[ok], where="post", color=f"C{i}", label=c)
        ax.set_xlabel(f"time until |p - pd| < {label} for good [s]")
        ax.set_title(f"Settling to {label} (noise {low:g} rad{_model_note(cols)})")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("trials settled [%]")
    axes[0].legend(fontsize=8)
    return _save(fig, path)


def switches(cols: Columns, controllers: list[str], levels: list[float], path: Path) -> Path:
    """Switches of ``h`` per flight against the noise level: mean and 99th percentile."""
    fig, ax = _pyplot().subplots(figsize=(8.5, 3.6))
    top = 1.0
    for i, c in enumerate(controllers):
        means, p99 = [], []
        for level in levels:
            sw = cols["switches"][_cell(cols, c, level)]
            means.append(sw.mean() if sw.size else math.nan)
            p99.append(np.quantile(sw, 0.99) if sw.size else math.nan)
        xs = [max(level, 1e-5) for level in levels]
        ax.plot(xs, means, "o-", color=f"C{i}", label=f"{c} (mean)")
        ax.plot(xs, p99, "s--", color=f"C{i}", alpha=0.5, label=f"{c} (99th pct)")
        top = max([top, *(x for x in p99 if math.isfinite(x))])
    ax.set_xscale("log")
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_ylim(-0.3, 2.0 * top + 1.0)
    ax.set_xlabel("attitude noise [rad] (0 drawn at 1e-5)")
    ax.set_ylabel("switches of h per flight")
    ax.set_title("Chatter: switches against measurement noise" + _model_note(cols))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    return _save(fig, path)


def unwinding(cols: Columns, controllers: list[str], levels: list[float], path: Path) -> Path:
    """The unwinding picture: the error quaternion's net turn on S^3 against the initial error
    angle, by kind of start, at the lowest noise level."""
    low = min(levels)
    quaternion = [c for c in controllers if c not in NO_QUATERNION_STATE]
    panels = max(1, len(quaternion))
    width_in = 3.4 * panels + 1
    fig, axes = _pyplot().subplots(1, panels, figsize=(width_in, 3.8), sharey=True)
    axes = np.atleast_1d(axes)
    rng = np.random.default_rng(0)
    looks = {
        "uniform": {"color": "0.7", "s": 3, "label": "uniform starts"},
        "antipodal": {"color": "C3", "s": 9, "label": "q = -q_ref, on the reference"},
        "inverted": {"color": "C0", "s": 9, "label": "upside down, on the reference"},
    }
    for ax, c in zip(axes, quaternion, strict=False):
        cell = _cell(cols, c, low)
        for kind, look in looks.items():
            idx = np.flatnonzero(cell & (cols["start_kind"] == kind))
            if idx.size > MAX_POINTS:
                idx = np.sort(rng.choice(idx, MAX_POINTS, replace=False))
            ax.scatter(
                np.degrees(cols["initial_error_angle_rad"][idx]),
                np.degrees(cols["net_turn_rad"][idx]),
                alpha=0.6,
                linewidths=0,
                **look,
            )
        ax.plot([0, 180], [0, 180], color="k", lw=0.6, ls=":")  # the shortest way
        ax.plot([0, 180], [360, 180], color="r", lw=0.6, ls=":")  # the long way round
        ax.set_title(c)
        ax.set_xlabel("initial error angle [deg]")
        ax.set_xlim(0, 180)
        ax.set_ylim(0, 365)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("error quaternion's net turn [deg]")
    axes[0].legend(fontsize=7, loc="upper center")
    left_out = [c for c in controllers if c in NO_QUATERNION_STATE]
    note = f"; {', '.join(left_out)}: no quaternion state, cannot unwind" if left_out else ""
    what = "Unwinding: on the black dotted line the shortest way, on the red one the long way round"
    cell = f"(noise {low:g} rad{_model_note(cols)}{note})"
    # about 13 characters an inch at 10 pt: a narrow figure's title goes on more lines
    chars = int(13 * width_in)
    title = f"{what} {cell}"
    if len(title) > chars:
        title = "\n".join(textwrap.fill(line, chars) for line in (what, cell))
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def failure_boundary(
    cols: Columns, controllers: list[str], levels: list[float], path: Path
) -> Path:
    """Success rate (and the share that left the ball) against the model error, per
    controller, at the lowest noise level: where a wrong mass stops each one."""
    low = min(levels)
    factors = _factors(cols)
    fig, ax = _pyplot().subplots(figsize=(7, 3.8))
    for i, c in enumerate(controllers):
        rates, out_ = [], []
        for f in factors:
            m = _cell(cols, c, low, f)
            rates.append(100.0 * cols["success"][m].mean() if m.any() else math.nan)
            out_.append(100.0 * cols["escaped"][m].mean() if m.any() else math.nan)
        ax.plot(factors, rates, "o-", color=f"C{i}", label=f"{c}: success")
        ax.plot(factors, out_, "x--", color=f"C{i}", alpha=0.6, label=f"{c}: left the ball")
    ax.axvline(1.0, color="k", lw=0.6, ls=":")
    ax.set_xlabel("the tracker's mass / the vehicle's (model error)")
    ax.set_ylabel("trials [%]")
    ax.set_ylim(-3, 105)
    ax.set_title(f"Failure boundary: success against model error (noise {low:g} rad)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=2)
    return _save(fig, path)


FIGURES = (success, settling, switches, unwinding, failure_boundary)
"""The report's figures, in its order; each is drawn to ``<its name>.png`` (the failure
boundary only for a sweep over more than one model error: :func:`figures_for`)."""

_READ = (
    "controller", "attitude_noise_rad", "model_mass_factor", "success", "escaped",
    "t_to_0_1_m_s", "t_to_0_01_m_s", "switches", "start_kind", "initial_error_angle_rad",
    "net_turn_rad",
)  # fmt: skip
"""The columns the figures read: only those are sent to the drawing process."""

PAIRS = ((success, unwinding), (settling, switches, failure_boundary))
"""Which figures each of the two drawing copies draws (about the same time each)."""


def figures_for(cols: Columns) -> tuple[Any, ...]:
    """The figures of this sweep, in :data:`FIGURES` order."""
    if len(_factors(cols)) > 1:
        return FIGURES
    return tuple(f for f in FIGURES if f is not failure_boundary)


def _paths(figures: tuple[Any, ...], out: Path) -> list[Path]:
    return [out / f"{f.__name__}.png" for f in figures]


def _draw(
    figures: tuple[Any, ...],
    cols: Columns,
    controllers: list[str],
    levels: list[float],
    out: Path,
) -> None:
    wanted = figures_for(cols)
    figures = tuple(f for f in figures if f in wanted)
    for f, path in zip(figures, _paths(figures, out), strict=True):
        f(cols, controllers, levels, path)


def _draw_on_two_cores(
    cols: Columns, controllers: list[str], levels: list[float], out: Path
) -> None:
    """In the drawing process: a forked copy draws the second pair of :data:`PAIRS` while
    this one draws the first. The copy's failure is this call's (its traceback on stderr)."""
    wanted = figures_for(cols)
    first, second = (tuple(f for f in pair if f in wanted) for pair in PAIRS)
    child = os.fork()
    if child == 0:  # the forked copy: its exit status says how it went
        code = 1
        try:
            _draw(second, cols, controllers, levels, out)
            code = 0
        except BaseException:
            traceback.print_exc()
        finally:
            os._exit(code)
    try:
        _draw(first, cols, controllers, levels, out)
    finally:
        _, status = os.waitpid(child, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f"drawing {', '.join(f.__name__ for f in second)} failed")


def _start_painter(parent: int) -> None:
    """In the drawing process: Ctrl-C is the parent's to handle (it ends the pool), the process
    ends by itself if the parent is gone (killed, it could not say so), and matplotlib is
    imported now, while the parent is busy with something else."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def exit_when_orphaned() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=exit_when_orphaned, daemon=True).start()
    _pyplot()


class Painters:
    """The drawing process, forked now and ended on leaving the ``with`` block (module notes);
    :meth:`draw` draws the figures with it, or here when it could not be forked."""

    def __init__(self) -> None:
        self._pool: ProcessPoolExecutor | None = None
        if "fork" not in multiprocessing.get_all_start_methods() or threading.active_count() > 1:
            return
        self._pool = ProcessPoolExecutor(
            1,
            mp_context=multiprocessing.get_context("fork"),
            initializer=_start_painter,
            initargs=(os.getpid(),),
        )
        self._pool.submit(int)  # with fork, the pool's process is forked on the first task

    def __enter__(self) -> Painters:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=kind is None, cancel_futures=True)

    @property
    def forked(self) -> bool:
        """The figures are drawn by the drawing process (else here)."""
        return self._pool is not None

    def draw(
        self, cols: Columns, controllers: list[str], levels: list[float], out: Path
    ) -> list[Path]:
        """This sweep's figures into ``out`` (:func:`figures_for`): their paths, in order."""
        if self._pool is None:
            return draw_here(cols, controllers, levels, out)
        out.mkdir(parents=True, exist_ok=True)
        read = {name: cols[name] for name in _READ if name in cols}
        self._pool.submit(_draw_on_two_cores, read, controllers, levels, out).result()
        return _paths(figures_for(cols), out)


def draw_here(cols: Columns, controllers: list[str], levels: list[float], out: Path) -> list[Path]:
    """The figures drawn in this process, one after the other."""
    out.mkdir(parents=True, exist_ok=True)
    _draw(FIGURES, cols, controllers, levels, out)
    return _paths(figures_for(cols), out)
