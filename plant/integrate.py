"""Time integration of eq. (2): classic fourth-order Runge-Kutta with quaternion renormalization.

:func:`rk4_step` advances the state of :mod:`plant.dynamics` by one physics step with thrust
and torque held constant over the step (zero-order hold, as the actuators deliver them);
:func:`propagate` does ``n_steps`` of them, i.e. one controller period at the physics rate, with
no Python in between.

Why RK4 plus renormalization is enough
--------------------------------------
*Accuracy.* RK4 has local error ``O(dt^5)`` and global error ``O(dt^4)``. On the test tumble
(``tests/unit/test_dynamics.py``: non-diagonal ``J``, ``|ω|`` up to 4 rad/s, ``T = 18`` N,
constant ``M``, 2 s, 40 m travelled) the largest differences from ``solve_ivp`` (DOP853,
``rtol = atol = 1e-12``) of the same eq. (2) were, at 1 kHz: position 8e-11 m, velocity
8e-11 m/s, quaternion 4e-12, ``R(q)`` 7e-12, ``ω`` 3e-11 rad/s. At 500 Hz and 250 Hz the position
error is 1.3e-9 m and 2.0e-8 m (a factor 16 per halving: fourth order); at 2 kHz the difference,
5e-12, is the reference's own error. Torque-free over 10 s at 1 kHz, the rotational energy and
the world angular momentum ``R(q) J ω`` drift by 5e-13 and 7e-12 relative. RK4 is not
symplectic, but at this step its drift is far below anything a flight test can see; the model's
omissions (drag, rotor dynamics) are many orders larger.

*Unit norm.* The exact flow of eq. (2c) keeps ``|q| = 1`` (``q · q' = 0``); RK4 does not exactly:
for a constant rate its amplification factor has modulus ``1 - y^6/144 + O(y^8)`` with
``y = |ω| dt / 2``, and rounding adds about an ulp per step. Measured without renormalization,
``|q| - 1 = -4.7e-13`` after 20 s of the tumble at 1 kHz. Such a drift grows with the number of
steps and would slowly bias ``R(q)`` (the Rodrigues formula assumes ``|q| = 1``), so each step
ends by dividing ``q`` by its norm. That projection moves ``q`` by far less than the truncation
error (over 20 s the error against DOP853 was the same with and without it: 9e-9 m in 3.9 km),
so the order is kept. The intermediate RK4 stages are left unnormalized: the vector field of
eq. (2) is smooth off the unit sphere and the order conditions need the raw stages.

Double cover
------------
The renormalization divides ``q`` by its norm, a positive number: it never flips the sign of
``q``. Nothing here canonicalizes ``q`` (no ``eta >= 0``): ``q`` and ``-q`` are different states
for the hybrid tracker, and a run started from ``-q`` stays exactly the negation of the run from
``q`` (eq. (2) is odd in ``q`` for ``q'`` and even in ``q`` for ``v'``, and IEEE negation is
exact).
"""

from __future__ import annotations

from base import quat
from base._jit import kernel
from base.vec3 import Vec3
from plant.dynamics import State, derivative, derivative_wrench, pack, unpack
from plant.params import VehicleModel


@kernel
def _axpy(s: float, a: State, b: State) -> State:
    """``s a + b`` for 13-element states."""
    return (
        s * a[0] + b[0],
        s * a[1] + b[1],
        s * a[2] + b[2],
        s * a[3] + b[3],
        s * a[4] + b[4],
        s * a[5] + b[5],
        s * a[6] + b[6],
        s * a[7] + b[7],
        s * a[8] + b[8],
        s * a[9] + b[9],
        s * a[10] + b[10],
        s * a[11] + b[11],
        s * a[12] + b[12],
    )


