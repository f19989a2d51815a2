"""The sampled-data compensation (tracking.sampled): its prediction and its choices."""

from __future__ import annotations

import itertools
import random
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from test_wire_fast import random_state

from base.loop import Command, MeasuredState, ReferenceSample
from hytrack.cli import COMPENSATION_CHOICES
from plant.dynamics import derivative, pack
from plant.integrate import propagate
from runtime.config import build
from tracking import law, sampled
from tracking.core import (
    NO_COMMANDS_IN_FLIGHT,
    SentCommand,
    control,
    in_flight_table,
    initial_memory,
    step,
)
from tracking.estimator import NO_ESTIMATE
from tracking.params import COMPENSATIONS
from tracking.reference import evaluate

CONFIG = build({})
GAINS = CONFIG.tracker.gains
MODEL = sampled.tracker_model(GAINS)
DT = CONFIG.vehicle.physics_dt_s


def some_state(seed: int, rate: float = 6.0) -> tuple[float, ...]:
    s = random_state(random.Random(seed), 3.0, 2.0, rate)
    return pack(s.p_w, s.v_w, s.q_wb, s.omega_b)


def test_the_tracker_model_is_the_vehicle_model() -> None:
    """The prediction integrates the very eq. (2) the vehicle does (same m, J, J^-1, g)."""
    assert CONFIG.vehicle.model() == MODEL


def test_prediction_over_half_a_period_is_the_vehicles_integration_bit_for_bit() -> None:
    x = some_state(1)
    torque = (0.3, -0.2, 0.05)
    half = 0.5 * GAINS.period_s  # 2 ms at 250 Hz: two physics steps of 1 ms
    got = sampled.hold(x, 16.0, torque, half, MODEL, GAINS.prediction_step_s, sampled.NO_PUSH)
    assert got == propagate(x, 16.0, torque, MODEL, DT, 2)


NO_MOTORS = (0.0, 0.0, 0.0, 0.0)
"""The motors' wrench where none is modelled (ideal actuators: ``tau = 0``)."""


def test_prediction_through_commands_in_flight_is_the_vehicles_integration() -> None:
    """Commands switching on the physics grid: the same steps as the vehicle (to rounding:
    a segment's length is a difference of times, ``3.002 - 3.0`` is not ``0.002``)."""
    x = some_state(2)
    t0 = 3.0
    cmds = [(t0 - 0.003, 15.0, (0.1, 0.0, 0.0)), (t0 + 0.002, 17.0, (0.0, -0.2, 0.1)),
            (t0 + 0.006, 14.0, (-0.1, 0.1, 0.0))]  # fmt: skip
    table = in_flight_table([SentCommand(a, Command(T, M)) for a, T, M in reversed(cmds)])
    got = sampled.through_in_flight(
        x, NO_MOTORS, t0, t0 + 0.009, table, MODEL, DT, 0.0, sampled.NO_PUSH
    )[0]
    want = propagate(x, 15.0, (0.1, 0.0, 0.0), MODEL, DT, 2)
    want = propagate(want, 17.0, (0.0, -0.2, 0.1), MODEL, DT, 4)
    want = propagate(want, 14.0, (-0.1, 0.1, 0.0), MODEL, DT, 3)
    np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-14)


def test_prediction_off_the_grid_matches_a_reference_integrator() -> None:
    """Switching times between physics steps: RK4 in segments of at most 1 ms against DOP853."""
    x = some_state(3)
    t0, until = 1.0, 1.0 + 0.0127
    cmds = [(t0 - 0.0011, 15.5, (0.2, -0.1, 0.02)), (t0 + 0.00433, 16.5, (-0.3, 0.1, 0.0)),
            (t0 + 0.0091, 15.0, (0.05, 0.25, -0.05))]  # fmt: skip
    table = in_flight_table([SentCommand(a, Command(T, M)) for a, T, M in cmds])
    got = np.array(
        sampled.through_in_flight(x, NO_MOTORS, t0, until, table, MODEL, DT, 0.0, sampled.NO_PUSH)[
            0
        ]
    )
    y = np.array(x)
    edges = [t0, cmds[1][0], cmds[2][0], until]
    for i, (a, b) in enumerate(itertools.pairwise(edges)):
        T, M = cmds[i][1], cmds[i][2]
        sol = solve_ivp(
            lambda _t, s, T=T, M=M: derivative(tuple(s), T, M, MODEL),
            (a, b), y, method="DOP853", rtol=1e-12, atol=1e-12,
        )  # fmt: skip
        y = sol.y[:, -1]
    np.testing.assert_allclose(got, y, rtol=0, atol=1e-10)


