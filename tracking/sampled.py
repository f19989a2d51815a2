"""Sampled-data compensation: the hybrid law evaluated where its command will act.

The problem
-----------
The paper proves ``omega -> omega0`` and ``p -> pd`` (Theorem 1) for the continuous-time law:
the torque of Section IV is applied at every instant to the state of that instant. A flight
controller samples the state at ``t_k`` and its command is held (zero-order hold) over

    [t_k + d, t_k + d + T_s]          d: latency (0 in lockstep), T_s: control period.

On average the vehicle then receives the law of a state ``d + T_s / 2`` old. The closed loop
has a lightly damped mode (velocity error -> tilt rate through ``omega1*`` of (9), near
30 rad/s with Section V's gains; :mod:`tracking.params`), and that lag is enough to make it
grow: measured on the Section V start with the wire's float32, ``|omega - omega0|`` rises from
0.03 rad/s at 10 s to 0.8 rad/s at 20 s at 250 Hz; at 100 Hz it settles into a 5.3 rad/s limit
cycle; three periods of latency at 250 Hz give 15 rad/s (the rate sweep of
``benchmarks/bench_rates.py``).

The compensation
----------------
Evaluate the law on the state predicted to the middle of the hold interval, with the vehicle
model the law already inverts (eq. (2) with the tracker's ``m``, ``J``, ``g``):

    x_b     = Phi(x(t_k); the commands already sent, over [t_k, t_k + d])       (base point)
    x_mid   = Phi(x_b; u_k held over [t_k + d, t_k + d + T_s/2])
    u_k     = kappa(x_mid, pd(t_k + d + T_s/2), q0, h)                           (implicit)

``kappa`` is the whole law of Section IV (eqs. (6)-(14): thrust ``T0`` and the torque of the
input transformation) and ``Phi`` the flow of eq. (2) under piecewise-constant inputs
(classic RK4, :func:`plant.integrate.rk4_step`, steps of at most ``prediction_step_s``).
The held command equals the continuous law averaged over its interval up to ``O(T_s^2)``
(midpoint rule), instead of ``O(T_s)``: the half-period lag is gone.

``u_k`` appears on both sides: the state at the middle depends on the command being computed.
It is solved by fixed-point iteration from ``u^0 = kappa(x_b, pd(t_k + d))``, the law at the
base point (for ``d = 0`` the plain law), with ``prediction_iterations`` corrections:

    u^{i+1} = kappa(Phi(x_b; u^i over T_s/2), ...)

The map is a contraction when ``(T_s/2) |d(J^-1 M)/d omega|`` is below one: about
``Gamma T_s / 2`` plus the gyroscopic and ``omega1*'`` terms, 0.04 at 250 Hz in the settled
flight. Predicting with the last command instead (no correction) is not enough: measured on
200 seeded hard starts at 100 Hz, 115 diverged (a jump flips ``omega1*`` and with it the
command, so the last command is a poor guess), against none with two corrections.

The trust region
----------------
Each correction changes the predicted body rate by ``c_i = |omega_mid^{i+1} - omega_mid^i|``.
The prediction is trusted when the iteration contracts, ``c_last <= prediction_contraction *
c_before`` (or ``c_last`` is below :data:`SETTLED_RAD_S`), and every predicted value is finite
and within the wire's bounds. Otherwise the hold part of the horizon is halved (``T_s/4``,
``T_s/8``, ... ``prediction_halvings`` times: a shorter horizon is a smaller contraction
factor) and, when no horizon is trusted, the command is the law at the base point ``x_b``
(``d = 0``: the plain law at the measured state; ``d > 0``: the state where the command starts
to act, which needs no iteration since only commands already sent enter it). At 250 Hz in the
Section V flight every step is trusted at the full horizon; at 50 Hz, where the transient asks
for tens of rad/s, the shorter horizons carry 85 % of 200 hard starts to convergence, against
31 % for the plain law, and none diverges that the plain law survives.

The motors
----------
A quad-X vehicle's motors lag their commands (:func:`plant.rotors.lag`: each rotor's
thrust ``f' = (f_cmd - f) / tau``). Inside the envelope the mixer is linear, so the wrench
``w = (T, M)`` they make follows the same first-order lag of the commanded wrench ``u``:

    w' = (u - w) / tau,   over a hold of length s:  w(s) = u + (w(0) - u) e^(-s/tau)

With ``gains.motor_time_constant_s = tau > 0`` every flow ``Phi`` above carries ``w`` with the
state: each RK4 step of eq. (2) is taken under the mean of ``w`` over the step, as the vehicle
does, and ``w`` at the sample (``applied``, a controller state like ``q0`` and ``h``, started
at hover ``(m g, 0)`` as the vehicle's motors are) is carried to the next sample through the
commands in flight and the command sent (``applied_next``). The tracker does not know the
mixer's saturation: where the mixer clips, the modelled ``w`` is not the vehicle's. With
``tau = 0`` (ideal actuators, or ``tracker.model_motors = false``) the flows are those above,
bit for bit.

Predicting the state is not the whole of the lag: every command reaches the vehicle filtered,
about ``tau`` late, and evaluating the law at a better predicted state does not undo that
(measured on the iris, ``tau`` = 30 ms, 250 Hz, Section V: the late ``|p - pd|`` goes from
0.97 mm to 0.95 mm with the motors modelled; with 1 ms motors it is 0.24 mm). The mean of
``w`` over a hold of ``T_s`` under ``u`` is ``u + (w(0) - u) m``, ``m = (tau/T_s)(1 -
e^(-T_s/tau))``; the ``u`` whose mean is the law's ``kappa`` is ``w + (kappa - w)/(1 - m)``, a
gain of 16 on ``kappa - w`` at 250 Hz, which saturates the rotors and diverges.
``tracker.motor_lead`` (``lead`` in [0, 1), 0 by default) sends a share of it:

    u = w + (kappa - w) (lead / (1 - m) + 1 - lead)

Measured (iris, envelope tuning, 250 Hz): ``lead = 0.3`` brings the Section V late
``|p - pd|`` to 0.27 mm and ``|omega - omega0|`` from 0.70 to 0.32 mrad/s with no rotor
saturated; of 200 hard starts one more falls out of the 20 m ball on one seed (199 instead of
200), none more on another. Not covered by any proof; off by default.

What is proved and what is measured
-----------------------------------
Nothing of Theorem 1 carries over to a sampled loop by proof, for either law: the paper's
guarantees are for the continuous-time system. The compensation does not change the law: on
the exact model and in the limit ``T_s -> 0`` it is the paper's feedback at the sample
instant. What holds in our loop is measured (``benchmarks/bench_rates.py``, the tests of
``tests/paper/``): convergence of ``|omega - omega0|`` and ``|p - pd|`` at 100 to 1000 Hz,
with the wire's float32, and with latency; the model mismatch it tolerates (mass or inertia
+-20 %) is in docs/sampled-data.md.

The hybrid logic (13) is not predicted: ``h`` jumps on the measured state, exactly as in the
plain law, and the predicted evaluations use the ``h`` so chosen. The model enters only the
continuous feedback, and the jump decision keeps the hysteresis margin ``delta`` of the paper
against measurement, not against a model. ``q0`` is carried on the measured samples as in the
plain law (:func:`tracking.attitude.transport_q0`); each predicted evaluation carries
it one chord further, to its own thrust direction, without storing it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from base._jit import kernel
from base.loop import MeasuredState
from base.quat import Quat
from base.vec3 import Vec3, matvec, scale, sub
from link.bounds import MAX_POSITION_M, MAX_RATE_RAD_S, MAX_SPEED_M_S
from plant.actuators import apply_limits
from plant.dynamics import State, pack, unpack
from plant.integrate import propagate, rk4_step_wrench
from plant.params import VehicleModel
from plant.rotors import QuadX, lag, mix, wrench
from tracking import estimator, geometric, law, reference
from tracking.estimator import Estimate
from tracking.gains import (
    COMPENSATION_NONE,
    CONTROLLER_GEOMETRIC,
    ESTIMATOR_NONE,
    FILTER_NONE,
    Gains,
)

SETTLED_RAD_S = 0.05
"""A last correction of the predicted rate below this [rad/s] is trusted whatever the ratio:
the iteration has converged further than the model can be right."""

LEVEL_BASE = -1
"""``level`` of :class:`Compensation` when no horizon was trusted: the law at the base point."""
LEVEL_OFF = -2
"""``level`` when compensation is off (:data:`~tracking.gains.COMPENSATION_NONE`)."""

IN_FLIGHT_COLUMNS = 5
"""Columns of the in-flight command table: ``apply_at_s, thrust_n, torque_b_nm[3]``."""


Wrench = tuple[float, float, float, float]
"""``(T, M_x, M_y, M_z)``: thrust [N] and body torque [N m], as the motors make them."""


class Push(NamedTuple):
    """What the tracker's model of eq. (2) adds to the motors' wrench in a prediction: the
    estimate of what the model misses as a force and a torque (:mod:`.estimator`)."""

    on: bool
    """False: eq. (2) as it is (no estimator), the flows bit for bit those without it."""
    force_w_n: Vec3
    """``m_hat a_hat`` [N], world."""
    torque_b_nm: Vec3
    """``J_hat alpha_hat`` [N m], body."""


NO_PUSH = Push(False, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


class Compensation(NamedTuple):
    """What the compensation did in one step."""

    horizon_s: float
    """From the sample to where the command was evaluated: ``d + theta T_s / 2`` [s]."""
    latency_s: float
    """``d``: the sample's age when its command starts to act [s]."""
    level: int
    """0: the full half period trusted; ``n``: halved ``n`` times; :data:`LEVEL_BASE`,
    :data:`LEVEL_OFF`."""
    correction_rad_s: float
    """The last correction of the predicted rate at the level used [rad/s] (0 without)."""
    contraction: float
    """Its ratio to the correction before (0 when that was 0)."""
    x_eval: State
    """The state the command was computed from (the sample itself when off or ``d = 0`` at
    the base)."""


