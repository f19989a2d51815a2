"""A quad-X rotor set: the mixer from ``(T, M)`` to four rotor thrusts, and the motors' lag.

Geometry (paper body frame FLU: x forward, y left, z up; thrust along ``+z``)
-----------------------------------------------------------------------------
Four rotors on the diagonals at distance ``arm_m`` from the centre of mass, so each sits
``d = arm_m / sqrt(2)`` off both body axes::

    rotor   position (x, y)   spin    roll  M_x = y f   pitch  M_y = -x f   yaw  M_z
    1       front right (+d, -d)   +      -d f            -d f                +c f
    2       rear left   (-d, +d)   +      +d f            +d f                +c f
    3       front left  (+d, +d)   -      +d f            -d f                -c f
    4       rear right  (-d, -d)   -      -d f            +d f                -c f

``f_i`` the thrust of rotor ``i`` [N] along body ``+z``; ``c = yaw_coeff_m`` the reaction
torque per newton of thrust [N m / N] (rotors 1, 2 turn one way, 3, 4 the other). So

    [T, M_x, M_y, M_z]^T = A f,   A = [[1, 1, 1, 1], [-d, d, d, -d], [-d, d, -d, d], [c, c, -c, -c]]

and ``f = A^-1 [T, M]`` (:func:`allocate`): ``f_i = T/4 + s_x M_x/(4d) + s_y M_y/(4d) +
s_z M_z/(4c)`` with the signs of the table.

The mixer's saturation policy (:func:`mix`)
-------------------------------------------
Each rotor makes a thrust in ``[0, max_rotor_thrust_n]``. When ``A^-1 [T, M]`` leaves that box:

1. **Yaw gives way first.** The rotors are first set for ``T`` and roll/pitch alone; the yaw
   part is then added scaled by the largest ``mu`` in ``[0, 1]`` that keeps every rotor in its
   range (yaw control on a quadrotor comes from small thrust differences between the pairs,
   and is the least needed for flight).
2. **Then collective thrust gives way to roll and pitch.** If ``T`` with the full roll/pitch
   torque does not fit, the collective thrust is moved (all four rotors by the same amount) to
   the nearest value that does: the attitude, which points the thrust, is kept before its
   magnitude.
3. **Then roll and pitch are scaled down, direction kept.** If no collective thrust fits the
   roll/pitch torque (the spread between rotors exceeds ``max_rotor_thrust_n``), roll/pitch is
   scaled by the largest factor that fits and the thrust is placed as near ``T`` as it can.

``T`` is first clamped to ``[0, 4 max_rotor_thrust_n]`` (rotors only push). Each step is
reported (:class:`MixFlags`): per-rotor saturation, and which of 1-3 gave way.

Motors
------
Each rotor's thrust follows its command through a first-order lag ``f' = (f_cmd - f) / tau``
(``motor_time_constant_s``). Over a physics step with the command held, the exact solution is
``f(t + dt) = f_cmd + (f - f_cmd) e^{-dt/tau}``, and its mean over the step
``f_cmd + (f - f_cmd) (tau/dt)(1 - e^{-dt/tau})`` is the thrust the rigid body gets for that
step (:func:`lag`): the wrench of eq. (2) is held over the step as before, at its mean.
``tau = 0`` is an ideal motor.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from base._jit import kernel
from base.vec3 import Vec3

Rotors = tuple[float, float, float, float]
"""Thrusts of rotors 1..4 [N] (module table)."""


class QuadX(NamedTuple):
    """Constants of the rotor set, as the kernels take them (module notes)."""

    arm_m: float
    """Centre of mass to each rotor [m]."""
    max_rotor_thrust_n: float
    """Largest thrust of one rotor [N]."""
    yaw_coeff_m: float
    """Reaction torque per newton of thrust [N m / N]."""
    motor_time_constant_s: float
    """First-order lag of each motor [s]; 0 is an ideal motor."""


class MixFlags(NamedTuple):
    """What the mixer had to give up at one command (module notes, policy 1-3)."""

    rotor_saturated: tuple[bool, bool, bool, bool]
    """Rotor ``i`` was asked for more than it makes, or less than 0, before the policy."""
    yaw_reduced: bool
    thrust_moved: bool
    roll_pitch_reduced: bool


@kernel
def allocate(thrust_n: float, torque_b_nm: Vec3, qx: QuadX) -> Rotors:
    """``A^-1 [T, M]``: the rotor thrusts that make ``(T, M)`` exactly (may leave the box)."""
    d = qx.arm_m / math.sqrt(2.0)
    t, rx, ry = 0.25 * thrust_n, torque_b_nm[0] / (4.0 * d), torque_b_nm[1] / (4.0 * d)
    rz = torque_b_nm[2] / (4.0 * qx.yaw_coeff_m)
    return (t - rx - ry + rz, t + rx + ry + rz, t + rx - ry - rz, t - rx + ry - rz)


@kernel
def wrench(f: Rotors, qx: QuadX) -> tuple[float, Vec3]:
    """``A f``: the collective thrust [N] and body torque [N m] of rotor thrusts ``f``."""
    d = qx.arm_m / math.sqrt(2.0)
    c = qx.yaw_coeff_m
    T = f[0] + f[1] + f[2] + f[3]
    M = (d * (-f[0] + f[1] + f[2] - f[3]), d * (-f[0] + f[1] - f[2] + f[3]),
         c * (f[0] + f[1] - f[2] - f[3]))  # fmt: skip
    return T, M


@kernel
def _room(base: Rotors, part: Rotors, top: float) -> float:
    """The largest ``s`` in ``[0, 1]`` with ``0 <= base_i + s part_i <= top`` for every rotor
    (``base`` inside the box)."""
    s = 1.0
    for i in range(4):
        if part[i] > 0.0:
            s = min(s, (top - base[i]) / part[i])
        elif part[i] < 0.0:
            s = min(s, -base[i] / part[i])
    return max(s, 0.0)


@kernel
def mix(thrust_n: float, torque_b_nm: Vec3, qx: QuadX) -> tuple[Rotors, MixFlags]:
    """Rotor thrust commands for ``(T, M)`` by the saturation policy of the module notes."""
    top = qx.max_rotor_thrust_n
    exact = allocate(thrust_n, torque_b_nm, qx)
    saturated = (
        exact[0] < 0.0 or exact[0] > top, exact[1] < 0.0 or exact[1] > top,
        exact[2] < 0.0 or exact[2] > top, exact[3] < 0.0 or exact[3] > top,
    )  # fmt: skip
    T = min(max(thrust_n, 0.0), 4.0 * top)
    rp = allocate(0.0, (torque_b_nm[0], torque_b_nm[1], 0.0), qx)  # roll/pitch part, sum 0
    spread = max(rp) - min(rp)
    rp_reduced = spread > top
    if rp_reduced:  # policy 3: no thrust fits the spread
        s = top / spread
        rp = (s * rp[0], s * rp[1], s * rp[2], s * rp[3])
    # policy 2: the collective thrust per rotor nearest T/4 with every rotor in [0, top]
    low, high = -min(rp), top - max(rp)
    per = min(max(0.25 * T, low), high)
    moved = 4.0 * per != thrust_n  # T/4 and 4 (T/4) are exact: equal unless moved or clamped
    base = (per + rp[0], per + rp[1], per + rp[2], per + rp[3])
    yaw = allocate(0.0, (0.0, 0.0, torque_b_nm[2]), qx)
    mu = _room(base, yaw, top)  # policy 1
    f = (base[0] + mu * yaw[0], base[1] + mu * yaw[1], base[2] + mu * yaw[2],
         base[3] + mu * yaw[3])  # fmt: skip
    f = (
        min(max(f[0], 0.0), top),
        min(max(f[1], 0.0), top),
        min(max(f[2], 0.0), top),
        min(max(f[3], 0.0), top),
    )  # fmt: skip  (rounding only)
    return f, MixFlags(saturated, mu < 1.0, moved, rp_reduced)


@kernel
def lag(f: Rotors, f_cmd: Rotors, tau_s: float, dt_s: float) -> tuple[Rotors, Rotors]:
    """``(f(t + dt), mean of f over the step)`` of the first-order motors with ``f_cmd`` held
    (module notes); ``tau_s <= 0``: ideal motors, both are ``f_cmd``."""
    if not tau_s > 0.0:
        return f_cmd, f_cmd
    e = math.exp(-dt_s / tau_s)
    m = tau_s / dt_s * (1.0 - e)
    nxt = (f_cmd[0] + (f[0] - f_cmd[0]) * e, f_cmd[1] + (f[1] - f_cmd[1]) * e,
           f_cmd[2] + (f[2] - f_cmd[2]) * e, f_cmd[3] + (f[3] - f_cmd[3]) * e)  # fmt: skip
    mean = (f_cmd[0] + (f[0] - f_cmd[0]) * m, f_cmd[1] + (f[1] - f_cmd[1]) * m,
            f_cmd[2] + (f[2] - f_cmd[2]) * m, f_cmd[3] + (f[3] - f_cmd[3]) * m)  # fmt: skip
    return nxt, mean