def test_without_commands_in_flight_the_latency_is_not_predicted_through() -> None:
    s = random_state(random.Random(4), 1.0, 1.0, 2.0)
    kind, coeffs = CONFIG.reference.kind, CONFIG.reference.coeffs()
    args = (MeasuredState(s.p_w, s.v_w, s.q_wb, s.omega_b), kind, coeffs, 2.0)
    memory = sampled.StepMemory(
        (1.0, 0.0, 0.0, 0.0), False, 1.0, (14.7, 0.0, 0.0, 0.0), NO_ESTIMATE
    )
    with_latency = sampled.step(*args, 0.01, NO_COMMANDS_IN_FLIGHT, memory, GAINS)
    without = sampled.step(*args, 0.0, NO_COMMANDS_IN_FLIGHT, memory, GAINS)
    assert with_latency == without
    assert with_latency.compensation.latency_s == 0.0


def test_compensation_none_is_the_plain_law() -> None:
    config = build({"tracker": {"compensation": "none"}})
    rng = random.Random(5)
    for _ in range(50):
        s = random_state(rng, 3.0, 2.0, 6.0)
        t = rng.uniform(0.0, 20.0)
        ref = ReferenceSample(*evaluate(config.reference.kind, config.reference.coeffs(), t))
        plain = step(s, ref, initial_memory(1), config.tracker)
        got = control(s, t, config.reference, initial_memory(1), config.tracker)
        command, memory, diagnostics = got
        assert memory.applied == (command.thrust_n, *command.torque_b_nm)  # ideal actuators
        # the plain law has no estimator; this step's is at its first sample (nothing yet)
        assert (command, replace(memory, applied=None, estimate=None), diagnostics) == plain
        assert got[2].compensation_level == sampled.LEVEL_OFF and got[2].horizon_s == 0.0


def test_the_settled_flight_trusts_the_full_half_period() -> None:
    """At 250 Hz, near the reference, every step is evaluated at the middle of its hold."""
    rng = random.Random(6)
    for _ in range(50):
        s = random_state(rng, 0.1, 0.1, 0.5)
        _, _, d = control(
            s, rng.uniform(0, 20), CONFIG.reference, initial_memory(1), CONFIG.tracker
        )
        assert d.compensation_level == 0
        assert d.horizon_s == 0.5 * GAINS.period_s
        assert d.correction_rad_s <= sampled.SETTLED_RAD_S or d.contraction <= 0.5


def test_the_command_is_the_law_at_the_predicted_state() -> None:
    """The fixed point: the command sent, held over half a period from the sample, leads to
    a state whose law is that command again, to what the iterations left (each divides the
    difference by about 1 / (Gamma T_s / 2) = 25 here)."""
    s = random_state(random.Random(7), 0.5, 0.5, 1.0)
    t = 5.0
    command, memory, d = control(s, t, CONFIG.reference, initial_memory(1), CONFIG.tracker)
    x = pack(s.p_w, s.v_w, s.q_wb, s.omega_b)
    x_mid = sampled.hold(
        x, command.thrust_n, command.torque_b_nm, d.horizon_s, MODEL, DT, sampled.NO_PUSH
    )
    kind, coeffs = CONFIG.reference.kind, CONFIG.reference.coeffs()
    assert memory.q0_wb is not None
    T, M = sampled.law_at(
        x_mid, t + d.horizon_s, kind, coeffs, memory.q0_wb, memory.h, GAINS, NO_ESTIMATE
    )
    assert abs(T - command.thrust_n) < 1e-4 * abs(T)
    np.testing.assert_allclose(M, command.torque_b_nm, rtol=0, atol=1e-3 * max(map(abs, M)))


