"""One controller step, assembled from the paper's parts and compiled as one kernel.

:func:`evaluate` is the continuous-time feedback of Section IV at a given controller state
``(q0, h)``; :func:`step` is what runs at each sample: propagate ``q0`` to the measured state,
apply the hybrid logic (13), then evaluate the feedback with the resulting ``h``.

Frames: ``p, v, pd...`` world (paper frame, z up); ``q_wb`` body to world; ``omega_b``,
``omega0`` and the torque in body axes (``omega0`` in the reference body frame ``R0``);
``omega1``, ``omega1*`` and ``eps1`` in world axes (``q1 = q ⊗ q0^-1`` is a world-frame error).
"""

from __future__ import annotations

from typing import NamedTuple

from base._jit import kernel
from base.loop import MeasuredState
from base.quat import Quat
from base.vec3 import Vec3, norm, scale, sub
from tracking import backstepping as bs
from tracking import geometric
from tracking import saturated as sat
from tracking.attitude import (
    heading_twist,
    initial_q0,
    omega0_and_rate,
    reanchor_heading,
    transport_q0,
)
from tracking.gains import CONTROLLER_GEOMETRIC, Gains
from tracking.hybrid import in_jump_set, jump_gap, next_h
from tracking.reference import Derivatives
from tracking.thrust import ThrustReference, thrust_reference


class AttitudeTerms(NamedTuple):
    """Everything of one step that does not depend on ``h``."""

    p0: Vec3
    v0: Vec3
    thrust: ThrustReference
    q0: Quat
    q1: Quat
    omega0: Vec3
    omega0_d: Vec3
    V0: float
    omega1_star_unit: Vec3
    """``omega1*`` for ``h = +1`` (world)."""
    omega1_star_unit_d: Vec3
    rel: Vec3
    """``R0 (omega - omega0)`` (world)."""
    V0_weighted: float
    """``beta V0``: what enters ``V1`` (:mod:`~tracking.backstepping`, coupling)."""


class LawOutput(NamedTuple):
    """Command and diagnostics of one evaluation of the feedback."""

    thrust_n: float
    torque_b_nm: Vec3
    h: float
    V1: float
    V2: float
    omega1_star: Vec3
    omega1_star_d: Vec3
    omega1: Vec3
    u2: Vec3


class StepOutput(NamedTuple):
    """A controller step: the new memory, the jump decision and the feedback."""

    terms: AttitudeTerms
    law: LawOutput
    h_before: float
    jumped: bool
    gap: float
    V2_before: float
    """Physical ``V2`` with the ``h`` the step started with."""


@kernel
def attitude_terms(
    state: MeasuredState,
    d: Derivatives,
    q0_prev: Quat,
    propagate_q0: bool,
    gains: Gains,
    accel_w: Vec3,
    with_V0: bool = True,
) -> AttitudeTerms:
    """Errors, eq. (6), ``q0``, ``q1``, ``omega0``, ``omega1*`` and their exact rates, with
    the estimate ``accel_w`` of the unmodelled acceleration in eq. (6)
    (:mod:`~tracking.estimator`; zero: the paper's law).

    With ``propagate_q0`` the given ``q0_prev`` is carried to this step's thrust direction
    (:func:`~tracking.attitude.transport_q0`); otherwise it is used as it is.
    ``with_V0 = False`` leaves ``V0`` (eq. (7)) at 0: the command does not depend on it (it
    enters ``V1``, ``V2`` and the jump logic only), and a prediction that wants the command
    alone saves its cost.
    """
    q_wb, omega_b = state.q_wb, state.omega_b
    p0 = sub(state.p_w, d[0])  # eq. (4) context
    v0 = sub(state.v_w, d[1])
    thr = thrust_reference(p0, v0, q_wb, omega_b, d[2], d[3], d[4], gains, accel_w)
    q0 = transport_q0(q0_prev, thr.r3) if propagate_q0 else q0_prev
    q1 = bs.error_quaternion(q_wb, q0)
    omega0, omega0_d = omega0_and_rate(q0, thr.r3_d, thr.r3_dd)

    K, kp, kv, a, b, c, k = gains.K, gains.kp, gains.kv, gains.a, gains.b, gains.c, gains.k
    beta = gains.coupling  # V1 = beta V0 + 2k(1 - h eta1): omega1* (9) scales with beta
    _, g_v = sat.grad_V0(p0, v0, K, kp, kv, a, b, c)
    g_v = scale(beta, g_v)
    g_v_d = scale(beta, sat.grad_V0_v_rate(p0, v0, thr.r_d, thr.v0_d, K, kp, kv, a, b, c))
    rel = bs.relative_rate(q0, omega_b, omega0)
    q1_d = bs.error_quaternion_rate(q1, rel)
    w1 = bs.omega1_star_unit(thr.F, q1, g_v, k)
    w1_d = bs.omega1_star_unit_rate(thr.F, thr.F_d, q1, q1_d, g_v, g_v_d, k)
    V0 = sat.V0(p0, v0, K, kp, kv, a, b, c) if with_V0 else 0.0
    return AttitudeTerms(p0, v0, thr, q0, q1, omega0, omega0_d, V0, w1, w1_d, rel, beta * V0)


