"""Actuator model: what the vehicle applies when the controller commands thrust and torque.

Model
-----
* **Ideal by default.** The commanded collective thrust (N, along body ``+e3``) and body torque
  (N m, body axes) are applied at once: no rotor dynamics, no delay, no allocation to individual
  rotors. This is the input of eq. (2) as the paper uses it.
* **Zero-order hold.** The applied command stays constant until the next controller command;
  :func:`plant.integrate.propagate` integrates the physics steps of one controller period
  with it.
* **Limits, when configured** (``vehicle.max_thrust_n``, ``vehicle.max_torque_nm``): thrust is
  clamped to ``[0, max_thrust_n]`` (rotors only push) and each torque component to
  ``[-max, +max]`` independently. Without a thrust limit the thrust is still clamped to
  ``>= 0``; without a torque limit the torque passes unchanged.
* **A quad-X rotor set instead** (``vehicle.actuators = "quadx"``, or ``vehicle.preset =
  "iris"``): the command goes through the mixer to four rotors, each with a thrust range and a
  first-order motor (:mod:`plant.rotors`, where the saturation policy is): :func:`actuate`.
* **Non-finite guard.** A command with any NaN or infinite component is not applied: thrust and
  torque both become zero (an untrustworthy command is dropped as a whole) and the returned flag
  says so, so that the caller can count and log it. NaN and inf therefore never reach eq. (2).

In the kernel "no limit" is ``+inf``; :class:`ActuatorLimits` converts the ``None`` of
:class:`~plant.params.VehicleParams` to it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from base import vec3
from base._jit import kernel
from base.vec3 import Vec3
from plant.disturbance import NO_DISTURBANCE, DisturbanceVector, propagate_disturbed
from plant.dynamics import State
from plant.params import VehicleModel, VehicleParams
from plant.rotors import QuadX, Rotors, lag, mix, wrench

NO_LIMIT = math.inf
"""The kernel's value for an absent limit."""

ZERO3: Vec3 = (0.0, 0.0, 0.0)


class ActuatorLimits(NamedTuple):
    """Limits as :func:`apply_limits` takes them; ``+inf`` means unlimited.

    Attributes
    ----------
    max_thrust_n
        Largest collective thrust, N.
    max_torque_nm
        Largest torque magnitude about each body axis (x, y, z), N m.
    """

    max_thrust_n: float
    max_torque_nm: Vec3

    @classmethod
    def from_params(cls, params: VehicleParams) -> ActuatorLimits:
        """The limits of ``params``, with ``None`` (unlimited) as ``+inf``."""
        thrust = NO_LIMIT if params.max_thrust_n is None else params.max_thrust_n
        torque = (
            (NO_LIMIT, NO_LIMIT, NO_LIMIT) if params.max_torque_nm is None else params.max_torque_nm
        )
        return cls(max_thrust_n=thrust, max_torque_nm=torque)


class AppliedCommand(NamedTuple):
    """Result of :func:`apply_limits`.

    Attributes
    ----------
    thrust_n
        Applied collective thrust, N, in ``[0, max_thrust_n]``.
    torque_b_nm
        Applied body torque, body axes, N m, each component in ``[-max, +max]``.
    rejected_nonfinite
        True when the command held a NaN or an infinity and was replaced by zero thrust and
        zero torque.
    """

    thrust_n: float
    torque_b_nm: Vec3
    rejected_nonfinite: bool


@kernel
def _clamp(value: float, low: float, high: float) -> float:
    return min(max(value, low), high)


@kernel
def apply_limits(
    thrust_n: float, torque_b_nm: Vec3, max_thrust_n: float, max_torque_nm: Vec3
) -> tuple[float, Vec3, bool]:
    """The command the vehicle applies: limited, and zero if it was not finite.

    Parameters
    ----------
    thrust_n
        Commanded collective thrust along body ``+e3``, N.
    torque_b_nm
        Commanded body torque, body axes, N m.
    max_thrust_n
        Thrust limit, N, ``> 0``; ``+inf`` for none.
    max_torque_nm
        Per-axis torque limits, N m, each ``> 0``; ``+inf`` for none.

    Returns
    -------
    tuple[float, Vec3, bool]
        ``(thrust_n, torque_b_nm, rejected_nonfinite)``; wrap in :class:`AppliedCommand` for
        names. ``rejected_nonfinite`` is True when any input component was NaN or infinite, in
        which case thrust and torque are zero.
    """
    if not (math.isfinite(thrust_n) and vec3.is_finite(torque_b_nm)):
        return (0.0, ZERO3, True)
    torque = (
        _clamp(torque_b_nm[0], -max_torque_nm[0], max_torque_nm[0]),
        _clamp(torque_b_nm[1], -max_torque_nm[1], max_torque_nm[1]),
        _clamp(torque_b_nm[2], -max_torque_nm[2], max_torque_nm[2]),
    )
    return (_clamp(thrust_n, 0.0, max_thrust_n), torque, False)


FLAG_ROTOR_SATURATED = (1, 2, 4, 8)
"""Bits of :func:`actuate`'s flags: rotor 1..4 asked for more than it makes (or below 0)."""
FLAG_YAW_REDUCED = 16
"""... the mixer gave up part of the yaw torque (:mod:`plant.rotors`, policy 1) ..."""
FLAG_THRUST_MOVED = 32
"""... the collective thrust gave way to roll/pitch (policy 2) ..."""
FLAG_ROLL_PITCH_REDUCED = 64
"""... roll/pitch was scaled down, its direction kept (policy 3) ..."""
FLAG_LIMITED = 128
"""... ideal actuators: the thrust or a torque was clamped to its limit ..."""
FLAG_NONFINITE = 256
"""... the command was not finite and zero thrust and torque were applied."""


