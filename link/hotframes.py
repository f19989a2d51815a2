"""The lockstep pair's two hot frames, ODOMETRY and HIL_ACTUATOR_CONTROLS, read and written by
compiled code in byte buffers: the wire part of each process's compiled turn
(:mod:`runtime.controller_turn`, :mod:`runtime.vehicle_turn`).

:class:`link.codec.Codec` makes and reads the same frames from Python (``struct``, pymavlink's
tables): a few microseconds each, once per control step on each side of the pair, plus the
Python objects around them. Here a datagram received into a preallocated buffer is checked and
read, and the answer written into another, without a Python object in between. The bytes are
the codec's, bit for bit (tested against it and against pymavlink): MAVLink 2, unsigned, the
payload's trailing zero bytes trimmed (one kept), CRC-16/MCRF4XX over the frame after its magic
byte and then the message's CRC-extra.

A frame is read only when the datagram is that one frame, whole and valid, from the expected
source: anything else (another message, two frames in one datagram, a bad CRC, a signed frame,
a stranger) is left to the codec, which counts what it refuses. The payload templates
(:func:`odometry_payload_template`, :func:`actuator_payload_template`) come from the codec's own
encoders, so that the fields a turn does not write (covariances, frames, flags, mode) are the
codec's bytes.
"""

from __future__ import annotations

import numpy as np
from pymavlink.dialects.v20 import common as ml

from base._jit import kernel
from link.actuator_controls import MAX_CONTROL, _actuator_flags, _actuator_mode
from link.bounds import MAX_POSITION_M, MAX_RATE_RAD_S, MAX_SPEED_M_S
from link.odometry import _ODOMETRY_HEAD, _ODOMETRY_LEN, QUAT_NORM_TOLERANCE, _odometry_tail

MAGIC = ml.PROTOCOL_MARKER_V2
"""The first byte of a MAVLink 2 frame."""
HEADER_BYTES = 10
"""Magic, length, incompatible and compatible flags, sequence, system, component, 24-bit id."""
FRAME_OVERHEAD = HEADER_BYTES + 2
"""The header and the CRC: a frame is its payload and this many bytes."""

ODOMETRY_ID = ml.MAVLINK_MSG_ID_ODOMETRY
ODOMETRY_CRC_EXTRA = ml.MAVLink_odometry_message.crc_extra
ODOMETRY_BYTES = _ODOMETRY_LEN
"""ODOMETRY's whole payload (233 bytes: ``time_usec``, 13 state floats, two covariances,
frames, reset counter, estimator type, quality)."""
_ODOMETRY_FLOATS_AT = 8
_ODOMETRY_FRAME_AT = _ODOMETRY_FLOATS_AT + 4 * (13 + 21 + 21)
"""``frame_id``; ``child_frame_id`` and ``reset_counter`` follow."""
_FRAME_LOCAL_NED = ml.MAV_FRAME_LOCAL_NED
_FRAME_BODY_FRD = ml.MAV_FRAME_BODY_FRD

ACTUATOR_ID = ml.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
ACTUATOR_CRC_EXTRA = ml.MAVLink_hil_actuator_controls_message.crc_extra
ACTUATOR_BYTES = 81
"""HIL_ACTUATOR_CONTROLS's payload: ``time_usec``, ``flags`` (uint64), 16 float controls,
``mode``."""
_ACTUATOR_CONTROLS_AT = 16
_ACTUATOR_MODE_AT = 80
_SAFETY_ARMED = ml.MAV_MODE_FLAG_SAFETY_ARMED

MAX_FRAME_BYTES = 280
"""A MAVLink 2 frame without signature is at most 255 + 12 bytes: buffers this long hold any."""

_TIME_MAX = (1 << 62) - 1
"""Times beyond this (uint64 on the wire) are left to the codec: the turns keep times in int64."""


@kernel
def crc16(buf: np.ndarray, start: int, stop: int, crc_extra: int) -> int:
    """CRC-16/MCRF4XX of ``buf[start:stop]`` followed by the byte ``crc_extra`` (MAVLink's
    ``crc_accumulate`` from 0xFFFF)."""
    crc = 0xFFFF
    for i in range(start, stop + 1):
        byte = crc_extra if i == stop else int(buf[i])
        tmp = (byte ^ (crc & 0xFF)) & 0xFF
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


@kernel
def read_lone_frame(
    buf: np.ndarray,
    n: int,
    msg_id: int,
    crc_extra: int,
    system_id: int,
    component_id: int,
    payload: np.ndarray,
    size: int,
) -> bool:
    """True when ``buf[:n]`` is exactly one valid, unsigned MAVLink 2 frame of ``msg_id`` from
    ``(system_id, component_id)`` with at most ``size`` payload bytes; its payload is then in
    ``payload[:size]``, zero-padded (MAVLink 2 trims trailing zeros)."""
    if n < FRAME_OVERHEAD or n > buf.shape[0] or buf[0] != MAGIC or buf[2] != 0:
        return False
    mlen = int(buf[1])
    if n != mlen + FRAME_OVERHEAD or mlen > size:
        return False
    if buf[5] != system_id or buf[6] != component_id:
        return False
    if (int(buf[7]) | (int(buf[8]) << 8) | (int(buf[9]) << 16)) != msg_id:
        return False
    crc = crc16(buf, 1, HEADER_BYTES + mlen, crc_extra)
    if crc != (int(buf[n - 2]) | (int(buf[n - 1]) << 8)):
        return False
    payload[:mlen] = buf[HEADER_BYTES : HEADER_BYTES + mlen]
    payload[mlen:size] = 0
    return True


