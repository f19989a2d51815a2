"""Saturated feedback for the double integrator (Appendix A).

The position error dynamics (eq. 4) ``p0' = v0, v0' = u0`` are stabilized per axis by

    u0_i = -sigma_K(r_i),   r_i = kp p0_i + kv v0_i                       (Proposition 1)

with the K-saturation ``sigma_K(s) = K tanh(s / K)`` (Definition 7; the paper asks only for a
smooth non-decreasing K-saturation, and Proposition 1's strict decrease needs
``sigma_K' > 0``, true for tanh). The Lyapunov function is eq. (16):

    V0 = sum_i 1/2 [sigma_K(r_i), v0_i] P [sigma_K(r_i), v0_i]^T + int_0^{r_i} sigma_K,

``P = [[a, -b], [-b, c]]`` positive definite, ``kp = c``, ``kv = a c / b``.

All functions work per axis on 3-tuples. Time derivatives take ``r'`` (and ``r''``) as inputs:
they are exact chain-rule expressions, no differencing.
"""

from __future__ import annotations

import math

from base._jit import kernel
from base.vec3 import Vec3, dot

LOG2 = math.log(2.0)


@kernel
def sigma(s: float, K: float) -> float:
    """``sigma_K(s) = K tanh(s/K)`` (Definition 7)."""
    return K * math.tanh(s / K)


@kernel
def sigma_d(s: float, K: float) -> float:
    """``d sigma_K / ds = 1 - tanh(s/K)^2``."""
    t = math.tanh(s / K)
    return 1.0 - t * t


@kernel
def sigma_dd(s: float, K: float) -> float:
    """``d^2 sigma_K / ds^2 = -(2/K) tanh(s/K) (1 - tanh(s/K)^2)``."""
    t = math.tanh(s / K)
    return -2.0 / K * t * (1.0 - t * t)


@kernel
def sigma_integral(s: float, K: float) -> float:
    """``int_0^s sigma_K = K^2 log cosh(s/K)``, evaluated without overflow."""
    x = abs(s / K)
    return K * K * (x + math.log1p(math.exp(-2.0 * x)) - LOG2)


@kernel
def sigma3(r: Vec3, K: float) -> Vec3:
    return (sigma(r[0], K), sigma(r[1], K), sigma(r[2], K))


@kernel
def sigma3_d(r: Vec3, K: float) -> Vec3:
    return (sigma_d(r[0], K), sigma_d(r[1], K), sigma_d(r[2], K))


@kernel
def sigma3_dd(r: Vec3, K: float) -> Vec3:
    return (sigma_dd(r[0], K), sigma_dd(r[1], K), sigma_dd(r[2], K))


@kernel
def combined_error(p0: Vec3, v0: Vec3, kp: float, kv: float) -> Vec3:
    """``r = kp p0 + kv v0`` (Proposition 1)."""
    return (kp * p0[0] + kv * v0[0], kp * p0[1] + kv * v0[1], kp * p0[2] + kv * v0[2])


@kernel
def u0_law(p0: Vec3, v0: Vec3, K: float, kp: float, kv: float) -> Vec3:
    """``u0_i = -sigma_K(kp p0_i + kv v0_i)`` (Proposition 1)."""
    s = sigma3(combined_error(p0, v0, kp, kv), K)
    return (-s[0], -s[1], -s[2])


@kernel
def u0_rate(r: Vec3, r_d: Vec3, K: float) -> Vec3:
    """``u0' = -sigma_K'(r) r'`` per axis."""
    s1 = sigma3_d(r, K)
    return (-s1[0] * r_d[0], -s1[1] * r_d[1], -s1[2] * r_d[2])


@kernel
def u0_second_rate(r: Vec3, r_d: Vec3, r_dd: Vec3, K: float) -> Vec3:
    """``u0'' = -(sigma_K''(r) r'^2 + sigma_K'(r) r'')`` per axis."""
    s1 = sigma3_d(r, K)
    s2 = sigma3_dd(r, K)
    return (
        -(s2[0] * r_d[0] * r_d[0] + s1[0] * r_dd[0]),
        -(s2[1] * r_d[1] * r_d[1] + s1[1] * r_dd[1]),
        -(s2[2] * r_d[2] * r_d[2] + s1[2] * r_dd[2]),
    )


