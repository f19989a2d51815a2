"""The vehicle state on the wire: ODOMETRY (#331), and its float32 conversions.

Vehicle state: ODOMETRY (#331)
------------------------------
=================================  =============================================================
field                              value
=================================  =============================================================
``time_usec``                      simulated time of the state [us]
``frame_id``                       ``MAV_FRAME_LOCAL_NED`` (the pose: ``x, y, z``, ``q``)
``child_frame_id``                 ``MAV_FRAME_BODY_FRD`` (the twist: ``vx..vz`` and the rates)
``x, y, z``                        position NED [m]
``q``                              ``q_ned_frd`` (w, x, y, z), FRD -> NED, **sign kept**
``vx, vy, vz``                     velocity in body FRD [m/s]: ``R(q_ned_frd)^T v_ned``
``rollspeed..yawspeed``            body rate FRD [rad/s]
``pose_covariance[0]``,            NaN: unknown (the rest zero), as MAVLink prescribes
``velocity_covariance[0]``
``reset_counter``                  caller's counter (bump it when the state jumps, e.g. a reset)
``estimator_type``                 ``MAV_ESTIMATOR_TYPE_NAIVE`` (below)
``quality``                        100 [%]
=================================  =============================================================

ODOMETRY follows ROS REP 147: the twist is expressed in ``child_frame_id``, so with
``MAV_FRAME_BODY_FRD`` the linear velocity is a *body* vector. ``estimator_type`` is
``MAV_ESTIMATOR_TYPE_NAIVE`` ("a naive estimator without any real covariance feedback"): the
simulator sends its exact state with unknown covariance. ``MOCAP`` or ``VISION`` would be
wrong, and PX4 would fuse them as external vision.

Quantization. pymavlink packs floats with ``struct`` format ``f`` (IEEE binary32, round to
nearest) and unpacks them exactly. :func:`encode_state_floats` does the same rounding, and the
decoder of a received message (:func:`state_from_odometry`) and :func:`state_roundtrip` both
call :func:`decode_state_floats`. So ``state_roundtrip(s)`` equals, bit for bit, what the
controller rebuilds from the bytes of ``odometry(t, s)``. The in-process simulation uses it to
reproduce the wire's quantization.
"""

from __future__ import annotations

import functools
import math
import struct
from collections.abc import Sequence
from typing import Any, NamedTuple

from pymavlink.dialects.v20 import common as ml

from base import quat
from base._jit import kernel
from base.frames import (
    attitude_enu_flu_to_ned_frd,
    attitude_ned_frd_to_enu_flu,
    enu_to_ned,
    flu_to_frd,
    frd_to_flu,
    ned_to_enu,
)
from base.loop import VehicleState
from base.quat import Quat
from base.vec3 import Vec3
from link.bounds import MAX_POSITION_M, MAX_RATE_RAD_S, MAX_SPEED_M_S
from link.fields import check_bound, check_finite, check_time_usec, f32, to_f32, wire_order_index
from link.rejections import WireError

QUAT_NORM_TOLERANCE: float = 1e-3
"""Largest ``| |q| - 1 |`` accepted from the wire; float32 rounding gives about 1e-7."""

_NAN = float("nan")
_COVARIANCE_UNKNOWN: tuple[float, ...] = (_NAN,) + (0.0,) * 20
"""MAVLink: "If unknown, assign NaN value to first element in the array"."""
_ODOMETRY_QUALITY_PCT = 100

_F32_STATE = struct.Struct("<13f")

_ODOMETRY_HEAD = struct.Struct("<Q")
_ODOMETRY_TAIL = struct.Struct("<21f21fBBBBb")


@functools.cache
def _odometry_tail(reset_counter: int) -> bytes:
    """ODOMETRY's payload after the state floats: covariances unknown, frames, counter, ..."""
    return _ODOMETRY_TAIL.pack(
        *_COVARIANCE_UNKNOWN,
        *_COVARIANCE_UNKNOWN,
        ml.MAV_FRAME_LOCAL_NED,
        ml.MAV_FRAME_BODY_FRD,
        reset_counter,
        ml.MAV_ESTIMATOR_TYPE_NAIVE,
        _ODOMETRY_QUALITY_PCT,
    )


# --- vehicle state: ODOMETRY ------------------------------------------------------------------