class ActuatorModel(NamedTuple):
    """What :func:`actuate` needs to know of the vehicle's actuators (kernel argument)."""

    limits: ActuatorLimits
    """Ideal actuators: the clamps of :func:`apply_limits`."""
    quadx: bool
    """A quad-X rotor set (:mod:`plant.rotors`) instead of ideal actuators."""
    rotors: QuadX

    @classmethod
    def from_params(cls, params: VehicleParams) -> ActuatorModel:
        return cls(ActuatorLimits.from_params(params), params.actuators == "quadx", params.quadx)


def hover_rotors(params: VehicleParams) -> Rotors:
    """The rotor thrusts of a vehicle at rest in hover: each a quarter of ``m g`` [N]. A run
    starts with its motors there (for ideal actuators they are not used)."""
    f = 0.25 * params.mass_kg * params.gravity_m_s2
    return (f, f, f, f)


@kernel
def mix_with_flags(thrust_n: float, torque_b_nm: Vec3, qx: QuadX) -> tuple[Rotors, int]:
    """The quad-X mixer (:func:`plant.rotors.mix`): the rotor thrust commands and the
    ``FLAG_*`` bits of what it could not make as asked."""
    f_cmd, mixed = mix(thrust_n, torque_b_nm, qx)
    flags = 0
    for i in range(4):
        if mixed.rotor_saturated[i]:
            flags |= FLAG_ROTOR_SATURATED[i]
    if mixed.yaw_reduced:
        flags |= FLAG_YAW_REDUCED
    if mixed.thrust_moved:
        flags |= FLAG_THRUST_MOVED
    if mixed.roll_pitch_reduced:
        flags |= FLAG_ROLL_PITCH_REDUCED
    return f_cmd, flags


@kernel
def actuate(
    x: State,
    rotors: Rotors,
    thrust_n: float,
    torque_b_nm: Vec3,
    model: VehicleModel,
    act: ActuatorModel,
    dt_s: float,
    n_steps: int,
    step0: int = 0,
    disturbance: DisturbanceVector = NO_DISTURBANCE,
) -> tuple[State, Rotors, float, Vec3, int]:
    """``n_steps`` physics steps of eq. (2) under the command ``(T, M)`` held over them:
    ``(x, rotors, thrust_applied, torque_applied, flags)``.

    ``disturbance`` (:mod:`plant.disturbance`, off when not given) adds its wrench of
    physics steps ``step0 .. step0 + n_steps - 1`` (``step0``: the physics steps flown before
    this call since ``t = 0``); off, the integration is the undisturbed one, bit for bit.

    Ideal actuators: :func:`apply_limits`, then :func:`plant.integrate.propagate` with the
    result (bit for bit the two calls); ``rotors`` passes through. Quad-X: the mixer
    (:func:`plant.rotors.mix`) once, then at each physics step the motors' lag
    (:func:`plant.rotors.lag`) and eq. (2) with the wrench of the step's mean rotor thrusts;
    the thrust and torque "applied" are those the mixer commanded (what the motors approach).
    ``flags`` are the ``FLAG_*`` bits.
    """
    if not (math.isfinite(thrust_n) and vec3.is_finite(torque_b_nm)):
        thrust_n, torque_b_nm, flags = 0.0, ZERO3, FLAG_NONFINITE
    else:
        flags = 0
    if not act.quadx:
        lim = act.limits
        thrust, torque, _ = apply_limits(thrust_n, torque_b_nm, lim.max_thrust_n, lim.max_torque_nm)
        if thrust != thrust_n or torque != torque_b_nm:
            flags |= FLAG_LIMITED
        x = propagate_disturbed(x, thrust, torque, model, dt_s, n_steps, step0, disturbance)
        return x, rotors, thrust, torque, flags
    qx = act.rotors
    f_cmd, mixer_flags = mix_with_flags(thrust_n, torque_b_nm, qx)
    flags |= mixer_flags
    for i in range(n_steps):
        rotors, mean = lag(rotors, f_cmd, qx.motor_time_constant_s, dt_s)
        T, M = wrench(mean, qx)
        x = propagate_disturbed(x, T, M, model, dt_s, 1, step0 + i, disturbance)
    T_cmd, M_cmd = wrench(f_cmd, qx)
    return x, rotors, T_cmd, M_cmd, flags


def rotors_message(
    t_s: float, rotors: Rotors, thrust_n: float, torque_b_nm: Vec3, flags: int, qx: QuadX
) -> dict[str, object]:
    """The ``/sitl/rotors`` message of a period :func:`actuate` flew for the command
    ``(thrust_n, torque_b_nm)``: the rotor thrusts the mixer set, the rotors' thrusts at the
    period's end, and the flags :func:`actuate` returned."""
    command, _ = mix(thrust_n, torque_b_nm, qx)
    return {
        "t_s": t_s,
        "command_n": list(command),
        "thrust_n": list(rotors),
        "saturated_rotors": flags & 15,
        "yaw_reduced": bool(flags & FLAG_YAW_REDUCED),
        "thrust_moved": bool(flags & FLAG_THRUST_MOVED),
        "roll_pitch_reduced": bool(flags & FLAG_ROLL_PITCH_REDUCED),
    }
