"""The estimate of what the model misses (tracking.estimator): its algebra, the values
it converges to, and the law without it bit for bit."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

from base.errors import ConfigError
from hytrack.batch import fly_batch, random_hard_starts
from runtime import sim
from runtime.config import build
from tracking import estimator
from tracking.estimator import NO_ESTIMATE, observer_gains

G = 9.81
AT_REST = {
    "scenario": "hover",
    "initial": {"p_offset": [0.0, 0.0, 0.0], "q": [1.0, 0.0, 0.0, 0.0], "omega": [0.0, 0.0, 0.0]},
}


@pytest.mark.parametrize("bandwidth", [2.0, 10.0, 40.0])
def test_the_gains_put_both_roots_of_the_error_dynamics_at_exp_minus_bandwidth_dt(
    bandwidth: float,
) -> None:
    dt = 0.004
    l1, l2 = observer_gains(bandwidth, dt)
    A = np.array([[1.0 - l1, 1.0 - l1], [-l2, 1.0 - l2]])
    roots = np.linalg.eigvals(A)
    np.testing.assert_allclose(roots, [math.exp(-bandwidth * dt)] * 2, rtol=1e-6)


def test_a_constant_push_is_estimated_as_the_error_dynamics_promise() -> None:
    """A vehicle level at hover thrust with a horizontal unmodelled acceleration ``a``: the
    estimate's error follows ``x_k = A x_{k-1}`` of the module notes exactly (the push is
    across the thrust axis, so none of it goes to the mass)."""
    gains = build({}).tracker.gains
    dt = gains.period_s
    a = (0.4, -0.25, 0.0)
    hover = (gains.mass_kg * G, 0.0, 0.0, 0.0)
    est = estimator.with_wrench(NO_ESTIMATE, hover, hover)
    v = np.zeros(3)
    q, w = (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    l1, l2 = observer_gains(gains.estimator_bandwidth_rad_s, dt)
    A = np.array([[1.0 - l1, 1.0 - l1], [-l2, 1.0 - l2]])
    est = estimator.update(
        est, 0.0, (0.0, 0.0, 0.0), tuple(v), q, w, gains
    )  # the first sample: a start
    est = estimator.with_wrench(est, hover, hover)
    x = np.array([0.0, dt * a[0]])  # (v - v_hat, dt (a - a_hat)) along x, a_hat = 0
    for k in range(1, 2000):
        v = v + dt * np.array(a)
        est = estimator.update(est, k * dt, (0.0, 0.0, 0.0), tuple(v), q, w, gains)
        est = estimator.with_wrench(est, hover, hover)
        x = A @ x
        assert est.accel_w[0] == pytest.approx(a[0] - x[1] / dt, abs=1e-12)
        assert est.accel_w[1] / a[1] == pytest.approx(est.accel_w[0] / a[0], abs=1e-12)
    assert est.accel_w == pytest.approx(a, abs=1e-12)  # converged: (1 + w t) e^(-w t)
    assert est.mass_kg == gains.mass_kg  # nothing along the thrust axis
    assert est.inertia_factor_b == (1.0, 1.0, 1.0) and est.alpha_b == (0.0, 0.0, 0.0)


def _hover(disturbance: dict, seconds: float = 30.0, **tracker: object) -> sim.SimResult:
    config = build({**AT_REST, "tracker": tracker, "disturbance": disturbance},
                   duration_s=seconds)  # fmt: skip
    return sim.simulate(config)


def test_a_constant_force_and_torque_are_estimated_and_leave_no_offset() -> None:
    """Hovering on the spot under a constant horizontal force and a torque: the estimates
    settle on ``f / m`` and ``J^-1 tau`` and the vehicle on the reference (the paper's law
    leaves 2.4 cm for this force: tests/unit/test_disturbance.py)."""
    f, tau = (0.3, -0.2, 0.0), (0.01, -0.02, 0.005)
    result = _hover({"force_w_n": list(f), "torque_b_nm": list(tau)})
    config = build(AT_REST)
    m, J = config.vehicle.mass_kg, np.array(config.vehicle.inertia_kg_m2)
    d = result.final_diagnostics
    assert d is not None and result.final_memory is not None
    np.testing.assert_allclose(d.accel_estimate_w, np.array(f) / m, rtol=0, atol=1e-6)
    # the torque's first moments also teach the inertia a little (its factor stays within
    # 0.1 %); at rest the estimate is what explains the vehicle under that inertia
    np.testing.assert_allclose(d.inertia_factor_b, [1.0, 1.0, 1.0], rtol=0, atol=1e-3)
    J_est = np.diag(np.sqrt(d.inertia_factor_b)) @ J @ np.diag(np.sqrt(d.inertia_factor_b))
    np.testing.assert_allclose(d.alpha_estimate_b, np.linalg.solve(J_est, tau), rtol=1e-6)
    assert d.position_error_m < 1e-5
    assert d.mass_estimate_kg == pytest.approx(m, rel=1e-4)


def test_a_vertical_push_is_a_lighter_vehicle() -> None:
    """In hover a push along the thrust axis cannot be told from a mass (module notes): it
    ends in the mass, ``m - f_z / g``, and the vehicle on the reference."""
    f_z = 0.9
    result = _hover({"force_w_n": [0.0, 0.0, f_z]}, seconds=60.0)
    d = result.final_diagnostics
    assert d is not None
    assert d.mass_estimate_kg == pytest.approx(1.5 - f_z / G, rel=1e-4)
    assert abs(d.accel_estimate_w[2]) < 1e-4
    assert d.position_error_m < 1e-5


@pytest.mark.parametrize("factor", [0.7, 1.3])
def test_a_wrong_mass_is_learned(factor: float) -> None:
    """The tracker's mass 30 % off the vehicle's: in hover the estimate finds the vehicle's."""
    result = _hover({}, seconds=30.0, model_mass_kg=1.5 * factor)
    d = result.final_diagnostics
    assert d is not None
    assert d.mass_estimate_kg == pytest.approx(1.5, rel=1e-4)
    assert d.position_error_m < 1e-5


