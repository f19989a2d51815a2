"""The MAVLink codec shared by the vehicle and controller processes (no sockets, no clocks).

Only link modules and process shells may import pymavlink; this is the codec they share. It uses
MAVLink 2 through :mod:`pymavlink.dialects.v20.common` directly, never the ``MAVLINK20``
environment switch. Inside hytrack everything is in the paper's frames (world ENU z up, body
FLU, thrust along body ``+z``, see :mod:`base.frames`); on the wire everything is NED/FRD.
Every axis flip goes through :mod:`base.frames`.

Builders are pure: dataclasses in, pymavlink message objects out; :class:`Codec` turns them
into bytes and back. Decoders refuse what they cannot trust with :class:`WireError`.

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

Ground-station views
--------------------
ATTITUDE_QUATERNION, ATTITUDE (Euler angles, display only), LOCAL_POSITION_NED, HEARTBEAT,
SYS_STATUS, POSITION_TARGET_LOCAL_NED, ATTITUDE_TARGET, NAMED_VALUE_FLOAT, DEBUG_FLOAT_ARRAY,
STATUSTEXT, COMMAND_ACK, AUTOPILOT_VERSION, TIMESYNC: see each builder.

pymavlink quirks handled here
-----------------------------
* Its parser keeps an unfinished frame in its buffer and glues it to the next input; UDP
  datagrams are independent, so :meth:`Codec.parse` counts such a tail as a bad frame and drops
  it.
* Frames with an unknown message id are returned without a CRC check (``MAVLink_unknown``);
  :meth:`Codec.parse` drops and counts them (``unknown_frames``).
* The environment variable ``MAV_IGNORE_CRC`` (any value, even ``"0"``) silently disables CRC
  checks at import; :class:`Codec` refuses to run with it.
* ``MAVLink.send`` needs a file and is what advances the sequence number; :meth:`Codec.pack`
  advances it itself.
* ``char[]`` fields must be given as ``bytes``.

Cost
----
The frame conversions of ODOMETRY run as one compiled kernel each way (:mod:`base._jit`;
calling the :mod:`base.frames` kernels one by one from Python cost three times as much).
Measured on the development machine (CPython 3.11, pymavlink 2.4.50 with fastcrc, best of
7; a busy machine doubles them): build ODOMETRY 3.4 us, :meth:`Codec.pack` 3.6 us,
:meth:`Codec.parse` 11 us (pymavlink's Python parser dominates), :func:`state_from_odometry`
2.4 us, :func:`state_roundtrip` 3.5 us; HIL_ACTUATOR_CONTROLS pack 2.5 us, parse 6.4 us.

For the shells
--------------
Message ids (``ODOMETRY_ID``, ...) and the few enum values the shells compare against are
re-exported, with :func:`gcs_heartbeat` and :func:`arm_command` for a ground-station client.
"""

from __future__ import annotations

import functools
import math
import struct
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np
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
    ned_to_geodetic,
)
from base.loop import Command, ReferenceSample, VehicleState
from base.quat import Quat
from base.vec3 import Vec3
from link.bounds import MAX_POSITION_M, MAX_RATE_RAD_S, MAX_SPEED_M_S

__all__ = [
    "ATTITUDE_ID",
    "ATTITUDE_QUATERNION_ID",
    "ATTITUDE_TARGET_ID",
    "AUTOPILOT_VERSION_ID",
    "COMMAND_ACK_ID",
    "COMMAND_LONG_ID",
    "CONTROLLER_COMPONENT_ID",
    "DEBUG_FLOAT_ARRAY_ID",
    "HEARTBEAT_ID",
    "HIL_ACTUATOR_CONTROLS_ID",
    "LOCAL_POSITION_NED_ID",
    "MAV_CMD_COMPONENT_ARM_DISARM",
    "MAV_RESULT_ACCEPTED",
    "MAV_STATE_ACTIVE",
    "MAV_STATE_BOOT",
    "MAV_STATE_CRITICAL",
    "MAV_STATE_POWEROFF",
    "MAV_STATE_STANDBY",
    "MAX_CONTROL",
    "MAX_POSITION_M",
    "MAX_RATE_RAD_S",
    "MAX_SPEED_M_S",
    "NAMED_VALUE_FLOAT_ID",
    "ODOMETRY_ID",
    "POSITION_TARGET_LOCAL_NED_ID",
    "QUAT_NORM_TOLERANCE",
    "REJECT_REASONS",
    "SIMULATOR_COMPONENT_ID",
    "STATUSTEXT_ID",
    "SYS_STATUS_ID",
    "SYS_STATUS_SENSORS",
    "TIMESYNC_ID",
    "ActuatorScale",
    "Codec",
    "OdometryFloats",
    "VehicleLimits",
    "WireError",
    "actuator_controls",
    "arm_command",
    "attitude",
    "attitude_quaternion",
    "attitude_target",
    "autopilot_version",
    "command_ack",
    "command_from_actuator_controls",
    "command_roundtrip",
    "debug_float_array",
    "decode_command_floats",
    "decode_state_floats",
    "encode_command_floats",
    "encode_state_floats",
    "gcs_heartbeat",
    "heartbeat",
    "local_position_ned",
    "named_value_float",
    "odometry",
    "position_target_local_ned",
    "state_from_odometry",
    "state_roundtrip",
    "statustext",
    "sys_status",
    "timesync_reply",
    "timesync_request",
    "vehicle_heartbeat",
]


class WireError(ValueError):
    """A message that cannot be encoded, or a received one that must not be trusted.

    The message says why (wrong frame, non-finite field, quaternion norm, ...); ``reason`` is
    one of :data:`REJECT_REASONS` (for the per-reason rejection counters of the shells).
    """

    def __init__(self, message: str, reason: str = "bad_field") -> None:
        super().__init__(message)
        self.reason = reason


REJECT_REASONS: tuple[str, ...] = (
    "bad_frame",
    "unknown_id",
    "wrong_source",
    "nonfinite",
    "out_of_range",
    "quaternion",
    "bad_field",
)
"""Why a received datagram or message is dropped, as counted by the process shells:

* ``bad_frame``: not MAVLink 2, a bad CRC, length or flags, a frame cut off by the datagram's
  end (:attr:`Codec.bad_frames`);
* ``unknown_id``: a well-formed frame of a message id outside the common dialect
  (:attr:`Codec.unknown_frames`);
* ``wrong_source``: a valid frame from a system/component other than the peer's
  (:attr:`Codec.wrong_source`);
* ``nonfinite``: a NaN or infinite state or command field;
* ``out_of_range``: a finite but absurd value (:data:`MAX_POSITION_M`, ...);
* ``quaternion``: a quaternion norm off by more than :data:`QUAT_NORM_TOLERANCE`;
* ``bad_field``: another field the decoder refuses (``frame_id``, ...).
"""


