"""The paper's convergence in the sampled loop: the rates, float widths and delays users run.

Theorem 1 is proved for the continuous-time law; a controller samples the state and holds its
command. Provenance of the figures: ``benchmarks/bench_rates.py`` (the same flights, more
rates and starts) and the module notes of :mod:`tracking.sampled`. Measured on the
Section V start with the wire's float32 over 35-40 s: compensated, ``|omega - omega0|`` <=
0.008 rad/s and ``|p - pd|`` <= 7e-5 m at 250 Hz and at 100 Hz; plain, 0.12 rad/s at 250 Hz
(after 0.84 at 15-25 s) and a 5.3 rad/s limit cycle at 100 Hz. The tolerances leave about
twice those margins.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest
from test_global_convergence import hard_starts

from hytrack.batch import fly_batch, initial_state
from runtime.config import build, load
from runtime.sim import simulate
from tracking.core import Diagnostics


@dataclass
class Window:
    """Largest errors over ``[start_s, end]`` of a run (``simulate``'s step callback)."""

    start_s: float
    omega_max: float = 0.0
    position_max: float = 0.0
    omega_final: float = 0.0
    levels: list[int] = field(default_factory=list)

    def __call__(self, k: int, t_s: float, d: Diagnostics) -> None:
        self.levels.append(d.compensation_level)
        self.omega_final = d.omega_error_rad_s
        if t_s >= self.start_s:
            self.omega_max = max(self.omega_max, d.omega_error_rad_s)
            self.position_max = max(self.position_max, d.position_error_m)


def fly_section_v(rate_hz: float, compensation: str, start_s: float = 35.0) -> Window:
    window = Window(start_s)
    config = load(None, duration_s=40.0, rate_hz=rate_hz, compensation=compensation)
    simulate(config, quantize_wire=True, on_step=window)
    return window


@pytest.mark.parametrize("rate_hz", [250.0, 100.0])
def test_section_v_converges_in_omega_and_position_through_the_wire(rate_hz: float) -> None:
    """Over 35-40 s, ``|omega - omega0|`` < 0.015 rad/s and ``|p - pd|`` < 2e-4 m; at the end
    ``|omega - omega0|`` < 0.01 rad/s (Theorem 1's ``omega -> omega0``)."""
    w = fly_section_v(rate_hz, "predictive")
    assert w.omega_max < 0.015, w
    assert w.omega_final < 0.01, w
    assert w.position_max < 2e-4, w


@pytest.mark.parametrize(("rate_hz", "at_least"), [(250.0, 0.1), (100.0, 1.0)])
def test_the_plain_law_does_not_settle_where_the_compensated_one_does(
    rate_hz: float, at_least: float
) -> None:
    """So that the compensation cannot switch itself off unseen: the plain law, sampled and
    held, leaves ``|omega - omega0|`` above ``at_least`` late in the same flight."""
    plain = fly_section_v(rate_hz, "none", start_s=15.0)
    assert plain.omega_max > at_least, plain
    assert set(plain.levels) == {-2}
    compensated = fly_section_v(rate_hz, "predictive", start_s=15.0)
    assert compensated.omega_max < 0.05, compensated
    assert compensated.levels.count(0) > 0.99 * len(compensated.levels)


def test_hard_starts_at_100_hz_never_diverge_where_the_plain_law_survives() -> None:
    """At 100 Hz the hard starts ask for tens of rad/s: no compensated flight leaves the 20 m
    ball (or turns NaN) where the plain one stays in it; measured, none leaves it at all."""
    runs = {}
    for compensation in ("none", "predictive"):
        config = build(
            {"tracker": {"rate_hz": 100.0, "compensation": compensation}}, duration_s=20.0
        )
        x0s, h0s, _ = hard_starts(config)
        runs[compensation] = fly_batch(config, x0s, h0s, quantize_wire=True)
    worse = (runs["predictive"].escaped > 0) & (runs["none"].escaped == 0)
    assert not worse.any(), np.nonzero(worse)
    assert runs["predictive"].escaped.sum() == 0
    assert np.mean(runs["predictive"].position_error_m < 0.01) >= 0.95


def test_three_periods_of_latency_are_predicted_through() -> None:
    """12 ms from each state to its command at 250 Hz (a slow link): the plain law leaves the
    ball from most starts, the compensated one converges from all of them."""
    results = {}
    for compensation in ("none", "predictive"):
        config = build({"tracker": {"compensation": compensation}}, duration_s=30.0)
        x0s, h0s, _ = hard_starts(config, n_random=10)
        x0s = np.vstack([initial_state(config), x0s])
        h0s = np.concatenate([[1.0], h0s])
        results[compensation] = fly_batch(
            config, x0s, h0s, latency_s=0.012, quantize_wire=True, late_window_s=5.0
        )
    plain, compensated = results["none"], results["predictive"]
    assert plain.escaped.mean() > 0.5
    assert compensated.escaped.sum() == 0
    assert compensated.late_max_position_error_m.max() < 0.01
    assert compensated.late_max_omega_error_rad_s[0] < 0.05  # the Section V start
