"""Flying a sweep: tasks through the batch kernels, here or on a Dask cluster, into Parquet.

Each task (:class:`hytrack.sweep.spec.Task`) draws its trials' starts
(:mod:`hytrack.sweep.starts`) and flies them with :func:`hytrack.batch.fly_batch`: the kernels
of ``hytrack sim`` and the pair's controller, no second copy of the math. In this process each
task's flights are shared by a thread per core, a few flights at a time (the kernels release
the GIL), two tasks at a time so that one's set-up and rows overlap the other's flights; with
Dask each task goes to a worker (one thread each), at most two per worker at a time, so the
driver's memory stays flat whatever the number of trials. Results are written to
``trials.parquet`` in task order, in row groups of :data:`ROW_GROUP_ROWS` rows: a task that
finishes early waits in a buffer of bounded size (no task starts more than a few per worker
past the first one not yet written), so the file holds the same rows in the same order from
either engine; a worker that dies has its task run again by Dask's scheduler, and the row is
the same.

The file is written as ``trials.parquet.partial`` and renamed when complete: a sweep that was
stopped leaves no file that looks finished.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from base.errors import ConfigError
from hytrack.batch import fly_batch
from hytrack.sweep.spec import SweepSpec, Task, noise_seed
from hytrack.sweep.starts import START_KINDS, starts

SCHEDULER_TIMEOUT_S = 10.0
"""How long ``--dask ADDRESS`` tries to reach the scheduler before it gives up."""

STATE_COLUMNS = (
    "start_p_x_m", "start_p_y_m", "start_p_z_m",
    "start_v_x_m_s", "start_v_y_m_s", "start_v_z_m_s",
    "start_q_w", "start_q_x", "start_q_y", "start_q_z",
    "start_omega_x_rad_s", "start_omega_y_rad_s", "start_omega_z_rad_s",
)  # fmt: skip
"""The start in the paper's frame (z up): ``p_w``, ``v_w``, ``q_wb``, ``omega_b``."""

SCHEMA = pa.schema(
    [
        ("trial", pa.int64()),
        ("controller", pa.string()),
        ("attitude_noise_rad", pa.float64()),
        ("model_mass_factor", pa.float64()),
        ("noise_seed", pa.int64()),
        ("start_kind", pa.string()),
        ("start_h", pa.int8()),
        *((name, pa.float64()) for name in STATE_COLUMNS),
        ("initial_error_angle_rad", pa.float64()),
        ("initial_eta1", pa.float64()),
        ("success", pa.bool_()),
        ("escaped", pa.bool_()),
        ("t_to_0_1_m_s", pa.float64()),
        ("t_to_0_01_m_s", pa.float64()),
        ("t_omega_to_0_01_s", pa.float64()),
        ("final_position_error_m", pa.float64()),
        ("final_omega_error_rad_s", pa.float64()),
        ("max_position_error_m", pa.float64()),
        ("late_max_position_error_m", pa.float64()),
        ("late_max_omega_error_rad_s", pa.float64()),
        ("switches", pa.int64()),
        ("final_h", pa.int8()),
        ("rotation_travelled_rad", pa.float64()),
        ("net_turn_rad", pa.float64()),
        ("height_loss_m", pa.float64()),
        ("peak_thrust_n", pa.float64()),
        ("peak_rate_rad_s", pa.float64()),
        ("late_torque_rms_nm", pa.float64()),
        ("late_rate_rms_rad_s", pa.float64()),
        ("saturated_steps", pa.int64()),
    ]
)
"""One row per trial and cell (docs/sweep.md describes each column). Times to a threshold are
the time after which the error stays below it until the end, NaN when it does not end below."""


