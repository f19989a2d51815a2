"""Exact rates of the tracker: ``omega0'`` and ``omega1*'`` against finite differences.

The derivatives are taken along the closed-loop vector field: vehicle eq. (2) with the
tracker's own command, ``q0' = 1/2 q0 ⊗ ν(omega0)`` and ``t' = 1``. At states sampled from a
closed-loop flight of the Section V scenario, the central difference (with Richardson
extrapolation) of ``omega0`` and ``omega1*`` along that field must match the analytic rates.

Each is checked for the paper's law and for the law with an estimate of what its model misses
(:mod:`tracking.estimator`: an unmodelled acceleration and angular acceleration, and
an adapted mass and inertia): its derivatives are exact along the model it believes, eq. (2)
with that mass and inertia and the estimate as an external force and torque.
"""

from __future__ import annotations

import numpy as np
import pytest

from base import quat
from base.loop import MeasuredState
from base.vec3 import E3
from plant.dynamics import derivative_wrench, pack, unpack
from plant.params import VehicleModel
from runtime.config import RunConfig, load
from runtime.sim import simulate
from tracking import estimator, law
from tracking.reference import evaluate as reference_at

ZERO = (0.0, 0.0, 0.0)
NONE = estimator.NO_ESTIMATE
"""No estimate: the paper's law."""
SOME = estimator.NO_ESTIMATE._replace(
    started=1.0, accel_w=(0.3, -0.2, 0.5), alpha_b=(0.4, -0.3, 0.2), mass_kg=1.8,
    inertia_factor_b=(0.8, 1.2, 1.1),
)  # fmt: skip
"""A constant estimate, and a mass and an inertia other than the vehicle's."""
ESTIMATES = pytest.mark.parametrize("est", [NONE, SOME], ids=["paper", "estimate"])


@pytest.fixture(scope="module")
def config() -> RunConfig:
    return load(None, duration_s=4.0, estimator="none")


def sampled_states(config: RunConfig) -> list[tuple[float, tuple, tuple, int]]:
    """``(t, x, q0, h)`` at a few instants of a closed-loop flight (transient and after)."""
    wanted = {1, 5, 13, 40, 125, 250, 500, 1000}
    out: list[tuple[float, tuple, tuple, int]] = []
    samples: dict[int, dict] = {}

    class Tap:
        def write(self, topic: str, t_ns: int, msg: dict) -> None:
            k = round(t_ns * 1e-9 * config.tracker.rate_hz)
            if k in wanted and topic in ("/vehicle/state", "/tracker"):
                samples.setdefault(k, {})[topic] = msg

        def write_log(self, *args: object, **kwargs: object) -> None:
            pass

    simulate(config, writer=Tap())  # type: ignore[arg-type]
    for k in sorted(samples):
        s, d = samples[k]["/vehicle/state"], samples[k]["/tracker"]
        x = pack(s["p_w_m"], s["v_w_m_s"], s["q_wb"], s["omega_b_rad_s"])
        out.append((s["t_s"], x, tuple(d["q0_wb"]), int(d["h"])))
    assert len(out) == len(wanted)
    return out


def gains_for(config: RunConfig, est: estimator.Estimate):
    """The tracker's gains with the estimate's mass and inertia (an on estimator's)."""
    on = config.tracker.gains._replace(estimator=1)
    return estimator.adapted(on, est) if est.started else config.tracker.gains


def law_at(config: RunConfig, t: float, x: tuple, q0: tuple, h: int, est=NONE):
    p, v, q, w = unpack(x)
    ref = reference_at(config.reference.kind, config.reference.coeffs(), t)
    gains = gains_for(config, est)
    state = MeasuredState(p, v, q, w)
    return law.evaluate(state, ref, q0, float(h), gains, est.accel_w, est.alpha_b)


