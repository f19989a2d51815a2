"""What a user of ``hytrack sweep`` waits for (issue 14): the whole command, and its parts.

Runs ``hytrack sweep --controllers hybrid --trials N --duration S`` as a new process (start-up,
the flights, the Parquet file, the summary, four figures and the HTML report), ``--repeat``
times, and prints the median wall time of the whole command, of its flights and of the rest,
with peak RSS. As a baseline measured in the same run: the batch kernels alone flying the same
trials in this process (:func:`hytrack.batch.fly_batch`, all cores), so that the ratio says what
the command costs over the flights themselves on this machine, whatever its load.

    .venv/bin/python benchmarks/bench_sweep.py                  # 1000 trials x 20 s, 3 repeats
    .venv/bin/python benchmarks/bench_sweep.py --trials 200 --repeat 1
    .venv/bin/python benchmarks/bench_sweep.py --dask local     # the same on a LocalCluster
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hytrack.batch import fly_batch
from hytrack.sweep.spec import SweepSpec, noise_seed
from hytrack.sweep.starts import starts


def _command(trials: int, duration: float, out: Path, dask: str | None) -> tuple[float, dict]:
    cmd = [sys.executable, "-m", "hytrack.cli", "sweep", "--controllers", "hybrid",
           "--trials", str(trials), "--duration", str(duration), "--out", str(out),
           "--quiet"]  # fmt: skip
    if dask:
        cmd += ["--dask", dask]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    return wall, json.loads((out / "summary.json").read_text())


def _kernels_alone(trials: int, duration: float) -> float:
    spec = SweepSpec(trials=trials, overrides={"duration_s": duration})
    config = spec.run_config("hybrid", 0.0)
    x0s, h0s, _ = starts(spec.seed, 0, trials, config, spec.starts)
    seeds = [float(noise_seed(spec.seed, t)) for t in range(trials)]
    fly_batch(config, x0s[:2], h0s[:2], quantize_wire=True)  # loaded from the cache
    t0 = time.perf_counter()
    fly_batch(config, x0s, h0s, quantize_wire=True, noise_seeds=np.array(seeds))
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=1000)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--dask", help="'local' or a scheduler address, passed to the command")
    args = ap.parse_args()

    walls, flights, kernels = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        _command(2, 0.1, Path(tmp) / "warm", args.dask)  # compile once, outside the figures
        for i in range(args.repeat):
            wall, summary = _command(args.trials, args.duration, Path(tmp) / f"r{i}", args.dask)
            walls.append(wall)
            flights.append(summary["timing"]["flights_s"])
            kernels.append(_kernels_alone(args.trials, args.duration))
    children_rss_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    steps = args.trials * args.duration * 250.0
    wall, flight, kernel = (statistics.median(x) for x in (walls, flights, kernels))
    print(f"hytrack sweep --controllers hybrid --trials {args.trials} --duration {args.duration:g}"
          f" ({'in-process' if not args.dask else '--dask ' + args.dask}, {os.cpu_count()} cores,"
          f" median of {args.repeat})")  # fmt: skip
    print(f"  whole command     {wall:7.2f} s   (peak RSS of the command {children_rss_mb:.0f} MB)")
    per_step_us = flight / steps * 1e6 * (os.cpu_count() or 1)
    print(f"  its flights       {flight:7.2f} s   ({per_step_us:.2f} us per vehicle-step per core)")
    print(
        f"  the rest          {wall - flight:7.2f} s   (start-up, Parquet, summary, figures, HTML)"
    )
    print(
        f"  baseline: kernels alone in this process {kernel:6.2f} s;"
        f" command / kernels = {wall / kernel:.2f}, flights / kernels = {flight / kernel:.2f}"
    )


if __name__ == "__main__":
    main()
