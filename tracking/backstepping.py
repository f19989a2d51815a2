"""Backstepping through the attitude: eqs. (7d), (8), (9), (10a), (14) and the torque law.

    q1      = q ⊗ q0^-1 = (eta1, eps1)                               (error quaternion)
    omega1* = (h/k) [0, 2 eta1 S(f) - 2 S(f) S(eps1)] grad V0         (9)
            = (2h/k) F × (eta1 g_v - eps1 × g_v),   g_v = dV0/dv0
    omega1  = omega1* + R0 (omega - omega0)                            (8)
    q1'     = 1/2 q1 ⊗ ν(omega1 - omega1*) = 1/2 q1 ⊗ ν(R0 (omega - omega0))   (7d)
    V1      = beta V0 + 2k (1 - h eta1)                                (10a), beta = 1
    V2      = V1 + 1/2 |omega1|^2                                      (Section IV)
    u2      = kappa2 = -Gamma omega1 - h k eps1                        (14)
    M       = S(omega) J omega
              + J (omega0' - S(omega0)(omega - omega0) + R0^T (-omega1*' + u2))

In (9) the ``[0 ...]`` block multiplies the ``p0`` half of the gradient by zero, leaving the
``v0`` half. With this choice the cross term of ``V0'`` cancels and
``V1' = -W0 + k h eps1^T omega1`` (docs/paper.md, "One controller step", step 6), so along flows
``V2' = -W0 - omega1^T Gamma omega1 <= 0``. The torque law makes ``omega1' = u2`` exactly.

``omega1*`` is linear in ``h``: the functions below compute it for ``h = +1`` and the caller
multiplies by ``h``, which lets the jump logic compare both values of ``h`` cheaply.

Flying inside a torque envelope (``tracker.coupling``, ``tracker.thrust_cut``)
------------------------------------------------------------------------------
The paper's ``V1`` is (10a) with ``beta = 1``. Any ``beta > 0`` gives the same proof: ``beta V0``
is as much a Lyapunov function of (4) as ``V0`` (Proposition 1), and the backstepping of
Section IV with ``beta V0`` in its place gives (9) with ``beta grad V0``: ``omega1*`` scales
with ``beta``, everything else is unchanged (Lemma 1 and Theorem 1 hold for every
``beta > 0``). ``omega1*`` is what the position loop asks of the attitude: the rotation that
cancels the cross term of ``V0'``. With Section V's gains it is ``(2/k)|F||dV0/dv0|``, 119
rad/s at the Section V start (1.4 m and 1.8 m/s off), and the torque that chases it 69 N m on
an Iris-class vehicle that makes about 1-2.5 N m. ``beta`` weighs the position error against
the attitude error in ``V1``: a small ``beta`` (0.03 for the ``iris`` preset) asks for less
rotation at a given position error, and the attitude loop then behaves much as a cascade's
(track ``q0``) while the proof still holds with exact torque.

``thrust_cut``: ``T = T0`` while the thrust axis ``b3 = R(q) e3`` points to the side of the
desired direction ``r3`` (``b3 . r3 > 0``), ``T = 0`` otherwise. The paper applies ``T0``
along ``b3`` whatever the attitude error; with exact torque the attitude is righted in tens of
milliseconds and it does not matter, but with torque limits righting an inverted vehicle takes
half a second, and ``T0`` along an inverted ``b3`` drives it into the ground at ``2 g``. The
cut is not covered by the proof (the translational dynamics (7c) assume ``T = T0``); what it
does is measured (``benchmarks/bench_envelope.py``).
"""

from __future__ import annotations

from base import quat
from base._jit import kernel
from base.quat import Quat
from base.vec3 import Mat3, Vec3, add, axpy, cross, dot, matvec, scale, sub


@kernel
def error_quaternion(q_wb: Quat, q0_wb: Quat) -> Quat:
    """``q1 = q ⊗ q0^-1`` (Section III, before eq. 7)."""
    return quat.multiply(q_wb, quat.inverse(q0_wb))


@kernel
def relative_rate(q0_wb: Quat, omega_b: Vec3, omega0_b: Vec3) -> Vec3:
    """``R0 (omega - omega0)``: ``omega1 - omega1*`` by eq. (8)."""
    return quat.rotate(q0_wb, sub(omega_b, omega0_b))


