"""Speed and timing of the two-process pair (issue: the SITL pair).

Lockstep real-time factor of the paper scenario over UDP at 250 Hz control / 1 kHz physics
with MCAP logging on, as the median of repeated runs, against two baselines measured in the
same run: the in-process simulation with its log, and the bare pair (:mod:`bare_pair`: the
same two processes' per-step work and nothing else, on one CPU). Then real-time runs' latency
and jitter, as launched by default and with ``--pin-cpu 0 --rt-priority 10`` (SCHED_FIFO,
when the system allows it).

    .venv/bin/python benchmarks/bench_pair.py           # 20 s flights, 3 repeats, 10 s real time
    .venv/bin/python benchmarks/bench_pair.py --quick   # a smoke run

Targets on 2-core machines: lockstep >= 30x real time (about 130 us per control step all-in);
real time latency p99 <= 1 ms, jitter p99 <= 0.5 ms. The lockstep pair is measured twice,
interleaved: as the scheduler places it (each process polls briefly for the other's answer)
and with both processes pinned to CPU 0 (``--pin-cpu 0``: they sleep instead of polling; their
log processes run on the other core). Pinned, each process's CPU time per step (its report's
``flight_cpu_s``) adds up to the step: that is the per-process breakdown to trust; the
per-section times (wire, tracker, ...) are wall time and include being switched out.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bare_pair import bare_pair_step_us

from base.errors import HytrackError
from hytrack.fly import process_reports
from logs.reader import read_log
from logs.summary import summarize
from logs.writer import TelemetryWriter, run_metadata
from runtime.config import load
from runtime.process import take_rt_priority
from runtime.sim import simulate, warm_up


def fly(run_dir: Path, duration: float, *extra: str) -> dict:
    cmd = [sys.executable, "-m", "hytrack.cli", "fly", "--duration", str(duration),
           "--run-dir", str(run_dir), "--quiet", *extra]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise SystemExit(f"fly failed: {proc.stderr}")
    return process_reports(run_dir)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    duration = 3.0 if args.quick else 20.0
    repeats = 1 if args.quick else 3
    rt_duration = 3.0 if args.quick else 10.0

    config = load(None, duration_s=duration)
    warm_up(config)
    sim_rtf = []
    with tempfile.TemporaryDirectory() as d:
        for i in range(repeats):
            start = time.perf_counter()
            with TelemetryWriter(
                Path(d) / f"sim{i}.mcap", metadata=run_metadata(config.to_dict()), config_toml=""
            ) as writer:
                simulate(config, writer=writer)
            sim_rtf.append(duration / (time.perf_counter() - start))

        runs, pinned, bare = [], [], []
        for i in range(repeats):  # interleaved, so every variant sees the same machine
            runs.append(fly(Path(d) / f"lock{i}", duration))
            pinned.append(fly(Path(d) / f"pin{i}", duration, "--pin-cpu", "0"))
            bare.append(bare_pair_step_us(config, config.n_steps))
        timing = {}
        fifo = ("--pin-cpu", "0", "--rt-priority", "10")
        for name, extra in (("default", ()), ("pinned, SCHED_FIFO 10", fifo)):
            if extra and not _fifo_allowed():
                print(f"  (real time {name}: skipped, SCHED_FIFO not permitted here)")
                continue
            rt = Path(d) / f"rt-{len(timing)}"
            stolen = _steal_s()
            fly(rt, rt_duration, "--realtime", *extra)
            timing[name] = summarize(read_log(rt / "run.mcap"))["timing"]
            after = _steal_s()
            timing[name]["steal_s"] = None if stolen is None or after is None else after - stolen

    steps = config.n_steps + 1
    loop_s = statistics.median(r["sitl"]["flight_wall_s"] for r in runs)
    pinned_s = statistics.median(r["sitl"]["flight_wall_s"] for r in pinned)
    bare_us = statistics.median(bare)

    def per_step(reports: list[dict], proc: str, key: str) -> float:
        return statistics.median(r[proc][key] for r in reports) / steps * 1e6

    rtf = duration / loop_s
    sim = statistics.median(sim_rtf)
    print(f"hytrack pair benchmark ({'quick' if args.quick else 'full'}), medians of {repeats}")
    print(f"  in-process sim with MCAP log (baseline)   {sim:7.1f} x real time")
    print(
        f"  bare pair on CPU 0 (baseline)             {duration / (bare_us * steps / 1e6):7.1f}"
        f" x real time   ({bare_us:.0f} us per control step: the per-step work only)"
    )
    print(
        f"  lockstep pair over UDP with MCAP logs     {rtf:7.1f} x real time"
        f"   ({loop_s / steps * 1e6:.0f} us per control step; target >= 30x, ~130 us)"
    )
    print(f"    ratio pair / in-process                 {rtf / sim:7.2f}")
    print(f"    ratio pair / bare pair                  {bare_us * steps / 1e6 / loop_s:7.2f}")
    print(
        f"  the same, both processes on CPU 0         {duration / pinned_s:7.1f} x real time"
        f"   ({pinned_s / steps * 1e6:.0f} us per control step; --pin-cpu 0, log processes free)"
    )
    c_cpu = per_step(pinned, "ctl", "flight_cpu_s")
    v_cpu = per_step(pinned, "sitl", "flight_cpu_s")
    print(
        f"    CPU per control step [us]: controller {c_cpu:5.1f}, vehicle {v_cpu:5.1f}"
        f" (sum {c_cpu + v_cpu:.0f}; the rest is switching between them)"
    )
    print("    per control step [us], wall time in each process's sections (unpinned runs):")
    ctl = {k: per_step(runs, "ctl", f"time_{k}_s") for k in ("wire", "tracker", "logging", "gcs")}
    veh = {k: per_step(runs, "sitl", f"time_{k}_s") for k in ("wire", "physics", "logging")}
    print(
        f"      controller: wire {ctl['wire']:5.1f}   tracker {ctl['tracker']:5.1f}"
        f"   logging {ctl['logging']:5.1f}   ground stations {ctl['gcs']:5.1f}"
    )
    print(
        f"      vehicle:    wire {veh['wire']:5.1f}   physics {veh['physics']:5.1f}"
        f"   logging {veh['logging']:5.1f}"
    )
    for name, t in timing.items():
        lat, jit = t["latency_ms"], t["jitter_ms"]
        print(
            f"  real time {rt_duration:g} s, {name}: latency p50 {lat['p50']:.3f} ms,"
            f" p99 {lat['p99']:.3f} ms, max {lat['max']:.3f} ms (target p99 <= 1 ms)"
        )
        print(
            f"      jitter p50 {jit['p50']:.3f} ms, p99 {jit['p99']:.3f} ms,"
            f" max {jit['max']:.3f} ms (target p99 <= 0.5 ms)"
        )
        if t["steal_s"] is not None:
            print(
                f"      steal (CPU time the hypervisor took, both CPUs) {t['steal_s']:.2f} s:"
                " a process kept off the CPU this way is late whatever it does"
            )


def _steal_s() -> float | None:
    """CPU time stolen by the hypervisor so far, all CPUs [s] (``/proc/stat``), None if unknown."""
    try:
        fields = Path("/proc/stat").read_text().splitlines()[0].split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def _fifo_allowed() -> bool:
    """Can a child of this process take SCHED_FIFO? (Tried in a throwaway fork.)"""
    pid = os.fork()
    if pid == 0:
        try:
            take_rt_priority(10)
        except HytrackError:
            os._exit(1)
        os._exit(0)
    return os.waitpid(pid, 0)[1] == 0


if __name__ == "__main__":
    main()