class StepMemory(NamedTuple):
    """What a controller step takes from the sample before: the controller's state ``(q0, h)``,
    the motors' wrench and the estimator's state."""

    q0_wb: Quat
    """``q0`` after the step before (unused at a start)."""
    has_q0: bool
    """False at a start: ``q0`` is set from the state (:func:`tracking.law.step`)."""
    h: float
    """``h`` after the step before (+1 or -1)."""
    applied: Wrench
    """The motors' wrench at this sample (module notes: the motors; unused with ideal
    actuators)."""
    estimate: Estimate
    """The estimator's state at the sample before."""


class CompensatedStep(NamedTuple):
    """A controller step of the compensated law."""

    measured: law.StepOutput
    """The hybrid logic and the law at the measured state (diagnostics, ``q0``, ``h``)."""
    thrust_n: float
    torque_b_nm: Vec3
    """The command sent: the law at ``x_eval``."""
    compensation: Compensation
    applied_next: Wrench
    """The motors' wrench at the next sample, ``T_s`` on (module notes: the motors); the
    command itself with ideal actuators."""
    estimate: Estimate
    """The estimator's state after this sample (:mod:`.estimator`), with the mean wrench of
    the hold that follows it."""


@kernel
def tracker_model(gains: Gains) -> VehicleModel:
    """The constants of eq. (2) that the tracker assumes: its ``m``, ``J``, ``J^-1``, ``g``."""
    return VehicleModel(gains.mass_kg, gains.J, gains.J_inv, gains.g)