CONTROLLER_COMPONENT_ID: int = ml.MAV_COMP_ID_AUTOPILOT1
"""Component id of the controller: ground stations only take compid 1 as a vehicle."""
SIMULATOR_COMPONENT_ID: int = ml.MAV_COMP_ID_ONBOARD_COMPUTER
"""Suggested component id of the simulator process: not 1, so that QGC ignores it."""

QUAT_NORM_TOLERANCE: float = 1e-3
"""Largest ``| |q| - 1 |`` accepted from the wire; float32 rounding gives about 1e-7."""
MAX_CONTROL: float = 1e6
"""Largest ``|controls[i]|`` (full scales) accepted in a received HIL_ACTUATOR_CONTROLS. The
controller's request is not clipped, so the bound only refuses the absurd."""

# Message ids and enum values the shells need, so that they can dispatch without pymavlink.
ODOMETRY_ID: int = ml.MAVLINK_MSG_ID_ODOMETRY
HIL_ACTUATOR_CONTROLS_ID: int = ml.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
HEARTBEAT_ID: int = ml.MAVLINK_MSG_ID_HEARTBEAT
SYS_STATUS_ID: int = ml.MAVLINK_MSG_ID_SYS_STATUS
ATTITUDE_ID: int = ml.MAVLINK_MSG_ID_ATTITUDE
ATTITUDE_QUATERNION_ID: int = ml.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
LOCAL_POSITION_NED_ID: int = ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED
POSITION_TARGET_LOCAL_NED_ID: int = ml.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED
ATTITUDE_TARGET_ID: int = ml.MAVLINK_MSG_ID_ATTITUDE_TARGET
NAMED_VALUE_FLOAT_ID: int = ml.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT
DEBUG_FLOAT_ARRAY_ID: int = ml.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY
STATUSTEXT_ID: int = ml.MAVLINK_MSG_ID_STATUSTEXT
COMMAND_LONG_ID: int = ml.MAVLINK_MSG_ID_COMMAND_LONG
COMMAND_ACK_ID: int = ml.MAVLINK_MSG_ID_COMMAND_ACK
TIMESYNC_ID: int = ml.MAVLINK_MSG_ID_TIMESYNC
AUTOPILOT_VERSION_ID: int = ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION
GLOBAL_POSITION_INT_ID: int = ml.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
HOME_POSITION_ID: int = ml.MAVLINK_MSG_ID_HOME_POSITION
MAV_STATE_BOOT: int = ml.MAV_STATE_BOOT
MAV_STATE_STANDBY: int = ml.MAV_STATE_STANDBY
MAV_STATE_ACTIVE: int = ml.MAV_STATE_ACTIVE
MAV_STATE_CRITICAL: int = ml.MAV_STATE_CRITICAL
MAV_STATE_POWEROFF: int = ml.MAV_STATE_POWEROFF
MAV_CMD_COMPONENT_ARM_DISARM: int = ml.MAV_CMD_COMPONENT_ARM_DISARM
MAV_RESULT_ACCEPTED: int = ml.MAV_RESULT_ACCEPTED
_FORCE_ARM_MAGIC = 21196
"""``param2`` of MAV_CMD_COMPONENT_ARM_DISARM that forces arming/disarming."""

_UINT64_MAX = 2**64 - 1
_UINT32_MASK = 0xFFFFFFFF
_NAN = float("nan")
_COVARIANCE_UNKNOWN: tuple[float, ...] = (_NAN,) + (0.0,) * 20
"""MAVLink: "If unknown, assign NaN value to first element in the array"."""
_ODOMETRY_QUALITY_PCT = 100
_N_CONTROLS = 16

_F32_STATE = struct.Struct("<13f")
_F32_COMMAND = struct.Struct("<4f")


# --- codec ------------------------------------------------------------------------------------


