"""The actuator command on the wire: HIL_ACTUATOR_CONTROLS (#93), and its float32 conversions.

Actuator command: HIL_ACTUATOR_CONTROLS (#93), PX4 simulator convention
----------------------------------------------------------------------
===============  ====================================================================
field            value
===============  ====================================================================
``time_usec``    the ``time_usec`` of the ODOMETRY this command answers [us]
``controls[0]``  ``thrust_n / thrust_scale_n``: thrust along body ``+z`` FLU (``-z``
                 FRD); the magnitude, 0..1 up to full scale
``controls[1]``  ``torque_frd[0] / torque_scale_nm[0]`` (roll, about body x)
``controls[2]``  ``torque_frd[1] / torque_scale_nm[1]`` (pitch, about body y FRD)
``controls[3]``  ``torque_frd[2] / torque_scale_nm[2]`` (yaw, about body z FRD)
``controls[4:]`` 0
``mode``         ``MAV_MODE_FLAG_CUSTOM_MODE_ENABLED``, plus ``MAV_MODE_FLAG_SAFETY_ARMED``
                 when armed (as PX4's simulator interface sets it)
``flags``        bit 0 (``HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP``): lockstep; PX4 sets
                 ``flags |= 1`` in lockstep builds and simulators test ``flags & 1``
===============  ====================================================================

``torque_frd = frames.flu_to_frd(torque_flu)``. The values are **not** clipped to ``[-1, 1]``
(MAVLink's nominal range): the vehicle's actuator model applies its own limits, and the
controller's unsaturated request stays visible on the wire. PX4 instead sends per-motor outputs
with ``time_usec`` its own clock; here there is no mixer on the controller side.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from pymavlink.dialects.v20 import common as ml

from base._jit import kernel
from base.frames import flu_to_frd, frd_to_flu
from base.loop import Command
from base.vec3 import Vec3
from link.fields import check_bound, check_finite, check_time_usec, f32, to_f32, wire_order_index
from link.rejections import WireError

MAX_CONTROL: float = 1e6
"""Largest ``|controls[i]|`` (full scales) accepted in a received HIL_ACTUATOR_CONTROLS. The
controller's request is not clipped, so the bound only refuses the absurd."""

_N_CONTROLS = 16

_F32_COMMAND = struct.Struct("<4f")

_ACTUATOR_FLAGS_AT = wire_order_index(ml.MAVLink_hil_actuator_controls_message, "flags")
_ACTUATOR_CONTROLS_AT = wire_order_index(ml.MAVLink_hil_actuator_controls_message, "controls")
_ACTUATOR_MODE_AT = wire_order_index(ml.MAVLink_hil_actuator_controls_message, "mode")


def controls_from_actuator_fields(
    fields: Sequence[Any],
) -> tuple[int, tuple[float, float, float, float], bool, bool]:
    """:func:`command_from_actuator_fields` with ``controls[0..3]`` as sent in place of the
    command (decode them with :data:`command_of_controls`, e.g. inside a compiled caller):
    same checks, same refusals (:class:`WireError`)."""
    c = _ACTUATOR_CONTROLS_AT
    controls = c0, c1, c2, c3 = fields[c : c + 4]
    m = MAX_CONTROL
    # controls[4:] are float32 values: their sum is finite exactly when each of them is
    if not (
        abs(c0) <= m and abs(c1) <= m and abs(c2) <= m and abs(c3) <= m
        and math.isfinite(sum(fields[c + 4 : c + _N_CONTROLS]))
    ):  # fmt: skip
        # refused: the message path's check raises the very error (the scale plays no part)
        command_from_actuator_fields(fields, ActuatorScale(1.0, (1.0, 1.0, 1.0)))
    flags, mode = fields[_ACTUATOR_FLAGS_AT], fields[_ACTUATOR_MODE_AT]
    armed = bool(mode & ml.MAV_MODE_FLAG_SAFETY_ARMED)
    lockstep = bool(flags & ml.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP)
    return int(fields[0]), controls, armed, lockstep


