"""Flying with a wrong model and a push: every controller, with and without the estimator.

The tracker believes a mass and an inertia (``tracker.model_mass_kg``,
``model_inertia_kg_m2``) other than the vehicle's, or the vehicle flies under a constant
force, a torque or gusts (``[disturbance]``). For each case, vehicle and controller, estimator
off (``tracker.estimator = "none"``, the law as printed) and on (``"observer"``,
:mod:`tracking.estimator`), with the batch kernels at 250 Hz through the wire's
float32:

* the Section V start: the largest ``|p - pd|`` [m] and ``|omega - omega0|`` [rad/s] over the
  last ``--late`` seconds of ``--duration``;
* ``--starts`` seeded hard starts (:func:`hytrack.batch.random_hard_starts`: 5 m off, 3 m/s,
  any attitude, 6 rad/s): how many end (over the same window) within 1 cm and 0.05 rad/s
  ("home"), and how many leave a 20 m ball around the reference ("out").

The controllers: the hybrid law with the paper's tuning and with the envelope tuning
(``tracker.tuning``), and the geometric baseline; on the ideal vehicle and on the ``iris``
quad-X (its mixer, 30 ms motors and torque limits; the paper's tuning falls there, so it
flies the envelope tuning and the geometric baseline).

    .venv/bin/python benchmarks/bench_robust.py                 # 200 starts x 40 s (~15 min)
    .venv/bin/python benchmarks/bench_robust.py --quick         # 20 starts x 20 s
    .venv/bin/python benchmarks/bench_robust.py --markdown      # the tables of docs/robustness.md
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from hytrack.batch import fly_batch, initial_state, random_hard_starts
from runtime.config import ModelError, build

GUSTS = {"force_w_n": [0.6, 0.0, 0.0], "gust_force_n": 0.3, "gust_torque_nm": 0.005, "seed": 3}
WIND_X, WIND_Y = {"force_w_n": [1.0, 0.0, 0.0]}, {"force_w_n": [0.0, 1.0, 0.0]}
CASES: dict[str, dict[str, Any]] = {
    "exact model": {},
    "mass x0.7 (a payload)": {"model": ModelError(mass=0.7)},
    "mass x1.3": {"model": ModelError(mass=1.3)},
    "inertia x0.7": {"model": ModelError(inertia=(0.7, 0.7, 0.7))},
    "inertia x1.3": {"model": ModelError(inertia=(1.3, 1.3, 1.3))},
    "mass x1.3, inertia x(0.7, 1.3, 0.7)": {"model": ModelError(1.3, (0.7, 1.3, 0.7))},
    "1 N wind, vertical part (0.8, 0, 0.6) N": {"disturbance": {"force_w_n": [0.8, 0.0, 0.6]}},
    "1.2 N up": {"disturbance": {"force_w_n": [0.0, 0.0, 1.2]}},
    "0.03 N m torque": {"disturbance": {"torque_b_nm": [0.03, 0.0, 0.0]}},
    "gusts 0.3 N, 0.005 N m over 0.6 N": {
        "disturbance": {
            "force_w_n": [0.6, 0.0, 0.0],
            "gust_force_n": 0.3,
            "gust_torque_nm": 0.005,
            "seed": 3,
        }
    },
    "mass x0.8, 1 N wind": {
        "model": ModelError(mass=0.8),
        "disturbance": {"force_w_n": [1.0, 0, 0]},
    },
    "mass x1.2, 1 N wind": {
        "model": ModelError(mass=1.2),
        "disturbance": {"force_w_n": [0, 1.0, 0]},
    },
}
VEHICLES: dict[str, tuple[dict[str, Any], dict[str, dict[str, Any]]]] = {
    "ideal": (
        {},
        {
            "hybrid, paper": {},
            "hybrid, envelope": {"tuning": "envelope"},
            "geometric": {"kind": "geometric"},
        },
    ),
    "iris": (
        {"preset": "iris"},
        {"hybrid, envelope": {"tuning": "envelope"}, "geometric": {"kind": "geometric"}},
    ),
}
ESTIMATORS = ("none", "observer")


@dataclass(frozen=True)
class Cell:
    late_p_m: float
    late_w_rad_s: float
    home: int
    out: int
    starts: int

    def text(self) -> str:
        sec5 = (
            "falls"
            if not np.isfinite(self.late_p_m) or self.late_p_m > 20
            else (f"{self.late_p_m:.2g} m, {self.late_w_rad_s:.2g} rad/s")
        )
        return f"{sec5}; {self.home}/{self.starts} home, {self.out} out"


def fly(vehicle: dict, tracker: dict, case: dict, args: argparse.Namespace) -> Cell:
    table: dict[str, Any] = {"vehicle": vehicle, "tracker": tracker}
    if "disturbance" in case:
        table["disturbance"] = case["disturbance"]
    config = build(table, duration_s=args.duration, model_error=case.get("model"))
    x0s, h0s = random_hard_starts(config, args.starts, seed=args.seed)
    x0s = np.vstack([initial_state(config), x0s])
    h0s = np.concatenate([[float(config.initial.h)], h0s])
    r = fly_batch(config, x0s, h0s, quantize_wire=True, late_window_s=args.late)
    lp, lw, esc = r.late_max_position_error_m, r.late_max_omega_error_rad_s, r.escaped
    home = (lp[1:] < 0.01) & (lw[1:] < 0.05) & (esc[1:] == 0)
    late_p = lp[0] if not esc[0] else float("inf")
    return Cell(float(late_p), float(lw[0]), int(home.sum()), int(esc[1:].sum()), args.starts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=200)
    parser.add_argument("--duration", type=float, default=40.0)
    parser.add_argument("--late", type=float, default=5.0, help="the window judged [s]")
    parser.add_argument("--seed", type=int, default=77, help="of the hard starts")
    parser.add_argument("--quick", action="store_true", help="20 starts x 20 s")
    parser.add_argument("--markdown", action="store_true", help="tables for the docs")
    parser.add_argument("--vehicle", choices=sorted(VEHICLES), action="append")
    args = parser.parse_args()
    if args.quick:
        args.starts, args.duration = 20, 20.0
    print(
        f"hytrack robustness census: Section V and {args.starts} hard starts (seed {args.seed}),"
        f" {args.duration:g} s, 250 Hz, the wire's float32; judged over the last {args.late:g} s:"
        " Section V's largest |p - pd|, |w - w0|; starts home (< 1 cm and < 0.05 rad/s) and out"
        " (left the 20 m ball)"
    )
    for vname in args.vehicle or list(VEHICLES):
        vehicle, controllers = VEHICLES[vname]
        columns = [(c, e) for c in controllers for e in ESTIMATORS]
        started = time.perf_counter()
        rows = {
            case: [fly(vehicle, {**controllers[c], "estimator": e}, spec, args) for c, e in columns]
            for case, spec in CASES.items()
        }
        print(f"\n{vname} vehicle ({time.perf_counter() - started:.0f} s)")
        if args.markdown:
            print("| case | " + " | ".join(f"{c}, estimator {e}" for c, e in columns) + " |")
            print("| --- |" + " --- |" * len(columns))
            for case, cells in rows.items():
                print(f"| {case} | " + " | ".join(cell.text() for cell in cells) + " |")
        else:
            for case, cells in rows.items():
                print(f"  {case}")
                for (c, e), cell in zip(columns, cells, strict=True):
                    print(f"    {c:<17} {e:<9} {cell.text()}")


if __name__ == "__main__":
    main()
