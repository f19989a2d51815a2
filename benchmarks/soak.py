"""Soak: a long lockstep flight of the pair over an impaired link, with the memory it takes.

Flies the paper scenario for ``--duration`` simulated seconds (default 600) with ``hytrack fly``
over a lossy, corrupting vehicle link (``--impair``, default 10 % loss and 10 % corruption each
way), samples the resident memory of both processes (``VmRSS`` and its peak ``VmHWM`` from
``/proc/PID/status``) every ``--sample-s`` wall seconds, and prints:

* the memory of the controller and the vehicle, and of their log processes, at the start of
  the flight (the first sample once simulated time runs, read from the controller's
  NAMED_VALUE_FLOAT ``t`` on the ground-station port), half-way and at its end (last
  sample), peak included, and the growth;
* the flight: final ``|p - pd|``, resends, rejection counters, wall time;
* with ``--compare`` (default), the same flight in one process through the wire's float32
  (``hytrack sim --quantize-wire``): a lockstep pair flies it bit for bit, so the final errors
  must be equal.

    .venv/bin/python benchmarks/soak.py                      # 600 s, about 20-30 min wall
    .venv/bin/python benchmarks/soak.py --duration 30        # a quick look

Exits non-zero if the flight fails, does not converge (final ``|p - pd|`` >= 0.01 m) or, with
``--compare``, differs from the in-process flight.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from link.codec import Codec
from link.udp import UdpEndpoint, free_base_port, free_port, wait_readable

CONVERGED_M = 0.01
"""The final position error [m] below which the flight counts as converged."""


@dataclass
class MemoryTrace:
    """VmRSS / VmHWM samples of one process [kB], with the simulated time of each [s]."""

    t_sim_s: list[float] = field(default_factory=list)
    rss_kb: list[int] = field(default_factory=list)
    hwm_kb: list[int] = field(default_factory=list)

    def summary(self) -> dict[str, float | int | None]:
        flying = [i for i, t in enumerate(self.t_sim_s) if t > 0.0]
        if not flying:
            return {"samples": 0}
        first, last = flying[0], flying[-1]
        half_t = self.t_sim_s[last] / 2
        mid = next(i for i in flying if self.t_sim_s[i] >= half_t)
        return {
            "samples": len(flying),
            "t_start_s": self.t_sim_s[first],
            "t_end_s": self.t_sim_s[last],
            "rss_start_mb": self.rss_kb[first] / 1024,
            "rss_mid_mb": self.rss_kb[mid] / 1024,
            "rss_end_mb": self.rss_kb[last] / 1024,
            "rss_growth_mb": (self.rss_kb[last] - self.rss_kb[first]) / 1024,
            "hwm_start_mb": self.hwm_kb[first] / 1024,
            "hwm_end_mb": self.hwm_kb[last] / 1024,
        }


class SimClock:
    """The flight's simulated time, from the controller's NAMED_VALUE_FLOAT ``t`` telemetry."""

    def __init__(self) -> None:
        self.endpoint = UdpEndpoint(port=free_port())
        self.codec = Codec(255, 190)
        self.t_s = 0.0

    @property
    def port(self) -> int:
        return self.endpoint.address[1]

    def wait(self, timeout_s: float) -> None:
        """Read telemetry for ``timeout_s`` [s]."""
        end = time.monotonic() + timeout_s
        while (left := end - time.monotonic()) > 0:
            if wait_readable([self.endpoint], left):
                for data, _ in self.endpoint.receive():
                    for msg in self.codec.parse(data):
                        if msg.get_type() == "NAMED_VALUE_FLOAT" and msg.name == "t":
                            self.t_s = max(self.t_s, float(msg.value))

    def close(self) -> None:
        self.endpoint.close()


def _status_kb(pid: int) -> tuple[int, int] | None:
    """``(VmRSS, VmHWM)`` [kB] of a live process, None once it is gone."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    values = dict(re.findall(r"^(VmRSS|VmHWM):\s+(\d+) kB", text, re.MULTILINE))
    if len(values) != 2:
        return None  # a zombie has no memory lines
    return int(values["VmRSS"]), int(values["VmHWM"])


def _kids(pid: int) -> list[tuple[int, list[bytes]]]:
    """``(pid, argv)`` of the children of ``pid``."""
    try:
        kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except FileNotFoundError:
        return []
    out = []
    for kid in map(int, kids):
        try:
            out.append((kid, Path(f"/proc/{kid}/cmdline").read_bytes().split(b"\0")))
        except FileNotFoundError:
            continue
    return out


def _children(pid: int) -> dict[str, int]:
    """The ``ctl`` and ``sitl`` children of the launcher, by subcommand, and their log
    processes (``ctl-log``, ``sitl-log``: ``logs.logsink``)."""
    out = {}
    for kid, argv in _kids(pid):
        try:  # forked by fly: fly's command line, named hytrack-ctl / hytrack-sitl
            comm = Path(f"/proc/{kid}/comm").read_text().strip()
        except OSError:
            continue
        for name in ("ctl", "sitl"):
            if comm == f"hytrack-{name}" or name.encode() in argv:
                out[name] = kid
                for grandchild, gargv in _kids(kid):
                    if b"logs.logspool" in gargv:
                        out[f"{name}-log"] = grandchild
    return out