class Codec:
    """One MAVLink 2 endpoint without I/O: messages to bytes and datagrams to messages.

    Parameters
    ----------
    system_id
        Source system id written into every packed frame (1..255).
    component_id
        Source component id (``CONTROLLER_COMPONENT_ID``, ``SIMULATOR_COMPONENT_ID``, ...).
    accept_from
        ``(system id, component id)`` of the only peer whose frames :meth:`parse` returns;
        frames from anyone else are dropped and counted (``wrong_source``). None: everyone
        (a ground-station socket).

    Attributes
    ----------
    bad_frames
        Count of rejected inputs: bytes before a frame start, frames with a bad CRC, length or
        flags, and a frame cut off at the end of a datagram.
    unknown_frames
        Count of well-formed frames whose message id is not in the common dialect (their CRC
        cannot be checked); they are dropped.
    wrong_source
        Count of valid frames from a source other than ``accept_from``; they are dropped.
    """

    def __init__(
        self, system_id: int, component_id: int, accept_from: tuple[int, int] | None = None
    ) -> None:
        if ml.MAVLINK_IGNORE_CRC:
            raise WireError(
                "the environment sets MAV_IGNORE_CRC: pymavlink would accept corrupt frames"
            )
        if not (1 <= system_id <= 255 and 0 <= component_id <= 255):
            raise WireError(f"bad ids: system {system_id!r}, component {component_id!r}")
        self.mav = ml.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.bad_frames = 0
        self.unknown_frames = 0
        self.wrong_source = 0
        self.accept_from = accept_from
        self._accept_bytes = None if accept_from is None else bytes(accept_from)
        self._tx = self.mav

    def sign_outgoing(self, key: bytes, *, link_id: int, timestamp: int) -> None:
        """Sign every frame :meth:`pack` makes from now on (MAVLink 2 signing, pymavlink's).

        ``key``: 32 bytes; ``link_id``: 0..255; ``timestamp``: the first signing timestamp
        [10 us since 2015-01-01 UTC], advanced by one per frame. :meth:`parse` is not
        affected: it decodes signed frames without checking them (the shell does, see
        :mod:`link.signing`).
        """
        if len(key) != 32 or not 0 <= link_id <= 255 or not 0 <= timestamp < 1 << 48:
            raise WireError(f"bad signing setup: {len(key)}-byte key, link id {link_id!r}")
        tx = ml.MAVLink(None, srcSystem=self.mav.srcSystem, srcComponent=self.mav.srcComponent)
        tx.seq = self.mav.seq
        tx.signing.secret_key = bytes(key)
        tx.signing.sign_outgoing = True
        tx.signing.link_id = link_id
        tx.signing.timestamp = timestamp
        self._tx = tx

    def pack(self, msg: ml.MAVLink_message) -> bytes:
        """One MAVLink 2 frame for ``msg`` with this endpoint's ids and the next sequence number
        (signed after :meth:`sign_outgoing`).

        Raises :class:`WireError` when a field does not fit its wire type.
        """
        tx = self._tx
        try:
            frame = msg.pack(tx)
        except (struct.error, OverflowError, TypeError, AttributeError, IndexError) as exc:
            raise WireError(f"cannot pack {msg.get_type()}: {exc}") from exc
        tx.seq = (tx.seq + 1) % 256
        return frame

    def pack_odometry(
        self, time_usec: int, state: VehicleState, *, reset_counter: int = 0
    ) -> bytes:
        """``pack(odometry(time_usec, state, reset_counter=...))``, byte for byte, faster.

        The hot frame of the vehicle: packs the payload directly (see :class:`_FrameEncoder`).
        Raises :class:`WireError` as :func:`odometry` does.
        """
        if self._tx is not self.mav:  # signing (sign_outgoing): through pymavlink
            return self.pack(odometry(time_usec, state, reset_counter=reset_counter))
        f = _state_to_wire(state.p_w, state.v_w, state.q_wb, state.omega_b)
        floats = _f32_bytes(f, _F32_STATE, "ODOMETRY")
        head = _ODOMETRY_HEAD.pack(_check_time_usec(time_usec))
        return self._framed(_ODOMETRY_FRAME, head + floats + _odometry_tail(reset_counter % 256))

    def pack_odometry_floats(
        self, time_usec: int, floats: Sequence[float], *, reset_counter: int = 0
    ) -> bytes:
        """:meth:`pack_odometry` of the state whose 13 wire floats (float64, NED/FRD, in
        :class:`OdometryFloats` order) are ``floats``, byte for byte.

        For a caller that already converted its state (:data:`state_to_wire_floats`), e.g. to
        check it with :func:`floats_fit_the_wire` first. Raises :class:`WireError` as
        :func:`odometry` does.
        """
        if self._tx is not self.mav:  # signing (sign_outgoing): through pymavlink
            f32 = OdometryFloats._make(_to_f32(floats, _F32_STATE, "ODOMETRY"))
            return self.pack(_odometry_of_floats(time_usec, f32, reset_counter % 256))
        mav = self.mav
        try:
            payload = _ODOMETRY_TIME_STATE.pack(time_usec, *floats)
        except (OverflowError, struct.error):  # refused below, or a time_usec not an int
            data = _f32_bytes(floats, _F32_STATE, "ODOMETRY")
            payload = _ODOMETRY_HEAD.pack(_check_time_usec(time_usec)) + data
        if not all(map(math.isfinite, floats)):
            _f32_bytes(floats, _F32_STATE, "ODOMETRY")  # raises (non-finite)
        # float64 finite and packed as float32 without overflow: finite there too (_f32_bytes)
        seq = mav.seq
        body = _odometry_header(seq, mav.srcSystem, mav.srcComponent)
        body += payload + _odometry_tail(reset_counter % 256)  # never trimmed: quality > 0
        crc = _mcrf4xx(body + _ODOMETRY_CRC_EXTRA)
        mav.seq = (seq + 1) % 256
        return b"\xfd" + body + crc.to_bytes(2, "little")

    def pack_actuator_controls(
        self, time_usec: int, command: Command, armed: bool, lockstep: bool, scale: ActuatorScale
    ) -> bytes:
        """``pack(actuator_controls(...))``, byte for byte, faster (the controller's hot frame).

        Raises :class:`WireError` as :func:`actuator_controls` does.
        """
        if self._tx is not self.mav:  # signing (sign_outgoing): through pymavlink
            return self.pack(actuator_controls(time_usec, command, armed, lockstep, scale))
        c = encode_command_floats(command, scale)
        payload = _ACTUATOR_PAYLOAD.pack(
            _check_time_usec(time_usec),
            _actuator_flags(lockstep),
            *c,
            *_UNUSED_CONTROLS,
            _actuator_mode(armed),
        )  # pymavlink's field order: time_usec, flags, controls, mode
        return self._framed(_ACTUATOR_FRAME, payload)

    def _framed(self, encoder: _FrameEncoder, payload: bytes) -> bytes:
        frame = encoder.frame(self.mav, payload)
        self.mav.seq = (self.mav.seq + 1) % 256
        return frame

    def parse(self, datagram: bytes) -> list[ml.MAVLink_message]:
        """Every valid message in one datagram, in order; bad bytes are counted, never raised.

        The datagram is taken as complete: a frame cut off at its end counts as bad and is
        not carried over to the next call. A datagram that is exactly one unsigned frame of a
        hot message (ODOMETRY, HIL_ACTUATOR_CONTROLS) takes :class:`_FastDecoder`; anything
        else goes through pymavlink's parser.
        """
        if self.mav.signing.secret_key is None:
            fast = _FAST_DECODER.decode(datagram)
            if fast is not None:
                if self.accept_from is not None and (datagram[5], datagram[6]) != self.accept_from:
                    self.wrong_source += 1
                    return []
                return [fast]
        try:
            found = self.mav.parse_buffer(datagram) or []
        except Exception:
            found = []
            self.bad_frames += 1
            self._reset()
        out: list[ml.MAVLink_message] = []
        source = self.accept_from
        for msg in found:
            if isinstance(msg, ml.MAVLink_bad_data):
                self.bad_frames += 1
            elif isinstance(msg, ml.MAVLink_unknown):
                self.unknown_frames += 1
            elif source is not None and (msg.get_srcSystem(), msg.get_srcComponent()) != source:
                self.wrong_source += 1
            else:
                out.append(msg)
        if self.mav.buf_len() > 0:
            self.bad_frames += 1
            self._reset()
        return out

    def parse_hot(self, datagram: bytes) -> tuple[int, tuple[Any, ...]] | None:
        """``(message id, payload fields in wire order)`` when ``datagram`` is exactly one
        valid, unsigned hot frame (ODOMETRY, HIL_ACTUATOR_CONTROLS, ...) from the accepted
        source;
        None for anything else, which :meth:`parse` then handles and counts as it always does.

        The lockstep turn's fast path: no message object is built (see :class:`_FastDecoder`).
        """
        if self.mav.signing.secret_key is not None:
            return None
        if self._accept_bytes is not None and datagram[5:7] != self._accept_bytes:
            return None
        return _FAST_DECODER.fields(datagram)

    def parse_hot_frames(self, datagram: bytes) -> list[tuple[int, tuple[Any, ...]]] | None:
        """:meth:`parse_hot` for a datagram of one or more frames: ``(message id, fields)``
        of each when all are valid, unsigned frames of the hot messages (ODOMETRY,
        HIL_ACTUATOR_CONTROLS, ATTITUDE_QUATERNION, LOCAL_POSITION_NED) from the accepted
        source; None for anything else (then :meth:`parse`)."""
        if self.mav.signing.secret_key is not None:
            return None
        return _FAST_DECODER.frames(datagram, self._accept_bytes)

    def rejected(self) -> dict[str, int]:
        """The frame-level counters by :data:`REJECT_REASONS` key."""
        return {
            "bad_frame": self.bad_frames,
            "unknown_id": self.unknown_frames,
            "wrong_source": self.wrong_source,
        }

    def _reset(self) -> None:
        self.mav.buf = bytearray()
        self.mav.buf_index = 0
        self.mav.expected_length = ml.HEADER_LEN_V1 + 2


