"""Run-time watch of Assumption 2: the desired thrust direction (6b) must be defined.

The tracker computes ``r3 = F / |F|`` with ``F = u0(p0, v0) + g e3 + pd''`` (6) and divides by
``|F|`` again in the derivatives of ``r3``; near ``|F| = 0`` the torque grows without bound and
at ``|F| = 0`` the compiled step raises. Assumption 2 (5), checked at load, keeps ``|F|``
away from zero: ``u0`` is saturated per axis at ``K``, so ``F_z >= g - K - max|pd''_z| > 0``.
In flight that bound can still be lost: a ground station may raise ``K`` (``HT_KSAT``, checked
against ``g`` only), or a reference may ask for more than the load-time check saw. This module
evaluates ``|F|`` before the tracker runs; below ``failsafe.min_thrust_accel_m_s2`` the
controller raises a fault and commands :func:`runtime.failsafe.brake_hover` instead.
"""

from __future__ import annotations

from base._jit import kernel
from base.loop import ReferenceSample, VehicleState
from base.vec3 import Vec3, norm, sub
from tracking.gains import Gains
from tracking.saturated import u0_law


def desired_thrust_accel_m_s2(
    state: VehicleState, reference: ReferenceSample, gains: Gains
) -> float:
    """``|F| = |u0(p0, v0) + g e3 + pd''|`` [m/s^2] of eq. (6).

    ``p0 = p - pd`` and ``v0 = v - pd'`` are the errors of Proposition 1.
    """
    p0 = sub(state.p_w, reference.p_w)
    v0 = sub(state.v_w, reference.v_w)
    return thrust_accel_norm(p0, v0, reference.a_w, gains, (0.0, 0.0, 0.0))


@kernel
def thrust_accel_norm(p0_w: Vec3, v0_w: Vec3, pd_dd_w: Vec3, gains: Gains, accel_w: Vec3) -> float:
    """``|F|`` [m/s^2] of eq. (6) from the errors ``p0``, ``v0``, ``pd''`` and the estimate
    ``a_hat`` of the unmodelled acceleration (world; :mod:`tracking.estimator`)."""
    u0 = u0_law(p0_w, v0_w, gains.K, gains.kp, gains.kv)
    a = sub(pd_dd_w, accel_w)
    return norm((u0[0] + a[0], u0[1] + a[1], u0[2] + gains.g + a[2]))


def holds(f_norm_m_s2: float, min_thrust_accel_m_s2: float) -> bool:
    """Assumption 2 holds with margin (a NaN ``|F|`` does not hold)."""
    return f_norm_m_s2 >= min_thrust_accel_m_s2