def fly_task(spec: SweepSpec, task: Task, threads: int = 0) -> pa.RecordBatch:
    """The rows of one task (module notes): its trials flown, ``threads`` threads (0: a
    thread per core)."""
    config = spec.run_config(task.controller, task.noise_level_rad, task.model_mass_factor)
    x0s, h0s, kinds = starts(spec.seed, task.first, task.count, config, spec.starts)
    trials = np.arange(task.first, task.first + task.count, dtype=np.int64)
    seeds = np.array([noise_seed(spec.seed, int(t)) for t in trials], dtype=np.int64)
    flight_seeds = seeds.astype(np.float64)  # what the kernels carry
    r = fly_batch(
        config,
        x0s,
        h0s,
        workers=threads or None,
        quantize_wire=spec.quantize_wire,
        noise_seeds=flight_seeds,
        gust_seeds=flight_seeds,  # its own gusts too (other channels of the draws)
    )
    reached = r.finite.astype(bool) & ~r.escaped.astype(bool)

    def settled(t: np.ndarray, final: np.ndarray, threshold: float) -> np.ndarray:
        return np.where(reached & (final < threshold), t, math.nan)

    success = reached & (r.position_error_m < spec.success_position_m)
    if spec.success_omega_rad_s is not None:
        success &= r.omega_error_rad_s < spec.success_omega_rad_s
    n = task.count
    columns: dict[str, Any] = {
        "trial": trials,
        "controller": pa.array([task.controller] * n, pa.string()),
        "attitude_noise_rad": np.full(n, task.noise_level_rad),
        "model_mass_factor": np.full(n, task.model_mass_factor),
        "noise_seed": seeds,
        "start_kind": pa.array([START_KINDS[k] for k in kinds], pa.string()),
        "start_h": h0s.astype(np.int8),
        **{name: x0s[:, j] for j, name in enumerate(STATE_COLUMNS)},
        "initial_error_angle_rad": r.initial_error_angle_rad,
        "initial_eta1": r.initial_eta1,
        "success": success,
        "escaped": r.escaped.astype(bool),
        "t_to_0_1_m_s": settled(r.t_below_0_1_m_s, r.position_error_m, 0.1),
        "t_to_0_01_m_s": settled(r.t_below_0_01_m_s, r.position_error_m, 0.01),
        "t_omega_to_0_01_s": settled(r.t_omega_below_0_01_s, r.omega_error_rad_s, 0.01),
        "final_position_error_m": r.position_error_m,
        "final_omega_error_rad_s": r.omega_error_rad_s,
        "max_position_error_m": r.max_position_error_m,
        "late_max_position_error_m": r.late_max_position_error_m,
        "late_max_omega_error_rad_s": r.late_max_omega_error_rad_s,
        "switches": r.jumps.astype(np.int64),
        "final_h": r.final_h.astype(np.int8),
        "rotation_travelled_rad": r.rotation_travelled_rad,
        "net_turn_rad": r.net_turn_rad,
        "height_loss_m": r.height_loss_m,
        "peak_thrust_n": r.peak_thrust_n,
        "peak_rate_rad_s": r.peak_rate_rad_s,
        "late_torque_rms_nm": r.late_torque_rms_nm,
        "late_rate_rms_rad_s": r.late_rate_rms_rad_s,
        "saturated_steps": r.saturated_steps.astype(np.int64),
    }
    return pa.RecordBatch.from_pydict(columns, schema=SCHEMA)


@dataclass
class Engine:
    """Where the tasks run: ``"in-process"`` or a Dask scheduler's address, and its workers."""

    name: str
    workers: int


Progress = Callable[[int], None]
"""Told the number of trials a finished task flew."""


ROW_GROUP_ROWS = 4096
"""Rows of ``trials.parquet`` gathered into one row group (at the least; the last one has what
is left). Parquet keeps each row group's metadata in memory until it writes the footer, some
30 kB with the columns' statistics: with a row group per task (100 trials) the command grew by
0.3 kB per trial (measured: 190 -> 222 MB over 100,000 short flights), where now it holds at
most a group's rows and a few kB per 4096 trials (186 -> 194 MB after the first group, flat
from there)."""


class _OrderedWriter:
    """Writes tasks' batches in task order as they arrive in any order (module notes), in row
    groups of :data:`ROW_GROUP_ROWS`."""

    def __init__(self, path: Path) -> None:
        self.partial = path.with_name(path.name + ".partial")
        self.path = path
        self._writer = pq.ParquetWriter(self.partial, SCHEMA, compression="zstd")
        self._waiting: dict[int, pa.RecordBatch] = {}
        self._next = 0
        self._group: list[pa.RecordBatch] = []

    def written(self) -> int:
        """The tasks taken in order so far (all those of index below this)."""
        return self._next

    def put(self, index: int, batch: pa.RecordBatch) -> None:
        self._waiting[index] = batch
        while self._next in self._waiting:
            self._group.append(self._waiting.pop(self._next))
            self._next += 1
            if sum(b.num_rows for b in self._group) >= ROW_GROUP_ROWS:
                self._write_group()

    def _write_group(self) -> None:
        if self._group:
            self._writer.write_table(pa.Table.from_batches(self._group, SCHEMA))
        self._group = []

    def close(self, *, complete: bool) -> None:
        """Written and closed: the tasks taken in order, all of them when ``complete``."""
        self._write_group()
        self._writer.close()
        if complete:
            if self._waiting:
                raise RuntimeError(f"tasks {sorted(self._waiting)} were never written")
            self.partial.replace(self.path)


