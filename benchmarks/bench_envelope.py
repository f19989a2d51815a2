"""Flying inside a vehicle's envelope (issue 12): the paper's law and the envelope tuning.

For each vehicle (ideal actuators; thrust and per-axis torque limits; the ``iris`` quad-X with
its mixer and motors) and each tracker tuning (the paper's Section V gains; ``tracker.tuning =
"envelope"``, :data:`tracking.params.TUNINGS`: ``K = 7, coupling = 0.01, thrust_cut,
yaw_reanchor_rad = 0.05``; the same without the heading re-anchoring, ``env-no-ra``):

* the Section V start, ``--duration`` s in the in-process simulation: final ``|p - pd|``, the
  height lost below the reference, the jumps, the control periods whose command the actuators
  could not make as it was;
* ``--starts`` seeded hard starts (:func:`hytrack.batch.random_hard_starts`: 5 m off, 3 m/s,
  any attitude, 6 rad/s) with the batch kernels: how many end below 1 cm, how many leave a
  20 m ball around the reference, the median and worst distance reached.

    .venv/bin/python benchmarks/bench_envelope.py            # 200 starts x 60 s
    .venv/bin/python benchmarks/bench_envelope.py --quick    # 20 starts x 20 s
    .venv/bin/python benchmarks/bench_envelope.py --seed 7   # other hard starts
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field

import numpy as np

from hytrack.batch import fly_batch, random_hard_starts
from runtime.config import build
from runtime.sim import simulate
from tracking.core import Diagnostics

VEHICLES = {
    "ideal (default)": {},
    "30 N, [3, 3, 1] N m": {"max_thrust_n": 30.0, "max_torque_nm": [3.0, 3.0, 1.0]},
    "30 N, [1, 1, 0.5] N m": {"max_thrust_n": 30.0, "max_torque_nm": [1.0, 1.0, 0.5]},
    "iris quad-X": {"preset": "iris"},
}
TUNINGS = {
    "paper": {},
    "envelope": {"tuning": "envelope"},
    "env-no-ra": {"tuning": "envelope", "yaw_reanchor_rad": 0.0},
}


@dataclass
class Track:
    height_loss_m: float = 0.0
    final_m: float = 0.0
    jumps: int = 0
    levels: list[int] = field(default_factory=list)

    def __call__(self, k: int, t_s: float, d: Diagnostics) -> None:
        self.height_loss_m = max(self.height_loss_m, -d.p0_w[2])
        self.final_m = d.position_error_m
        self.jumps += d.jumped


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=200)
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--quick", action="store_true", help="20 starts x 20 s")
    parser.add_argument("--seed", type=int, default=20261214, help="of the hard starts")
    args = parser.parse_args()
    if args.quick:
        args.starts, args.duration = 20, 20.0
    print(
        f"hytrack envelope census: the Section V start and {args.starts} seeded hard starts,"
        f" {args.duration:g} s each, 250 Hz, compensation on; 'fell' = left a 20 m ball"
    )
    print(
        f"  {'vehicle':<22} {'tuning':<9} Section V: {'final':>9} {'height':>7} {'jumps':>5}"
        f" {'sat.':>5}   starts: {'< 1 cm':>6} {'fell':>5} {'dist p50':>8} {'max':>6}"
    )
    for vname, vehicle in VEHICLES.items():
        for tname, tuning in TUNINGS.items():
            started = time.perf_counter()
            config = build({"vehicle": vehicle, "tracker": tuning}, duration_s=args.duration)
            track = Track()
            try:
                result = simulate(config, on_step=track)
                sec5 = (
                    f"{track.final_m:9.2g} {track.height_loss_m:7.3g} {track.jumps:5d}"
                    f" {result.saturated_steps:5d}"
                )
            except Exception as exc:  # a simulation that blew up: say so, keep going
                sec5 = f"{type(exc).__name__:>29}"
            x0s, h0s = random_hard_starts(config, args.starts, seed=args.seed)
            r = fly_batch(config, x0s, h0s)
            ok = (r.position_error_m < 0.01) & (r.escaped == 0)
            print(
                f"  {vname:<22} {tname:<9}            {sec5}           {int(ok.sum()):>6d}"
                f" {int(r.escaped.sum()):>5d} {np.median(r.max_position_error_m):8.3g}"
                f" {r.max_position_error_m.max():6.3g}"
                f"   ({time.perf_counter() - started:.0f} s)"
            )


if __name__ == "__main__":
    main()