def test_a_wrong_inertia_is_learned_where_the_flight_excites_it() -> None:
    """Section V with the tracker's roll and pitch inertia 30 % low: the transient's
    commanded accelerations teach the estimate the vehicle's inertia."""
    config = build({"tracker": {"model_inertia_kg_m2": [0.7 * 0.029125, 0.7 * 0.029125,
                                                        0.055225]}}, duration_s=20.0)  # fmt: skip
    d = sim.simulate(config).final_diagnostics
    assert d is not None
    np.testing.assert_allclose(d.inertia_factor_b[:2], [1 / 0.7, 1 / 0.7], rtol=0.05)
    assert d.omega_error_rad_s < 0.02


def test_without_an_estimator_the_estimates_stay_zero() -> None:
    result = _hover({"force_w_n": [0.3, 0.0, 0.0]}, seconds=2.0, estimator="none")
    d = result.final_diagnostics
    assert d is not None
    assert d.accel_estimate_w == (0.0, 0.0, 0.0) and d.alpha_estimate_b == (0.0, 0.0, 0.0)
    assert d.mass_estimate_kg == 1.5 and d.inertia_factor_b == (1.0, 1.0, 1.0)


# Digests of the step records (their first 88 floats: the record before the estimator's fields)
# and of batch end states, measured on the commit before the estimator existed
# (5f61c24). With tracker.estimator = "none" the flights must be those, bit for bit.
WITHOUT_ESTIMATOR = {
    "paper": ({}, 20.0, "47017e49ee727f69"),
    "iris": (
        {"vehicle": {"preset": "iris"}, "tracker": {"tuning": "envelope"}},
        10.0,
        "de268896e6c17746",
    ),
    "geometric": ({"tracker": {"kind": "geometric"}}, 10.0, "40288376441942a9"),
    "wind": (
        {"disturbance": {"force_w_n": [0.3, 0.2, 0.1], "gust_force_n": 0.2, "seed": 4}},
        10.0,
        "b76f44dc0b19920e",
    ),
}


