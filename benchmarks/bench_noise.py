"""Flying with noisy sensors: what the vehicle really does, calm, with a wrong model and pushed.

The vehicle measures its state with the noise of ``--noise`` (by default the issue's: a
centimetre, 2 cm/s, 5 mrad, 0.01 rad/s); the configuration fills in the state filter from it
(docs/noise.md). Each case flies the Section V start for ``--duration`` seconds with the batch
kernels at 250 Hz through the wire's float32, once per noise seed, and is judged on the true
state (``late_window_s``, the last ``--late`` seconds): the largest ``|p - pd|``, the body
rate's and the commanded torque's root mean squares, as the median over the seeds and the
worst seed in brackets. The first row flies without noise, for scale.

``--tracker KEY=VALUE`` (repeatable) sets ``[tracker]`` keys for every case: an A/B of a
filter setting is two runs of this script.

    .venv/bin/python benchmarks/bench_noise.py                  # 4 seeds x 40 s (a few seconds)
    .venv/bin/python benchmarks/bench_noise.py --seeds 12       # the spread over seeds
    .venv/bin/python benchmarks/bench_noise.py --tracker filter_process_jerk_m_s3=0.5
    .venv/bin/python benchmarks/bench_noise.py --markdown       # the tables of docs/noise.md
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from hytrack.batch import fly_batch, initial_state
from runtime.config import ModelError, build

NOISE = {"position_m": 0.01, "velocity_m_s": 0.02, "attitude_rad": 0.005, "rate_rad_s": 0.01}
"""The measurement noise flown unless ``--noise`` says otherwise."""

CASES: dict[str, dict[str, Any]] = {
    "no noise": {"noise": False},
    "noise": {},
    "inertia x0.7": {"model": ModelError(inertia=(0.7, 0.7, 0.7))},
    "inertia x1.3": {"model": ModelError(inertia=(1.3, 1.3, 1.3))},
    "mass x0.7": {"model": ModelError(mass=0.7)},
    "mass x0.8": {"model": ModelError(mass=0.8)},
    "mass x1.3": {"model": ModelError(mass=1.3)},
    "mass x0.7, inertia x(1.3, 0.7, 1.3)": {"model": ModelError(0.7, (1.3, 0.7, 1.3))},
    "wind (0.8, -0.5, 0) N": {"disturbance": {"force_w_n": [0.8, -0.5, 0.0]}},
    "wind (0.8, -0.5, 0.3) N": {"disturbance": {"force_w_n": [0.8, -0.5, 0.3]}},
    "gusts 0.3 N, period 5 s": {"disturbance": {"gust_force_n": 0.3, "gust_period_s": 5.0}},
    "gusts 0.3 N, period 2 s": {"disturbance": {"gust_force_n": 0.3, "gust_period_s": 2.0}},
}


def _value(text: str) -> Any:
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text, text)


def _pairs(items: list[str], what: str) -> dict[str, Any]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"{what}: {item!r} is not KEY=VALUE")
        out[key.strip()] = _value(value.strip())
    return out


def fly(case: dict[str, Any], args: argparse.Namespace) -> tuple[np.ndarray, ...]:
    """The case's true late figures per seed: ``|p - pd|`` max [m], rate rms, torque rms."""
    table: dict[str, Any] = {"tracker": dict(args.tracker_table)}
    if case.get("noise", True):
        table["noise"] = args.noise_table
    if "disturbance" in case:
        table["disturbance"] = case["disturbance"]
    config = build(
        table, duration_s=args.duration, model_error=case.get("model"), vehicle_preset=args.vehicle
    )
    seeds = np.arange(1.0, 1.0 + args.seeds)
    x0 = np.repeat(initial_state(config)[None], len(seeds), axis=0)
    h0 = np.full(len(seeds), float(config.initial.h))
    r = fly_batch(config, x0, h0, quantize_wire=True, late_window_s=args.late, noise_seeds=seeds)
    return r.late_max_position_error_m, r.late_rate_rms_rad_s, r.late_torque_rms_nm


def _cell(values: np.ndarray, scale: float, fmt: str) -> str:
    return f"{format(scale * np.median(values), fmt)} ({format(scale * values.max(), fmt)})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=4, help="noise seeds 1..N per case")
    parser.add_argument("--duration", type=float, default=40.0)
    parser.add_argument("--late", type=float, default=10.0, help="the window judged [s]")
    parser.add_argument("--vehicle", default=None, help="a vehicle preset (e.g. iris)")
    parser.add_argument(
        "--noise", action="append", default=[], metavar="KEY=VALUE",
        help="[noise] keys (position_m, velocity_m_s, attitude_rad, rate_rad_s)",
    )  # fmt: skip
    parser.add_argument("--tracker", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--case", action="append", choices=sorted(CASES), help="only these")
    parser.add_argument("--markdown", action="store_true", help="a table for the docs")
    args = parser.parse_args()
    args.noise_table = {**NOISE, **_pairs(args.noise, "--noise")}
    args.tracker_table = _pairs(args.tracker, "--tracker")
    noise = ", ".join(f"{k} {v:g}" for k, v in args.noise_table.items())
    print(
        f"hytrack under noise ({noise}): Section V, {args.duration:g} s, 250 Hz, the wire's"
        f" float32, vehicle {args.vehicle or 'ideal'}, tracker {args.tracker_table or 'default'};"
        f" true figures over the last {args.late:g} s, median of {args.seeds} seeds (worst)"
    )
    started = time.perf_counter()
    if args.markdown:
        print("| case | true `|p - pd|` max | true body rate, rms | commanded torque, rms |")
        print("| --- | --- | --- | --- |")
    for name in args.case or list(CASES):
        p, rate, torque = fly(CASES[name], args)
        cells = (_cell(p, 1e3, ".1f") + " mm", _cell(rate, 1.0, ".3f"), _cell(torque, 1.0, ".3f"))
        if args.markdown:
            print(f"| {name} | {cells[0]} | {cells[1]} rad/s | {cells[2]} N m |")
        else:
            print(f"  {name:<38} {cells[0]:<18} rate {cells[1]:<16} torque {cells[2]}")
    print(f"({time.perf_counter() - started:.0f} s)")


if __name__ == "__main__":
    main()