def flow(config: RunConfig, t: float, x: tuple, q0: tuple, h: int, est=NONE):
    """``(x', q0')`` of the closed loop at this point, on the model the law believes."""
    terms, fb = law_at(config, t, x, q0, h, est)
    gains = gains_for(config, est)
    model = VehicleModel(gains.mass_kg, gains.J, gains.J_inv, gains.g)
    force = tuple(gains.mass_kg * a for a in est.accel_w)
    torque = tuple(np.array(gains.J) @ np.array(est.alpha_b))
    xdot = derivative_wrench(x, fb.thrust_n, fb.torque_b_nm, force, torque, model)
    return xdot, quat.derivative(q0, terms.omega0)


def directional_fd(config, t, x, q0, h, pick, eps, est=NONE):
    xdot, q0dot = flow(config, t, x, q0, h, est)

    def at(s: float) -> np.ndarray:
        xs = tuple(a + s * b for a, b in zip(x, xdot, strict=True))
        qs = tuple(a + s * b for a, b in zip(q0, q0dot, strict=True))
        return np.array(pick(*law_at(config, t + s, xs, qs, h, est)))

    d1 = (at(eps) - at(-eps)) / (2 * eps)
    d2 = (at(eps / 2) - at(-eps / 2)) / eps
    return (4 * d2 - d1) / 3  # Richardson: O(eps^4)


def relative_error(exact: np.ndarray, approx: np.ndarray) -> float:
    return float(np.linalg.norm(exact - approx) / max(np.linalg.norm(exact), 1e-3))


@ESTIMATES
def test_omega0_rate_is_exact(config: RunConfig, est: estimator.Estimate) -> None:
    worst = 0.0
    for t, x, q0, h in sampled_states(config):
        terms, _ = law_at(config, t, x, q0, h, est)
        fd = directional_fd(config, t, x, q0, h, lambda terms, fb: terms.omega0, 1e-4, est)
        worst = max(worst, relative_error(np.array(terms.omega0_d), fd))
    assert worst < 1e-6


@ESTIMATES
def test_omega1_star_rate_is_exact(config: RunConfig, est: estimator.Estimate) -> None:
    worst = 0.0
    for t, x, q0, h in sampled_states(config):
        _, fb = law_at(config, t, x, q0, h, est)
        fd = directional_fd(config, t, x, q0, h, lambda terms, fb: fb.omega1_star, 1e-4, est)
        worst = max(worst, relative_error(np.array(fb.omega1_star_d), fd))
    assert worst < 1e-6


@ESTIMATES
def test_thrust_direction_rates_are_exact(config: RunConfig, est: estimator.Estimate) -> None:
    for t, x, q0, h in sampled_states(config):
        terms, _ = law_at(config, t, x, q0, h, est)
        thr = terms.thrust
        fd1 = directional_fd(config, t, x, q0, h, lambda terms, fb: terms.thrust.r3, 1e-4, est)
        fd2 = directional_fd(config, t, x, q0, h, lambda terms, fb: terms.thrust.r3_d, 1e-4, est)
        assert relative_error(np.array(thr.r3_d), fd1) < 1e-6
        assert relative_error(np.array(thr.r3_dd), fd2) < 1e-6


@ESTIMATES
def test_omega1_rate_equals_u2_under_the_torque_law(
    config: RunConfig, est: estimator.Estimate
) -> None:
    """The input transformation of Section IV gives ``omega1' = u2`` exactly (with an
    estimate: on the model it believes, whose torque less ``J alpha_hat`` it inverts)."""
    for t, x, q0, h in sampled_states(config):
        _, fb = law_at(config, t, x, q0, h, est)
        fd = directional_fd(config, t, x, q0, h, lambda terms, fb: fb.omega1, 1e-4, est)
        assert relative_error(np.array(fb.u2), fd) < 1e-6


def test_omega0_has_no_third_component_and_R0_e3_is_the_thrust_direction(
    config: RunConfig,
) -> None:
    for t, x, q0, h in sampled_states(config):
        terms, _ = law_at(config, t, x, q0, h)
        assert abs(terms.omega0[2]) <= 1e-15 * max(1.0, np.linalg.norm(terms.omega0))
        assert abs(terms.omega0_d[2]) <= 1e-15 * max(1.0, np.linalg.norm(terms.omega0_d))
        np.testing.assert_allclose(quat.rotate(q0, E3), terms.thrust.r3, atol=1e-14)