@kernel
def push_of(est: Estimate, gains: Gains) -> Push:
    """The estimate as the prediction's force and torque on the tracker's model."""
    if gains.estimator == ESTIMATOR_NONE:
        return NO_PUSH
    return Push(True, scale(gains.mass_kg, est.accel_w), matvec(gains.J, est.alpha_b))


@kernel
def _flow(
    x: State, thrust_n: float, torque_b_nm: Vec3, model: VehicleModel, dt_s: float, n: int,
    push: Push,
) -> State:  # fmt: skip
    """``n`` RK4 steps of eq. (2) under the held wrench, with the ``push`` when it is on."""
    if not push.on:
        return propagate(x, thrust_n, torque_b_nm, model, dt_s, n)
    for _ in range(n):
        x = rk4_step_wrench(x, thrust_n, torque_b_nm, push.force_w_n, push.torque_b_nm, model, dt_s)
    return x


@kernel
def hold(
    x: State,
    thrust_n: float,
    torque_b_nm: Vec3,
    duration_s: float,
    model: VehicleModel,
    max_step_s: float,
    push: Push,
) -> State:
    """Eq. (2) from ``x`` over ``duration_s`` with the command held: RK4 in
    ``ceil(duration_s / max_step_s)`` equal steps (none for ``duration_s <= 0``)."""
    if not duration_s > 0.0:
        return x
    n = max(1, math.ceil(duration_s / max_step_s - 1e-9))
    return _flow(x, max(thrust_n, 0.0), torque_b_nm, model, duration_s / n, n, push)