def test_an_untrusted_prediction_falls_back_to_the_plain_law() -> None:
    """At 20 Hz and tens of rad/s the iteration does not contract at any horizon: the command
    is the law at the measured state, as without compensation."""
    config = build({"tracker": {"rate_hz": 20.0, "prediction_halvings": 0}})
    plain_config = build({"tracker": {"rate_hz": 20.0, "compensation": "none"}})
    rng = random.Random(8)
    fallbacks = 0
    for _ in range(40):
        s = random_state(rng, 5.0, 5.0, 40.0)
        t = rng.uniform(0.0, 10.0)
        command, _, d = control(s, t, config.reference, initial_memory(1), config.tracker)
        if d.compensation_level == sampled.LEVEL_BASE:
            fallbacks += 1
            plain, _, _ = control(
                s, t, plain_config.reference, initial_memory(1), plain_config.tracker
            )
            assert command == plain
            assert d.horizon_s == 0.0
    assert fallbacks >= 5


def test_jumps_are_decided_on_the_measured_state() -> None:
    """The hybrid logic (13) does not see the prediction: h after a step is the plain law's."""
    plain_config = build({"tracker": {"compensation": "none"}})
    rng = random.Random(9)
    for _ in range(100):
        s = random_state(rng, 3.0, 2.0, 6.0)
        h0 = rng.choice((-1, 1))
        t = rng.uniform(0, 10)
        _, m1, d1 = control(s, t, CONFIG.reference, initial_memory(h0), CONFIG.tracker)
        _, m2, d2 = control(s, t, plain_config.reference, initial_memory(h0), plain_config.tracker)
        assert ((m1.q0_wb, m1.h), d1.jumped, d1.V2, d1.omega_error_rad_s) == (
            (m2.q0_wb, m2.h),
            d2.jumped,
            d2.V2,
            d2.omega_error_rad_s,
        )


def test_cli_choices_are_the_params_choices() -> None:
    assert set(COMPENSATION_CHOICES) == set(COMPENSATIONS)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("compensation", "midpoint"),
        ("prediction_iterations", 1),
        ("prediction_iterations", 2.5),
        ("prediction_halvings", -1),
        ("prediction_contraction", 1.0),
        ("prediction_step_s", 0.0),
        ("latency_s", -0.001),
        ("latency_s", "auto"),
    ],
)
def test_bad_compensation_settings_are_refused_with_their_name(key: str, value: object) -> None:
    from base.errors import ConfigError

    with pytest.raises(ConfigError, match=f"tracker.{key}"):
        build({"tracker": {key: value}})


def test_law_at_is_the_law() -> None:
    """``kappa`` of the module notes is the feedback of law.evaluate with q0 carried."""
    x = some_state(10)
    kind, coeffs = CONFIG.reference.kind, CONFIG.reference.coeffs()
    d = evaluate(kind, coeffs, 1.5)
    q0 = (0.9, 0.1, -0.3, 0.2)
    q0 = tuple(c / np.linalg.norm(q0) for c in q0)
    T, M = sampled.law_at(x, 1.5, kind, coeffs, q0, -1.0, GAINS, NO_ESTIMATE)
    p, v, q, w = x[0:3], x[3:6], x[6:10], x[10:13]
    zero = (0.0, 0.0, 0.0)
    terms = law.attitude_terms(MeasuredState(p, v, q, w), d, q0, True, GAINS, zero)
    fb = law.feedback(terms, w, -1.0, GAINS, zero)
    assert (fb.thrust_n, fb.torque_b_nm) == (T, M)