def _mcrf4xx(buf: bytes) -> int:
    """MAVLink's CRC-16/MCRF4XX: fastcrc's function where pymavlink found it, else pymavlink's."""
    if _MCRF4XX is not None:
        return int(_MCRF4XX(buf, 0xFFFF))
    return int(ml.x25crc(buf).crc)


_MCRF4XX = getattr(ml, "mcrf4xx", None)
"""The CRC function pymavlink's own ``x25crc`` calls when fastcrc is installed (or None)."""


class _FrameEncoder:
    """Frame an already packed payload of one message type, as pymavlink's ``_pack`` does.

    pymavlink packs through a message object (build it, pack its fields, build a header
    object, CRC through a wrapper object): about 11 us for ODOMETRY here, once per control
    step on each side of a lockstep pair. The frame is the same bytes: magic, length, flags
    (0: unsigned), sequence, ids, 24-bit id, the payload with its trailing zero bytes trimmed
    (at least one kept, MAVLink 2), CRC-16/MCRF4XX over all but the magic plus CRC-extra.
    Tested byte for byte against pymavlink.
    """

    def __init__(self, cls: type[ml.MAVLink_message]) -> None:
        self._id = cls.id.to_bytes(3, "little")
        self._crc_extra = bytes((cls.crc_extra,))

    def frame(self, mav: ml.MAVLink, payload: bytes) -> bytes:
        payload = payload.rstrip(b"\0") or b"\0"
        body = bytes((len(payload), 0, 0, mav.seq, mav.srcSystem, mav.srcComponent))
        body += self._id + payload
        crc = _mcrf4xx(body + self._crc_extra)
        return b"\xfd" + body + crc.to_bytes(2, "little")


_ODOMETRY_FRAME = _FrameEncoder(ml.MAVLink_odometry_message)
_ACTUATOR_FRAME = _FrameEncoder(ml.MAVLink_hil_actuator_controls_message)
_ODOMETRY_HEAD = struct.Struct("<Q")
_ODOMETRY_TAIL = struct.Struct("<21f21fBBBBb")
_ACTUATOR_PAYLOAD = struct.Struct("<QQ16fB")


class _FastDecoder:
    """Decode one complete, unsigned MAVLink 2 frame of a few hot message types, quickly.

    pymavlink's generic path (a byte-by-byte state machine, then a decode that regroups
    array fields with list slicing) costs about 15 us per ODOMETRY here; a lockstep pair
    parses one such frame per control step on each side. This does the same checks
    (magic, length, flags, CRC with the message's CRC-extra) and builds the same message
    object from the same ``struct`` layout, with the field grouping precomputed from
    pymavlink's own tables, in a few microseconds. Any datagram that is not exactly one such
    frame returns None and goes through pymavlink (tested to give identical messages).
    """

    def __init__(self, classes: Sequence[type[ml.MAVLink_message]]) -> None:
        self._layouts: dict[int, tuple[Any, ...]] = {}
        for cls in classes:
            lengths = cls.lengths
            starts = [sum(lengths[:i]) for i in range(len(lengths))]
            groups = []
            for i in range(len(cls.orders)):
                order = cls.orders[i]
                is_bytes = cls.fieldtypes[i] == "char"
                groups.append((starts[order], lengths[order], is_bytes))
            self._layouts[cls.id] = (cls, cls.unpacker, cls.crc_extra, tuple(groups))

    def _checked(
        self, data: bytes, at: int = 0, lone: bool = True
    ) -> tuple[tuple[Any, ...], bytes, int] | None:
        """``(layout, payload padded to full size, crc)`` of the valid hot frame at ``at``
        (``lone``: the frame is the whole datagram), or None."""
        n = len(data) - at
        if n < 12 or data[at] != ml.PROTOCOL_MARKER_V2 or data[at + 2] != 0:
            return None
        mlen = data[at + 1]
        if n < mlen + 12 or (lone and n != mlen + 12):
            return None
        layout = self._layouts.get(data[at + 7] | (data[at + 8] << 8) | (data[at + 9] << 16))
        if layout is None:
            return None
        crc = _mcrf4xx(data[at + 1 : at + 10 + mlen] + bytes((layout[2],)))
        end = at + mlen + 12
        if crc != (data[end - 2] | (data[end - 1] << 8)):
            return None  # pymavlink's parser then counts it as bad
        payload = data[at + 10 : at + 10 + mlen]
        size = layout[1].size
        if mlen < size:
            payload += bytes(size - mlen)  # MAVLink 2 trims trailing zero bytes
        elif mlen > size:
            return None
        return layout, payload, crc

    def fields(self, data: bytes) -> tuple[int, tuple[Any, ...]] | None:
        """``(message id, payload fields in wire order)`` of a lone valid hot frame, or None.

        Wire order is pymavlink's ``unpacker`` order (fields sorted by type size, arrays
        spread); :func:`state_from_odometry_fields` and :func:`command_from_actuator_fields`
        take it as it is, without a message object.
        """
        checked = self._checked(data)
        if checked is None:
            return None
        layout, payload, _ = checked
        return layout[0].id, layout[1].unpack(payload)

    def frames(self, data: bytes, source: bytes | None) -> list[tuple[int, tuple[Any, ...]]] | None:
        """:meth:`fields` of every frame of ``data`` when it is nothing but valid hot frames
        (from ``source``, the two id bytes, unless None); None otherwise."""
        if not data:
            return None
        out = []
        at, n = 0, len(data)
        while at < n:
            if source is not None and data[at + 5 : at + 7] != source:
                return None
            checked = self._checked(data, at, lone=False)
            if checked is None:
                return None
            layout, payload, _ = checked
            out.append((layout[0].id, layout[1].unpack(payload)))
            at += data[at + 1] + 12
        return out

    def decode(self, data: bytes) -> ml.MAVLink_message | None:
        checked = self._checked(data)
        if checked is None:
            return None
        (cls, unpacker, _, groups), payload, crc = checked
        t = unpacker.unpack(payload)
        args = [t[s] if (L == 1 or is_bytes) else list(t[s : s + L]) for s, L, is_bytes in groups]
        msg = cls(*args)
        msg._msgbuf = bytearray(data)
        msg._payload = payload
        msg._crc = crc
        msg._header = ml.MAVLink_header(cls.id, 0, data[3], data[1], data[4], data[5], data[6])
        return msg


