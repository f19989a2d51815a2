"""The rigid-body model of the vehicle, eq. (2) of Casau et al., as compiled kernels.

Eq. (2), with the paper's frames (world frame z-up, gravity ``-g e3``, thrust along body ``+e3``)::

    p' = v                                   (2a)
    v' = R(q) e3 T / m - g e3                (2b)
    q' = 1/2 q ⊗ ν(ω)                        (2c)
    ω' = -J^-1 S(ω) J ω + J^-1 M             (2d)

``T`` is the collective thrust (N), ``M`` the body torque (N m), ``ω`` the body angular rate.
Conversion to and from NED/FRD happens at the MAVLink boundary, never here.

State layout
------------
The state is a flat 13-tuple of floats (a value, no allocation, fast in the kernels)::

    index   0..2      3..5      6..9                      10..12
    name    p_w (m)   v_w (m/s) q_wb = (eta, eps1..3)     omega_b (rad/s)

``p_w``, ``v_w``: position of the centre of mass and its velocity in the world frame. ``q_wb``:
attitude, scalar first, ``R(q_wb)`` maps body vectors to world vectors (:mod:`base.quat`).
``omega_b``: angular rate of the body relative to the world, in body axes. The slices
:data:`P_W`, :data:`V_W`, :data:`Q_WB`, :data:`OMEGA_B` index the layout from Python; the kernels
:func:`pack` and :func:`unpack` convert to and from the four parts.

Notes
-----
Eq. (2b) is evaluated as ``(T R(q) e3 - m g e3) / m``, algebraically the same. Written that way
the hover thrust ``T = m g`` cancels exactly in floating point (for a level attitude
``R(q) e3 = e3`` exactly), so a hovering vehicle stays exactly at rest; ``(m g) / m`` differs from
``g`` in the last bit for about 3 % of masses.
"""

from __future__ import annotations

from base import quat, vec3
from base._jit import kernel
from base.quat import Quat
from base.vec3 import E3, Vec3
from plant.params import VehicleModel

State = tuple[
    float, float, float, float, float, float, float, float, float, float, float, float, float
]
"""``(p_w[3], v_w[3], q_wb[4], omega_b[3])`` flattened; see the module docstring."""

STATE_SIZE = 13
P_W = slice(0, 3)
"""Position of the centre of mass, world frame (m)."""
V_W = slice(3, 6)
"""Velocity, world frame (m/s)."""
Q_WB = slice(6, 10)
"""Attitude quaternion, scalar first, body to world."""
OMEGA_B = slice(10, 13)
"""Body angular rate, body axes (rad/s)."""


@kernel
def pack(p_w: Vec3, v_w: Vec3, q_wb: Quat, omega_b: Vec3) -> State:
    """The flat state from its parts (layout in the module docstring)."""
    return (
        p_w[0],
        p_w[1],
        p_w[2],
        v_w[0],
        v_w[1],
        v_w[2],
        q_wb[0],
        q_wb[1],
        q_wb[2],
        q_wb[3],
        omega_b[0],
        omega_b[1],
        omega_b[2],
    )


@kernel
def unpack(x: State) -> tuple[Vec3, Vec3, Quat, Vec3]:
    """The parts ``(p_w, v_w, q_wb, omega_b)`` of the flat state."""
    return (
        (x[0], x[1], x[2]),
        (x[3], x[4], x[5]),
        (x[6], x[7], x[8], x[9]),
        (x[10], x[11], x[12]),
    )


@kernel
def _div(a: Vec3, s: float) -> Vec3:
    """``a / s`` element-wise (a true division, not a multiplication by ``1/s``)."""
    return (a[0] / s, a[1] / s, a[2] / s)


@kernel
def acceleration_w(q_wb: Quat, thrust_n: float, model: VehicleModel) -> Vec3:
    """``v' = R(q) e3 T / m - g e3`` (eq. 2b), world frame (m/s²).

    Evaluated as ``(T R(q) e3 - m g e3) / m`` so that hover thrust cancels exactly (module Notes).
    """
    m = model.mass_kg
    thrust_w = vec3.scale(thrust_n, quat.rotate(q_wb, E3))
    weight_w = vec3.scale(m * model.gravity_m_s2, E3)
    return _div(vec3.sub(thrust_w, weight_w), m)


@kernel
def angular_acceleration_b(omega_b: Vec3, torque_b_nm: Vec3, model: VehicleModel) -> Vec3:
    """``ω' = J^-1 (M - ω × J ω)`` (eq. 2d), body axes (rad/s²)."""
    gyroscopic = vec3.cross(omega_b, vec3.matvec(model.J, omega_b))
    return vec3.matvec(model.J_inv, vec3.sub(torque_b_nm, gyroscopic))


@kernel
def derivative(x: State, thrust_n: float, torque_b_nm: Vec3, model: VehicleModel) -> State:
    """The right-hand side of eq. (2): ``x' = f(x, T, M)``.

    Parameters
    ----------
    x
        State ``(p_w, v_w, q_wb, omega_b)`` (layout in the module docstring).
    thrust_n
        Collective thrust ``T`` along body ``+e3``, N.
    torque_b_nm
        Body torque ``M``, body axes, N m.
    model
        ``m``, ``J``, ``J^-1``, ``g`` (:meth:`plant.params.VehicleParams.model`).

    Returns
    -------
    State
        ``(p', v', q', ω')`` in the same layout: eqs. (2a)-(2d).
    """
    _p_w, v_w, q_wb, omega_b = unpack(x)
    return pack(
        v_w,  # (2a)
        acceleration_w(q_wb, thrust_n, model),  # (2b)
        quat.derivative(q_wb, omega_b),  # (2c)
        angular_acceleration_b(omega_b, torque_b_nm, model),  # (2d)
    )


@kernel
def derivative_wrench(
    x: State, thrust_n: float, torque_b_nm: Vec3, f_w: Vec3, tau_b: Vec3, model: VehicleModel
) -> State:
    """:func:`derivative` with an external wrench: a force ``f_w`` (world frame, N) and a
    torque ``tau_b`` (body axes, N m) on the body, :mod:`plant.disturbance`.

    Eq. (2b) gains ``f_w / m`` and eq. (2d) ``J^-1 tau_b``, added to :func:`derivative`'s
    ``v'`` and ``ω'`` (so the difference from it is exactly those terms).
    """
    p_dot, v_dot, q_dot, omega_dot = unpack(derivative(x, thrust_n, torque_b_nm, model))
    return pack(
        p_dot,
        vec3.add(v_dot, _div(f_w, model.mass_kg)),  # (2b) + f_w / m
        q_dot,
        vec3.add(omega_dot, vec3.matvec(model.J_inv, tau_b)),  # (2d) + J^-1 tau_b
    )
