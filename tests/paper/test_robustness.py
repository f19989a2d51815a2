"""Theorem 1 with a model that is not the vehicle: the estimator's census.

The paper proves convergence for the exact model of eq. (2) (Section III leaves out external
forces and torques). Here the tracker's mass and inertia are off the vehicle's, or the
vehicle is pushed, and the claims are checked where users fly (250 Hz, the wire's float32,
the batch kernels of ``hytrack sweep``), from the Section V start and from seeded hard starts
(5 m off, 3 m/s, any attitude, 6 rad/s; ``hytrack.batch.random_hard_starts``). What is proved
of the estimator and what only measured: ``tracking/estimator.py``. The full table,
every controller with the estimator on and off: ``benchmarks/bench_robust.py``.

Bars (issue 20): the Section V flight over 35-40 s within 5 mm and 0.05 rad/s; at least 97 %
of the hard starts within 1 cm and 0.05 rad/s over the same window; none leaves a 20 m ball.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from hytrack.batch import fly_batch, initial_state, random_hard_starts
from runtime.config import ModelError, build

STARTS = 40
SEED = 77
"""Hard starts per case and their seed (``benchmarks/bench_robust.py`` flies 200)."""


def census(table: dict[str, Any], model: ModelError | None = None) -> tuple[float, float, int, int]:
    """``(late |p - pd|, late |w - w0|)`` of Section V over 35-40 s, and of :data:`STARTS`
    hard starts how many end home (1 cm, 0.05 rad/s) and how many leave the 20 m ball."""
    config = build(table, duration_s=40.0, model_error=model)
    x0s, h0s = random_hard_starts(config, STARTS, seed=SEED)
    x0s = np.vstack([initial_state(config), x0s])
    h0s = np.concatenate([[float(config.initial.h)], h0s])
    r = fly_batch(config, x0s, h0s, quantize_wire=True, late_window_s=5.0)
    lp, lw, out = r.late_max_position_error_m, r.late_max_omega_error_rad_s, r.escaped
    assert not out[0]
    home = (lp[1:] < 0.01) & (lw[1:] < 0.05) & (out[1:] == 0)
    return float(lp[0]), float(lw[0]), int(home.sum()), int(out[1:].sum())


@pytest.mark.parametrize(
    ("table", "model"),
    [
        ({}, ModelError(mass=0.7)),
        ({}, ModelError(mass=1.3)),
        ({}, ModelError(1.3, (0.7, 1.3, 0.7))),
        ({}, ModelError(0.7, (1.3, 0.7, 1.3))),
        ({"disturbance": {"force_w_n": [0.0, 0.0, 1.2]}}, None),
        ({"disturbance": {"force_w_n": [0.8, -0.8, 0.3]}}, None),
        ({"disturbance": {"torque_b_nm": [0.02, -0.02, 0.01]}}, None),
    ],
    ids=["mass x0.7", "mass x1.3", "mass x1.3 inertia mixed", "mass x0.7 inertia mixed",
         "1.2 N up", "1.2 N aslant", "0.03 N m"],
)  # fmt: skip
def test_a_wrong_model_or_a_push_still_converges(table: dict, model: ModelError | None) -> None:
    """Start 23 of these 40, with the inertia wrong differently on each axis, is spun past
    300 rad/s by the paper's tuning in its first 0.2 s; the gyroscopic term of the wrong
    inertia there is thousands of rad/s^2, and it diverged at 250 Hz while the estimate of
    the angular acceleration was bounded at 50 rad/s^2 (now 5000: the estimator's notes)."""
    late_p, late_w, home, out = census(table, model)
    assert late_p < 5e-3 and late_w < 0.05
    assert home >= 0.97 * STARTS and out == 0


def test_the_paper_law_alone_does_not() -> None:
    """The same law without the estimate (``tracker.estimator = "none"``), mass 30 % low: a
    metre-scale offset and starts lost, where the estimator brings every one home."""
    late_p, _, home, out = census({"tracker": {"estimator": "none"}}, ModelError(mass=0.7))
    assert late_p > 1.0 and home == 0 and out > 0.2 * STARTS


def test_gusts_over_a_mean_wind_stay_within_3_cm() -> None:
    gusts = {"force_w_n": [0.6, 0.0, 0.0], "gust_force_n": 0.3, "gust_torque_nm": 0.005, "seed": 3}
    late_p, _, _, out = census({"disturbance": gusts})
    assert late_p < 0.03 and out == 0


@pytest.mark.parametrize("mass", [0.8, 1.2])
def test_the_iris_in_wind_with_a_wrong_mass(mass: float) -> None:
    """The quad-X with its mixer, 30 ms motors and torque limits, flying its default (the
    envelope tuning): the Section V start within 1 cm by 40 s, 95 % of the starts home, at
    most one of 40 out."""
    table = {"vehicle": {"preset": "iris"}, "disturbance": {"force_w_n": [0.7, 0.7, 0.0]}}
    late_p, _, home, out = census(table, ModelError(mass=mass))
    assert late_p < 0.01
    assert home >= 0.95 * STARTS and out <= 1