@kernel
def lag_wrench(w: Wrench, u: Wrench, tau_s: float, dt_s: float) -> tuple[Wrench, Wrench]:
    """``(w(t + dt), mean of w over the step)`` for ``w' = (u - w) / tau`` with ``u`` held
    (module notes: the motors); ``tau_s <= 0``: both are ``u``. The wrench lags as each rotor
    does, so this is the rotors' own lag (:func:`plant.rotors.lag`) on ``(T, M)``."""
    return lag(w, u, tau_s, dt_s)


@kernel
def hold_lagged(
    x: State,
    w: Wrench,
    thrust_n: float,
    torque_b_nm: Vec3,
    duration_s: float,
    model: VehicleModel,
    max_step_s: float,
    tau_s: float,
    push: Push,
) -> tuple[State, Wrench]:
    """Eq. (2) and the motors from ``(x, w)`` over ``duration_s`` with the command held:
    RK4 steps as in :func:`hold`, each under the mean wrench of its step. ``tau_s <= 0``:
    :func:`hold`, and ``w`` becomes the command."""
    u = (max(thrust_n, 0.0), torque_b_nm[0], torque_b_nm[1], torque_b_nm[2])
    if not duration_s > 0.0:
        return x, w
    if not tau_s > 0.0:
        return hold(x, thrust_n, torque_b_nm, duration_s, model, max_step_s, push), u
    n = max(1, math.ceil(duration_s / max_step_s - 1e-9))
    dt = duration_s / n
    for _ in range(n):
        w, mean = lag_wrench(w, u, tau_s, dt)
        x = _flow(x, mean[0], (mean[1], mean[2], mean[3]), model, dt, 1, push)
    return x, w


@kernel
def lead_the_motors(
    thrust_n: float, torque_b_nm: Vec3, w: Wrench, gains: Gains
) -> tuple[float, Vec3]:
    """The command that makes the motors' mean wrench over the hold nearer the law's
    (module notes: the motors): ``w + (u - w) (lead / (1 - m) + 1 - lead)``, ``m`` the lag's
    share of the hold; the command itself when ``lead = 0`` or without the motors' lag."""
    tau, lead = gains.motor_time_constant_s, gains.motor_lead
    if not (tau > 0.0 and lead > 0.0):
        return thrust_n, torque_b_nm
    m = tau / gains.period_s * (1.0 - math.exp(-gains.period_s / tau))
    g = lead / (1.0 - m) + (1.0 - lead)
    return w[0] + (thrust_n - w[0]) * g, (
        w[1] + (torque_b_nm[0] - w[1]) * g,
        w[2] + (torque_b_nm[1] - w[2]) * g,
        w[3] + (torque_b_nm[2] - w[3]) * g,
    )


@kernel
def _active_row(in_flight: np.ndarray, t_s: float) -> int:
    """The row of the command acting at ``t_s`` (the first before any is applied)."""
    active = 0
    for i in range(in_flight.shape[0]):
        if in_flight[i, 0] <= t_s:
            active = i
    return active


@kernel
def through_in_flight(
    x: State,
    w: Wrench,
    t_s: float,
    until_s: float,
    in_flight: np.ndarray,
    model: VehicleModel,
    max_step_s: float,
    tau_s: float,
    push: Push,
) -> tuple[State, Wrench]:
    """Eq. (2) and the motors (:func:`hold_lagged`) from ``(x, w)`` at ``t_s`` to ``until_s``
    under the commands already sent: ``(x, w)`` there.

    ``in_flight`` has one row per command, ``(apply_at_s, thrust_n, torque_b_nm[3])``, in
    increasing ``apply_at_s`` (the time it starts to act, on the sample's clock). The command
    acting at a time is the last one applied by then; before the first row, the first row's.
    """
    n = in_flight.shape[0]
    if n == 0 or not until_s > t_s:
        return x, w
    active = _active_row(in_flight, t_s)
    s = t_s
    for i in range(active + 1, n + 1):
        end = until_s if i == n else min(in_flight[i, 0], until_s)
        if end > s:
            r = in_flight[active]
            x, w = hold_lagged(
                x, w, r[1], (r[2], r[3], r[4]), end - s, model, max_step_s, tau_s, push
            )
            s = end
        if s >= until_s:
            break
        active = i
    return x, w