@kernel
def feedback(
    terms: AttitudeTerms, omega_b: Vec3, h: float, gains: Gains, alpha_b: Vec3
) -> LawOutput:
    """The feedback of Section IV for a given ``h``: ``T = T0`` and the torque law, for the
    vehicle whose unmodelled angular acceleration is estimated as ``alpha_b`` (body; zero:
    the paper's law)."""
    k = gains.k
    omega1_star = scale(h, terms.omega1_star_unit)
    omega1_star_d = scale(h, terms.omega1_star_unit_d)
    omega1 = bs.omega1_for(h, terms.omega1_star_unit, terms.rel)
    V1 = bs.V1(terms.V0_weighted, terms.q1[0], h, k)
    V2 = bs.V2(V1, omega1)
    u2 = bs.kappa2(omega1, terms.q1, h, k, gains.Gamma)
    M = bs.torque(
        omega_b, terms.omega0, terms.omega0_d, terms.q0, omega1_star_d, u2, gains.J, alpha_b
    )
    thrust = terms.thrust.T0
    if gains.thrust_cut and bs.thrust_points_away(terms.q1, terms.thrust.r3):
        thrust = 0.0
    return LawOutput(thrust, M, h, V1, V2, omega1_star, omega1_star_d, omega1, u2)


@kernel
def evaluate(
    state: MeasuredState,
    d: Derivatives,
    q0: Quat,
    h: float,
    gains: Gains,
    accel_w: Vec3,
    alpha_b: Vec3,
) -> tuple[AttitudeTerms, LawOutput]:
    """The continuous-time feedback at the controller state ``(q0, h)``: no jump, no update
    (``accel_w``, ``alpha_b``: the estimate, :mod:`~tracking.estimator`)."""
    terms = attitude_terms(state, d, q0, False, gains, accel_w)
    return terms, feedback(terms, state.omega_b, h, gains, alpha_b)