class OdometryFloats(NamedTuple):
    """The float fields of ODOMETRY that carry the state, float32-rounded, in wire frames."""

    x_m: float
    """Position north [m], MAV_FRAME_LOCAL_NED."""
    y_m: float
    """Position east [m]."""
    z_m: float
    """Position down [m]."""
    q_w: float
    """``q_ned_frd`` scalar part (FRD -> NED), sign kept."""
    q_x: float
    q_y: float
    q_z: float
    vx_m_s: float
    """Velocity along body forward [m/s], MAV_FRAME_BODY_FRD."""
    vy_m_s: float
    """Velocity along body right [m/s]."""
    vz_m_s: float
    """Velocity along body down [m/s]."""
    rollspeed_rad_s: float
    """Body rate about forward [rad/s], FRD."""
    pitchspeed_rad_s: float
    """Body rate about right [rad/s]."""
    yawspeed_rad_s: float
    """Body rate about down [rad/s]."""


@kernel
def _state_to_wire(p_w: Vec3, v_w: Vec3, q_wb: Quat, omega_b: Vec3) -> tuple[float, ...]:
    """ENU/FLU -> the 13 ODOMETRY floats in float64 (one compiled call: see _jit.py)."""
    q_ned_frd = attitude_enu_flu_to_ned_frd(q_wb)
    p = enu_to_ned(p_w)
    # ODOMETRY's twist is in child_frame_id (BODY_FRD): v_frd = R(q_ned_frd)^T v_ned
    v = quat.rotate_inverse(q_ned_frd, enu_to_ned(v_w))
    w = flu_to_frd(omega_b)
    q = q_ned_frd
    return (p[0], p[1], p[2], q[0], q[1], q[2], q[3], v[0], v[1], v[2], w[0], w[1], w[2])


@kernel
def _wire_to_state(f: tuple[float, ...]) -> tuple[Vec3, Vec3, Quat, Vec3]:
    """The 13 ODOMETRY floats -> ENU/FLU ``(p_w, v_w, q_wb, omega_b)``; renormalizes ``q``."""
    q_ned_frd = quat.normalize((f[3], f[4], f[5], f[6]))  # divides by |q| > 0: sign kept
    # v_ned = R(q_ned_frd) v_frd (the twist is in BODY_FRD)
    v_ned = quat.rotate(q_ned_frd, (f[7], f[8], f[9]))
    return (
        ned_to_enu((f[0], f[1], f[2])),
        ned_to_enu(v_ned),
        attitude_ned_frd_to_enu_flu(q_ned_frd),
        frd_to_flu((f[10], f[11], f[12])),
    )


def encode_state_floats(state: VehicleState) -> OdometryFloats:
    """ENU/FLU state -> the ODOMETRY floats (NED / FRD), rounded to float32 like pymavlink.

    ``state.q_wb`` is assumed unit norm. Raises :class:`WireError` for non-finite values or
    values beyond the float32 range.
    """
    f = _state_to_wire(state.p_w, state.v_w, state.q_wb, state.omega_b)
    return OdometryFloats._make(to_f32(f, _F32_STATE, "ODOMETRY"))


def decode_state_floats(f: OdometryFloats) -> VehicleState:
    """ODOMETRY floats (NED / FRD) -> ENU/FLU state; the inverse of :func:`encode_state_floats`.

    The quaternion is renormalized (dividing by its positive norm: the sign is kept) when
    ``| |q| - 1 | <= QUAT_NORM_TOLERANCE`` and refused otherwise. Raises :class:`WireError`.
    """
    check_finite(f, "ODOMETRY")
    return _decode_finite_state(f)


def _decode_finite_state(f: OdometryFloats) -> VehicleState:
    n = math.sqrt(f.q_w * f.q_w + f.q_x * f.q_x + f.q_y * f.q_y + f.q_z * f.q_z)
    if not abs(n - 1.0) <= QUAT_NORM_TOLERANCE:
        if not math.isfinite(n):
            raise WireError("ODOMETRY: non-finite value", "nonfinite")
        raise WireError(
            f"ODOMETRY: quaternion norm {n!r} is not 1 within {QUAT_NORM_TOLERANCE}", "quaternion"
        )
    p_w, v_w, q_wb, omega_b = _wire_to_state(tuple(f))
    return VehicleState(p_w=p_w, v_w=v_w, q_wb=q_wb, omega_b=omega_b)


def state_roundtrip(state: VehicleState) -> VehicleState:
    """What the controller reconstructs from ``odometry(t, state)``, bit for bit, without bytes."""
    return decode_state_floats(encode_state_floats(state))