def run(
    spec: SweepSpec,
    out_dir: Path,
    *,
    dask: str | None = None,
    on_task: Progress | None = None,
    threads: int = 0,
) -> Engine:
    """Fly ``spec`` into ``out_dir/trials.parquet``; ``dask`` is ``None`` (this process),
    ``"local"`` (a ``LocalCluster`` of a process per core) or a scheduler's address."""
    out_dir.mkdir(parents=True, exist_ok=True)
    if dask is None:
        engine = Engine("in-process", threads or os.cpu_count() or 1)
        with _writing(out_dir) as writer:
            for index, batch, count in _in_threads(spec, engine.workers, writer.written):
                writer.put(index, batch)
                if on_task:
                    on_task(count)
        return engine
    with _client(dask) as client:  # reached before any file is opened
        n = len(client.scheduler_info(n_workers=-1)["workers"])
        engine = Engine(dask, n)
        with _writing(out_dir) as writer:
            for index, batch, count in _on_cluster(client, spec, max(1, n), writer.written):
                writer.put(index, batch)
                if on_task:
                    on_task(count)
    return engine


class _Feeder:
    """The tasks to submit next: at most ``in_flight`` submitted and not yet returned, and none
    more than ``window`` tasks past the first one not yet written (so the writer's buffer of
    early finishers stays bounded however slow one task is)."""

    def __init__(self, spec: SweepSpec, in_flight: int, written: Callable[[], int]) -> None:
        self._tasks = spec.tasks()
        self._next = 0
        self._in_flight = in_flight
        self._window = 2 * in_flight
        self._written = written

    def take(self, pending: int) -> list[Task]:
        """The tasks to submit now, with ``pending`` submitted and not yet returned."""
        out: list[Task] = []
        while (
            self._next < len(self._tasks)
            and pending + len(out) < self._in_flight
            and self._next < self._written() + self._window
        ):
            out.append(self._tasks[self._next])
            self._next += 1
        return out


@contextmanager
def _writing(out_dir: Path) -> Iterator[_OrderedWriter]:
    """``out_dir/trials.parquet``, renamed from its partial name only if every task was written."""
    writer = _OrderedWriter(out_dir / "trials.parquet")
    complete = False
    try:
        yield writer
        complete = True
    finally:
        writer.close(complete=complete)


def _in_threads(
    spec: SweepSpec, workers: int, written: Callable[[], int]
) -> Iterator[tuple[int, pa.RecordBatch, int]]:
    """The tasks' batches, each task's flights shared by ``workers`` threads (the kernels
    release the GIL; :func:`hytrack.batch.fly_batch` hands them out a few at a time, so no
    core idles while another finishes a task), in the order they finish (:class:`_Feeder`
    says which run). Two tasks run at once: one's set-up and rows overlap the other's
    flights."""
    feeder = _Feeder(spec, 2, written)
    pool = ThreadPoolExecutor(2)
    try:
        pending = {pool.submit(_worker_task, spec, t, workers) for t in feeder.take(0)}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                yield future.result()
                pending |= {
                    pool.submit(_worker_task, spec, t, workers) for t in feeder.take(len(pending))
                }
    finally:  # stopped (Ctrl-C, an error): the tasks not yet started are not flown
        pool.shutdown(wait=True, cancel_futures=True)


@contextmanager
def _client(address: str) -> Iterator[Any]:
    """A Dask client: of a ``LocalCluster`` started here (``"local"``) or of a scheduler."""
    from distributed import Client, LocalCluster

    if address == "local":
        cores = os.cpu_count() or 1
        with (
            LocalCluster(
                n_workers=cores,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=40,
            ) as cluster,
            Client(cluster) as client,
        ):
            yield client
    else:
        try:
            client = Client(address, timeout=SCHEDULER_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError(
                "--dask", f"cannot reach a Dask scheduler at {address}: {exc}"
            ) from None
        with client:
            yield client


def _on_cluster(
    client: Any, spec: SweepSpec, workers: int, written: Callable[[], int]
) -> Iterator[tuple[int, pa.RecordBatch, int]]:
    """The tasks' batches as the cluster's workers finish them (:class:`_Feeder`)."""
    from distributed import as_completed

    feeder = _Feeder(spec, 2 * workers, written)
    pending = as_completed([_submit(client, spec, t) for t in feeder.take(0)])
    for future in pending:
        index, batch, count = future.result()
        future.release()
        yield index, batch, count
        for task in feeder.take(pending.count()):
            pending.add(_submit(client, spec, task))


def _submit(client: Any, spec: SweepSpec, task: Task) -> Any:
    return client.submit(
        _worker_task, spec, task, key=f"hytrack-sweep-{task.index}-{time.time_ns()}", pure=False
    )


def _worker_task(spec: SweepSpec, task: Task, threads: int = 1) -> tuple[int, pa.RecordBatch, int]:
    """A task on ``threads`` threads (a Dask worker's one, or this process's), its index kept
    for the order."""
    return task.index, fly_task(spec, task, threads=threads), task.count