@kernel
def _rk4_slope(k1: State, k2: State, k3: State, k4: State) -> State:
    """``k1 + 2 k2 + 2 k3 + k4``: six times the RK4 average slope."""
    return (
        k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0],
        k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1],
        k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2],
        k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3],
        k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4],
        k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5],
        k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6],
        k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7],
        k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8],
        k1[9] + 2.0 * (k2[9] + k3[9]) + k4[9],
        k1[10] + 2.0 * (k2[10] + k3[10]) + k4[10],
        k1[11] + 2.0 * (k2[11] + k3[11]) + k4[11],
        k1[12] + 2.0 * (k2[12] + k3[12]) + k4[12],
    )


@kernel
def normalize_attitude(x: State) -> State:
    """The state with ``q_wb`` divided by its norm (positive: the sign of ``q`` is kept)."""
    p_w, v_w, q_wb, omega_b = unpack(x)
    return pack(p_w, v_w, quat.normalize(q_wb), omega_b)


@kernel
def rk4_step(
    x: State, thrust_n: float, torque_b_nm: Vec3, model: VehicleModel, dt_s: float
) -> State:
    """One classic RK4 step of eq. (2) with ``T``, ``M`` held constant (zero-order hold).

    Parameters
    ----------
    x
        State ``(p_w, v_w, q_wb, omega_b)`` (:mod:`plant.dynamics`), ``q_wb`` of unit norm.
    thrust_n
        Collective thrust ``T`` along body ``+e3`` over the step, N. Must be finite: commands
        pass :func:`plant.actuators.apply_limits` first.
    torque_b_nm
        Body torque ``M`` over the step, body axes, N m; finite.
    model
        Constants of eq. (2) (:meth:`plant.params.VehicleParams.model`).
    dt_s
        Step length, s.

    Returns
    -------
    State
        The state after ``dt_s``, its quaternion renormalized by dividing by its norm (never a
        sign flip).
    """
    h = 0.5 * dt_s
    k1 = derivative(x, thrust_n, torque_b_nm, model)
    k2 = derivative(_axpy(h, k1, x), thrust_n, torque_b_nm, model)
    k3 = derivative(_axpy(h, k2, x), thrust_n, torque_b_nm, model)
    k4 = derivative(_axpy(dt_s, k3, x), thrust_n, torque_b_nm, model)
    return normalize_attitude(_axpy(dt_s / 6.0, _rk4_slope(k1, k2, k3, k4), x))


@kernel
def rk4_step_wrench(
    x: State,
    thrust_n: float,
    torque_b_nm: Vec3,
    f_w: Vec3,
    tau_b: Vec3,
    model: VehicleModel,
    dt_s: float,
) -> State:
    """:func:`rk4_step` with an external force ``f_w`` (world frame, N) and torque ``tau_b``
    (body axes, N m) held over the step too (:func:`plant.dynamics.derivative_wrench`;
    :mod:`plant.disturbance` makes them)."""
    h = 0.5 * dt_s
    k1 = derivative_wrench(x, thrust_n, torque_b_nm, f_w, tau_b, model)
    k2 = derivative_wrench(_axpy(h, k1, x), thrust_n, torque_b_nm, f_w, tau_b, model)
    k3 = derivative_wrench(_axpy(h, k2, x), thrust_n, torque_b_nm, f_w, tau_b, model)
    k4 = derivative_wrench(_axpy(dt_s, k3, x), thrust_n, torque_b_nm, f_w, tau_b, model)
    return normalize_attitude(_axpy(dt_s / 6.0, _rk4_slope(k1, k2, k3, k4), x))


@kernel
def propagate(
    x: State,
    thrust_n: float,
    torque_b_nm: Vec3,
    model: VehicleModel,
    dt_s: float,
    n_steps: int,
) -> State:
    """``n_steps`` calls of :func:`rk4_step` with the same held inputs (one controller period).

    The result is bit-identical to calling :func:`rk4_step` ``n_steps`` times from Python.
    ``n_steps <= 0`` returns ``x`` unchanged.
    """
    for _ in range(n_steps):
        x = rk4_step(x, thrust_n, torque_b_nm, model, dt_s)
    return x
