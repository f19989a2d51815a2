"""Speed of the tracker, the in-process simulation and batch flights (issue: tracker core).

Prints medians of repeated runs and ratios against a baseline measured in the same run (a
plain-Python RK4 step of the 13-state model, eq. 2), since the machines here are shared.

    .venv/bin/python benchmarks/bench_tracker.py            # full figures
    .venv/bin/python benchmarks/bench_tracker.py --quick    # a smoke run (seconds)

Targets on 2-core machines: tracker step <= 40 us median; in-process run >= 60x real time at
250 Hz control / 1 kHz physics; 1000 initial conditions x 20 s in under a minute.
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from base.loop import ReferenceSample, VehicleState
from hytrack.batch import fly_batch, initial_state
from logs.writer import TelemetryWriter, run_metadata
from plant.integrate import propagate, rk4_step
from runtime.config import load
from runtime.sim import simulate
from tracking import law
from tracking.core import control, initial_memory, step
from tracking.reference import evaluate as reference_at


def median_us(fn: Callable[[], object], calls: int, repeats: int) -> float:
    """Median over ``repeats`` of the mean time per call of ``fn`` [us]."""
    fn()
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        samples.append((time.perf_counter() - start) / calls * 1e6)
    return statistics.median(samples)


def plain_python_rk4(
    x: list[float], T: float, M: tuple[float, float, float], dt: float
) -> list[float]:
    """Baseline: eq. (2) and one RK4 step in plain Python floats (diagonal inertia)."""
    m, g, J = 1.5, 9.81, (0.029125, 0.029125, 0.055225)

    def f(s: list[float]) -> list[float]:
        _, _, _, vx, vy, vz, e, a, b, c, wx, wy, wz = s
        r13 = 2 * (a * c + e * b)
        r23 = 2 * (b * c - e * a)
        r33 = 1 - 2 * (a * a + b * b)
        return [
            vx, vy, vz,
            r13 * T / m, r23 * T / m, r33 * T / m - g,
            -0.5 * (a * wx + b * wy + c * wz),
            0.5 * (e * wx + b * wz - c * wy),
            0.5 * (e * wy + c * wx - a * wz),
            0.5 * (e * wz + a * wy - b * wx),
            (M[0] - (J[2] - J[1]) * wy * wz) / J[0],
            (M[1] - (J[0] - J[2]) * wz * wx) / J[1],
            (M[2] - (J[1] - J[0]) * wx * wy) / J[2],
        ]  # fmt: skip

    k1 = f(x)
    k2 = f([a + 0.5 * dt * b for a, b in zip(x, k1, strict=True)])
    k3 = f([a + 0.5 * dt * b for a, b in zip(x, k2, strict=True)])
    k4 = f([a + dt * b for a, b in zip(x, k3, strict=True)])
    out = [
        a + dt / 6 * (b + 2 * c + 2 * d + e)
        for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True)
    ]
    n = math.sqrt(sum(q * q for q in out[6:10]))
    out[6:10] = [q / n for q in out[6:10]]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes, for a smoke run")
    args = parser.parse_args()
    calls, repeats = (500, 3) if args.quick else (5000, 7)
    sim_repeats = 1 if args.quick else 3
    duration = 2.0 if args.quick else 20.0
    n_batch = 20 if args.quick else 1000

    config = load(None, duration_s=duration)
    ic = config.initial
    x0 = list(ic.p_w) + list(ic.v_w) + list(ic.q_wb) + list(ic.omega_b)
    model = config.vehicle.model()
    ref = ReferenceSample(*reference_at(config.reference.kind, config.reference.coeffs(), 0.5))
    state = VehicleState(ic.p_w, ic.v_w, ic.q_wb, ic.omega_b)
    _, memory, _ = step(state, ref, initial_memory(), config.tracker)
    gains = config.tracker.gains
    M = (0.01, -0.02, 0.003)

    baseline = median_us(lambda: plain_python_rk4(x0, 15.0, M, 1e-3), calls, repeats)
    tracker_us = median_us(lambda: step(state, ref, memory, config.tracker), calls, repeats)
    traj = config.reference
    control_us = median_us(
        lambda: control(state, 0.5, traj, memory, config.tracker), calls, repeats
    )
    kernel_us = median_us(
        lambda: law.step(
            ic.p_w,
            ic.v_w,
            ic.q_wb,
            ic.omega_b,
            ref.p_w,
            ref.v_w,
            ref.a_w,
            ref.jerk_w,
            ref.snap_w,
            memory.q0_wb,
            True,
            1.0,
            gains,
            (0.0, 0.0, 0.0),
            (0.0, 0.0, 0.0),
        ),
        calls,
        repeats,
    )
    x0t = tuple(x0)
    rk4_call_us = median_us(lambda: rk4_step(x0t, 15.0, M, model, 1e-3), calls, repeats)
    rk4_inner_us = median_us(lambda: propagate(x0t, 15.0, M, model, 1e-3, 1000), 20, repeats) / 1000

    def run(log: bool) -> float:
        start = time.perf_counter()
        if log:
            with tempfile.TemporaryDirectory() as d:
                path = Path(d) / "bench.mcap"
                with TelemetryWriter(
                    path, metadata=run_metadata(config.to_dict()), config_toml=config.to_toml()
                ) as writer:
                    simulate(config, writer=writer)
        else:
            simulate(config)
        return duration / (time.perf_counter() - start)

    run(False)
    rtf_nolog = statistics.median(run(False) for _ in range(sim_repeats))
    rtf_log = statistics.median(run(True) for _ in range(sim_repeats))

    rng = np.random.default_rng(1)
    x0s = np.repeat(initial_state(config)[None, :], n_batch, axis=0)
    x0s[:, 0:3] += rng.uniform(-3, 3, (n_batch, 3))
    q = rng.normal(size=(n_batch, 4))
    x0s[:, 6:10] = q / np.linalg.norm(q, axis=1, keepdims=True)
    h0s = np.ones(n_batch)
    fly_batch(config, x0s[:2], h0s[:2])  # compile
    batch_times = []
    for _ in range(1 if args.quick else 3):
        start = time.perf_counter()
        fly_batch(config, x0s, h0s)
        batch_times.append(time.perf_counter() - start)
    batch_s = statistics.median(batch_times)
    steps = n_batch * (config.n_steps + 1)

    print(f"hytrack benchmark ({'quick' if args.quick else 'full'}), medians of repeated runs")
    print(f"  baseline: plain-Python RK4 step (eq. 2)       {baseline:8.2f} us")
    print(
        f"  tracker step, tracking.step                   {tracker_us:8.2f} us"
        f"   ({tracker_us / baseline:.2f}x baseline; target <= 40 us)"
    )
    print(
        f"  ... compensated, tracking.control             {control_us:8.2f} us"
        f"   ({control_us / tracker_us:.2f}x the plain step; target <= 2x)"
    )
    print(
        f"  tracker kernel law.step called from Python    {kernel_us:8.2f} us"
        f"   ({kernel_us / baseline:.2f}x baseline)"
    )
    print(
        f"  RK4 step called from Python                   {rk4_call_us:8.2f} us"
        f"   ({baseline / rk4_call_us:.1f}x faster than baseline)"
    )
    print(
        f"  RK4 step inside propagate (compiled loop)     {rk4_inner_us:8.3f} us"
        f"   ({baseline / rk4_inner_us:.0f}x faster than baseline)"
    )
    print(
        f"  in-process sim, paper {duration:g} s, no log         {rtf_nolog:8.1f} x real time"
        "   (target >= 60x)"
    )
    print(f"  in-process sim, paper {duration:g} s, MCAP log       {rtf_log:8.1f} x real time")
    print(
        f"  batch: {n_batch} flights x {duration:g} s                {batch_s:8.2f} s"
        f"   ({batch_s / steps * 1e6:.2f} us per vehicle-step; target < 60 s for 1000 x 20 s)"
    )


if __name__ == "__main__":
    main()