@kernel
def error_quaternion_rate(q1: Quat, rel: Vec3) -> Quat:
    """``q1' = 1/2 q1 ⊗ ν(omega1 - omega1*)`` (7d), with ``rel = R0 (omega - omega0)``."""
    return quat.derivative(q1, rel)


@kernel
def omega1_star_unit(F: Vec3, q1: Quat, g_v: Vec3, k: float) -> Vec3:
    """``omega1*`` of eq. (9) for ``h = +1``: ``(2/k) F × (eta1 g_v - eps1 × g_v)``."""
    eps1 = (q1[1], q1[2], q1[3])
    w = sub(scale(q1[0], g_v), cross(eps1, g_v))
    return scale(2.0 / k, cross(F, w))


@kernel
def omega1_star_unit_rate(
    F: Vec3, F_d: Vec3, q1: Quat, q1_d: Quat, g_v: Vec3, g_v_d: Vec3, k: float
) -> Vec3:
    """Exact time derivative of :func:`omega1_star_unit` (product rule)."""
    eps1 = (q1[1], q1[2], q1[3])
    eps1_d = (q1_d[1], q1_d[2], q1_d[3])
    w = sub(scale(q1[0], g_v), cross(eps1, g_v))
    w_d = sub(
        add(scale(q1_d[0], g_v), scale(q1[0], g_v_d)),
        add(cross(eps1_d, g_v), cross(eps1, g_v_d)),
    )
    return scale(2.0 / k, add(cross(F_d, w), cross(F, w_d)))


@kernel
def V1(V0_weighted: float, eta1: float, h: float, k: float) -> float:
    """Eq. (10a), with ``V0_weighted = beta V0`` (module notes; the paper: ``beta = 1``)."""
    return V0_weighted + 2.0 * k * (1.0 - h * eta1)


@kernel
def thrust_points_away(q1: Quat, r3_w: Vec3) -> bool:
    """``b3 . r3 <= 0``: the thrust axis ``b3 = R(q) e3 = R(q1) r3`` (``R(q) = R(q1) R0`` and
    ``R0 e3 = r3``) does not point to the side of the desired direction (module notes)."""
    return dot(quat.rotate(q1, r3_w), r3_w) <= 0.0


@kernel
def V2(V1: float, omega1: Vec3) -> float:
    """``V2 = V1 + 1/2 omega1^T omega1`` (Section IV)."""
    return V1 + 0.5 * dot(omega1, omega1)


@kernel
def kappa2(omega1: Vec3, q1: Quat, h: float, k: float, Gamma: Mat3) -> Vec3:
    """``u2 = -Gamma omega1 - h k eps1`` (14)."""
    eps1 = (q1[1], q1[2], q1[3])
    return sub(scale(-1.0, matvec(Gamma, omega1)), scale(h * k, eps1))


@kernel
def torque(
    omega_b: Vec3,
    omega0_b: Vec3,
    omega0_d: Vec3,
    q0_wb: Quat,
    omega1_star_d: Vec3,
    u2: Vec3,
    J: Mat3,
    alpha_b: Vec3,
) -> Vec3:
    """The input transformation of Section IV, giving ``omega1' = u2``:

    ``M = S(omega) J omega + J (omega0' - S(omega0)(omega - omega0) + R0^T (-omega1*' + u2))``,

    less ``J alpha_b``, the estimate of the angular acceleration the model misses
    (:mod:`tracking.estimator`; ``alpha_b = +0`` leaves every bit of ``M``).
    """
    gyro = cross(omega_b, matvec(J, omega_b))
    inner = sub(omega0_d, cross(omega0_b, sub(omega_b, omega0_b)))
    inner = add(inner, quat.rotate_inverse(q0_wb, sub(u2, omega1_star_d)))
    return add(gyro, matvec(J, sub(inner, alpha_b)))


@kernel
def omega1_for(h: float, omega1_star_unit_b: Vec3, rel: Vec3) -> Vec3:
    """``omega1 = h omega1*|_{h=1} + R0 (omega - omega0)`` (8)."""
    return axpy(h, omega1_star_unit_b, rel)
