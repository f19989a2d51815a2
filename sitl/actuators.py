"""Actuator model: what the vehicle applies when the controller commands thrust and torque.

Model
-----
* **Ideal by default.** The commanded collective thrust (N, along body ``+e3``) and body torque
  (N m, body axes) are applied at once: no rotor dynamics, no delay, no allocation to individual
  rotors. This is the input of eq. (2) as the paper uses it.
* **Zero-order hold.** The applied command stays constant until the next controller command;
  :func:`sitl.integrate.propagate` integrates the physics steps of one controller period with it.
* **Limits, when configured** (``vehicle.max_thrust_n``, ``vehicle.max_torque_nm``): thrust is
  clamped to ``[0, max_thrust_n]`` (rotors only push) and each torque component to
  ``[-max, +max]`` independently. Without a thrust limit the thrust is still clamped to
  ``>= 0``; without a torque limit the torque passes unchanged.
* **Non-finite guard.** A command with any NaN or infinite component is not applied: thrust and
  torque both become zero (an untrustworthy command is dropped as a whole) and the returned flag
  says so, so that the caller can count and log it. NaN and inf therefore never reach eq. (2).

In the kernel "no limit" is ``+inf``; :class:`ActuatorLimits` converts the ``None`` of
:class:`~sitl.params.VehicleParams` to it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from flightctl import vec3
from flightctl._jit import kernel
from flightctl.vec3 import Vec3
from sitl.params import VehicleParams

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