@kernel
def write_frame(
    out: np.ndarray,
    seq: int,
    system_id: int,
    component_id: int,
    msg_id: int,
    crc_extra: int,
    payload: np.ndarray,
    size: int,
) -> int:
    """The frame of ``payload[:size]`` (trailing zeros trimmed, one kept) written to ``out``:
    its length [bytes]."""
    mlen = size
    while mlen > 1 and payload[mlen - 1] == 0:
        mlen -= 1
    out[0] = MAGIC
    out[1] = mlen
    out[2] = 0
    out[3] = 0
    out[4] = seq & 0xFF
    out[5] = system_id
    out[6] = component_id
    out[7] = msg_id & 0xFF
    out[8] = (msg_id >> 8) & 0xFF
    out[9] = (msg_id >> 16) & 0xFF
    out[HEADER_BYTES : HEADER_BYTES + mlen] = payload[:mlen]
    crc = crc16(out, 1, HEADER_BYTES + mlen, crc_extra)
    out[HEADER_BYTES + mlen] = crc & 0xFF
    out[HEADER_BYTES + mlen + 1] = crc >> 8
    return mlen + FRAME_OVERHEAD


@kernel
def _f32_at(payload: np.ndarray, at: int) -> float:
    return np.float64(payload[at : at + 4].view(np.float32)[0])


@kernel
def _u64_at(payload: np.ndarray, at: int) -> int:
    """The uint64 at ``at``, or -1 when it is beyond :data:`_TIME_MAX`."""
    value = payload[at : at + 8].view(np.int64)[0]  # int64: unified with -1, uint64 is float
    if value < 0 or value > _TIME_MAX:
        return -1
    return value


@kernel
def _put_time_and_floats(
    payload: np.ndarray, time_usec: int, at: int, values: tuple[float, ...]
) -> None:
    """``time_usec`` as the payload's first uint64 and ``values`` as float32 from ``at``."""
    payload[0:8].view(np.uint64)[0] = np.uint64(time_usec)
    as_f32 = payload[at : at + 4 * len(values)].view(np.float32)
    for i in range(len(values)):
        as_f32[i] = np.float32(values[i])


@kernel
def within_bounds(f: tuple[float, ...]) -> bool:
    """Position, velocity and rate of the 13 ODOMETRY floats within the bounds the decoder
    takes (:func:`link.odometry._in_range` in compiled code; false for NaN)."""
    p_max, v_max, w_max = MAX_POSITION_M, MAX_SPEED_M_S, MAX_RATE_RAD_S
    return (
        abs(f[0]) <= p_max and abs(f[1]) <= p_max and abs(f[2]) <= p_max
        and abs(f[7]) <= v_max and abs(f[8]) <= v_max and abs(f[9]) <= v_max
        and abs(f[10]) <= w_max and abs(f[11]) <= w_max and abs(f[12]) <= w_max
    )  # fmt: skip


@kernel
def read_odometry(
    buf: np.ndarray, n: int, system_id: int, component_id: int, payload: np.ndarray
) -> tuple[int, tuple[float, ...]]:
    """``(time_usec [us], the 13 state floats)`` of a lone valid ODOMETRY frame whose state the
    controller takes as it is (:func:`link.odometry.state_from_odometry`: ``LOCAL_NED`` and
    ``BODY_FRD``, position, velocity and rate within the bounds, ``| |q| - 1 |`` within
    :data:`~link.odometry.QUAT_NORM_TOLERANCE`); time -1 for anything else, which the codec
    then reads and refuses or takes. ``payload``: a scratch buffer of
    :data:`ODOMETRY_BYTES` or more."""
    nothing = (0.0,) * 13
    if not read_lone_frame(
        buf, n, ODOMETRY_ID, ODOMETRY_CRC_EXTRA, system_id, component_id, payload, ODOMETRY_BYTES
    ):
        return -1, nothing
    at = _ODOMETRY_FRAME_AT
    if payload[at] != _FRAME_LOCAL_NED or payload[at + 1] != _FRAME_BODY_FRD:
        return -1, nothing
    f0 = _ODOMETRY_FLOATS_AT
    f = (
        _f32_at(payload, f0), _f32_at(payload, f0 + 4), _f32_at(payload, f0 + 8),
        _f32_at(payload, f0 + 12), _f32_at(payload, f0 + 16), _f32_at(payload, f0 + 20),
        _f32_at(payload, f0 + 24), _f32_at(payload, f0 + 28), _f32_at(payload, f0 + 32),
        _f32_at(payload, f0 + 36), _f32_at(payload, f0 + 40), _f32_at(payload, f0 + 44),
        _f32_at(payload, f0 + 48),
    )  # fmt: skip
    if not within_bounds(f):
        return -1, nothing
    norm = np.sqrt(f[3] * f[3] + f[4] * f[4] + f[5] * f[5] + f[6] * f[6])
    if not abs(norm - 1.0) <= QUAT_NORM_TOLERANCE:
        return -1, nothing
    return _u64_at(payload, 0), f