_FAST_DECODER = _FastDecoder(
    (
        ml.MAVLink_odometry_message,
        ml.MAVLink_hil_actuator_controls_message,
        ml.MAVLink_attitude_quaternion_message,
        ml.MAVLink_local_position_ned_message,
    )
)
"""The lockstep pair's hot frames: the two of every step, and the standard views the vehicle
adds to its state every few steps."""

# --- float32 helpers --------------------------------------------------------------------------


def _to_f32(values: Sequence[float], packer: struct.Struct, what: str) -> tuple[float, ...]:
    """``values`` rounded to binary32 exactly as pymavlink's ``struct`` format ``f`` does."""
    try:
        out: tuple[float, ...] = packer.unpack(packer.pack(*values))
    except OverflowError:
        raise WireError(f"{what}: a value exceeds the float32 range") from None
    if not all(map(math.isfinite, out)):
        raise WireError(f"{what}: non-finite value", "nonfinite")
    return out


def _f32_bytes(values: Sequence[float], packer: struct.Struct, what: str) -> bytes:
    """``values`` packed as binary32 (what :func:`_to_f32` rounds to), checked the same way."""
    try:
        data: bytes = packer.pack(*values)
    except OverflowError:
        raise WireError(f"{what}: a value exceeds the float32 range") from None
    if not all(map(math.isfinite, packer.unpack(data))):
        raise WireError(f"{what}: non-finite value")
    return data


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


def _check_time_usec(time_usec: int) -> int:
    if not 0 <= time_usec <= _UINT64_MAX:
        raise WireError(f"time_usec out of uint64 range: {time_usec!r}")
    return int(time_usec)


def _ms(time_boot_ms: int) -> int:
    """``time_boot_ms`` wraps at 2^32 ms (49.7 days), as MAVLink's uint32 does."""
    return int(time_boot_ms) & _UINT32_MASK


def _check_finite(values: Sequence[float], what: str) -> None:
    if not all(map(math.isfinite, values)):
        raise WireError(f"{what}: non-finite value", "nonfinite")


def _check_bound(values: Sequence[float], bound: float, what: str) -> None:
    """Refuse (``out_of_range``) a component beyond ``bound``; call after :func:`_check_finite`."""
    if not max(map(abs, values)) <= bound:
        raise WireError(f"{what} beyond {bound:g}: {tuple(values)!r}", "out_of_range")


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
    return OdometryFloats._make(_to_f32(f, _F32_STATE, "ODOMETRY"))


def decode_state_floats(f: OdometryFloats) -> VehicleState:
    """ODOMETRY floats (NED / FRD) -> ENU/FLU state; the inverse of :func:`encode_state_floats`.

    The quaternion is renormalized (dividing by its positive norm: the sign is kept) when
    ``| |q| - 1 | <= QUAT_NORM_TOLERANCE`` and refused otherwise. Raises :class:`WireError`.
    """
    _check_finite(f, "ODOMETRY")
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
def _f32(x: float) -> float:
    """``x`` rounded to binary32 (round to nearest even, as ``struct`` format ``f``)."""
    return np.float64(np.float32(x))  # float64: numba types float() of a float32 as float32


@kernel
def state_roundtrip_kernel(
    p_w: Vec3, v_w: Vec3, q_wb: Quat, omega_b: Vec3
) -> tuple[Vec3, Vec3, Quat, Vec3]:
    """:func:`state_roundtrip` as a kernel, for compiled loops (``hytrack.batch``): the same
    conversion and float32 rounding, bit for bit, without its checks (a value beyond float32
    becomes infinite; the caller tells)."""
    f = _state_to_wire(p_w, v_w, q_wb, omega_b)
    r = (
        _f32(f[0]), _f32(f[1]), _f32(f[2]), _f32(f[3]), _f32(f[4]), _f32(f[5]), _f32(f[6]),
        _f32(f[7]), _f32(f[8]), _f32(f[9]), _f32(f[10]), _f32(f[11]), _f32(f[12]),
    )  # fmt: skip
    return _wire_to_state(r)


@kernel
def command_roundtrip_kernel(
    thrust_n: float, torque_b_nm: Vec3, thrust_scale_n: float, torque_scale_nm: Vec3
) -> tuple[float, Vec3]:
    """:func:`command_roundtrip` as a kernel (same arithmetic and rounding, bit for bit)."""
    t_frd = flu_to_frd(torque_b_nm)
    s = torque_scale_nm
    controls = (
        _f32(thrust_n / thrust_scale_n),
        _f32(t_frd[0] / s[0]),
        _f32(t_frd[1] / s[1]),
        _f32(t_frd[2] / s[2]),
    )
    return command_of_controls(controls, thrust_scale_n, torque_scale_nm)


