"""Desired thrust and thrust direction, eq. (6), with their exact time derivatives.

    F   = u0(p0, v0) + g e3 + pd'' - a_hat   (the paper's ``f_d(pd')`` is ``pd''``)
    T0  = m |F|                              (6a)
    r3  = R0 e3 = F / |F|                    (6b)

The paper's ``f`` of (7c) and (9) is ``F = R0 e3 T0 / m``. ``a_hat`` is the estimate of the
acceleration the model misses (:mod:`tracking.estimator`; zero without one, and then
every value here is the paper's, bit for bit): the law is the paper's for the reference
acceleration ``pd'' - a_hat``.

Derivatives (needed by ``omega0'`` and ``omega1*'``) follow the chain rule through the model
(eq. 2, with the estimate) with the thrust ``T = T0`` applied:

    v0'  = R(q) e3 |F| - (g e3 - a_hat) - pd''
    v0'' = R(q) S(omega) e3 |F| + R(q) e3 |F|' - pd'''      (a_hat' = 0 between samples)
    r'   = kp v0' + kv v0''  ... see :func:`thrust_reference`

They need ``omega`` but not ``omega'``, so no torque enters: there is no algebraic loop.
"""

from __future__ import annotations

from typing import NamedTuple

from base import quat
from base._jit import kernel
from base.quat import Quat
from base.vec3 import E3, Vec3, add, axpy, cross, dot, norm, scale, sub
from tracking.gains import Gains
from tracking.saturated import combined_error, u0_law, u0_rate, u0_second_rate


class ThrustReference(NamedTuple):
    """Eq. (6) and the time derivatives along the closed loop."""

    u0: Vec3
    F: Vec3
    """Desired specific thrust vector ``F = f`` [m/s^2], world frame."""
    F_d: Vec3
    F_dd: Vec3
    F_norm: float
    F_norm_d: float
    T0: float
    """Thrust magnitude [N] (6a)."""
    r3: Vec3
    """Desired thrust direction ``R0 e3`` (6b), world frame, unit."""
    r3_d: Vec3
    r3_dd: Vec3
    v0_d: Vec3
    """``v0'`` along the model with ``T = T0``."""
    r_d: Vec3
    """``r' = kp v0 + kv v0'`` (argument of the saturations)."""


@kernel
def thrust_reference(
    p0: Vec3,
    v0: Vec3,
    q_wb: Quat,
    omega_b: Vec3,
    pd_dd: Vec3,
    pd_ddd: Vec3,
    pd_dddd: Vec3,
    gains: Gains,
    accel_w: Vec3,
) -> ThrustReference:
    """Evaluate eq. (6) and its first two time derivatives (exact, analytic), with the
    estimate ``accel_w`` of the unmodelled acceleration (world; ``(0, 0, 0)``: none)."""
    K, kp, kv = gains.K, gains.kp, gains.kv
    # g e3 - a_hat: the gravity the model flies in; exactly (0, 0, g) for a_hat = +0
    gravity = sub((0.0, 0.0, gains.g), accel_w)
    u0 = u0_law(p0, v0, K, kp, kv)
    F = add(add(u0, gravity), pd_dd)
    n = norm(F)
    r3 = scale(1.0 / n, F)

    # v0' = R(q) e3 T0/m - (g e3 - a_hat) - pd''   (eq. 2b with T = T0 = m |F|)
    b3 = quat.rotate(q_wb, E3)
    v0_d = sub(sub(scale(n, b3), gravity), pd_dd)
    r = combined_error(p0, v0, kp, kv)
    r_d = axpy(kp, v0, scale(kv, v0_d))

    # F' = u0' + pd'''; u0' needs only r'.
    u0_d = u0_rate(r, r_d, K)
    F_d = add(u0_d, pd_ddd)
    n_d = dot(r3, F_d)

    # v0'' = R(q) S(omega) e3 |F| + R(q) e3 |F|' - pd'''   (derivative of eq. 2b, T' = m |F|')
    b3_d = quat.rotate(q_wb, cross(omega_b, E3))
    v0_dd = sub(add(scale(n, b3_d), scale(n_d, b3)), pd_ddd)
    r_dd = axpy(kp, v0_d, scale(kv, v0_dd))
    u0_dd = u0_second_rate(r, r_d, r_dd, K)
    F_dd = add(u0_dd, pd_dddd)

    # r3 = F/n:  r3' = (F' - r3 n')/n,  r3'' = (F'' - 2 r3' n' - r3 n'')/n,
    # with n' = r3.F' and n'' = r3'.F' + r3.F''.
    r3_d = scale(1.0 / n, axpy(-n_d, r3, F_d))
    n_dd = dot(r3_d, F_d) + dot(r3, F_dd)
    r3_dd = scale(1.0 / n, sub(axpy(-2.0 * n_d, r3_d, F_dd), scale(n_dd, r3)))

    return ThrustReference(u0, F, F_d, F_dd, n, n_d, gains.mass_kg * n, r3, r3_d, r3_dd, v0_d, r_d)
