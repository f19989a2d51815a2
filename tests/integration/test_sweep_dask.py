"""``hytrack sweep --dask``: a sweep on a Dask cluster is the in-process sweep, bit for bit,
even when a worker is killed in the middle of it (its task is run again elsewhere)."""

from __future__ import annotations

import os
import signal
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from hytrack.sweep.run import run
from hytrack.sweep.spec import SweepSpec

distributed = pytest.importorskip("distributed")

SPEC = SweepSpec(
    controllers=("hybrid", "discontinuous"),
    trials=16,
    noise_levels_rad=(0.0, 0.01),
    chunk=2,
    seed=11,
    overrides={"duration_s": 1.0},
)


@pytest.fixture(scope="module")
def cluster() -> Iterator[object]:
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as c:
        yield c


@pytest.fixture(scope="module")
def in_process(tmp_path_factory: pytest.TempPathFactory) -> dict[str, np.ndarray]:
    out = tmp_path_factory.mktemp("in-process")
    run(SPEC, out)
    return _table(out / "trials.parquet")


def _table(path: Path) -> dict[str, np.ndarray]:
    t = pq.read_table(path)
    return {n: t.column(n).to_numpy(zero_copy_only=False) for n in t.column_names}


def _assert_same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert a.keys() == b.keys()
    for name in a:
        equal_nan = a[name].dtype.kind == "f"
        assert np.array_equal(a[name], b[name], equal_nan=equal_nan), name


def test_a_sweep_on_two_workers_is_the_in_process_sweep(
    cluster: object, in_process: dict[str, np.ndarray], tmp_path: Path
) -> None:
    engine = run(SPEC, tmp_path, dask=cluster.scheduler_address)  # type: ignore[attr-defined]
    assert engine.workers == 2
    _assert_same(_table(tmp_path / "trials.parquet"), in_process)


def test_a_worker_killed_mid_sweep_changes_no_result(
    cluster: object, in_process: dict[str, np.ndarray], tmp_path: Path
) -> None:
    with distributed.Client(cluster) as client:
        pids = client.run(os.getpid)
    victim = sorted(pids.values())[0]
    done: list[int] = []

    def kill_after_the_first_task(count: int) -> None:
        done.append(count)
        if len(done) == 1:
            os.kill(victim, signal.SIGKILL)  # a worker of this test's own cluster

    run(SPEC, tmp_path, dask=cluster.scheduler_address, on_task=kill_after_the_first_task)  # type: ignore[attr-defined]
    assert sum(done) == SPEC.flights
    with distributed.Client(cluster) as client:
        client.wait_for_workers(2, timeout=60)
        after = set(client.run(os.getpid).values())
    assert victim not in after  # the nanny started a new worker in its place
    _assert_same(_table(tmp_path / "trials.parquet"), in_process)


def test_an_unreachable_scheduler_is_a_clear_error_and_writes_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import socket

    from base.errors import ConfigError
    from hytrack.sweep import run as sweep_run

    monkeypatch.setattr(sweep_run, "SCHEDULER_TIMEOUT_S", 1.0)
    with socket.socket() as s:  # a loopback port of ours with nothing listening on it
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        with pytest.raises(ConfigError, match="cannot reach a Dask scheduler"):
            run(SPEC, tmp_path, dask=f"tcp://127.0.0.1:{port}")
    assert list(tmp_path.iterdir()) == []
