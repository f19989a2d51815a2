"""Same-run A/B of the lockstep pair: two source trees of hytrack flown alternately.

Each repeat flies ``hytrack fly --duration D`` from tree A, then from tree B (``python -m
hytrack.cli`` run in the tree, so its own packages are imported), then measures the bare
ping-pong floor (:func:`bare_pair.ping_pong_us`) between them; it prints the medians of the
vehicle's wall time per control step [us] and of the whole command [s] (as a shell sees it),
and B against A and against the floor. The trees share this environment's packages; a tree
whose kernels are not in numba's cache compiles them on its first flight (run once before).

    git archive main | tar -x -C /tmp/a      # the tree before a change
    .venv/bin/python benchmarks/ab_pair.py --a /tmp/a --b . --repeats 5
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


def fly(tree: Path, run_dir: Path, duration: float) -> tuple[float, float]:
    """Wall time per control step [us] (the vehicle's report) and of the whole command [s]."""
    base = free_base_port(lambda: random.randrange(20000, 60000))
    cmd = [sys.executable, "-m", "hytrack.cli", "fly", "--duration", str(duration), "--quiet",
           "--run-dir", str(run_dir), "--base-port", str(base),
           "--gcs-out-port", str(base + 3)]  # fmt: skip
    start = time.perf_counter()
    done = subprocess.run(cmd, cwd=tree, capture_output=True, text=True, check=False)
    command_s = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"fly in {tree} failed ({done.returncode}): {done.stderr}")
    text = (run_dir / "sitl.out").read_text()
    report = json.loads(text.split("vehicle report ", 1)[1].splitlines()[0])
    return report["flight_wall_s"] / report["steps"] * 1e6, command_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--a", type=Path, required=True, help="the tree before")
    parser.add_argument("--b", type=Path, required=True, help="the tree after")
    parser.add_argument("--duration", type=float, default=60.0, help="simulated s (default 60)")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    step: dict[str, list[float]] = {"A": [], "B": []}
    whole: dict[str, list[float]] = {"A": [], "B": []}
    floor: list[float] = []
    steps = round(args.duration * 250)
    with tempfile.TemporaryDirectory() as d:
        for i in range(args.repeats):
            for name, tree in (("A", args.a), ("B", args.b)):
                us, s = fly(tree.resolve(), Path(d) / f"{name}{i}", args.duration)
                step[name].append(us)
                whole[name].append(s)
            floor.append(ping_pong_us(steps, spin_s=0.0))
    f = statistics.median(floor)
    print(f"A/B of the lockstep pair, {args.duration:g} s flights, medians of {args.repeats}")
    print(f"  bare ping-pong floor {f:.1f} us per round trip")
    for name in ("A", "B"):
        us, s = statistics.median(step[name]), statistics.median(whole[name])
        print(
            f"  {name}: {us:6.1f} us per control step ({us / f:.2f}x the floor),"
            f" whole command {s:.2f} s ({args.duration / s:.1f}x real time)"
        )
    ratio = statistics.median(step["B"]) / statistics.median(step["A"])
    print(f"  B / A per control step {ratio:.3f}; each repeat: " + ", ".join(
        f"{b / a:.2f}" for a, b in zip(step["A"], step["B"], strict=True)))  # fmt: skip


if __name__ == "__main__":
    main()