@kernel
def state_roundtrip_kernel(
    p_w: Vec3, v_w: Vec3, q_wb: Quat, omega_b: Vec3
) -> tuple[Vec3, Vec3, Quat, Vec3]:
    """:func:`state_roundtrip` as a kernel, for compiled loops (``hytrack.batch``): the same
    conversion and float32 rounding, bit for bit, without its checks (a value beyond float32
    becomes infinite; the caller tells)."""
    f = _state_to_wire(p_w, v_w, q_wb, omega_b)
    r = (
        f32(f[0]), f32(f[1]), f32(f[2]), f32(f[3]), f32(f[4]), f32(f[5]), f32(f[6]),
        f32(f[7]), f32(f[8]), f32(f[9]), f32(f[10]), f32(f[11]), f32(f[12]),
    )  # fmt: skip
    return _wire_to_state(r)


def odometry(
    time_usec: int, state: VehicleState, *, reset_counter: int = 0
) -> ml.MAVLink_odometry_message:
    """ODOMETRY (#331) for ``state`` at simulated time ``time_usec`` [us] (module docstring).

    ``reset_counter`` is taken modulo 256. Raises :class:`WireError` (see
    :func:`encode_state_floats`).
    """
    f = encode_state_floats(state)
    return ml.MAVLink_odometry_message(
        time_usec=check_time_usec(time_usec),
        frame_id=ml.MAV_FRAME_LOCAL_NED,
        child_frame_id=ml.MAV_FRAME_BODY_FRD,
        x=f.x_m,
        y=f.y_m,
        z=f.z_m,
        q=(f.q_w, f.q_x, f.q_y, f.q_z),
        vx=f.vx_m_s,
        vy=f.vy_m_s,
        vz=f.vz_m_s,
        rollspeed=f.rollspeed_rad_s,
        pitchspeed=f.pitchspeed_rad_s,
        yawspeed=f.yawspeed_rad_s,
        pose_covariance=_COVARIANCE_UNKNOWN,
        velocity_covariance=_COVARIANCE_UNKNOWN,
        reset_counter=reset_counter % 256,
        estimator_type=ml.MAV_ESTIMATOR_TYPE_NAIVE,
        quality=_ODOMETRY_QUALITY_PCT,
    )


def state_from_odometry(msg: ml.MAVLink_message) -> tuple[int, VehicleState]:
    """``(time_usec [us], state)`` from a received ODOMETRY, in the paper's frames.

    Refuses (:class:`WireError`, with its ``reason``) other messages, frames other than
    ``LOCAL_NED`` / ``BODY_FRD`` (``bad_field``), non-finite state fields (``nonfinite``), a
    position, velocity or rate component beyond :data:`MAX_POSITION_M`, :data:`MAX_SPEED_M_S`
    or :data:`MAX_RATE_RAD_S` (``out_of_range``) and a quaternion norm off by more than
    :data:`QUAT_NORM_TOLERANCE` (``quaternion``). The covariances, reset counter and quality
    are not used.
    """
    if msg.get_type() != "ODOMETRY":
        raise WireError(f"expected ODOMETRY, got {msg.get_type()}")
    if msg.frame_id != ml.MAV_FRAME_LOCAL_NED:
        raise WireError(f"ODOMETRY: frame_id {msg.frame_id} is not MAV_FRAME_LOCAL_NED")
    if msg.child_frame_id != ml.MAV_FRAME_BODY_FRD:
        raise WireError(f"ODOMETRY: child_frame_id {msg.child_frame_id} is not MAV_FRAME_BODY_FRD")
    q = msg.q
    f = OdometryFloats(
        msg.x, msg.y, msg.z, q[0], q[1], q[2], q[3], msg.vx, msg.vy, msg.vz,
        msg.rollspeed, msg.pitchspeed, msg.yawspeed,
    )  # fmt: skip
    return int(msg.time_usec), _checked_state(f)


def state_from_odometry_fields(fields: Sequence[Any]) -> tuple[int, VehicleState]:
    """:func:`state_from_odometry` of the payload fields :meth:`Codec.parse_hot` returns
    (same checks, same refusals, same state)."""
    if fields[_ODOMETRY_FRAME_AT] != ml.MAV_FRAME_LOCAL_NED:
        raise WireError(
            f"ODOMETRY: frame_id {fields[_ODOMETRY_FRAME_AT]} is not MAV_FRAME_LOCAL_NED"
        )
    if fields[_ODOMETRY_FRAME_AT + 1] != ml.MAV_FRAME_BODY_FRD:
        child = fields[_ODOMETRY_FRAME_AT + 1]
        raise WireError(f"ODOMETRY: child_frame_id {child} is not MAV_FRAME_BODY_FRD")
    x = _ODOMETRY_X_AT
    return int(fields[0]), _checked_state(OdometryFloats._make(fields[x : x + 13]))