def _report(run_dir: Path, name: str, who: str) -> dict:
    text = (run_dir / f"{name}.out").read_text()
    m = re.search(rf"^{who} report (\{{.*\}})$", text, re.MULTILINE)
    return json.loads(m.group(1)) if m else {}


def soak(run_dir: Path, duration_s: float, impair: str, sample_s: float) -> dict:
    clock = SimClock()
    cmd = [
        sys.executable, "-m", "hytrack.cli", "fly", "--duration", repr(duration_s),
        "--impair", impair, "--run-dir", str(run_dir), "--json", "--quiet",
        "--gcs-out-port", str(clock.port), "--base-port", str(free_base_port()),
    ]  # fmt: skip
    traces = {name: MemoryTrace() for name in ("ctl", "sitl", "ctl-log", "sitl-log")}
    start = time.monotonic()
    try:
        with subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        ) as proc:
            pids: dict[str, int] = {}
            while proc.poll() is None:
                pids.update(_children(proc.pid))
                for name, pid in pids.items():
                    sample = _status_kb(pid)
                    if sample is not None:
                        traces[name].t_sim_s.append(clock.t_s)
                        traces[name].rss_kb.append(sample[0])
                        traces[name].hwm_kb.append(sample[1])
                clock.wait(sample_s)
            stdout, stderr = proc.communicate()
    finally:
        clock.close()
    wall = time.monotonic() - start
    if proc.returncode != 0:
        raise SystemExit(f"soak: the flight failed (exit {proc.returncode}): {stderr.strip()}")
    summary = json.loads(stdout)
    return {
        "duration_s": duration_s,
        "impair": impair,
        "wall_s": wall,
        "position_error_m": summary["position_error_m"],
        "link_events": summary["link_events"],
        "memory": {name: trace.summary() for name, trace in traces.items()},
        "controller": _report(run_dir, "ctl", "controller"),
        "vehicle": _report(run_dir, "sitl", "vehicle"),
        "run_mcap_mb": (run_dir / "run.mcap").stat().st_size / 2**20,
    }


def in_process_final_error(duration_s: float, work: Path) -> float:
    cmd = [sys.executable, "-m", "hytrack.cli", "sim", "--duration", repr(duration_s),
           "--quantize-wire", "--log", str(work / "sim.mcap"), "--json", "--quiet"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise SystemExit(f"soak: the in-process flight failed: {proc.stderr.strip()}")
    return float(json.loads(proc.stdout)["position_error_m"]["final"])


def _print(result: dict, reference_m: float | None) -> None:
    err = result["position_error_m"]
    ctl, veh = result["controller"], result["vehicle"]
    print(f"soak: {result['duration_s']:g} s simulated, --impair {result['impair']}")
    print(f"  wall          {result['wall_s']:.1f} s; run.mcap {result['run_mcap_mb']:.1f} MB")
    print(f"  |p - pd|      final {err['final']:.4g} m, max {err['max']:.4g} m")
    if reference_m is not None:
        same = "equal" if reference_m == err["final"] else "DIFFERENT"
        print(f"  in-process    final {reference_m:.4g} m ({same}, sim --quantize-wire)")
    print(f"  vehicle       steps {veh.get('steps')}, resends {veh.get('resends')},"
          f" stale commands {veh.get('stale_commands')}")  # fmt: skip
    print(f"  controller    steps {ctl.get('steps')}, duplicate states"
          f" {ctl.get('duplicate_states')}, stale {ctl.get('stale_states')}")  # fmt: skip
    for who, report in (("vehicle", veh), ("controller", ctl)):
        nonzero = {k: v for k, v in report.get("rejections", {}).items() if v}
        print(f"  rejected by {who:<10} {nonzero}; impairment {report.get('link_impairment')}")
    print("  memory [MB]   process  RSS start  half-way    end  growth  peak VmHWM at end")
    for name, m in result["memory"].items():
        if not m["samples"]:
            print(f"                {name:<8} no samples in flight")
            continue
        print(
            f"                {name:<8} {m['rss_start_mb']:9.1f}  {m['rss_mid_mb']:8.1f}"
            f"  {m['rss_end_mb']:5.1f}  {m['rss_growth_mb']:+6.1f}  {m['hwm_end_mb']:8.1f}"
            f"   (t = {m['t_start_s']:.1f} .. {m['t_end_s']:.1f} s, {m['samples']} samples)"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=600.0, help="simulated seconds")
    parser.add_argument("--impair", default="loss=0.1,corrupt=0.1,seed=5", help="--impair spec")
    parser.add_argument("--sample-s", type=float, default=1.0, help="memory sampling period [s]")
    parser.add_argument("--no-compare", dest="compare", action="store_false",
                        help="skip the in-process reference flight")  # fmt: skip
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.add_argument("--keep", type=Path, help="keep the run folder here")
    args = parser.parse_args(argv)
    if not (args.duration > 0 and args.sample_s > 0):
        parser.error("--duration and --sample-s must be > 0")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        run_dir = args.keep or work / "soak"
        result = soak(run_dir, args.duration, args.impair, args.sample_s)
        reference = in_process_final_error(args.duration, work) if args.compare else None
    result["in_process_final_m"] = reference
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        _print(result, reference)
    final = result["position_error_m"]["final"]
    if not final < CONVERGED_M:
        print(f"soak: did not converge: final |p - pd| {final} m", file=sys.stderr)
        return 1
    if reference is not None and reference != final:
        print("soak: the pair and the in-process flight differ", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
