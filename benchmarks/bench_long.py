"""Logs at any flight length: what a user waits for, and the memory and disk it takes.

Flies the paper scenario in lockstep with ``hytrack fly`` for each ``--durations`` (default
20, 600 and 3600 simulated seconds) and reports, per flight:

* the whole command's wall time (launch to exit, summary printed) and the flight's own wall
  time (the vehicle's report: first armed command to the end), with their real-time factors;
  the start-up (launch to armed) and how long ``run.mcap`` took to finish after the flight,
  as ``fly`` prints them (``command_time`` in ``--json``);
* the peak resident memory of every process of the run: ``fly`` itself (``wait4``'s
  ``ru_maxrss``, exact), the controller, the vehicle and their log processes (``VmHWM`` from
  ``/proc/PID/status``, sampled every 0.1 s until each exits);
* the bytes on disk: the run folder and ``run.mcap``.

Then ``hytrack review`` of the longest log: the summary, ``--plot`` and ``--html`` (wall time,
``ru_maxrss``, the page's size), and ``hytrack sim --duration 60`` (whole process). The 20 s
flight is the median of ``--repeats`` runs (the others run once: they are long); as the
machine's pace of the moment, the bare pair (:mod:`bare_pair`, the per-step work and nothing
else) is measured in the same run and the flights' pace is given against it.

    .venv/bin/python benchmarks/bench_long.py                        # about 3-4 minutes
    .venv/bin/python benchmarks/bench_long.py --durations 20 120     # a quick look
    .venv/bin/python benchmarks/bench_long.py --json out.json        # also the raw figures

Targets (issue 11, 2-core machine): 20 s whole command <= 2.5 s, start-up <= 1 s; 600 s
<= 25 s; 3600 s <= 150 s; every process <= 300 MB; run folder <= 1.1 x run.mcap; review of
the 3600 s log: summary <= 20 s and <= 500 MB, --plot <= 40 s, --html page <= 15 MB;
``hytrack sim --duration 60`` >= 40 x real time for the whole process.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from bare_pair import bare_pair_step_us

from link.udp import free_base_port
from runtime.config import load
from runtime.sim import warm_up

MB = 1e6


def _hwm_kb(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    except (OSError, ValueError):
        return None
    return None


def _cmdline(pid: int) -> list[str]:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace").split("\0")
    except OSError:
        return []


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(p) for p in text.split()]


def _comm(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/comm").read_text().strip()
    except OSError:
        return ""


def _role(pid: int, argv: list[str], parent_role: str | None) -> str:
    """What a process of the run is: the pair's are forked from fly and named hytrack-ctl /
    hytrack-sitl (/proc/PID/comm), the run-log writer is forked too (fly's name)."""
    comm = _comm(pid)
    if comm in ("hytrack-ctl", "hytrack-sitl"):
        return "controller" if comm == "hytrack-ctl" else "vehicle"
    if "logs.logspool" in argv:
        return f"{parent_role} log process"
    if "fly" in argv:  # forked by fly, so with fly's command line
        return "run-log writer"
    for name, role in (("ctl", "controller"), ("sitl", "vehicle")):
        if name in argv:
            return role
    return " ".join(argv[:3])


class PeakMemory(threading.Thread):
    """VmHWM of every descendant of ``pid``, by role, sampled until stopped [MB]."""

    def __init__(self, pid: int, period_s: float = 0.1) -> None:
        super().__init__(daemon=True)
        self.pid, self.period_s = pid, period_s
        self.roles: dict[int, str] = {}
        self.peak_mb: dict[str, float] = {}
        self._done = threading.Event()

    def run(self) -> None:
        while not self._done.is_set():
            self._sample(self.pid, None)
            self._done.wait(self.period_s)

    def _sample(self, pid: int, parent_role: str | None) -> None:
        for child in _children(pid):
            role = self.roles.get(child)
            if role is None:
                argv = _cmdline(child)
                if not argv or not argv[0]:
                    continue
                role = self.roles[child] = _role(child, argv, parent_role)
            hwm = _hwm_kb(child)
            if hwm is not None:
                self.peak_mb[role] = max(self.peak_mb.get(role, 0.0), hwm * 1e3 / MB)
            self._sample(child, role)

    def stop(self) -> None:
        self._done.set()
        self.join()


def run_measured(argv: list[str], *, sample_children: bool = False) -> dict[str, Any]:
    """Run a command; its wall time [s], its own peak RSS [MB] and (with
    ``sample_children``) its descendants' by role, and its stdout."""
    start = time.perf_counter()
    with tempfile.TemporaryFile() as out:
        proc = subprocess.Popen(argv, stdout=out, stderr=subprocess.PIPE)
        sampler = PeakMemory(proc.pid) if sample_children else None
        if sampler is not None:
            sampler.start()
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - start
        if sampler is not None:
            sampler.stop()
        proc.returncode = os.waitstatus_to_exitcode(status)
        stderr = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
        out.seek(0)
        stdout = out.read().decode(errors="replace")
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed ({proc.returncode}): {stderr[-2000:]}")
    return {
        "wall_s": wall,
        "rss_mb": usage.ru_maxrss * 1e3 / MB,  # kB on Linux
        "children_mb": sampler.peak_mb if sampler is not None else {},
        "stdout": stdout,
    }


def hytrack(*args: str) -> list[str]:
    return [sys.executable, "-m", "hytrack.cli", *args]


def folder_bytes(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def fly(run_dir: Path, duration: float) -> dict[str, Any]:
    base = str(free_base_port())
    argv = hytrack(
        "fly", "--duration", f"{duration:g}", "--run-dir", str(run_dir), "--quiet", "--json",
        "--base-port", base, "--gcs-out-port", str(free_base_port()),
    )  # fmt: skip
    measured = run_measured(argv, sample_children=True)
    summary = json.loads(measured.pop("stdout"))
    speed, times = summary["flight_speed"], summary["command_time"]
    return {
        "duration_s": duration,
        "whole_s": measured["wall_s"],
        "flight_s": speed["flight_wall_s"],
        "startup_s": times["startup_s"],
        "log_after_flight_s": times["log_after_flight_s"],
        "step_us": speed["step_wall_us"],
        "rss_mb": {
            "fly (launcher)": measured["rss_mb"],
            **measured["children_mb"],
        },
        "folder_bytes": folder_bytes(run_dir),
        "run_mcap_bytes": (run_dir / "run.mcap").stat().st_size,
        "files": sorted(p.name for p in run_dir.iterdir()),
        "run_dir": str(run_dir),
    }


def review(log: Path, out: Path) -> dict[str, dict[str, Any]]:
    results = {}
    for name, extra in (
        ("summary", []),
        ("--plot", ["--plot", str(out / "plots")]),
        ("--html", ["--html", str(out / "report.html")]),
    ):
        m = run_measured(hytrack("review", str(log), *extra))
        m.pop("stdout")
        results[name] = m
    results["--html"]["page_bytes"] = (out / "report.html").stat().st_size
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--durations", type=float, nargs="+", default=[20.0, 600.0, 3600.0])
    parser.add_argument("--repeats", type=int, default=3, help="runs of the shortest flight")
    parser.add_argument("--keep", type=Path, help="keep the run folders here")
    parser.add_argument("--json", type=Path, help="write the figures as JSON here")
    args = parser.parse_args()

    config = load(None)
    warm_up(config)  # a cold cache compiles once here, not inside a timed run
    bare_us = statistics.median(bare_pair_step_us(config, config.n_steps) for _ in range(3))
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        flights = []
        shortest = min(args.durations)
        for duration in args.durations:
            repeats = args.repeats if duration == shortest else 1
            runs = [fly(root / f"fly-{duration:g}-{i}", duration) for i in range(repeats)]
            runs.sort(key=lambda r: r["whole_s"])
            flights.append(runs[len(runs) // 2])  # the median by whole-command time
        longest = max(flights, key=lambda r: r["duration_s"])
        reviews = review(Path(longest["run_dir"]) / "run.mcap", root / "review")
        sim = run_measured(hytrack("sim", "--duration", "60", "--quiet", "--log",
                                   str(root / "sim60.mcap")))  # fmt: skip
        sim.pop("stdout")

    print("hytrack long-flight benchmark (lockstep, paper scenario; 2-core machine figures are")
    print("noisy: the bare pair below is this machine's pace during this run)")
    print(f"  bare pair (baseline): {bare_us:.0f} us per control step, "
          f"{1e6 / 250 / bare_us:.1f}x real time")  # fmt: skip
    for f in flights:
        d = f["duration_s"]
        print(f"  fly --duration {d:g}:")
        print(
            f"    whole command {f['whole_s']:7.2f} s ({d / f['whole_s']:5.1f}x real time);"
            f" flight {f['flight_s']:7.2f} s ({d / f['flight_s']:5.1f}x, {f['step_us']:.0f} us"
            f" per step, {f['step_us'] / bare_us:.2f}x the bare pair's)"
        )
        print(
            f"    start-up {f['startup_s']:.2f} s (launch to armed); run.mcap finished"
            f" {f['log_after_flight_s']:.2f} s after the flight"
        )
        rss = ", ".join(f"{k} {v:.0f}" for k, v in f["rss_mb"].items())
        print(f"    peak RSS [MB]: {rss}")
        ratio = f["folder_bytes"] / f["run_mcap_bytes"]
        print(
            f"    disk: run folder {f['folder_bytes'] / MB:.1f} MB, run.mcap"
            f" {f['run_mcap_bytes'] / MB:.1f} MB (folder / run.mcap = {ratio:.3f});"
            f" files {', '.join(f['files'])}"
        )
    print(f"  hytrack review of the {longest['duration_s']:g} s log:")
    for name, r in reviews.items():
        extra = f", page {r['page_bytes'] / MB:.1f} MB" if "page_bytes" in r else ""
        print(f"    {name:8s} {r['wall_s']:6.2f} s, peak RSS {r['rss_mb']:.0f} MB{extra}")
    print(
        f"  hytrack sim --duration 60: {sim['wall_s']:.2f} s whole process"
        f" ({60 / sim['wall_s']:.1f}x real time), peak RSS {sim['rss_mb']:.0f} MB"
    )
    if args.json is not None:
        figures = {"bare_pair_step_us": bare_us, "flights": flights, "review": reviews,
                   "sim_60": sim}  # fmt: skip
        args.json.write_text(json.dumps(figures, indent=2))


if __name__ == "__main__":
    main()
