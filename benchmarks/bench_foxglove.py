"""The lockstep pair's pace with ``--foxglove`` against without, in the same run.

``hytrack fly`` (the paper scenario, lockstep) is flown alternately without and with
``--foxglove 127.0.0.1:0``; with ``--client NODE_MODULES`` a Foxglove WebSocket client
(``tests/integration/foxglove_live.cjs`` under node, subscribed to every channel) is
connected for the flights with the server (``--client-nice 19``: at the lowest priority, so
that what is measured is the server's cost, not the client's decoding competing for the same
CPUs). The pace is the pair's own (the vehicle's report: simulated seconds per wall second
from the first armed command, start-up excluded), the median of the repeats; the ratio with /
without is what counts (target >= 0.90).

    .venv/bin/python benchmarks/bench_foxglove.py             # 60 s flights, 3 repeats each
    .venv/bin/python benchmarks/bench_foxglove.py --client DIR/node_modules   # a client too
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from hytrack.fly import process_reports

ROOT = Path(__file__).resolve().parents[1]
CLIENT = ROOT / "tests" / "integration" / "foxglove_live.cjs"
NICE: list[str] = []
"""Prefix of the client's command (--client-nice)."""
CONTROL_DT_S = 0.004
"""The paper scenario's control period (250 Hz) [s]."""


def fly(run_dir: Path, duration: float, live: bool, client: Path | None) -> tuple[float, float]:
    """The flight's real-time factor (simulated / wall seconds of the pair's flight), and the
    pair's CPU time per control step [us] (both processes' ``flight_cpu_s``: what a step
    costs them whatever else the machine runs)."""
    argv = [sys.executable, "-m", "hytrack.cli", "fly", "--duration", str(duration),
            "--run-dir", str(run_dir), "--quiet"]  # fmt: skip
    if live:
        argv += ["--foxglove", "127.0.0.1:0"]
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    listener = None
    assert proc.stderr is not None
    if live:
        line = proc.stderr.readline()
        url = re.search(r"Foxglove live at (ws://\S+) ", line)
        if url is None:
            raise SystemExit(f"no Foxglove address: {line!r}")
        if client is not None:
            listener = subprocess.Popen(
                [*NICE, "node", str(CLIENT), url.group(1), str(duration)],
                stdout=subprocess.DEVNULL,
                env={**os.environ, "NODE_PATH": str(client)},
            )
    _, err = proc.communicate()
    if listener is not None:
        listener.kill()
        listener.wait()
    if proc.returncode != 0:
        raise SystemExit(f"fly failed: {err}")
    reports = process_reports(run_dir)
    sitl, ctl = reports["sitl"], reports["ctl"]
    steps = float(sitl["steps"])
    cpu_us = (float(sitl["flight_cpu_s"]) + float(ctl["flight_cpu_s"])) / steps * 1e6
    return steps * CONTROL_DT_S / float(sitl["flight_wall_s"]), cpu_us


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--client", type=Path, help="node_modules with @foxglove/ws-protocol")
    parser.add_argument(
        "--client-nice", type=int, default=0, help="run the client at this nice value"
    )
    args = parser.parse_args()
    if args.client_nice:
        NICE[:] = ["nice", "-n", str(args.client_nice)]
    pace: dict[bool, list[float]] = {False: [], True: []}
    cpu: dict[bool, list[float]] = {False: [], True: []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeats):
            for live in (False, True):
                x, us = fly(Path(tmp) / f"r{i}{int(live)}", args.duration, live, args.client)
                pace[live].append(x)
                cpu[live].append(us)
                print(
                    f"  {'with' if live else 'without'} --foxglove: {x:.1f}x real time,"
                    f" the pair's CPU {us:.0f} us per step"
                )
    without, with_ = statistics.median(pace[False]), statistics.median(pace[True])
    cpu_without, cpu_with = statistics.median(cpu[False]), statistics.median(cpu[True])
    client = "a client subscribed to every channel" if args.client else "no client"
    print(
        f"lockstep pair, {args.duration:g} s flights, median of {args.repeats}: without"
        f" {without:.1f}x, with --foxglove ({client}) {with_:.1f}x real time; ratio"
        f" {with_ / without:.3f} (target >= 0.90); the pair's CPU per step {cpu_without:.0f}"
        f" us without, {cpu_with:.0f} us with (ratio {cpu_with / cpu_without:.3f})"
    )


if __name__ == "__main__":
    main()