@kernel
def step(
    p_w: Vec3,
    v_w: Vec3,
    q_wb: Quat,
    omega_b: Vec3,
    pd: Vec3,
    pd_d: Vec3,
    pd_dd: Vec3,
    pd_ddd: Vec3,
    pd_dddd: Vec3,
    q0_prev: Quat,
    has_q0: bool,
    h_prev: float,
    gains: Gains,
    accel_w: Vec3,
    alpha_b: Vec3,
) -> StepOutput:
    """One sample of the hybrid controller (13) with the feedback (14), for the estimate
    ``accel_w``, ``alpha_b`` of what the model misses (:mod:`~tracking.estimator`;
    zeros: the paper's law).

    ``has_q0`` false starts the controller: ``q0`` is set to ``R0(0)`` of
    :func:`~tracking.attitude.initial_q0` before the jump logic runs. With
    ``gains.yaw_reanchor_rad > 0`` the heading of ``q0`` is re-anchored before it, when the
    twist of ``q1`` about ``r3`` exceeds it (:mod:`~tracking.attitude`; not the
    paper's, off by default).
    """
    state = MeasuredState(p_w, v_w, q_wb, omega_b)
    d = (pd, pd_d, pd_dd, pd_ddd, pd_dddd)
    if gains.kind == CONTROLLER_GEOMETRIC:
        return geometric_step(state, d, h_prev, gains, accel_w, alpha_b)
    if has_q0:
        q0_start = q0_prev
        propagate = True
    else:
        # R0(0): the thrust direction does not depend on q0, so evaluate it with any q0.
        p0, v0 = sub(state.p_w, d[0]), sub(state.v_w, d[1])
        thr0 = thrust_reference(p0, v0, state.q_wb, state.omega_b, d[2], d[3], d[4], gains, accel_w)
        q0_start = initial_q0(thr0.r3)
        propagate = False
    terms = attitude_terms(state, d, q0_start, propagate, gains, accel_w)
    if gains.yaw_reanchor_rad > 0.0 and h_prev * terms.q1[0] > 0.0:
        twist_rad, twist = heading_twist(terms.q1, terms.thrust.r3)
        if twist_rad > gains.yaw_reanchor_rad:
            q0_anchored = reanchor_heading(terms.q0, twist)
            terms = attitude_terms(state, d, q0_anchored, False, gains, accel_w)
    k = gains.k
    eta1 = terms.q1[0]
    w1, rel = terms.omega1_star_unit, terms.rel
    V0w = terms.V0_weighted
    V2_plus = bs.V2(bs.V1(V0w, eta1, 1.0, k), bs.omega1_for(1.0, w1, rel))
    V2_minus = bs.V2(bs.V1(V0w, eta1, -1.0, k), bs.omega1_for(-1.0, w1, rel))
    gap = jump_gap(gains.jump_rule, h_prev, eta1, V2_plus, V2_minus, k)
    # jump map (13d): the other h is the minimizer; or a baseline's rule (hybrid.next_h)
    h, jumped = next_h(gains.kind, h_prev, eta1, in_jump_set(gap, gains.delta))
    law = feedback(terms, state.omega_b, h, gains, alpha_b)
    V2_before = V2_plus if h_prev > 0.0 else V2_minus
    return StepOutput(terms, law, h_prev, jumped, gap, V2_before)


@kernel
def geometric_step(
    state: MeasuredState,
    d: Derivatives,
    h_prev: float,
    gains: Gains,
    accel_w: Vec3,
    alpha_b: Vec3,
) -> StepOutput:
    """A step of the geometric baseline (:mod:`~tracking.geometric`) in the hybrid
    step's output: ``q0`` is ``Rd``, ``q1 = q ⊗ Rd^-1``, ``omega0`` the desired body rate (so
    ``|omega - omega0|`` is ``|e_W|``); ``h`` never changes; the Lyapunov and backstepping
    terms of the hybrid law are zero (they do not exist for this controller); the errors and
    eq. (6) are kept for the diagnostics."""
    geo = geometric.control(state, d, gains, accel_w, alpha_b)
    zero = (0.0, 0.0, 0.0)
    q_wb = state.q_wb
    p0, v0 = sub(state.p_w, d[0]), sub(state.v_w, d[1])
    thr = thrust_reference(p0, v0, q_wb, state.omega_b, d[2], d[3], d[4], gains, accel_w)
    terms = AttitudeTerms(
        p0, v0, thr, geo.q_d, bs.error_quaternion(q_wb, geo.q_d), geo.omega_d_b,
        zero, 0.0, zero, zero, zero, 0.0,
    )  # fmt: skip
    out = LawOutput(geo.thrust_n, geo.torque_b_nm, h_prev, 0.0, 0.0, zero, zero, zero, zero)
    return StepOutput(terms, out, h_prev, False, 0.0, 0.0)


@kernel
def omega_error(omega_b: Vec3, omega0_b: Vec3) -> float:
    """``|omega - omega0|`` [rad/s] (Fig. 1)."""
    return norm(sub(omega_b, omega0_b))
