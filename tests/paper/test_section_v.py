"""Section V of the paper, reproduced by the in-process simulation.

Provenance: Casau et al., Section V: gains ``kp = 1, kv = 2, k = 2, Gamma = 20 I``, the ellipse
``f_d`` with ``nu0 = 0.9 rad/s``, ``p(0) = pd(0) + [1, 0, 1]``, ``v(0) = 0``, ``q(0) = -q0``,
``omega(0) = 0``, ``h(0) = 1``. The paper reports a jump at ``t = 0`` (``q1(0) = [-1, 0]`` lies
in the jump set), ``omega -> omega0`` much faster than ``p -> pd``, ``e3^T omega0 = 0`` and some
loss of height before convergence (Figs. 1-3). ``K`` and ``delta`` are ours
(:mod:`tracking.params`); the tolerances leave margin around the figures measured with
them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from base import quat
from base.vec3 import E3
from runtime.config import build, load
from runtime.sim import simulate
from tracking.core import Diagnostics


@dataclass
class Trace:
    t: list[float] = field(default_factory=list)
    d: list[Diagnostics] = field(default_factory=list)

    def __call__(self, k: int, t_s: float, diag: Diagnostics) -> None:
        self.t.append(t_s)
        self.d.append(diag)

    def series(self, name: str) -> np.ndarray:
        return np.array([getattr(d, name) for d in self.d])

    def settle_time(self, name: str, threshold: float) -> float:
        """Time after which ``name`` stays below ``threshold``."""
        x, t = self.series(name), np.array(self.t)
        above = np.nonzero(x >= threshold)[0]
        assert len(above) == 0 or above[-1] < len(x) - 1, f"{name} never settles"
        return 0.0 if len(above) == 0 else float(t[above[-1] + 1])


@pytest.fixture(scope="module")
def paper_run() -> Trace:
    trace = Trace()
    simulate(load(None, duration_s=20.0), on_step=trace)
    return trace


def test_starts_in_the_jump_set_and_jumps_once_at_t0(paper_run: Trace) -> None:
    first = paper_run.d[0]
    np.testing.assert_allclose(first.q1, (-1.0, 0.0, 0.0, 0.0), atol=1e-15)
    assert first.jumped and first.h_before == 1 and first.h == -1
    assert [t for t, d in zip(paper_run.t, paper_run.d, strict=True) if d.jumped] == [0.0]


def test_position_converges(paper_run: Trace) -> None:
    err = paper_run.series("position_error_m")
    assert err[0] == pytest.approx(np.sqrt(2.0))
    assert err[-1] < 1e-3
    assert paper_run.settle_time("position_error_m", 0.1) < 8.0
    assert paper_run.settle_time("position_error_m", 0.01) < 12.0


def test_angular_rate_converges_much_faster_than_position(paper_run: Trace) -> None:
    t_omega = paper_run.settle_time("omega_error_rad_s", 0.1)
    t_pos = paper_run.settle_time("position_error_m", 0.1)
    assert t_omega < 1.0
    assert t_omega < t_pos / 4
    assert paper_run.series("omega_error_rad_s")[-1] < 0.1


def test_e3_omega0_is_zero_and_R0_e3_is_the_thrust_direction(paper_run: Trace) -> None:
    for d in paper_run.d:
        assert abs(d.omega0_b[2]) <= 1e-14 * max(1.0, float(np.linalg.norm(d.omega0_b)))
        np.testing.assert_allclose(quat.rotate(d.q0_wb, E3), d.thrust_dir_w, atol=1e-13)


def test_loses_some_height_before_converging(paper_run: Trace) -> None:
    """Fig. 3: the vehicle dips below the reference plane on its way in."""
    drop = -np.array([d.p0_w[2] for d in paper_run.d])  # pd_z - p_z
    assert 0.02 < drop.max() < 1.0


def test_thrust_stays_positive(paper_run: Trace) -> None:
    thrust = paper_run.series("T0_n")
    m, g, K = 1.5, 9.81, 5.0
    assert thrust.min() >= m * (g - K)  # Assumption 2 with |u0_z| < K


def test_V2_does_not_increase_along_flows_at_a_high_rate() -> None:
    """Theorem 1: ``V2' = -W0 - omega1^T Gamma omega1 <= 0`` between jumps.

    Sampled at 250 Hz the loop departs from the continuous-time law; at 4 kHz it is close
    enough that ``V2`` decreases at every step after the jump at t = 0.
    """
    config = build(
        {"tracker": {"rate_hz": 4000.0}, "vehicle": {"physics_rate_hz": 8000.0}},
        duration_s=3.0,
    )
    trace = Trace()
    simulate(config, on_step=trace)
    V2 = trace.series("V2")
    jumped = trace.series("jumped")
    assert jumped[0] and not jumped[1:].any()
    rises = np.diff(V2)
    assert rises.max() <= 1e-9 * V2[0]
    assert V2[-1] < 1e-2 * V2[1]
