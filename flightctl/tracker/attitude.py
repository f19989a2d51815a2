"""The reference attitude ``q0`` and its body rate ``omega0`` (Section III, after eq. 6).

``q0`` is a state of the controller with ``q0' = 1/2 q0 ⊗ ν(omega0)`` and

    omega0 = S(e3) R0^T (R0 e3)' = e3 × (R0^T r3')

(the paper prints ``d/dt(R0)``; dimensionally it is the derivative of the thrust direction
``r3 = R0 e3``, NOTES.md). With ``e3^T omega0 = 0`` this gives ``R0' = R0 S(omega0)`` and keeps
``R0 e3 = r3``. Differentiating, with ``(R0^T)' = -S(omega0) R0^T``:

    omega0' = e3 × (R0^T r3'' - omega0 × R0^T r3').

Discrete propagation of ``q0``
------------------------------
Between controller steps ``q0`` is carried by parallel transport along the chord of the
thrust direction: ``q0_k = between(R(q0_{k-1}) e3, r3_k) ⊗ q0_{k-1}``. In world coordinates
the continuous flow rotates ``R0`` at ``R0 omega0 = r3 × r3'``, a rotation about an axis
perpendicular to ``r3``; the minimal rotation between consecutive thrust directions is the same
motion along a geodesic chord. So:

* ``R0 e3 = r3`` holds exactly (to rounding) at every step: the thrust axis never drifts;
* the body rotation axis has no ``e3`` part, as ``e3^T omega0 = 0`` requires;
* the only discretization error is in the free yaw about ``r3`` (second order in the step);
* ``q0`` moves continuously (``eta`` of each increment is near 1): its sign is never lost.

``R0(0)`` is any rotation with ``R0 e3 = r3(0)`` (the yaw is free); we take the minimal tilt
from the world frame, ``between(e3, r3(0))``.
"""

from __future__ import annotations

from base import quat
from base._jit import kernel
from base.quat import Quat
from base.vec3 import E3, Vec3, cross, sub


@kernel
def initial_q0(r3: Vec3) -> Quat:
    """``q0(0)``: the minimal rotation taking ``e3`` to ``r3(0)`` (yaw zero, ``eta >= 0``)."""
    return quat.between(E3, r3)


@kernel
def transport_q0(q0_prev: Quat, r3: Vec3) -> Quat:
    """Carry ``q0`` to the new thrust direction ``r3`` by parallel transport (module notes)."""
    axis_prev = quat.rotate(q0_prev, E3)
    return quat.normalize(quat.multiply(quat.between(axis_prev, r3), q0_prev))


@kernel
def omega0_and_rate(q0: Quat, r3_d: Vec3, r3_dd: Vec3) -> tuple[Vec3, Vec3]:
    """``(omega0, omega0')`` [rad/s, rad/s^2], reference body frame (module notes)."""
    y = quat.rotate_inverse(q0, r3_d)  # R0^T r3'
    omega0 = cross(E3, y)
    z = sub(quat.rotate_inverse(q0, r3_dd), cross(omega0, y))
    return omega0, cross(E3, z)