def _checked_state(f: OdometryFloats) -> VehicleState:
    if not _in_range(f):  # the reason is sorted out only on failure
        check_finite(f, "ODOMETRY")
        check_bound(f[0:3], MAX_POSITION_M, "ODOMETRY: position [m]")
        check_bound(f[7:10], MAX_SPEED_M_S, "ODOMETRY: velocity [m/s]")
        check_bound(f[10:13], MAX_RATE_RAD_S, "ODOMETRY: body rate [rad/s]")
    return _decode_finite_state(f)  # a NaN in q fails its norm check


_ODOMETRY_X_AT = wire_order_index(ml.MAVLink_odometry_message, "x")
"""x, y, z, q[4], vx, vy, vz and the three rates follow: the 13 :class:`OdometryFloats`."""
_ODOMETRY_FRAME_AT = wire_order_index(ml.MAVLink_odometry_message, "frame_id")
"""child_frame_id follows."""


def _in_range(f: Sequence[float]) -> bool:
    """Position, velocity and rate of the 13 ODOMETRY floats within the bounds the decoder
    takes: one pass of comparisons, false for NaN too (``q`` is checked by its norm)."""
    p_max, v_max, w_max = MAX_POSITION_M, MAX_SPEED_M_S, MAX_RATE_RAD_S
    return (
        abs(f[0]) <= p_max and abs(f[1]) <= p_max and abs(f[2]) <= p_max
        and abs(f[7]) <= v_max and abs(f[8]) <= v_max and abs(f[9]) <= v_max
        and abs(f[10]) <= w_max and abs(f[11]) <= w_max and abs(f[12]) <= w_max
    )  # fmt: skip


def state_fits_the_wire(state: VehicleState) -> bool:
    """True when ODOMETRY can carry ``state`` and :func:`state_from_odometry` would take it:
    every field finite, position, velocity (body FRD, as sent) and rate within the bounds."""
    return floats_fit_the_wire(_state_to_wire(state.p_w, state.v_w, state.q_wb, state.omega_b))


# --- the vehicle's hot path: one conversion per step -------------------------------------------

state_to_wire_floats = _state_to_wire
"""``(p_w, v_w, q_wb, omega_b)`` ENU/FLU -> the 13 ODOMETRY floats (float64, NED/FRD, in
:class:`OdometryFloats` order, before the float32 rounding): the kernel :meth:`Codec.pack_odometry`
runs, public so that a compiled caller converts once, checks the result with
:func:`floats_fit_the_wire` and sends it with :meth:`Codec.pack_odometry_floats`."""


def floats_fit_the_wire(floats: Sequence[float]) -> bool:
    """:func:`state_fits_the_wire` of the state whose wire floats (:data:`state_to_wire_floats`)
    are ``floats``."""
    return _in_range(floats) and all(map(math.isfinite, floats))


_ODOMETRY_TIME_STATE = struct.Struct("<Q13f")
"""ODOMETRY's payload up to the state floats: ``time_usec`` and :class:`OdometryFloats`."""
_ODOMETRY_CRC_EXTRA = bytes((ml.MAVLink_odometry_message.crc_extra,))
_ODOMETRY_LEN = _ODOMETRY_TIME_STATE.size + _ODOMETRY_TAIL.size
assert _odometry_tail(0)[-1] != 0  # quality: the payload's last byte, so it is never trimmed


@functools.cache
def _odometry_header(seq: int, system_id: int, component_id: int) -> bytes:
    """An ODOMETRY frame's bytes after the magic and before the payload (see _FrameEncoder)."""
    head = bytes((_ODOMETRY_LEN, 0, 0, seq, system_id, component_id))
    return head + ml.MAVLink_odometry_message.id.to_bytes(3, "little")


def _odometry_of_floats(
    time_usec: int, f: OdometryFloats, reset_counter: int
) -> ml.MAVLink_odometry_message:
    """:func:`odometry` from float32-rounded wire floats (the signing path of
    :meth:`Codec.pack_odometry_floats`)."""
    msg = odometry(time_usec, _ZERO_STATE, reset_counter=reset_counter)
    msg.x, msg.y, msg.z = f.x_m, f.y_m, f.z_m
    msg.q = (f.q_w, f.q_x, f.q_y, f.q_z)
    msg.vx, msg.vy, msg.vz = f.vx_m_s, f.vy_m_s, f.vz_m_s
    msg.rollspeed, msg.pitchspeed, msg.yawspeed = f[10], f[11], f[12]
    return msg


_ZERO_STATE = VehicleState((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