@kernel
def achievable(thrust_n: float, torque_b_nm: Vec3, gains: Gains) -> tuple[float, Vec3]:
    """The wrench the vehicle's actuators make of a command, as the vehicle's own mixer
    (quad-X) or limits (ideal actuators) would (:mod:`plant.rotors`,
    :func:`plant.actuators.apply_limits`): the estimator's model of the motors."""
    if gains.envelope_quadx != 0:
        r = gains.envelope_rotors
        f, _ = mix(thrust_n, torque_b_nm, QuadX(r[0], r[1], r[2], 0.0))
        return wrench(f, QuadX(r[0], r[1], r[2], 0.0))
    T, M, _ = apply_limits(
        thrust_n, torque_b_nm, gains.envelope_max_thrust_n, gains.envelope_max_torque_nm
    )
    return T, M


@kernel
def _as_made(u: Wrench, gains: Gains) -> Wrench:
    """``u`` through :func:`achievable`."""
    T, M = achievable(u[0], (u[1], u[2], u[3]), gains)
    return (T, M[0], M[1], M[2])


@kernel
def _accumulate(total: Wrench, mean: Wrench, duration_s: float) -> Wrench:
    """``total + duration mean``, per component."""
    return (
        total[0] + duration_s * mean[0],
        total[1] + duration_s * mean[1],
        total[2] + duration_s * mean[2],
        total[3] + duration_s * mean[3],
    )


@kernel
def next_applied(
    w: Wrench,
    t_s: float,
    latency_s: float,
    in_flight: np.ndarray,
    thrust_n: float,
    torque_b_nm: Vec3,
    period_s: float,
    tau_s: float,
    gains: Gains,
    as_made: bool,
) -> tuple[Wrench, Wrench]:
    """The motors' wrench one period after the sample and its mean over that period: through
    the commands in flight until ``t_s + latency_s``, then under the command sent (module
    notes: the motors). With ideal motors the wrench is the command acting, which is the
    one sent at the next sample. ``as_made``: each command as the actuators make it
    (:func:`achievable`), for the estimator; otherwise as commanded, for the prediction."""
    u = (max(thrust_n, 0.0), torque_b_nm[0], torque_b_nm[1], torque_b_nm[2])
    if as_made:
        u = _as_made(u, gains)
    end = t_s + period_s
    until = min(t_s + latency_s, end)
    n = in_flight.shape[0]
    total = (0.0, 0.0, 0.0, 0.0)
    if n > 0 and until > t_s:
        active = _active_row(in_flight, t_s)
        s = t_s
        for i in range(active + 1, n + 1):
            stop = until if i == n else min(in_flight[i, 0], until)
            if stop > s:
                r = in_flight[active]
                acting = (max(r[1], 0.0), r[2], r[3], r[4])
                if as_made:
                    acting = _as_made(acting, gains)
                w, mean = lag_wrench(w, acting, tau_s, stop - s)
                total = _accumulate(total, mean, stop - s)
                s = stop
            if s >= until:
                break
            active = i
    else:
        until = t_s
    if end > until:
        w, mean = lag_wrench(w, u, tau_s, end - until)
        total = _accumulate(total, mean, end - until)
    average = (total[0] / period_s, total[1] / period_s, total[2] / period_s, total[3] / period_s)
    if not tau_s > 0.0:
        return u, average
    return w, average


@kernel
def fits_the_wire(x: State) -> bool:
    """A predicted state the law may be evaluated on: finite and within the wire's bounds."""
    for i in range(13):
        if not math.isfinite(x[i]):
            return False
    return (
        abs(x[0]) <= MAX_POSITION_M and abs(x[1]) <= MAX_POSITION_M and abs(x[2]) <= MAX_POSITION_M
        and abs(x[3]) <= MAX_SPEED_M_S and abs(x[4]) <= MAX_SPEED_M_S
        and abs(x[5]) <= MAX_SPEED_M_S
        and abs(x[10]) <= MAX_RATE_RAD_S and abs(x[11]) <= MAX_RATE_RAD_S
        and abs(x[12]) <= MAX_RATE_RAD_S
    )  # fmt: skip