@kernel
def command_of_controls(
    controls: tuple[float, float, float, float],
    thrust_scale_n: float,
    torque_scale_nm: tuple[float, float, float],
) -> tuple[float, Vec3]:
    """``(thrust_n, torque_b_nm)`` (N along body +z, N m FLU) of checked ``controls[0..3]``:
    the arithmetic of :func:`decode_command_floats`, as a kernel (bit for bit the same)."""
    s = torque_scale_nm
    torque_frd = (controls[1] * s[0], controls[2] * s[1], controls[3] * s[2])
    return controls[0] * thrust_scale_n, frd_to_flu(torque_frd)


# --- actuator command: HIL_ACTUATOR_CONTROLS --------------------------------------------------


class VehicleLimits(Protocol):
    """What :meth:`ActuatorScale.from_vehicle` reads (``plant.params.VehicleParams``
    has it)."""

    @property
    def mass_kg(self) -> float: ...
    @property
    def gravity_m_s2(self) -> float: ...
    @property
    def max_thrust_n(self) -> float | None: ...
    @property
    def max_torque_nm(self) -> Vec3 | None: ...


@dataclass(frozen=True, slots=True)
class ActuatorScale:
    """Full-scale values that map the command to ``controls[0..3]`` (module docstring).

    Both sides of the link must use the same scale.
    """

    thrust_scale_n: float
    """Thrust [N] sent as ``controls[0] = 1``."""
    torque_scale_nm: tuple[float, float, float]
    """Torques [N m] about body FRD x, y, z sent as ``controls[1..3] = 1``."""

    def __post_init__(self) -> None:
        values = (self.thrust_scale_n, *self.torque_scale_nm)
        if len(self.torque_scale_nm) != 3 or not all(math.isfinite(v) and v > 0 for v in values):
            raise ValueError(f"actuator scales must be finite and > 0, got {values!r}")

    @classmethod
    def from_vehicle(cls, vehicle: VehicleLimits) -> ActuatorScale:
        """The scale both processes derive from the same vehicle parameters.

        Full scale is the vehicle's limit where it has one: ``max_thrust_n`` [N] and
        ``max_torque_nm`` [N m per body axis]. Unlimited (``None``) thrust is scaled by
        ``2 m g`` (hover at 0.5) and unlimited torque by 1 N m; any positive scale is exact on
        the wire since nothing is clipped.
        """
        thrust = vehicle.max_thrust_n
        if thrust is None:
            thrust = 2.0 * vehicle.mass_kg * vehicle.gravity_m_s2
        torque = vehicle.max_torque_nm
        if torque is None:
            torque = (1.0, 1.0, 1.0)
        return cls(float(thrust), (float(torque[0]), float(torque[1]), float(torque[2])))


def encode_command_floats(command: Command, scale: ActuatorScale) -> tuple[float, ...]:
    """``controls[0..3]`` for ``command``, float32-rounded like pymavlink (not clipped).

    Raises :class:`WireError` for non-finite or out-of-float32-range values.
    """
    t_frd = flu_to_frd(command.torque_b_nm)
    s = scale.torque_scale_nm
    return to_f32(
        (
            command.thrust_n / scale.thrust_scale_n,  # magnitude along body +z FLU (-z FRD)
            t_frd[0] / s[0],
            t_frd[1] / s[1],
            t_frd[2] / s[2],
        ),
        _F32_COMMAND,
        "HIL_ACTUATOR_CONTROLS",
    )


def decode_command_floats(controls: Sequence[float], scale: ActuatorScale) -> Command:
    """``controls[0..3]`` -> :class:`Command` (thrust [N] along body +z, torque FLU [N m])."""
    check_finite(controls[:4], "HIL_ACTUATOR_CONTROLS")
    return _decode_finite_command(controls, scale)


def _decode_finite_command(c: Sequence[float], scale: ActuatorScale) -> Command:
    s = scale.torque_scale_nm
    torque_frd: Vec3 = (c[1] * s[0], c[2] * s[1], c[3] * s[2])
    return Command(thrust_n=c[0] * scale.thrust_scale_n, torque_b_nm=frd_to_flu(torque_frd))


def command_roundtrip(command: Command, scale: ActuatorScale) -> Command:
    """What the vehicle reconstructs from ``actuator_controls(...)``, bit for bit."""
    return decode_command_floats(encode_command_floats(command, scale), scale)


