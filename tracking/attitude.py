"""The reference attitude ``q0`` and its body rate ``omega0`` (Section III, after eq. 6).

``q0`` is a state of the controller with ``q0' = 1/2 q0 ⊗ ν(omega0)`` and

    omega0 = S(e3) R0^T (R0 e3)' = e3 × (R0^T r3')

(the paper prints ``d/dt(R0)``; dimensionally it is the derivative of the thrust direction
``r3 = R0 e3``, docs/paper.md). With ``e3^T omega0 = 0`` this gives ``R0' = R0 S(omega0)`` and
keeps ``R0 e3 = r3``. Differentiating, with ``(R0^T)' = -S(omega0) R0^T``:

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

Re-anchoring the heading of ``q0`` (``tracker.yaw_reanchor_rad``, off by default)
-------------------------------------------------------------------------------
The heading of ``q0`` about ``r3`` is free: the position loop needs only ``R0 e3 = r3``. The
paper keeps it as a state and the torque law turns the vehicle to it, ``-h k eps1`` in (14)
working on the whole error ``q1``. A quadrotor's yaw torque is a few tenths of a N m (rotor
drag, and the mixer gives it up first), so a vehicle spun up at 6 rad/s about its thrust axis
drifts far from that heading before it can stop, and the law then asks for a large turn back
that the vehicle cannot make while it rights itself. Re-anchoring gives up the heading instead.
Split the error quaternion into its twist about ``r3`` and the rest (swing-twist):

    q1 = s ⊗ t,    t = (eta1, (eps1 . r3) r3) / |(eta1, (eps1 . r3) r3)|   (sign: eta_t >= 0)

When ``h eta1 > 0`` and the twist angle ``2 atan2(|eps1 . r3|, |eta1|)`` exceeds the
threshold, ``q0 := t ⊗ q0``. ``t`` is a rotation about ``r3 = R0 e3``, so the thrust axis of
``q0`` stays ``r3`` and ``e3^T omega0 = 0`` still holds; the new error is the swing,
``q1 := s``, with ``|eta_s| >= |eta1|`` and the sign of ``eta1``: ``h eta1`` rises and the
attitude term ``2k(1 - h eta1)`` of ``V1`` (10a) falls. With ``h eta1 <= 0`` (the far side of
the hysteresis, where the law turns the vehicle through ``eta1 = 0`` or jumps) the same reset
would push ``eta1`` back against the law, so it waits (measured: one hard start in 200 held
upside down at ``eta1 = 0`` while falling). ``omega1`` (8) changes with ``q0`` and ``V2`` may rise:
the reset is not a jump of the paper's hybrid system (13) and the proof does not cover it. What
it does is measured (``benchmarks/bench_envelope.py``); with the threshold 0 (off) the law is
the paper's, bit for bit.
"""

from __future__ import annotations

import math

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
def heading_twist(q1: Quat, r3: Vec3) -> tuple[float, Quat]:
    """The twist of ``q1`` about ``r3``: its angle [rad] in ``[0, pi]`` and the unit
    quaternion ``t`` with ``eta_t >= 0`` (module notes: re-anchoring the heading)."""
    along = q1[1] * r3[0] + q1[2] * r3[1] + q1[3] * r3[2]
    sign = 1.0 if q1[0] >= 0.0 else -1.0
    angle = 2.0 * math.atan2(abs(along), abs(q1[0]))
    twist = (sign * q1[0], sign * along * r3[0], sign * along * r3[1], sign * along * r3[2])
    return angle, quat.normalize(twist)


@kernel
def reanchor_heading(q0: Quat, twist: Quat) -> Quat:
    """``q0 := t ⊗ q0``: the heading of ``q0`` turned by the twist of ``q1`` (module notes)."""
    return quat.normalize(quat.multiply(twist, q0))


@kernel
def omega0_and_rate(q0: Quat, r3_d: Vec3, r3_dd: Vec3) -> tuple[Vec3, Vec3]:
    """``(omega0, omega0')`` [rad/s, rad/s^2], reference body frame (module notes)."""
    y = quat.rotate_inverse(q0, r3_d)  # R0^T r3'
    omega0 = cross(E3, y)
    z = sub(quat.rotate_inverse(q0, r3_dd), cross(omega0, y))
    return omega0, cross(E3, z)
