"""Same-run A/B of the lockstep pair: two source trees of hytrack flown alternately.

Each repeat flies ``hytrack fly --duration D`` from tree A, then from tree B (``python -m
hytrack.cli`` run in the tree, so its own packages are imported), then measures the bare
ping-pong floor (:func:`bare_pair.ping_pong_us`) between them; it prints the medians of the
vehicle's wall time per control step [us] and of the whole command [s] (as a shell sees it),
and B against A and against the floor. The trees share this environment's packages; a tree
whose kernels are not in numba's cache compiles them on its first flight (run once before).

    git archive main | tar -x -C /tmp/a      # the tree before a change
    .venv/bin/python benchmarks/ab_pair.py --a /tmp/a --b . --repeats 5 [--pin-cpu 0]

On a machine that other programs keep busy the wall times swing by several times; the CPU
time per step (both processes' ``flight_cpu_s``) moves much less.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bare_pair import ping_pong_us

from link.udp import free_base_port


def fly(tree: Path, run_dir: Path, duration: float, extra: list[str]) -> tuple[float, float, float]:
    """Wall time per control step [us] (the vehicle's report), of the whole command [s], and
    the two processes' CPU time per control step [us] (their reports' ``flight_cpu_s``: what
    they computed, whatever else the machine ran)."""
    base = free_base_port(lambda: random.randrange(20000, 60000))
    cmd = [sys.executable, "-m", "hytrack.cli", "fly", "--duration", str(duration), "--quiet",
           "--run-dir", str(run_dir), "--base-port", str(base),
           "--gcs-out-port", str(base + 3), *extra]  # fmt: skip
    start = time.perf_counter()
    done = subprocess.run(cmd, cwd=tree, capture_output=True, text=True, check=False)
    command_s = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"fly in {tree} failed ({done.returncode}): {done.stderr}")
    reports = {}
    for name, label in (("sitl", "vehicle"), ("ctl", "controller")):
        text = (run_dir / f"{name}.out").read_text()
        reports[name] = json.loads(text.split(f"{label} report ", 1)[1].splitlines()[0])
    steps = reports["sitl"]["steps"]
    cpu_s = reports["sitl"]["flight_cpu_s"] + reports["ctl"]["flight_cpu_s"]
    return reports["sitl"]["flight_wall_s"] / steps * 1e6, command_s, cpu_s / steps * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--a", type=Path, required=True, help="the tree before")
    parser.add_argument("--b", type=Path, required=True, help="the tree after")
    parser.add_argument("--duration", type=float, default=60.0, help="simulated s (default 60)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--pin-cpu", type=int, help="fly both processes on this CPU")
    args = parser.parse_args()
    extra = [] if args.pin_cpu is None else ["--pin-cpu", str(args.pin_cpu)]
    step: dict[str, list[float]] = {"A": [], "B": []}
    whole: dict[str, list[float]] = {"A": [], "B": []}
    cpu: dict[str, list[float]] = {"A": [], "B": []}
    floor: list[float] = []
    steps = round(args.duration * 250)
    with tempfile.TemporaryDirectory() as d:
        for i in range(args.repeats):
            for name, tree in (("A", args.a), ("B", args.b)):
                us, s, c = fly(tree.resolve(), Path(d) / f"{name}{i}", args.duration, extra)
                step[name].append(us)
                whole[name].append(s)
                cpu[name].append(c)
            floor.append(ping_pong_us(steps, spin_s=0.0))
    f = statistics.median(floor)
    print(f"A/B of the lockstep pair, {args.duration:g} s flights, medians of {args.repeats}")
    print(f"  bare ping-pong floor {f:.1f} us per round trip")
    for name in ("A", "B"):
        us, s = statistics.median(step[name]), statistics.median(whole[name])
        print(
            f"  {name}: {us:6.1f} us per control step ({us / f:.2f}x the floor),"
            f" whole command {s:.2f} s ({args.duration / s:.1f}x real time),"
            f" CPU {statistics.median(cpu[name]):.1f} us per control step (both processes)"
        )
    ratio = statistics.median(step["B"]) / statistics.median(step["A"])
    cpu_ratio = statistics.median(cpu["B"]) / statistics.median(cpu["A"])
    print(f"  B / A CPU per control step {cpu_ratio:.3f}")
    print(f"  B / A per control step {ratio:.3f}; each repeat: " + ", ".join(
        f"{b / a:.2f}" for a, b in zip(step["A"], step["B"], strict=True)))  # fmt: skip


if __name__ == "__main__":
    main()