@kernel
def write_odometry(
    out: np.ndarray,
    seq: int,
    system_id: int,
    component_id: int,
    time_usec: int,
    floats: tuple[float, ...],
    payload: np.ndarray,
) -> int:
    """The ODOMETRY frame of the 13 wire floats (float64, rounded to float32 here) at
    ``time_usec`` written to ``out``: its length [bytes]. ``payload``:
    :func:`odometry_payload_template` (its covariances, frames, counter and quality are kept).
    The caller checked the floats (:func:`link.odometry.floats_fit_the_wire`)."""
    _put_time_and_floats(payload, time_usec, _ODOMETRY_FLOATS_AT, floats)
    return write_frame(
        out, seq, system_id, component_id, ODOMETRY_ID, ODOMETRY_CRC_EXTRA, payload, ODOMETRY_BYTES
    )


@kernel
def read_actuator_controls(
    buf: np.ndarray, n: int, system_id: int, component_id: int, payload: np.ndarray
) -> tuple[int, bool, tuple[float, float, float, float]]:
    """``(time_usec [us], armed, controls[0..3])`` of a lone valid HIL_ACTUATOR_CONTROLS frame
    whose controls the vehicle takes (all 16 finite, ``controls[0..3]`` within
    :data:`~link.actuator_controls.MAX_CONTROL`); time -1 for anything else (the codec's
    then). ``payload``: a scratch buffer of :data:`ACTUATOR_BYTES` or more."""
    nothing = (0.0, 0.0, 0.0, 0.0)
    if not read_lone_frame(
        buf, n, ACTUATOR_ID, ACTUATOR_CRC_EXTRA, system_id, component_id, payload, ACTUATOR_BYTES
    ):
        return -1, False, nothing
    c = _ACTUATOR_CONTROLS_AT
    for i in range(16):
        if not np.isfinite(_f32_at(payload, c + 4 * i)):
            return -1, False, nothing
    controls = (
        _f32_at(payload, c), _f32_at(payload, c + 4), _f32_at(payload, c + 8),
        _f32_at(payload, c + 12),
    )  # fmt: skip
    m = MAX_CONTROL
    if not (
        abs(controls[0]) <= m and abs(controls[1]) <= m and abs(controls[2]) <= m
        and abs(controls[3]) <= m
    ):  # fmt: skip
        return -1, False, nothing
    armed = (int(payload[_ACTUATOR_MODE_AT]) & _SAFETY_ARMED) != 0
    return _u64_at(payload, 0), armed, controls


@kernel
def write_actuator_controls(
    out: np.ndarray,
    seq: int,
    system_id: int,
    component_id: int,
    time_usec: int,
    controls: tuple[float, float, float, float],
    payload: np.ndarray,
) -> int:
    """The HIL_ACTUATOR_CONTROLS frame of ``controls[0..3]`` (float32 already) at
    ``time_usec`` written to ``out``: its length [bytes]. ``payload``:
    :func:`actuator_payload_template` (its flags, ``controls[4:]`` and mode are kept)."""
    _put_time_and_floats(payload, time_usec, _ACTUATOR_CONTROLS_AT, controls)
    return write_frame(
        out, seq, system_id, component_id, ACTUATOR_ID, ACTUATOR_CRC_EXTRA, payload, ACTUATOR_BYTES
    )


def odometry_payload_template(reset_counter: int = 0) -> np.ndarray:
    """ODOMETRY's payload as :meth:`link.codec.Codec.pack_odometry_floats` makes it, with zero
    time and state: what :func:`write_odometry` fills in."""
    head = _ODOMETRY_HEAD.pack(0) + bytes(4 * 13)
    return np.frombuffer(head + _odometry_tail(reset_counter % 256), np.uint8).copy()


def actuator_payload_template(armed: bool, lockstep: bool) -> np.ndarray:
    """HIL_ACTUATOR_CONTROLS's payload as :meth:`link.codec.Codec.pack_actuator_controls`
    makes it, with zero time and controls: what :func:`write_actuator_controls` fills in."""
    payload = np.zeros(ACTUATOR_BYTES, np.uint8)
    payload[8:16] = np.frombuffer(int(_actuator_flags(lockstep)).to_bytes(8, "little"), np.uint8)
    payload[_ACTUATOR_MODE_AT] = _actuator_mode(armed)
    return payload


def buffer() -> np.ndarray:
    """A buffer any unsigned MAVLink 2 frame fits in (:data:`MAX_FRAME_BYTES`)."""
    return np.zeros(MAX_FRAME_BYTES, np.uint8)
