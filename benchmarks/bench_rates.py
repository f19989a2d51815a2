"""The paper's convergence in the sampled loop: rates, latency and model mismatch (issue 10).

For each case, the plain law (``tracker.compensation = "none"``) and the compensated one
(``"predictive"``, :mod:`tracking.sampled`) fly the Section V start and ``--starts``
seeded hard starts (:func:`hytrack.batch.random_hard_starts`) for ``--duration`` simulated
seconds with the batch kernels, state and command through the wire's float32 as in a lockstep
pair. Printed per case:

* Section V: final ``|omega - omega0|`` [rad/s] and ``|p - pd|`` [m], and their maxima over
  the last ``--window`` seconds;
* the hard starts: how many converge (final ``|omega - omega0|`` < 0.01 rad/s and ``|p - pd|``
  < 0.01 m), how many diverge (leave a 20 m ball around the reference, or NaN), the 90th
  percentile and the largest late-window ``|omega - omega0|`` of those that stay, and how
  many diverge with compensation where the plain law stays (the issue's "never worse").

Cases: controller rates 50, 100, 125, 200, 250, 500, 1000 Hz in lockstep (physics at 1 kHz);
at 250 Hz, latencies of 2, 5 and 10 ms between a state and its command (the prediction told
the latency exactly; the pair estimates it, :mod:`link.latency`); at
250 Hz, the tracker's model of the vehicle off by -20 % and +20 % in mass and in inertia.

The step cost, last: the controller's fused step
(:func:`tracking.flat.controller_step_into`) with and without compensation,
medians of repeated timings in the same run (the target: the compensated step within 2x of
the plain one).

    .venv/bin/python benchmarks/bench_rates.py             # all cases, 200 starts x 40 s
    .venv/bin/python benchmarks/bench_rates.py --quick     # 20 starts x 20 s, a smoke run
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
from bench_tracker import median_us

from hytrack.batch import BatchResult, fly_batch, initial_state, random_hard_starts
from runtime.config import RunConfig, build
from tracking.core import NO_COMMANDS_IN_FLIGHT, hover_wrench
from tracking.estimator import estimate_array
from tracking.flat import controller_step_into
from tracking.gains import gains_vector

CONVERGED_RAD_S = 0.01
CONVERGED_M = 0.01
RATES_HZ = (50.0, 100.0, 125.0, 200.0, 250.0, 500.0, 1000.0)
"""150 Hz has no whole number of microseconds per period (MAVLink ``time_usec``): 125 and 200."""
LATENCIES_S = (0.002, 0.005, 0.010)
MISMATCH = (("mass x0.8", 0.8, 1.0), ("mass x1.2", 1.2, 1.0), ("J x0.8", 1.0, 0.8),
            ("J x1.2", 1.0, 1.2))  # fmt: skip
"""``(label, tracker mass / vehicle mass, tracker inertia / vehicle inertia)``."""


@dataclasses.dataclass(frozen=True)
class Case:
    label: str
    rate_hz: float
    latency_s: float = 0.0
    mass_ratio: float = 1.0
    inertia_ratio: float = 1.0


def config_for(case: Case, compensation: str, duration_s: float) -> RunConfig:
    physics = 1000.0
    config = build(
        {"tracker": {"rate_hz": case.rate_hz, "compensation": compensation}},
        duration_s=duration_s,
        physics_rate_hz=physics,
    )
    if case.mass_ratio != 1.0 or case.inertia_ratio != 1.0:
        t = config.tracker
        J = tuple(tuple(case.inertia_ratio * x for x in row) for row in t.inertia_kg_m2)
        tracker = dataclasses.replace(t, mass_kg=case.mass_ratio * t.mass_kg, inertia_kg_m2=J)
        config = dataclasses.replace(config, tracker=tracker)
    return config


def fly(case: Case, compensation: str, starts: int, duration_s: float, window_s: float) -> dict:
    config = config_for(case, compensation, duration_s)
    x0s, h0s = random_hard_starts(config, starts)
    x0s = np.vstack([initial_state(config), x0s])
    h0s = np.concatenate([[float(config.initial.h)], h0s])
    r: BatchResult = fly_batch(
        config, x0s, h0s, latency_s=case.latency_s, quantize_wire=True, late_window_s=window_s
    )
    stays = r.escaped[1:] == 0
    converged = (r.omega_error_rad_s[1:] < CONVERGED_RAD_S) & (r.position_error_m[1:] < CONVERGED_M)
    late_w = r.late_max_omega_error_rad_s[1:][stays]
    return {
        "v_escaped": bool(r.escaped[0]),
        "v_w": r.omega_error_rad_s[0],
        "v_w_late": r.late_max_omega_error_rad_s[0],
        "v_p": r.position_error_m[0],
        "v_p_late": r.late_max_position_error_m[0],
        "converged": int(np.count_nonzero(converged & stays)),
        "escaped": r.escaped[1:] > 0,
        "w90": float(np.percentile(late_w, 90)) if len(late_w) else float("nan"),
        "wmax": float(late_w.max()) if len(late_w) else float("nan"),
    }


def _g(x: float) -> str:
    return f"{x:9.2g}"


def print_table(title: str, cases: list[Case], args: argparse.Namespace) -> None:
    w = args.window
    print(f"\n{title}")
    print(
        f"  {'case':<12} {'law':<11}  Section V: {'|w-w0|':>9} {f'late {w:g}s':>9}"
        f" {'|p-pd|':>9} {f'late {w:g}s':>9}   {args.starts} starts: converge diverge"
        f" {'late w p90':>10} {'max':>9}  worse"
    )
    for case in cases:
        started = time.perf_counter()
        runs = {c: fly(case, c, args.starts, args.duration, w) for c in ("none", "predictive")}
        for c, r in runs.items():
            worse = ""
            if c == "predictive":
                worse = str(int(np.count_nonzero(r["escaped"] & ~runs["none"]["escaped"])))
            sec5 = (
                "   diverged" + " " * 29
                if r["v_escaped"]
                else f"{_g(r['v_w'])} {_g(r['v_w_late'])} {_g(r['v_p'])} {_g(r['v_p_late'])}"
            )
            name = case.label if c == "none" else ""
            label = "plain" if c == "none" else "compensated"
            escaped = int(r["escaped"].sum())
            print(
                f"  {name:<12} {label:<11}  {sec5}   {r['converged']:>12d} {escaped:>7d}"
                f" {r['w90']:10.2g} {r['wmax']:9.2g}  {worse:>5}"
            )
        print(f"  {'':<12} ({time.perf_counter() - started:.1f} s)")


def step_cost() -> None:
    print("\ncontroller step (tracking.flat.controller_step_into, from Python), medians")
    times = {}
    for compensation in ("none", "predictive"):
        config = build({"tracker": {"compensation": compensation}})
        ic = config.initial
        args = (
            ic.p_w, ic.v_w, ic.q_wb, ic.omega_b, config.reference.kind,
            config.reference.coeffs(), 0.5, (1.0, 0.0, 0.0, 0.0), True, 1.0,
            gains_vector(config.tracker.gains), 1.0, 0.0, NO_COMMANDS_IN_FLIGHT,
            hover_wrench(config.tracker), estimate_array(), estimate_array(),
        )  # fmt: skip
        times[compensation] = median_us(lambda args=args: controller_step_into(*args), 3000, 7)
        print(f"  {compensation:<11} {times[compensation]:8.2f} us")
    ratio = times["predictive"] / times["none"]
    print(f"  ratio compensated / plain: {ratio:.2f} (target <= 2)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=200, help="hard starts (default 200)")
    parser.add_argument("--duration", type=float, default=40.0, help="simulated s (default 40)")
    parser.add_argument("--window", type=float, default=5.0, help="late window [s] (default 5)")
    parser.add_argument("--quick", action="store_true", help="20 starts x 20 s")
    args = parser.parse_args()
    if args.quick:
        args.starts, args.duration = 20, 20.0
    print(
        f"hytrack rate sweep: {args.starts} seeded hard starts + the Section V start,"
        f" {args.duration:g} s each, lockstep, state and command through the wire's float32;"
        f" late = max over the last {args.window:g} s; converge: final |w-w0| < 0.01 rad/s and"
        " |p-pd| < 0.01 m; diverge: left a 20 m ball (or NaN); worse: diverged compensated"
        " where the plain law stayed"
    )
    print_table("controller rate (lockstep)", [Case(f"{r:g} Hz", r) for r in RATES_HZ], args)
    print_table(
        "latency between state and command, 250 Hz",
        [Case(f"{1e3 * d:g} ms", 250.0, latency_s=d) for d in LATENCIES_S],
        args,
    )
    print_table(
        "the tracker's model off the vehicle's, 250 Hz",
        [Case(label, 250.0, mass_ratio=m, inertia_ratio=j) for label, m, j in MISMATCH],
        args,
    )
    step_cost()


if __name__ == "__main__":
    main()