def actuator_controls(
    time_usec: int, command: Command, armed: bool, lockstep: bool, scale: ActuatorScale
) -> ml.MAVLink_hil_actuator_controls_message:
    """HIL_ACTUATOR_CONTROLS (#93) for ``command`` (layout in the module docstring).

    ``time_usec`` [us] echoes the ODOMETRY the command answers.
    """
    c = encode_command_floats(command, scale)
    return ml.MAVLink_hil_actuator_controls_message(
        check_time_usec(time_usec),
        (*c, *_UNUSED_CONTROLS),
        _actuator_mode(armed),
        _actuator_flags(lockstep),
    )


_UNUSED_CONTROLS = (0.0,) * (_N_CONTROLS - 4)


def _actuator_mode(armed: bool) -> int:
    return ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (ml.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)


def _actuator_flags(lockstep: bool) -> int:
    return ml.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP if lockstep else 0


def command_from_actuator_controls(
    msg: ml.MAVLink_message, scale: ActuatorScale
) -> tuple[int, Command, bool, bool]:
    """``(time_usec [us], command, armed, lockstep)`` from a received HIL_ACTUATOR_CONTROLS.

    Refuses (:class:`WireError`, with its ``reason``) other messages, non-finite controls
    (``nonfinite``) and ``controls[0..3]`` beyond :data:`MAX_CONTROL` (``out_of_range``). No
    clipping.
    """
    if msg.get_type() != "HIL_ACTUATOR_CONTROLS":
        raise WireError(f"expected HIL_ACTUATOR_CONTROLS, got {msg.get_type()}")
    return _checked_command(msg.time_usec, msg.controls, msg.mode, msg.flags, scale)


def command_from_actuator_fields(
    fields: Sequence[Any], scale: ActuatorScale
) -> tuple[int, Command, bool, bool]:
    """:func:`command_from_actuator_controls` of the payload fields :meth:`Codec.parse_hot`
    returns (same checks, same refusals, same command)."""
    c = _ACTUATOR_CONTROLS_AT
    controls = fields[c : c + _N_CONTROLS]
    return _checked_command(
        fields[0], controls, fields[_ACTUATOR_MODE_AT], fields[_ACTUATOR_FLAGS_AT], scale
    )


def _checked_command(
    time_usec: int, controls: Sequence[float], mode: int, flags: int, scale: ActuatorScale
) -> tuple[int, Command, bool, bool]:
    check_finite(controls, "HIL_ACTUATOR_CONTROLS")
    check_bound(controls[:4], MAX_CONTROL, "HIL_ACTUATOR_CONTROLS: controls[0..3]")
    command = _decode_finite_command(controls, scale)
    armed = bool(mode & ml.MAV_MODE_FLAG_SAFETY_ARMED)
    lockstep = bool(flags & ml.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP)
    return int(time_usec), command, armed, lockstep


@kernel
def controls_of_command(
    thrust_n: float, torque_b_nm: Vec3, thrust_scale_n: float, torque_scale_nm: Vec3
) -> tuple[float, float, float, float]:
    """``controls[0..3]`` of a command, float32-rounded: :func:`encode_command_floats` as a
    kernel (same arithmetic and rounding; no check: a value beyond float32 becomes
    infinite, the caller tells)."""
    t_frd = flu_to_frd(torque_b_nm)
    s = torque_scale_nm
    return (
        f32(thrust_n / thrust_scale_n),
        f32(t_frd[0] / s[0]),
        f32(t_frd[1] / s[1]),
        f32(t_frd[2] / s[2]),
    )


@kernel
def command_roundtrip_kernel(
    thrust_n: float, torque_b_nm: Vec3, thrust_scale_n: float, torque_scale_nm: Vec3
) -> tuple[float, Vec3]:
    """:func:`command_roundtrip` as a kernel (same arithmetic and rounding, bit for bit)."""
    controls = controls_of_command(thrust_n, torque_b_nm, thrust_scale_n, torque_scale_nm)
    return command_of_controls(controls, thrust_scale_n, torque_scale_nm)
