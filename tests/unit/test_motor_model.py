"""The prediction's model of a quad-X vehicle's motors (tracking.sampled, the motors).

Inside the envelope the mixer is linear and every rotor lags with the same time constant, so
the wrench the tracker models is the vehicle's own; these tests hold it to that, to the closed
form of the lag, and to what modelling and leading the motors buy on the Section V flight.
"""

from __future__ import annotations

import math

import pytest

from base.loop import MeasuredState
from base.quat import IDENTITY
from plant.actuators import ActuatorModel, actuate, hover_rotors
from plant.dynamics import pack, unpack
from plant.rotors import wrench
from runtime.config import build
from runtime.sim import simulate
from tracking import flat, sampled
from tracking.core import NO_COMMANDS_IN_FLIGHT, hover_wrench
from tracking.estimator import NO_ESTIMATE
from tracking.flat import controller_step
from tracking.gains import gains_vector

IRIS = {"vehicle": {"preset": "iris"}, "tracker": {"tuning": "envelope"}}


def test_the_lag_is_its_closed_form() -> None:
    w, u, tau = (10.0, 0.1, -0.2, 0.01), (15.0, -0.3, 0.2, 0.0), 0.03
    end, mean = sampled.lag_wrench(w, u, tau, 0.004)
    e = math.exp(-0.004 / tau)
    assert end == pytest.approx(tuple(b + (a - b) * e for a, b in zip(w, u, strict=True)))
    m = tau / 0.004 * (1.0 - e)  # the mean of the exponential over the step
    assert mean == pytest.approx(tuple(b + (a - b) * m for a, b in zip(w, u, strict=True)))
    assert sampled.lag_wrench(w, u, 0.0, 0.004) == (u, u)  # ideal motors


def test_the_modelled_wrench_is_the_vehicles_inside_the_envelope() -> None:
    """The Section V flight of the iris (no rotor saturates): at every sample the motors'
    wrench the controller carries equals the wrench of the vehicle's rotors."""
    config = build(IRIS, duration_s=2.0)
    v = config.vehicle
    model, act = v.model(), ActuatorModel.from_params(v)
    gains = gains_vector(config.tracker.gains)
    ic = config.initial
    x, rotors = pack(ic.p_w, ic.v_w, ic.q_wb, ic.omega_b), hover_rotors(v)
    q0, has_q0, h = IDENTITY, False, float(ic.h)
    motors, estimate = hover_wrench(config.tracker), NO_ESTIMATE
    kind, coeffs = config.reference.kind, config.reference.coeffs()
    flight = flat.FlightSetup(kind, coeffs, gains, 0.0)
    worst = 0.0
    for k in range(config.n_steps):
        T, M = wrench(rotors, act.rotors)
        gaps = [abs(a - b) for a, b in zip((T, *M), motors, strict=True)]
        worst = max(worst, *gaps)
        p, vel, q, w = unpack(x)
        _, record, motors, estimate = controller_step(
            MeasuredState(p, vel, q, w), flight, k * config.control_dt_s, 0.0,
            NO_COMMANDS_IN_FLIGHT, sampled.StepMemory(q0, has_q0, h, motors, estimate),
        )  # fmt: skip
        command, memory = flat.command_of(record), flat.memory_of(record, motors, estimate)
        q0, has_q0, h = memory.q0_wb, True, float(memory.h)
        x, rotors, _, _, flags = actuate(
            x, rotors, command.thrust_n, command.torque_b_nm, model, act, v.physics_dt_s,
            config.substeps,
        )  # fmt: skip
        assert flags == 0  # inside the envelope: the mixer is linear
    assert worst < 1e-9


def _late(tracker: dict) -> tuple[float, float]:
    config = build({**IRIS, "tracker": {**IRIS["tracker"], **tracker}}, duration_s=40.0)
    late_p = late_w = 0.0

    def track(k: int, t_s: float, d) -> None:
        nonlocal late_p, late_w
        if t_s >= 35.0:
            late_p, late_w = max(late_p, d.position_error_m), max(late_w, d.omega_error_rad_s)

    simulate(config, on_step=track)
    return late_p, late_w


def test_leading_the_motors_takes_the_iris_nearer_the_paper() -> None:
    """30 ms motors: each command reaches the vehicle about 30 ms late. Modelled, not led:
    0.95 mm late in the Section V flight; with ``motor_lead = 0.3``: 0.27 mm, and
    ``|omega - omega0|`` halved (tracking.sampled, the motors)."""
    plain_p, plain_w = _late({})
    led_p, led_w = _late({"motor_lead": 0.3})
    assert 0.8e-3 < plain_p < 1.2e-3
    assert led_p < 0.4e-3 and led_w < 0.6 * plain_w
