"""What a user waits for: ``hytrack sim --duration 60`` and the start-up of ``hytrack fly``.

Issue 11's figures, as whole commands in fresh processes (interpreter, imports, the kernels
loaded from numba's cache, the flight, the log written and finished, the summary printed):

* ``hytrack sim --scenario paper --duration 60 --log FILE``: the whole process's wall time and
  its real-time factor (target: >= 40x, <= 1.5 s);
* ``hytrack fly`` (paper, 20 s, lockstep pair): the start-up it prints (launch to armed,
  target <= 1 s) and the whole command.

Each figure is the median of ``--runs`` runs. With ``--baseline REF`` (default ``main``) the same
commands of that git revision (exported to a temporary folder, run with this interpreter) are
run alternately with this tree's, so that both see the same load on a shared machine, and the
ratio of the medians is printed. One untimed run of each warms the caches first (a revision
whose kernels were never compiled compiles them then). Output goes to ``/dev/null``, so no
progress bar is drawn (as under ``--quiet``).

    python benchmarks/bench_sim.py [--runs 7] [--baseline main | --baseline none]
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
_STARTUP = re.compile(r"start-up ([0-9.]+) s \(launch to armed\)")


def _export(ref: str, into: Path) -> Path:
    """The tree of git revision ``ref`` in ``into`` (``git archive``)."""
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", ref], check=True, capture_output=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into


def _run(tree: Path, argv: list[str]) -> tuple[float, str]:
    """Wall time [s] of ``python -m hytrack.cli ARGV`` with ``tree`` first on the path, and
    its standard output."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "hytrack.cli", *argv],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return time.perf_counter() - start, done.stdout


def _figures(tree: Path, work: Path, name: str) -> dict[str, float]:
    sim_s, _ = _run(tree, ["sim", "--duration", "60", "--log", str(work / f"{name}.mcap")])
    fly_s, out = _run(tree, ["fly", "--duration", "20", "--run-dir", str(work / f"{name}-fly")])
    found = _STARTUP.search(out)
    return {
        "sim_s": sim_s,
        "fly_s": fly_s,
        "fly_startup_s": float(found.group(1)) if found else float("nan"),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--baseline", default="main", help="git revision, or 'none'")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="hytrack-bench-sim-") as tmp:
        work = Path(tmp)
        trees = {"this tree": ROOT}
        if args.baseline != "none":
            base = work / "baseline"
            base.mkdir()
            trees[f"baseline {args.baseline}"] = _export(args.baseline, base)
        for name, tree in trees.items():
            _figures(tree, work, name.split()[0])  # warm caches (or compile), untimed
        runs: dict[str, list[dict[str, float]]] = {name: [] for name in trees}
        for _ in range(args.runs):
            for name, tree in trees.items():
                runs[name].append(_figures(tree, work, name.split()[0]))
    medians = {
        name: {key: statistics.median(r[key] for r in rs) for key in rs[0]}
        for name, rs in runs.items()
    }
    print(f"medians of {args.runs} runs, alternating (load average now {os.getloadavg()[0]:.2f})")
    for name, m in medians.items():
        print(
            f"  {name:16s} sim --duration 60: {m['sim_s']:.2f} s whole process"
            f" ({60 / m['sim_s']:.0f}x real time); fly (20 s): start-up"
            f" {m['fly_startup_s']:.2f} s, whole command {m['fly_s']:.2f} s"
        )
    if len(medians) == 2:
        (_, new), (base_name, old) = medians.items()
        print(
            f"  this tree / {base_name}: sim {new['sim_s'] / old['sim_s']:.2f},"
            f" fly start-up {new['fly_startup_s'] / old['fly_startup_s']:.2f},"
            f" fly whole {new['fly_s'] / old['fly_s']:.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