def _without(conf: dict, seconds: float) -> object:
    return build({**conf, "tracker": {**conf.get("tracker", {}), "estimator": "none"}},
                 duration_s=seconds)  # fmt: skip


@pytest.mark.parametrize("name", sorted(WITHOUT_ESTIMATOR))
def test_estimator_none_flies_the_law_without_it_bit_for_bit(name: str) -> None:
    conf, seconds, digest = WITHOUT_ESTIMATOR[name]
    h = hashlib.sha256()
    sim.simulate(_without(conf, seconds), quantize_wire=True,  # type: ignore[arg-type]
                 on_record=lambda k, t, rec: h.update(np.array(rec[:88]).tobytes()))  # fmt: skip
    assert h.hexdigest()[:16] == digest


@pytest.mark.parametrize(
    ("conf", "seconds", "latency_s", "digest"),
    [({}, 10.0, 0.0, "fcc42208d863da44"),
     ({"vehicle": {"preset": "iris"}, "tracker": {"tuning": "envelope"}}, 5.0, 0.006,
      "4d1498c6d90310ad")],
    ids=["lockstep", "iris-latency"],
)  # fmt: skip
def test_estimator_none_batch_flights_bit_for_bit(
    conf: dict, seconds: float, latency_s: float, digest: str
) -> None:
    config = _without(conf, seconds)
    x0s, h0s = random_hard_starts(config, 20, 5)  # type: ignore[arg-type]
    r = fly_batch(config, x0s, h0s, quantize_wire=True, latency_s=latency_s, workers=1)  # type: ignore[arg-type]
    assert hashlib.sha256(r.final_state.tobytes()).hexdigest()[:16] == digest


def test_the_estimate_is_bounded_so_that_assumption_2_holds() -> None:
    """``K + a_up + max |pd''_z| < g`` with the failsafe's margin: refused otherwise, naming
    the parameter; without an estimator the bound does not apply."""
    with pytest.raises(ConfigError, match=r"tracker\.estimator_max_lift_m_s2"):
        build({"tracker": {"K": 7.0, "estimator_max_lift_m_s2": 3.0}})
    build({"tracker": {"K": 7.0, "estimator": "none"}})
    with pytest.raises(ConfigError, match=r"tracker\.estimator"):
        build({"tracker": {"estimator": "kalman"}})
    for key in ("estimator_bandwidth_rad_s", "estimator_rate_bandwidth_rad_s",
                "estimator_max_accel_m_s2", "estimator_max_alpha_rad_s2"):  # fmt: skip
        with pytest.raises(ConfigError, match=rf"tracker\.{key}"):
            build({"tracker": {key: 0.0}})
    with pytest.raises(ConfigError, match=r"tracker\.model_mass_kg"):
        build({"tracker": {"model_mass_kg": -1.0}})
    with pytest.raises(ConfigError, match=r"tracker\.model_inertia_kg_m2"):
        build({"tracker": {"model_inertia_kg_m2": [0.03, -0.03, 0.05]}})


def test_the_model_apart_from_the_truth() -> None:
    """``model_mass_kg`` and ``model_inertia_kg_m2`` are the tracker's; the vehicle keeps
    its own; the resolved configuration reloads to the same tracker."""
    config = build({"tracker": {"model_mass_kg": 1.2, "model_inertia_kg_m2": [0.02, 0.03, 0.05]}})
    assert config.tracker.mass_kg == 1.2 and config.vehicle.mass_kg == 1.5
    assert config.tracker.inertia_kg_m2 == ((0.02, 0.0, 0.0), (0.0, 0.03, 0.0), (0.0, 0.0, 0.05))
    assert config.vehicle.inertia_kg_m2[0][0] == 0.029125
    assert build({"tracker": config.tracker.to_dict()}).tracker == config.tracker
    plain = build({})
    assert plain.tracker.mass_kg == plain.vehicle.mass_kg and "model_mass_kg" not in (
        plain.tracker.to_dict()
    )
