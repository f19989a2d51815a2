"""Quaternion conventions of the whole code base (the paper's Section II).

A quaternion is ``q = (eta, eps1, eps2, eps3)``: scalar first, unit norm. ``q_wb`` is the
attitude of the body frame ``b`` in the world frame ``w``: ``R(q_wb)`` maps body vectors to
world vectors, ``v_w = R(q_wb) v_b = q_wb ⊗ ν(v_b) ⊗ q_wb^-1``.

* ``R(q) = I + 2 eta S(eps) + 2 S(eps)^2`` (Rodrigues formula)
* ``q1 ⊗ q2 = (eta1 eta2 - eps1·eps2, eta1 eps2 + eta2 eps1 + eps1 × eps2)``
* ``q^-1 = (eta, -eps)``, ``ν(v) = (0, v)``
* ``q ⊗ ν(ω) = [q]⊗ ω`` with ``[q]⊗ = [[-eps^T], [eta I + S(eps)]]``. The paper prints the
  first row as ``+eps^T``; its own product gives ``-eps^T`` (docs/paper.md, "Misprints and
  corrections").
* kinematics ``q' = 1/2 q ⊗ ν(ω)`` with ``ω`` the body angular rate (eq. 2c).

Double cover
------------
``q`` and ``-q`` give the same ``R`` but are *different points* for the hybrid tracker (the
whole point of its logic variable ``h``). Nothing here that carries a sign goes through a
rotation matrix or Euler angles; normalization divides by the (positive) norm and never flips
the sign. ``rotation_matrix`` exists for display and tests only.
"""

from __future__ import annotations

import math

from base._jit import kernel
from base.vec3 import Mat3, Vec3, cross, dot

Quat = tuple[float, float, float, float]

IDENTITY: Quat = (1.0, 0.0, 0.0, 0.0)


@kernel
def multiply(q1: Quat, q2: Quat) -> Quat:
    """The paper's product ``q1 ⊗ q2`` (Section II)."""
    e1, x1, y1, z1 = q1
    e2, x2, y2, z2 = q2
    return (
        e1 * e2 - (x1 * x2 + y1 * y2 + z1 * z2),
        e1 * x2 + e2 * x1 + (y1 * z2 - z1 * y2),
        e1 * y2 + e2 * y1 + (z1 * x2 - x1 * z2),
        e1 * z2 + e2 * z1 + (x1 * y2 - y1 * x2),
    )


@kernel
def inverse(q: Quat) -> Quat:
    """``q^-1 = (eta, -eps)`` for a unit quaternion."""
    return (q[0], -q[1], -q[2], -q[3])


@kernel
def negate(q: Quat) -> Quat:
    """``-q``: the same attitude, the other point of the double cover."""
    return (-q[0], -q[1], -q[2], -q[3])


@kernel
def norm(q: Quat) -> float:
    return math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])


@kernel
def normalize(q: Quat) -> Quat:
    """Divide by the norm; the sign of ``q`` is kept."""
    n = norm(q)
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


@kernel
def vector_part(q: Quat) -> Vec3:
    return (q[1], q[2], q[3])


@kernel
def pure(v: Vec3) -> Quat:
    """``ν(v) = (0, v)``."""
    return (0.0, v[0], v[1], v[2])


@kernel
def rotate(q: Quat, v: Vec3) -> Vec3:
    """``R(q) v = v + 2 eta (eps × v) + 2 eps × (eps × v)`` (Rodrigues, Section II)."""
    eps = (q[1], q[2], q[3])
    t = cross(eps, v)
    tt = cross(eps, t)
    eta2 = 2.0 * q[0]
    return (
        v[0] + eta2 * t[0] + 2.0 * tt[0],
        v[1] + eta2 * t[1] + 2.0 * tt[1],
        v[2] + eta2 * t[2] + 2.0 * tt[2],
    )


@kernel
def rotate_inverse(q: Quat, v: Vec3) -> Vec3:
    """``R(q)^T v = R(q^-1) v``."""
    return rotate((q[0], -q[1], -q[2], -q[3]), v)


@kernel
def rotation_matrix(q: Quat) -> Mat3:
    """``R(q)`` as rows; for display and tests (it loses the sign of ``q``)."""
    e, x, y, z = q
    return (
        (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - e * z), 2.0 * (x * z + e * y)),
        (2.0 * (x * y + e * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - e * x)),
        (2.0 * (x * z - e * y), 2.0 * (y * z + e * x), 1.0 - 2.0 * (x * x + y * y)),
    )


@kernel
def skew(x: Vec3) -> Mat3:
    """``S(x)``, with ``S(x) y = x × y`` (Section II)."""
    return ((0.0, -x[2], x[1]), (x[2], 0.0, -x[0]), (-x[1], x[0], 0.0))


@kernel
def left_matrix(q: Quat) -> tuple[Vec3, Vec3, Vec3, Vec3]:
    """``[q]⊗`` (4x3, rows), so that ``q ⊗ ν(ω) = [q]⊗ ω``; first row ``-eps^T``."""
    e, x, y, z = q
    return ((-x, -y, -z), (e, -z, y), (z, e, -x), (-y, x, e))


@kernel
def derivative(q: Quat, omega_b: Vec3) -> Quat:
    """``q' = 1/2 q ⊗ ν(ω)`` (eq. 2c), ``omega_b`` the body rate."""
    e = q[0]
    eps = (q[1], q[2], q[3])
    c = cross(eps, omega_b)
    return (
        -0.5 * dot(eps, omega_b),
        0.5 * (e * omega_b[0] + c[0]),
        0.5 * (e * omega_b[1] + c[1]),
        0.5 * (e * omega_b[2] + c[2]),
    )


@kernel
def from_axis_angle(axis: Vec3, angle_rad: float) -> Quat:
    """Rotation by ``angle_rad`` about the unit ``axis``; ``eta = cos(angle/2)``."""
    s = math.sin(0.5 * angle_rad)
    return (math.cos(0.5 * angle_rad), s * axis[0], s * axis[1], s * axis[2])


@kernel
def between(a: Vec3, b: Vec3) -> Quat:
    """The minimal rotation taking unit vector ``a`` to unit vector ``b``: ``R(q) a = b``.

    Its axis is ``a × b`` (perpendicular to both) and ``eta >= 0``. For ``b = -a`` the axis is
    any unit vector perpendicular to ``a``.
    """
    c = dot(a, b)
    ax = cross(a, b)
    w = 1.0 + c
    if w < 1e-12:
        # Antiparallel: rotate by pi about an axis perpendicular to a.
        p = cross(a, (1.0, 0.0, 0.0)) if abs(a[0]) < 0.9 else cross(a, (0.0, 1.0, 0.0))
        n = math.sqrt(dot(p, p))
        return (0.0, p[0] / n, p[1] / n, p[2] / n)
    return normalize((w, ax[0], ax[1], ax[2]))


@kernel
def is_finite(q: Quat) -> bool:
    return (
        math.isfinite(q[0]) and math.isfinite(q[1]) and math.isfinite(q[2]) and math.isfinite(q[3])
    )


def euler_zyx_deg(q: Quat) -> tuple[float, float, float]:
    """Roll, pitch, yaw in degrees (ZYX), for display only: Euler angles lose the sign of ``q``."""
    e, x, y, z = q
    roll = math.atan2(2.0 * (e * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (e * y - z * x))))
    yaw = math.atan2(2.0 * (e * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (math.degrees(roll), math.degrees(pitch), math.degrees(yaw))