@kernel
def V0(p0: Vec3, v0: Vec3, K: float, kp: float, kv: float, a: float, b: float, c: float) -> float:
    """Eq. (16)."""
    total = 0.0
    for i in range(3):
        r = kp * p0[i] + kv * v0[i]
        s = sigma(r, K)
        total += 0.5 * (a * s * s - 2.0 * b * s * v0[i] + c * v0[i] * v0[i])
        total += sigma_integral(r, K)
    return total


@kernel
def _grad_V0_axis(
    p: float, v: float, K: float, kp: float, kv: float, a: float, b: float, c: float
) -> tuple[float, float]:
    r = kp * p + kv * v
    s = sigma(r, K)
    A = (a * s - b * v) * sigma_d(r, K) + s
    return kp * A, kv * A + c * v - b * s


@kernel
def grad_V0(
    p0: Vec3, v0: Vec3, K: float, kp: float, kv: float, a: float, b: float, c: float
) -> tuple[Vec3, Vec3]:
    """``(dV0/dp0, dV0/dv0)`` of eq. (16).

    Per axis, with ``s = sigma_K(r)``, ``s' = sigma_K'(r)`` and
    ``A = (a s - b v0) s' + s``: ``dV0/dp0 = kp A`` and ``dV0/dv0 = kv A + c v0 - b s``.
    """
    x = _grad_V0_axis(p0[0], v0[0], K, kp, kv, a, b, c)
    y = _grad_V0_axis(p0[1], v0[1], K, kp, kv, a, b, c)
    z = _grad_V0_axis(p0[2], v0[2], K, kp, kv, a, b, c)
    return (x[0], y[0], z[0]), (x[1], y[1], z[1])


@kernel
def _grad_V0_v_rate_axis(
    r: float,
    v: float,
    r_d: float,
    v_d: float,
    K: float,
    kv: float,
    a: float,
    b: float,
    c: float,
) -> float:
    """One axis of :func:`grad_V0_v_rate`, at the combined error ``r = kp p + kv v``."""
    s = sigma(r, K)
    s1 = sigma_d(r, K)
    s_t = s1 * r_d  # d/dt sigma(r)
    s1_t = sigma_dd(r, K) * r_d  # d/dt sigma'(r)
    A_t = (a * s_t - b * v_d) * s1 + (a * s - b * v) * s1_t + s_t
    return kv * A_t + c * v_d - b * s_t


@kernel
def grad_V0_v_rate(
    p0: Vec3,
    v0: Vec3,
    r_d: Vec3,
    v0_d: Vec3,
    K: float,
    kp: float,
    kv: float,
    a: float,
    b: float,
    c: float,
) -> Vec3:
    """``d/dt (dV0/dv0)`` given ``r'`` and ``v0'`` (chain rule of :func:`grad_V0`)."""
    r = combined_error(p0, v0, kp, kv)
    return (
        _grad_V0_v_rate_axis(r[0], v0[0], r_d[0], v0_d[0], K, kv, a, b, c),
        _grad_V0_v_rate_axis(r[1], v0[1], r_d[1], v0_d[1], K, kv, a, b, c),
        _grad_V0_v_rate_axis(r[2], v0[2], r_d[2], v0_d[2], K, kv, a, b, c),
    )


@kernel
def W0(p0: Vec3, v0: Vec3, K: float, kp: float, kv: float, a: float, b: float, c: float) -> float:
    """``W0 = -<grad V0, (v0, u0)>`` (proof of Proposition 1): positive away from the origin."""
    gp, gv = grad_V0(p0, v0, K, kp, kv, a, b, c)
    u0 = u0_law(p0, v0, K, kp, kv)
    return -(dot(gp, v0) + dot(gv, u0))
