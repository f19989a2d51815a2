"""Same-run A/B of the controller's step as the controller process calls it: two source trees.

Each repeat runs, in tree A and then in tree B (alternating which goes first), the in-process
simulation's step-by-step path (the one the controller process takes: one compiled call of
the fused step from Python per control period) over ``--duration`` seconds of the Section V
flight, and times every call of that step. It prints the median per-step time of each tree
[us] and B against A. The trees share this environment's packages; run once before so that
both trees' kernels are in numba's cache.

    git worktree add /tmp/a <commit>          # the tree before a change
    .venv/bin/python benchmarks/ab_step.py --a /tmp/a --b . --repeats 5
    .venv/bin/python benchmarks/ab_step.py --a /tmp/a --b . --config '{"vehicle": {"preset":
        "iris"}, "tracker": {"tuning": "envelope"}}'
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

CHILD = """
import json, statistics, sys, time
import runtime.sim as sim
from runtime.config import build
config = build(json.loads(sys.argv[1]), duration_s=float(sys.argv[2]))
name = "controller_step_into" if hasattr(sim, "controller_step_into") else "controller_step"
inner, times = getattr(sim, name), []
def timed(*args):
    start = time.perf_counter_ns()
    out = inner(*args)
    times.append(time.perf_counter_ns() - start)
    return out
setattr(sim, name, timed)
sim.simulate(config, on_record=lambda *a: None)  # compiled or loaded, and warm
times.clear()
sim.simulate(config, on_record=lambda *a: None)
print(statistics.median(times) / 1e3)
"""


def step_us(tree: Path, config: str, duration: float) -> float:
    """Median time of one call of the fused step in ``tree`` [us]."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    done = subprocess.run(
        [sys.executable, "-c", CHILD, config, str(duration)],
        env=env, cwd=tree, capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    if done.returncode != 0:
        raise SystemExit(f"{tree}: {done.stderr.strip().splitlines()[-1]}")
    return float(done.stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--a", type=Path, required=True, help="the tree before")
    parser.add_argument("--b", type=Path, default=Path("."), help="the tree after")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--config", default="{}", help="run configuration tables, as JSON")
    args = parser.parse_args()
    json.loads(args.config)  # refuse bad JSON here, not in a child
    trees = {"A": args.a.resolve(), "B": args.b.resolve()}
    times: dict[str, list[float]] = {"A": [], "B": []}
    for r in range(args.repeats):
        for name in ("A", "B") if r % 2 == 0 else ("B", "A"):
            times[name].append(step_us(trees[name], args.config, args.duration))
    for name, tree in trees.items():
        runs = ", ".join(f"{t:.2f}" for t in times[name])
        print(f"{name} {tree}: median {statistics.median(times[name]):.2f} us per step ({runs})")
    ratio = statistics.median(times["B"]) / statistics.median(times["A"])
    print(f"B / A: {ratio:.3f}")


if __name__ == "__main__":
    main()
