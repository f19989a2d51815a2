"""The values that go around the loop: paper frames (world z up, thrust along body +z), SI.

The vehicle produces a :class:`VehicleState` (the state of eq. (2)), the controller turns it and a
:class:`ReferenceSample` into a :class:`Command` (the input of eq. (2)); the link carries the state
and the command between the processes (NED/FRD on the wire, :mod:`link`). Frozen dataclasses of
float tuples (:mod:`base.vec3`, :mod:`base.quat`). :mod:`tracking.core` exports them
too; they live here so that the vehicle and the link use them without the controller.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from base.quat import Quat
from base.vec3 import Vec3


@dataclass(frozen=True, slots=True)
class VehicleState:
    """Measured vehicle state (eq. 2): world position, velocity, attitude, body rate."""

    p_w: Vec3
    """Position [m], world frame."""
    v_w: Vec3
    """Velocity [m/s], world frame."""
    q_wb: Quat
    """Attitude, body to world, scalar first."""
    omega_b: Vec3
    """Angular rate [rad/s], body frame."""


@dataclass(frozen=True, slots=True)
class ReferenceSample:
    """``pd`` and its first four time derivatives at one instant, world frame."""

    p_w: Vec3
    """[m]"""
    v_w: Vec3
    """[m/s]"""
    a_w: Vec3
    """[m/s^2]"""
    jerk_w: Vec3
    """[m/s^3]"""
    snap_w: Vec3
    """[m/s^4]"""


@dataclass(frozen=True, slots=True)
class Command:
    """Actuator command: thrust along body +z [N] and body torque [N m]."""

    thrust_n: float
    torque_b_nm: Vec3


class MeasuredState(NamedTuple):
    """A :class:`VehicleState` as the compiled kernels take it (a named tuple of float
    tuples, one argument where there were four): the same fields, the same frames and units."""

    p_w: Vec3
    """Position [m], world frame."""
    v_w: Vec3
    """Velocity [m/s], world frame."""
    q_wb: Quat
    """Attitude, body to world, scalar first."""
    omega_b: Vec3
    """Angular rate [rad/s], body frame."""
