"""Speed and timing of the two-process pair, against its floors measured in the same run.

Lockstep: the paper scenario at 250 Hz control / 1 kHz physics over UDP with its MCAP log and
ground-station telemetry on (``hytrack fly``), as the median of repeated runs, against three
baselines measured in the same run, interleaved with it so that each sees the same machine:

* the bare ping-pong (:func:`bare_pair.ping_pong_us`): two Python processes, one 200-byte
  datagram each way over loopback, nothing computed: the floor of any pair of processes;
* the bare pair (:func:`bare_pair.bare_pair_step_us`): the two processes' per-step work (codec,
  compiled steps) and nothing else;
* the in-process simulation with its log.

Each bare figure is measured waiting as the pair does (polling 0.3 ms, then sleeping in
``select``, polling only while it catches the answers) and sleeping at once; the faster is
the floor. The ratios are of
per-step wall times. Then the whole command (``hytrack fly --duration D``, start-up and the
log included, from the shell's view), and real-time runs' latency and jitter, as launched by
default and with ``--pin-cpu 0 --rt-priority 10`` (SCHED_FIFO, when the system allows it).

    .venv/bin/python benchmarks/bench_pair.py           # 60 s flights, 3 repeats, 10 s real time
    .venv/bin/python benchmarks/bench_pair.py --quick   # a smoke run

Targets on 2-core machines: a lockstep control step within 2.5x the bare ping-pong, the whole
``hytrack fly --duration 60`` >= 25x real time; real time latency p99 <= 1 ms, jitter p99 <=
0.5 ms. The pinned lockstep pair (``--pin-cpu 0``: both processes on CPU 0, sleeping instead of
polling, their log processes on the other core) gives each process's CPU time per step (its
report's ``flight_cpu_s``): the per-process breakdown to trust; the per-section times (wire,
tracker, ...) are wall time and include being switched out.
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

from bare_pair import bare_pair_step_us, ping_pong_us

from base.errors import HytrackError
from hytrack.fly import process_reports
from logs.reader import read_log
from logs.summary import summarize
from logs.writer import TelemetryWriter, run_metadata
from runtime.config import load
from runtime.process import take_rt_priority
from runtime.sim import simulate, warm_up


def fly(run_dir: Path, duration: float, *extra: str) -> dict:
    """The children's reports of a ``hytrack fly`` run, and ``command_s``: its whole wall time
    as a shell sees it (interpreter start, start-up, flight, log) [s]."""
    cmd = [sys.executable, "-m", "hytrack.cli", "fly", "--duration", str(duration),
           "--run-dir", str(run_dir), "--quiet", *extra]  # fmt: skip
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    command_s = time.perf_counter() - start
    if proc.returncode != 0:
        said = [(run_dir / f"{n}.out").read_text(errors="replace")[-400:] for n in ("ctl", "sitl")]
        raise SystemExit(f"fly failed: {proc.stderr}\n" + "\n".join(said))
    return {**process_reports(run_dir), "command_s": command_s}


def _floor(samples: dict[str, list[float]]) -> tuple[float, str]:
    """The faster of the waits' medians [us] and its name."""
    medians = {name: statistics.median(v) for name, v in samples.items()}
    name = min(medians, key=medians.__getitem__)
    return medians[name], name


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--duration", type=float, help="lockstep flight [s] (default 60)")
    parser.add_argument("--repeats", type=int, help="runs of each variant (default 3)")
    args = parser.parse_args()
    duration = args.duration or (3.0 if args.quick else 60.0)
    repeats = args.repeats or (1 if args.quick else 3)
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

        runs, pinned = [], []
        waits = {"polling": 0.0003, "sleeping": 0.0}
        ping: dict[str, list[float]] = {w: [] for w in waits}
        bare: dict[str, list[float]] = {w: [] for w in waits}
        for i in range(repeats):  # interleaved, so every variant sees the same machine
            for wait, spin_s in waits.items():
                ping[wait].append(ping_pong_us(config.n_steps, spin_s=spin_s))
                bare[wait].append(bare_pair_step_us(config, config.n_steps, spin_s=spin_s))
            runs.append(fly(Path(d) / f"lock{i}", duration))
            pinned.append(fly(Path(d) / f"pin{i}", duration, "--pin-cpu", "0"))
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
    command_s = statistics.median(r["command_s"] for r in runs)
    floor_us, floor_wait = _floor(ping)
    bare_us, bare_wait = _floor(bare)
    pair_us = loop_s / steps * 1e6

    def per_step(reports: list[dict], proc: str, key: str) -> float:
        return statistics.median(r[proc][key] for r in reports) / steps * 1e6

    def both(samples: dict[str, list[float]]) -> str:
        return ", ".join(f"{w} {statistics.median(v):.1f}" for w, v in samples.items())

    sim = statistics.median(sim_rtf)
    print(
        f"hytrack pair benchmark ({'quick' if args.quick else 'full'}), {duration:g} s flights,"
        f" medians of {repeats}"
    )
    print(
        f"  bare ping-pong (the floor)                {floor_us:7.1f} us per round trip"
        f"   ({floor_wait}; {both(ping)})"
    )
    print(
        f"  bare pair (the step's work only)          {bare_us:7.1f} us per control step"
        f"   ({bare_wait}; {both(bare)})  {bare_us / floor_us:5.2f}x the floor"
    )
    print(
        f"  lockstep pair, logs and ground stations   {pair_us:7.1f} us per control step"
        f"   {pair_us / floor_us:5.2f}x the floor (target <= 2.5x), {pair_us / bare_us:5.2f}x"
        f" the bare pair; {duration / loop_s:.1f}x real time"
    )
    print(
        f"  the whole command, hytrack fly --duration {duration:g}: {command_s:.2f} s,"
        f" {duration / command_s:.1f}x real time (target >= 25x for 60 s)"
    )
    print(
        f"  in-process sim with MCAP log              {sim:7.1f} x real time"
        f"   (the pair: {duration / loop_s / sim:.2f}x of it)"
    )
    print(
        f"  the pair, both processes on CPU 0         {duration / pinned_s:7.1f} x real time"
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
