"""A baseline: the geometric tracking controller on SE(3) of Lee, Leok and McClamroch (2010).

T. Lee, M. Leok, N. H. McClamroch, "Geometric tracking control of a quadrotor UAV on SE(3)",
IEEE CDC 2010, Section III: the field's standard almost-globally attractive tracker, flown
here on the same loop as the hybrid law (``tracker.kind = "geometric"``). Written in the
paper's frames (world z up, thrust along body ``+e3``: Lee's z-down signs flipped), with
``R = R(q)``, its columns ``r1, r2, r3``, and ``Rd`` with columns ``d1, d2, d3``:

    e_x = p - pd,  e_v = v - pd'
    A   = -k_x e_x - k_v e_v + m g e3 + m pd''            desired force [N]
    f   = A . r3                                           thrust [N]
    d3  = A / |A|,  d2 = (d3 × b1d) / |d3 × b1d|,  d1 = d2 × d3,   b1d = e1 (heading east)
    e_R = 1/2 vee(Rd^T R - R^T Rd),  e_W = omega - R^T Rd omega_d
    M   = -k_R e_R - k_W e_W + omega × J omega - J (S(omega) R^T Rd omega_d - R^T Rd omega_d')

With an estimate of what the model misses (:mod:`.estimator`: ``a_hat`` world, ``alpha_hat``
body), ``pd''`` becomes ``pd'' - a_hat`` in ``A`` and in the acceleration the model predicts,
and ``M`` loses ``J alpha_hat``: the same estimate the hybrid law takes, so that the two are
compared like with like (``tracker.estimator = "none"``: Lee et al.'s law, bit for bit).

``omega_d = vee(Rd^T Rd')`` is computed exactly from ``A'``, with the acceleration the model
predicts under the thrust the vehicle can make (``p'' = -g e3 + (max(f, 0)/m) r3``: rotors do
not push down) and ``pd'''``. Lee et al. take ``f`` as it is; past 90 deg of tilt it is
negative, and its phantom acceleration turns ``d3`` after the vehicle's own thrust axis, so
``omega_d`` leads the vehicle on to upside down: from 150 deg of roll at hover it ended inverted
and fell (found by ``hytrack sweep``); with the clamp it rights itself. ``omega_d'`` is
taken as zero (it needs ``A''``, hence ``f'``; on the Section V ellipse, ``nu0 = 0.9 rad/s``,
it is small): the one simplification, stated. The controller has no ``h`` and no ``q0``
state: it cannot tell ``q`` from ``-q`` and never jumps. Its attraction is almost global: from
attitudes near ``R^T Rd`` a rotation of ``pi`` (the unstable equilibria of ``e_R``) it can be
slow to leave.

Gains (``tracker.geometric_kx``, ``_kv``, ``_kR``, ``_kW``): Lee et al.'s own (``k_x = 16 m``,
``k_v = 5.6 m``, ``k_R = 8.81``, ``k_W = 2.54`` for ``J = diag(0.082, 0.0845, 0.1377)``),
scaled to this vehicle's mass and to its roll inertia (``0.029125 / 0.082``): 24, 8.4, 3.13,
0.90.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from base import quat
from base._jit import kernel
from base.loop import MeasuredState
from base.quat import Quat
from base.vec3 import Vec3, add, cross, dot, matvec, norm, scale, sub
from tracking.gains import Gains
from tracking.reference import Derivatives

E1 = (1.0, 0.0, 0.0)
E2 = (0.0, 1.0, 0.0)
E3 = (0.0, 0.0, 1.0)


class GeometricOutput(NamedTuple):
    thrust_n: float
    torque_b_nm: Vec3
    q_d: Quat
    """``Rd`` as a unit quaternion (``eta >= 0``), world from desired body."""
    omega_d_b: Vec3
    """``R^T Rd omega_d`` [rad/s], the desired rate in body axes: ``e_W = omega - this``."""


@kernel
def _unit(a: Vec3) -> tuple[Vec3, float]:
    n = norm(a)
    return scale(1.0 / n, a), n


@kernel
def _unit_rate(u: Vec3, a_d: Vec3, n: float) -> Vec3:
    """``d/dt (a/|a|)`` for the unit vector ``u = a/|a|``: ``(a' - (u . a') u) / |a|``."""
    return scale(1.0 / n, sub(a_d, scale(dot(u, a_d), u)))


@kernel
def quaternion_of_columns(c1: Vec3, c2: Vec3, c3: Vec3) -> Quat:
    """The unit quaternion (``eta >= 0``) of the rotation with columns ``c1, c2, c3``."""
    m00, m11, m22 = c1[0], c2[1], c3[2]
    trace = m00 + m11 + m22
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = (0.25 * s, (c2[2] - c3[1]) / s, (c3[0] - c1[2]) / s, (c1[1] - c2[0]) / s)
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = ((c2[2] - c3[1]) / s, 0.25 * s, (c2[0] + c1[1]) / s, (c3[0] + c1[2]) / s)
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((c3[0] - c1[2]) / s, (c2[0] + c1[1]) / s, 0.25 * s, (c3[1] + c2[2]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((c1[1] - c2[0]) / s, (c3[0] + c1[2]) / s, (c3[1] + c2[2]) / s, 0.25 * s)
    if q[0] < 0.0:
        q = (-q[0], -q[1], -q[2], -q[3])
    return quat.normalize(q)


@kernel
def control(
    state: MeasuredState, d: Derivatives, gains: Gains, accel_w: Vec3, alpha_b: Vec3
) -> GeometricOutput:
    """Thrust and torque of the geometric controller (module notes) at the measured ``state``
    and the reference ``d`` (``pd`` and its derivatives; the fourth is not used), for the
    estimate ``accel_w``, ``alpha_b`` of what the model misses (module notes; zeros: Lee et
    al.'s law)."""
    m, g, J = gains.mass_kg, gains.g, gains.J
    kx, kv, kR, kW = gains.geometric_kx, gains.geometric_kv, gains.geometric_kR, gains.geometric_kW
    q_wb, omega_b = state.q_wb, state.omega_b
    pd_dd, pd_ddd = d[2], d[3]
    e_x, e_v = sub(state.p_w, d[0]), sub(state.v_w, d[1])
    pd_dd_model = sub(pd_dd, accel_w)  # the acceleration to ask of the model
    A = add(scale(-kx, e_x), add(scale(-kv, e_v), add(scale(m * g, E3), scale(m, pd_dd_model))))
    r1, r2, r3 = quat.rotate(q_wb, E1), quat.rotate(q_wb, E2), quat.rotate(q_wb, E3)
    f = dot(A, r3)
    # eq. (2b) with the estimate, under the thrust it can make
    accel = add(scale(-1.0, sub(scale(g, E3), accel_w)), scale(max(f, 0.0) / m, r3))
    A_d = add(scale(-kx, e_v), add(scale(-kv, sub(accel, pd_dd)), scale(m, pd_ddd)))
    d3, nA = _unit(A)
    d3_d = _unit_rate(d3, A_d, nA)
    c, nc = _unit(cross(d3, E1))
    c_d = _unit_rate(c, cross(d3_d, E1), nc)
    d2, d2_d = c, c_d
    d1 = cross(d2, d3)
    d1_d = add(cross(d2_d, d3), cross(d2, d3_d))
    omega_d = (dot(d3, d2_d), dot(d1, d3_d), dot(d2, d1_d))  # vee(Rd^T Rd')
    e_R = (
        0.5 * (dot(d3, r2) - dot(d2, r3)),
        0.5 * (dot(d1, r3) - dot(d3, r1)),
        0.5 * (dot(d2, r1) - dot(d1, r2)),
    )
    w_d_world = add(scale(omega_d[0], d1), add(scale(omega_d[1], d2), scale(omega_d[2], d3)))
    w_d_b = quat.rotate_inverse(q_wb, w_d_world)  # R^T Rd omega_d
    e_W = sub(omega_b, w_d_b)
    gyro = cross(omega_b, matvec(J, omega_b))
    feedforward = matvec(J, cross(omega_b, w_d_b))  # J S(omega) R^T Rd omega_d (omega_d' = 0)
    M = sub(add(scale(-kR, e_R), add(scale(-kW, e_W), gyro)), feedforward)
    if gains.estimator != 0:  # less J alpha_hat (kept out of the plain law, bit for bit)
        M = sub(M, matvec(J, alpha_b))
    return GeometricOutput(f, M, quaternion_of_columns(d1, d2, d3), w_d_b)
