"""Live progress of a run on the terminal: sim time, real-time factor and the tracker's state."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from tracking import flat
from tracking.core import Diagnostics


class _NoBar:
    """The bar's interface when it is not shown (no terminal, ``--quiet``): rich not imported."""

    def add_task(self, *args: Any, **kwargs: Any) -> int:
        return 0

    def update(self, *args: Any, **kwargs: Any) -> None:
        pass

    def __enter__(self) -> _NoBar:
        return self

    def __exit__(self, *exc: object) -> None:
        pass


def _flight_bar(*, enabled: bool, time_remaining: bool) -> Any:
    """The bar both progress views show: sim time, RT factor, |p - pd|, h and jumps (stderr)."""
    if not enabled:
        return _NoBar()
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    columns = [
        TextColumn("[bold]t[/] {task.fields[t]:>7.2f} / {task.fields[total_s]:.2f} s"),
        BarColumn(),
        TextColumn("{task.fields[rtf]:>6.1f}x RT"),
        TextColumn("|p-pd| {task.fields[pos]:.4f} m"),
        TextColumn("h {task.fields[h]:+.0f}  jumps {task.fields[jumps]:.0f}"),
    ]
    if time_remaining:
        columns.append(TimeRemainingColumn())
    return Progress(*columns, console=Console(stderr=True))


class RunProgress:
    """A progress bar updated every ``every`` steps (cheap enough for the control loop)."""

    def __init__(self, duration_s: float, n_steps: int, *, enabled: bool, every: int = 25) -> None:
        self._enabled = enabled
        self._every = max(1, every)
        self._n_steps = n_steps
        self._jumps = 0
        self._start = time.perf_counter()
        self._progress = _flight_bar(enabled=enabled, time_remaining=True)
        self._task = self._progress.add_task(
            "run", total=n_steps + 1, t=0.0, total_s=duration_s, rtf=0.0, pos=0.0, h=1, jumps=0
        )

    def __enter__(self) -> RunProgress:
        self._progress.__enter__()
        return self

    def __exit__(self, *exc_info: Any) -> None:  # the exception, as the bar's own __exit__
        self._progress.__exit__(*exc_info)

    def __call__(self, k: int, t_s: float, diag: Diagnostics) -> None:
        self._update(k, t_s, diag.jumped, diag.position_error_m, diag.h)

    def record(self, k: int, t_s: float, record: tuple[float, ...]) -> None:
        """The same from a step record (:mod:`tracking.flat`)."""
        self._update(
            k, t_s, record[flat.JUMPED_AT] != 0.0, record[flat.POSITION_ERROR_AT],
            int(record[flat.H_AT]),
        )  # fmt: skip

    def block(self, k: int, t_s: float, records: np.ndarray) -> None:
        """The same from a block of step records ending at step ``k`` (time ``t_s``): its
        jumps counted, the bar at its last step (:mod:`runtime.simsteps`); a block shorter
        than ``every`` steps updates it only at the steps a step would."""
        last = records[-1]
        self._jumps += int(np.count_nonzero(records[:, flat.JUMPED_AT]))
        position_error_m, h = float(last[flat.POSITION_ERROR_AT]), int(last[flat.H_AT])
        if len(records) >= self._every:
            self._show(k, t_s, position_error_m, h)
        else:
            self._update(k, t_s, False, position_error_m, h)

    def _update(self, k: int, t_s: float, jumped: bool, position_error_m: float, h: int) -> None:
        self._jumps += jumped
        if k % self._every == 0 or k == self._n_steps:
            self._show(k, t_s, position_error_m, h)

    def _show(self, k: int, t_s: float, position_error_m: float, h: int) -> None:
        if not self._enabled:
            return
        wall = time.perf_counter() - self._start
        self._progress.update(
            self._task,
            completed=k + 1,
            t=t_s,
            rtf=t_s / wall if wall > 0 else 0.0,
            pos=position_error_m,
            h=h,
            jumps=self._jumps,
        )


class LiveFigures:
    """The latest tracker figures a ground station receives (NAMED_VALUE_FLOAT)."""

    def __init__(self) -> None:
        self.values: dict[str, float] = {}

    def update(self, name: str, value: float) -> None:
        self.values[name.rstrip("\x00")] = value

    def get(self, name: str, default: float = math.nan) -> float:
        return self.values.get(name, default)


class PairProgress:
    """Progress of a two-process flight, fed from the controller's telemetry."""

    def __init__(self, duration_s: float, *, enabled: bool) -> None:
        self._duration = duration_s
        self._start = time.perf_counter()
        self._progress = _flight_bar(enabled=enabled, time_remaining=False)
        self._task = self._progress.add_task(
            "fly", total=duration_s, t=0.0, total_s=duration_s, rtf=0.0, pos=0.0, h=1, jumps=0
        )

    def __enter__(self) -> PairProgress:
        self._progress.__enter__()
        self._start = time.perf_counter()
        return self

    def __exit__(self, *exc: object) -> None:
        self._progress.__exit__(None, None, None)

    def update(self, figures: LiveFigures, *, done: bool = False) -> None:
        t = self._duration if done else figures.get("t", 0.0)
        wall = time.perf_counter() - self._start
        self._progress.update(
            self._task,
            completed=t,
            t=t,
            rtf=t / wall if wall > 0 else 0.0,
            pos=figures.get("pos_err", 0.0),
            h=figures.get("h", 1.0),
            jumps=figures.get("jumps", 0.0),
        )