def odometry(
    time_usec: int, state: VehicleState, *, reset_counter: int = 0
) -> ml.MAVLink_odometry_message:
    """ODOMETRY (#331) for ``state`` at simulated time ``time_usec`` [us] (module docstring).

    ``reset_counter`` is taken modulo 256. Raises :class:`WireError` (see
    :func:`encode_state_floats`).
    """
    f = encode_state_floats(state)
    return ml.MAVLink_odometry_message(
        time_usec=_check_time_usec(time_usec),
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
        _check_finite(f, "ODOMETRY")
        _check_bound(f[0:3], MAX_POSITION_M, "ODOMETRY: position [m]")
        _check_bound(f[7:10], MAX_SPEED_M_S, "ODOMETRY: velocity [m/s]")
        _check_bound(f[10:13], MAX_RATE_RAD_S, "ODOMETRY: body rate [rad/s]")
    return _decode_finite_state(f)  # a NaN in q fails its norm check


def _wire_order_index(cls: type[ml.MAVLink_message], name: str) -> int:
    """Where field ``name`` starts in ``cls.unpacker``'s tuple (pymavlink's own tables:
    ``lengths`` follow the wire order ``ordered_fieldnames``)."""
    return sum(cls.lengths[: cls.ordered_fieldnames.index(name)])


_ODOMETRY_X_AT = _wire_order_index(ml.MAVLink_odometry_message, "x")
"""x, y, z, q[4], vx, vy, vz and the three rates follow: the 13 :class:`OdometryFloats`."""
_ODOMETRY_FRAME_AT = _wire_order_index(ml.MAVLink_odometry_message, "frame_id")
"""child_frame_id follows."""
_ACTUATOR_FLAGS_AT = _wire_order_index(ml.MAVLink_hil_actuator_controls_message, "flags")
_ACTUATOR_CONTROLS_AT = _wire_order_index(ml.MAVLink_hil_actuator_controls_message, "controls")
_ACTUATOR_MODE_AT = _wire_order_index(ml.MAVLink_hil_actuator_controls_message, "mode")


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


# --- standard views ---------------------------------------------------------------------------


def attitude_quaternion(
    time_boot_ms: int, state: VehicleState
) -> ml.MAVLink_attitude_quaternion_message:
    """ATTITUDE_QUATERNION (#31): ``q_ned_frd`` (sign kept) and body rates FRD [rad/s]."""
    q = attitude_enu_flu_to_ned_frd(state.q_wb)
    w = flu_to_frd(state.omega_b)
    return ml.MAVLink_attitude_quaternion_message(
        _ms(time_boot_ms), q[0], q[1], q[2], q[3], w[0], w[1], w[2]
    )


def attitude(time_boot_ms: int, state: VehicleState) -> ml.MAVLink_attitude_message:
    """ATTITUDE (#30): roll, pitch, yaw [rad] (ZYX of ``q_ned_frd``) and rates FRD [rad/s].

    For display only: Euler angles lose the sign of ``q``.
    """
    roll, pitch, yaw = quat.euler_zyx_deg(attitude_enu_flu_to_ned_frd(state.q_wb))
    w = flu_to_frd(state.omega_b)
    return ml.MAVLink_attitude_message(
        _ms(time_boot_ms), math.radians(roll), math.radians(pitch), math.radians(yaw), *w
    )


def local_position_ned(
    time_boot_ms: int, state: VehicleState
) -> ml.MAVLink_local_position_ned_message:
    """LOCAL_POSITION_NED (#32): position [m] and velocity [m/s], both world NED."""
    p = enu_to_ned(state.p_w)
    v = enu_to_ned(state.v_w)
    return ml.MAVLink_local_position_ned_message(_ms(time_boot_ms), *p, *v)


def _clamped_int(x: float, low: int, high: int) -> int:
    return max(low, min(high, round(x)))


def global_position_int(
    time_boot_ms: int, state: VehicleState, lat0_deg: float, lon0_deg: float, alt0_m: float
) -> ml.MAVLink_global_position_int_message:
    """GLOBAL_POSITION_INT (#33) around a geodetic origin (``frames.ned_to_geodetic``).

    lat/lon in 1e-7 deg, ``alt`` above mean sea level and ``relative_alt`` above the origin in
    mm, velocity NED in cm/s, heading (yaw of the NED/FRD attitude) in cdeg, 0..35999.
    QGroundControl and Mission Planner put a vehicle on the map from this message only.
    """
    p = enu_to_ned(state.p_w)
    v = enu_to_ned(state.v_w)
    lat, lon, alt = ned_to_geodetic(p, lat0_deg, lon0_deg, alt0_m)
    yaw = quat.euler_zyx_deg(attitude_enu_flu_to_ned_frd(state.q_wb))[2] % 360.0
    i16 = (-32768, 32767)
    return ml.MAVLink_global_position_int_message(
        _ms(time_boot_ms),
        _clamped_int(lat * 1e7, -900_000_000, 900_000_000),
        _clamped_int(lon * 1e7, -1_800_000_000, 1_800_000_000),
        _clamped_int(alt * 1000.0, -(2**31), 2**31 - 1),
        _clamped_int(-p[2] * 1000.0, -(2**31), 2**31 - 1),
        *(_clamped_int(c * 100.0, *i16) for c in v),
        _clamped_int(yaw * 100.0, 0, 35999),
    )


def home_position(
    lat0_deg: float, lon0_deg: float, alt0_m: float
) -> ml.MAVLink_home_position_message:
    """HOME_POSITION (#242): the geodetic origin of the paper frame, local position zero."""
    return ml.MAVLink_home_position_message(
        round(lat0_deg * 1e7), round(lon0_deg * 1e7), round(alt0_m * 1000.0),
        0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
    )  # fmt: skip


# --- actuator command: HIL_ACTUATOR_CONTROLS --------------------------------------------------


class VehicleLimits(Protocol):
    """What :meth:`ActuatorScale.from_vehicle` reads (``sitl.model.params.VehicleParams``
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
    return _to_f32(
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
    _check_finite(controls[:4], "HIL_ACTUATOR_CONTROLS")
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
        _check_time_usec(time_usec),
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
    _check_finite(controls, "HIL_ACTUATOR_CONTROLS")
    _check_bound(controls[:4], MAX_CONTROL, "HIL_ACTUATOR_CONTROLS: controls[0..3]")
    command = _decode_finite_command(controls, scale)
    armed = bool(mode & ml.MAV_MODE_FLAG_SAFETY_ARMED)
    lockstep = bool(flags & ml.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP)
    return int(time_usec), command, armed, lockstep


# --- ground-station telemetry -----------------------------------------------------------------


def heartbeat(armed: bool, system_status: int, custom_mode: int) -> ml.MAVLink_heartbeat_message:
    """HEARTBEAT (#0) of the controller: the vehicle ground stations show (send at 1 Hz).

    ``MAV_TYPE_QUADROTOR`` with ``MAV_AUTOPILOT_GENERIC`` (claiming PX4 or ArduPilot would make
    ground stations expect those stacks' parameters and modes); ``base_mode`` is
    ``CUSTOM_MODE_ENABLED | HIL_ENABLED``, plus ``SAFETY_ARMED`` when armed. ``system_status``
    is a ``MAV_STATE`` (STANDBY or ACTIVE); ``custom_mode`` is hytrack's mode number.
    Send it from component ``CONTROLLER_COMPONENT_ID`` (1).
    """
    base_mode = ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | ml.MAV_MODE_FLAG_HIL_ENABLED
    if armed:
        base_mode |= ml.MAV_MODE_FLAG_SAFETY_ARMED
    return ml.MAVLink_heartbeat_message(
        ml.MAV_TYPE_QUADROTOR, ml.MAV_AUTOPILOT_GENERIC, base_mode, custom_mode, system_status, 3
    )


def vehicle_heartbeat(system_status: int = ml.MAV_STATE_ACTIVE) -> ml.MAVLink_heartbeat_message:
    """HEARTBEAT (#0) of the simulator process, which ground stations must not take as a vehicle.

    ``MAV_TYPE_ONBOARD_CONTROLLER`` (QGC ignores heartbeats of that type) with
    ``MAV_AUTOPILOT_INVALID`` (MAVProxy ignores autopilot INVALID, and it marks the sender as
    "not a flight controller" for everyone else), ``base_mode`` 0, ``system_status``
    ``MAV_STATE_ACTIVE`` (``CRITICAL`` in its failsafe, ``POWEROFF`` when its flight ended). Send
    it from a component other than 1 (``SIMULATOR_COMPONENT_ID``), which QGC also ignores.
    """
    return ml.MAVLink_heartbeat_message(
        ml.MAV_TYPE_ONBOARD_CONTROLLER, ml.MAV_AUTOPILOT_INVALID, 0, 0, system_status, 3
    )


def gcs_heartbeat() -> ml.MAVLink_heartbeat_message:
    """HEARTBEAT (#0) of a ground-station client (e.g. ``hytrack fly``): ``MAV_TYPE_GCS``,
    ``MAV_AUTOPILOT_INVALID``; send it from ids 255/190 like QGC and MAVProxy."""
    return ml.MAVLink_heartbeat_message(
        ml.MAV_TYPE_GCS, ml.MAV_AUTOPILOT_INVALID, 0, 0, ml.MAV_STATE_ACTIVE, 3
    )


def request_message_command(
    msg_id: int,
    *,
    target_system: int = 1,
    target_component: int = CONTROLLER_COMPONENT_ID,
) -> ml.MAVLink_command_long_message:
    """COMMAND_LONG ``MAV_CMD_REQUEST_MESSAGE`` (512), ``param1`` the message id: the
    controller sends that message once, at its next turn (COMMAND_ACK first)."""
    return ml.MAVLink_command_long_message(
        target_system, target_component, ml.MAV_CMD_REQUEST_MESSAGE, 0,
        float(msg_id), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    )  # fmt: skip


def arm_command(
    arm: bool,
    *,
    force: bool = False,
    target_system: int = 1,
    target_component: int = CONTROLLER_COMPONENT_ID,
) -> ml.MAVLink_command_long_message:
    """COMMAND_LONG ``MAV_CMD_COMPONENT_ARM_DISARM`` (400): ``param1`` 1 arm / 0 disarm,
    ``param2`` 21196 when ``force``. The controller answers with COMMAND_ACK."""
    return ml.MAVLink_command_long_message(
        target_system,
        target_component,
        ml.MAV_CMD_COMPONENT_ARM_DISARM,
        0,
        1.0 if arm else 0.0,
        float(_FORCE_ARM_MAGIC) if force else 0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    )


SYS_STATUS_SENSORS: int = (
    ml.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | ml.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | ml.MAV_SYS_STATUS_AHRS
    | ml.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | ml.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | ml.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | ml.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | ml.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | ml.MAV_SYS_STATUS_SENSOR_3D_MAG
    | ml.MAV_SYS_STATUS_SENSOR_GPS
    | ml.MAV_SYS_STATUS_PREARM_CHECK
)
"""What the controller has: the state from the simulator (gyro, accelerometer, magnetometer,
AHRS and GPS stand for it: rates, attitude with heading, and the position that
GLOBAL_POSITION_INT places around the geodetic origin), rate, attitude, altitude and position
control (the tracker), motor outputs, and a pre-arm check (passed while vehicle states
arrive, when an arm command is accepted). MAVSDK's ``Telemetry.health()`` reads these bits:
GPS makes ``is_local_position_ok`` and ``is_global_position_ok``, 3D_MAG
``is_magnetometer_calibration_ok``, PREARM_CHECK ``is_armable``, so ``health_all_ok()`` is
true while the vehicle link is up."""
_STATE_SENSORS = (
    ml.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | ml.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | ml.MAV_SYS_STATUS_SENSOR_3D_MAG
    | ml.MAV_SYS_STATUS_AHRS
    | ml.MAV_SYS_STATUS_SENSOR_GPS
    | ml.MAV_SYS_STATUS_PREARM_CHECK
)


def sys_status(
    *,
    healthy: bool = True,
    load_permille: int = 0,
    drop_rate_comm_cpct: int = 0,
    errors_comm: int = 0,
) -> ml.MAVLink_sys_status_message:
    """SYS_STATUS (#1) with coherent sensor bits.

    ``present = enabled = SYS_STATUS_SENSORS``; ``health`` is the same set (minus the state
    sensors and the pre-arm check when ``healthy`` is False: the state stream from the vehicle
    is stale or absent),
    plus ``MAV_SYS_STATUS_GEOFENCE``: "no fence breach", as ArduPilot reports it. MAVProxy's
    fence module starts out "healthy" and announces "fence breach" at the first SYS_STATUS
    whose geofence health bit is clear, even with no fence present. ``load_permille`` is the
    main-loop load [0.1 %]; ``drop_rate_comm_cpct`` the drop rate [0.01 %]. No battery
    (voltage UINT16_MAX, current and remaining -1).
    """
    health = SYS_STATUS_SENSORS | ml.MAV_SYS_STATUS_GEOFENCE
    if not healthy:
        health &= ~_STATE_SENSORS
    return ml.MAVLink_sys_status_message(
        SYS_STATUS_SENSORS,
        SYS_STATUS_SENSORS,
        health,
        max(0, min(1000, int(load_permille))),
        0xFFFF,
        -1,
        -1,
        max(0, min(10000, int(drop_rate_comm_cpct))),
        max(0, min(0xFFFF, int(errors_comm))),
        0,
        0,
        0,
        0,
    )


_POSITION_TARGET_PVA: int = (
    ml.POSITION_TARGET_TYPEMASK_YAW_IGNORE | ml.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)
"""Position, velocity and acceleration valid; yaw and yaw rate ignored (the tracker's
reference is a position trajectory only)."""


def position_target_local_ned(
    time_boot_ms: int, reference: ReferenceSample
) -> ml.MAVLink_position_target_local_ned_message:
    """POSITION_TARGET_LOCAL_NED (#85): the reference ``pd, pd', pd''`` in world NED.

    ``coordinate_frame = MAV_FRAME_LOCAL_NED``; position [m], velocity [m/s], acceleration
    [m/s^2] set, yaw and yaw rate ignored (``type_mask`` bits 10, 11).
    """
    p = enu_to_ned(reference.p_w)
    v = enu_to_ned(reference.v_w)
    a = enu_to_ned(reference.a_w)
    return ml.MAVLink_position_target_local_ned_message(
        _ms(time_boot_ms), ml.MAV_FRAME_LOCAL_NED, _POSITION_TARGET_PVA, *p, *v, *a, 0.0, 0.0
    )


def attitude_target(
    time_boot_ms: int, q0_wb: Quat, omega0_b: Vec3, thrust_normalized: float
) -> ml.MAVLink_attitude_target_message:
    """ATTITUDE_TARGET (#83): the tracker's reference attitude ``q0`` and rate ``omega0``.

    ``q0_wb`` (ENU/FLU) goes out as ``q_ned_frd`` with its sign kept (``h`` picks the
    hemisphere), ``omega0_b`` [rad/s] FLU as FRD body rates. ``thrust_normalized`` is the
    thrust magnitude over full scale (e.g. ``T0 / thrust_scale_n``), 0..1 nominal, not clipped.
    ``type_mask`` 0: every field valid.
    """
    q = attitude_enu_flu_to_ned_frd(q0_wb)
    w = flu_to_frd(omega0_b)
    return ml.MAVLink_attitude_target_message(
        _ms(time_boot_ms), 0, q, w[0], w[1], w[2], float(thrust_normalized)
    )


def _ascii_name(name: str, max_len: int) -> bytes:
    try:
        raw = name.encode("ascii")
    except UnicodeEncodeError:
        raise WireError(f"name {name!r} is not ASCII") from None
    if not 1 <= len(raw) <= max_len or b"\x00" in raw:
        raise WireError(f"name {name!r} must be 1..{max_len} characters without NUL")
    return raw


def named_value_float(
    time_boot_ms: int, name: str, value: float
) -> ml.MAVLink_named_value_float_message:
    """NAMED_VALUE_FLOAT (#251): a scalar for plots (``"h"``, ``"V2"``, ``"jumps"``, ...).

    ``name``: ASCII, 1..10 characters (the wire field is ``char[10]``); else :class:`WireError`.
    """
    return ml.MAVLink_named_value_float_message(
        _ms(time_boot_ms), _ascii_name(name, 10), float(value)
    )


def debug_float_array(
    time_usec: int, name: str, array_id: int, data: Sequence[float]
) -> ml.MAVLink_debug_float_array_message:
    """DEBUG_FLOAT_ARRAY (#350): up to 58 floats under one name (e.g. a diagnostics vector).

    ``time_usec`` [us]; ``name`` ASCII 1..10 characters; ``array_id`` 0..65535; ``data`` is
    zero-padded to 58 (MAVLink 2 then trims trailing zeros from the frame).
    """
    if len(data) > 58:
        raise WireError(f"DEBUG_FLOAT_ARRAY holds 58 floats, got {len(data)}")
    if not 0 <= array_id <= 0xFFFF:
        raise WireError(f"array_id out of uint16 range: {array_id!r}")
    padded = (*map(float, data), *(0.0,) * (58 - len(data)))
    return ml.MAVLink_debug_float_array_message(
        _check_time_usec(time_usec), _ascii_name(name, 10), array_id, padded
    )


_STATUSTEXT_LEN = 50


def statustext(
    severity: int, text: str, *, chunk_id: int | None = None
) -> list[ml.MAVLink_statustext_message]:
    """STATUSTEXT (#253) messages for ``text``: one if it fits 50 characters, else chunks.

    Non-ASCII characters become ``?``. A text of up to 50 characters is one message with
    ``id = 0`` ("emit immediately"). A longer one is split in 50-character chunks with
    ``chunk_seq = 0, 1, ...`` and a common non-zero ``id`` (``chunk_id``, by default derived
    from the text's CRC-32); receivers take a chunk with a NUL in its text as the last, so
    a text whose length is a multiple of 50 gets an empty final chunk. ``severity`` is a
    ``MAV_SEVERITY``.
    """
    raw = text.encode("ascii", errors="replace")
    if len(raw) <= _STATUSTEXT_LEN:
        return [ml.MAVLink_statustext_message(severity, raw, 0, 0)]
    if chunk_id is None:
        chunk_id = (zlib.crc32(raw) & 0xFFFF) or 1
    if not 1 <= chunk_id <= 0xFFFF:
        raise WireError(f"statustext chunk_id must be 1..65535, got {chunk_id!r}")
    chunks = [raw[i : i + _STATUSTEXT_LEN] for i in range(0, len(raw), _STATUSTEXT_LEN)]
    if len(chunks[-1]) == _STATUSTEXT_LEN:
        chunks.append(b"")
    if len(chunks) > 256:
        raise WireError(f"statustext too long: {len(raw)} characters")
    return [
        ml.MAVLink_statustext_message(severity, chunk, chunk_id, seq)
        for seq, chunk in enumerate(chunks)
    ]


def command_ack(
    command: int,
    result: int,
    *,
    target_system: int = 0,
    target_component: int = 0,
    progress: int = 0,
    result_param2: int = 0,
) -> ml.MAVLink_command_ack_message:
    """COMMAND_ACK (#77) for ``command`` (``MAV_CMD``) with ``result`` (``MAV_RESULT``).

    Set ``target_system`` / ``target_component`` to the sender of the command.
    """
    return ml.MAVLink_command_ack_message(
        command, result, progress, result_param2, target_system, target_component
    )


def autopilot_version(
    version: tuple[int, int, int] = (0, 1, 0),
    *,
    capabilities: int = ml.MAV_PROTOCOL_CAPABILITY_MAVLINK2,
    custom_version: bytes = b"",
    uid: int = 0,
) -> ml.MAVLink_autopilot_version_message:
    """AUTOPILOT_VERSION (#148), which QGC requests on connect.

    ``flight_sw_version = major << 24 | minor << 16 | patch << 8 | FIRMWARE_VERSION_TYPE_DEV``;
    ``capabilities`` a ``MAV_PROTOCOL_CAPABILITY`` bitmask (default: MAVLink 2 only; add the
    parameter-encoding bit the parameter server implements); ``custom_version`` up to 8
    bytes (e.g. a git hash prefix) as ``flight_custom_version``; ``uid`` the 64-bit vehicle id.
    """
    major, minor, patch = version
    if not all(0 <= v <= 255 for v in version):
        raise WireError(f"version parts must be 0..255, got {version!r}")
    if len(custom_version) > 8:
        raise WireError("custom_version holds at most 8 bytes")
    sw = (major << 24) | (minor << 16) | (patch << 8) | ml.FIRMWARE_VERSION_TYPE_DEV
    custom = tuple(custom_version.ljust(8, b"\x00"))
    zeros8 = (0,) * 8
    return ml.MAVLink_autopilot_version_message(
        capabilities, sw, 0, 0, 0, custom, zeros8, zeros8, 0, 0, uid
    )


def timesync_request(ts1_ns: int) -> ml.MAVLink_timesync_message:
    """TIMESYNC (#111) asking the peer's time: ``tc1 = 0``, ``ts1`` = own time [ns]."""
    return ml.MAVLink_timesync_message(0, int(ts1_ns))


def timesync_reply(tc1_ns: int, ts1: int) -> ml.MAVLink_timesync_message:
    """TIMESYNC (#111) answering a request: ``tc1`` = own time [ns], ``ts1`` echoed as received."""
    return ml.MAVLink_timesync_message(int(tc1_ns), int(ts1))