@kernel
def law_at(
    x: State,
    t_s: float,
    kind: int,
    coeffs: tuple[float, ...],
    q0: Quat,
    h: float,
    gains: Gains,
    est: Estimate,
) -> tuple[float, Vec3]:
    """``kappa``: the law of Section IV at state ``x`` and time ``t_s`` with the controller
    state ``(q0, h)`` (``q0`` carried to this state's thrust direction, not stored) and the
    estimate ``est`` of what the model misses."""
    return law_on(x, reference.evaluate(kind, coeffs, t_s), q0, h, gains, est)


@kernel
def law_on(
    x: State, d: reference.Derivatives, q0: Quat, h: float, gains: Gains, est: Estimate
) -> tuple[float, Vec3]:
    """:func:`law_at` given the reference there (``d``: ``pd`` and its four derivatives, as
    :func:`tracking.reference.evaluate` returns them): the corrections of one
    horizon all evaluate the law at the same time."""
    p, v, q, w = unpack(x)
    state = MeasuredState(p, v, q, w)
    a, alpha = est.accel_w, est.alpha_b
    if gains.kind == CONTROLLER_GEOMETRIC:
        geo = geometric.control(state, d, gains, a, alpha)
        return geo.thrust_n, geo.torque_b_nm
    terms = law.attitude_terms(state, d, q0, True, gains, a, False)
    fb = law.feedback(terms, state.omega_b, h, gains, alpha)
    return fb.thrust_n, fb.torque_b_nm


@kernel
def _finite_command(thrust_n: float, torque_b_nm: Vec3) -> bool:
    return (
        math.isfinite(thrust_n)
        and math.isfinite(torque_b_nm[0])
        and math.isfinite(torque_b_nm[1])
        and math.isfinite(torque_b_nm[2])
    )


@kernel
def step(
    state: MeasuredState,
    kind: int,
    coeffs: tuple[float, ...],
    t_s: float,
    latency_s: float,
    in_flight: np.ndarray,
    memory: StepMemory,
    gains: Gains,
) -> CompensatedStep:
    """One controller step at the sample ``t_s``: the estimator (:mod:`.estimator`) on the
    measured state, the hybrid logic (13) and the diagnostics there
    (:func:`tracking.law.step`), the command by the compensation of the module
    notes. ``latency_s`` is ``d``; ``in_flight`` the commands already sent
    (:func:`through_in_flight`; empty in lockstep, where ``d = 0``); ``memory`` what the
    sample before left (:class:`StepMemory`).

    With ``gains.compensation == COMPENSATION_NONE`` the command is the plain law's, bit for
    bit :func:`tracking.law.step`.
    """
    applied, estimate = memory.applied, memory.estimate
    p_w, v_w, q_wb, omega_b = state
    est = estimator.update(estimate, t_s, p_w, v_w, q_wb, omega_b, gains)
    gains = estimator.adapted(gains, est)  # the mass and inertia as estimated
    if gains.state_filter != FILTER_NONE:  # the law is fed the filtered state
        state = MeasuredState(est.p_w, est.v_w, est.q_wb, est.omega_b)
    push = push_of(est, gains)
    d = reference.evaluate(kind, coeffs, t_s)
    measured = law.step(
        state.p_w, state.v_w, state.q_wb, state.omega_b, d[0], d[1], d[2], d[3], d[4],
        memory.q0_wb, memory.has_q0, memory.h, gains, est.accel_w, est.alpha_b,
    )  # fmt: skip
    x = pack(state.p_w, state.v_w, state.q_wb, state.omega_b)
    plain_T, plain_M = measured.law.thrust_n, measured.law.torque_b_nm
    tau = gains.motor_time_constant_s
    # Without the commands that act meanwhile the latency cannot be predicted through.
    latency = max(latency_s, 0.0) if in_flight.shape[0] > 0 else 0.0
    made = estimate.made if estimate.started > 0.0 else applied  # the motors as made
    if gains.compensation == COMPENSATION_NONE:
        off = Compensation(0.0, 0.0, LEVEL_OFF, 0.0, 0.0, x)
        return _sent(measured, plain_T, plain_M, off, applied, made, est, t_s, latency,
                     in_flight, gains)  # fmt: skip
    model = tracker_model(gains)
    max_step = gains.prediction_step_s
    q0, h = measured.terms.q0, measured.law.h

    # The base point: where the command starts to act, reached with commands already sent.
    x_base, base_T, base_M = x, plain_T, plain_M
    w_base = applied
    link_latency = latency  # what the motors see, even where the prediction gives up on it
    if latency > 0.0:
        x_base, w_base = through_in_flight(
            x, applied, t_s, t_s + latency, in_flight, model, max_step, tau, push
        )
        if fits_the_wire(x_base):
            base_T, base_M = law_at(x_base, t_s + latency, kind, coeffs, q0, h, gains, est)
        if not (fits_the_wire(x_base) and _finite_command(base_T, base_M)):
            # the commands in flight lead nowhere the law can be evaluated: the plain law
            x_base, base_T, base_M, latency, w_base = x, plain_T, plain_M, 0.0, applied
    base = Compensation(latency, latency, LEVEL_BASE, 0.0, 0.0, x_base)

    half = 0.5 * gains.period_s
    for level in range(gains.prediction_halvings + 1):
        span = half / (2.0**level)
        u_T, u_M = base_T, base_M
        w_prev = (0.0, 0.0, 0.0)
        c_last, c_before = 0.0, 0.0
        trusted = True
        x_mid = x_base
        d_mid = reference.evaluate(kind, coeffs, t_s + latency + span)
        for i in range(gains.prediction_iterations + 1):
            x_mid = hold_lagged(x_base, w_base, u_T, u_M, span, model, max_step, tau, push)[0]
            if not fits_the_wire(x_mid):
                trusted = False
                break
            w_mid = (x_mid[10], x_mid[11], x_mid[12])
            if i > 0:
                c_before, c_last = c_last, law.norm(sub(w_mid, w_prev))
            w_prev = w_mid
            u_T, u_M = law_on(x_mid, d_mid, q0, h, gains, est)
            if not _finite_command(u_T, u_M):
                trusted = False
                break
        if trusted and (
            c_last <= SETTLED_RAD_S or c_last <= gains.prediction_contraction * c_before
        ):
            ratio = c_last / c_before if c_before > 0.0 else 0.0
            used = Compensation(latency + span, latency, level, c_last, ratio, x_mid)
            u_T, u_M = lead_the_motors(u_T, u_M, w_base, gains)
            return _sent(measured, u_T, u_M, used, applied, made, est, t_s, link_latency,
                         in_flight, gains)  # fmt: skip
    base_T, base_M = lead_the_motors(base_T, base_M, w_base, gains)
    return _sent(measured, base_T, base_M, base, applied, made, est, t_s, link_latency,
                 in_flight, gains)  # fmt: skip


@kernel
def _sent(
    measured: law.StepOutput,
    thrust_n: float,
    torque_b_nm: Vec3,
    comp: Compensation,
    applied: Wrench,
    made: Wrench,
    est: Estimate,
    t_s: float,
    latency_s: float,
    in_flight: np.ndarray,
    gains: Gains,
) -> CompensatedStep:
    """The step that sends ``(thrust_n, torque_b_nm)``: the motors' wrench at the next
    sample as the prediction models it (``applied`` now), and the estimator's state with the
    wrench the actuators make over the hold (``made`` now; :func:`achievable`)."""
    tau = gains.motor_time_constant_s
    after, _ = next_applied(
        applied, t_s, latency_s, in_flight, thrust_n, torque_b_nm, gains.period_s, tau, gains,
        False,
    )  # fmt: skip
    if gains.estimator != ESTIMATOR_NONE:
        made_next, mean = next_applied(
            made, t_s, latency_s, in_flight, thrust_n, torque_b_nm, gains.period_s, tau, gains,
            True,
        )  # fmt: skip
        est = estimator.with_wrench(est, mean, made_next)
    return CompensatedStep(measured, thrust_n, torque_b_nm, comp, after, est)
