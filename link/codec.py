"""The MAVLink 2 codec of the link: messages to frames and datagrams to messages (no sockets,
no clocks), with a fast path for the hot frames of the lockstep pair.

Only the link's modules import pymavlink (:mod:`link`). It uses MAVLink 2 through
:mod:`pymavlink.dialects.v20.common` directly, never the ``MAVLINK20`` environment switch.
Inside hytrack everything is in the paper's frames (world ENU z up, body FLU, thrust along body
``+z``, see :mod:`base.frames`); on the wire everything is NED/FRD. Every axis flip goes through
:mod:`base.frames`.

Builders are pure: dataclasses in, pymavlink message objects out (:mod:`link.odometry`,
:mod:`link.actuator_controls`, :mod:`link.messages`); :class:`Codec` turns them into bytes and
back. Decoders refuse what they cannot trust with :class:`~link.rejections.WireError`.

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
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from typing import Any

from pymavlink.dialects.v20 import common as ml

from base.loop import Command, VehicleState
from link.actuator_controls import (
    _UNUSED_CONTROLS,
    ActuatorScale,
    _actuator_flags,
    _actuator_mode,
    actuator_controls,
    encode_command_floats,
)
from link.fields import _f32_bytes, check_time_usec, to_f32
from link.odometry import (
    _F32_STATE,
    _ODOMETRY_CRC_EXTRA,
    _ODOMETRY_HEAD,
    _ODOMETRY_TIME_STATE,
    OdometryFloats,
    _odometry_header,
    _odometry_of_floats,
    _odometry_tail,
    _state_to_wire,
    odometry,
)
from link.rejections import WireError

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

    @property
    def unsigned(self) -> bool:
        """Neither signs what it packs nor expects signatures: the frames of
        :mod:`link.hotframes` are this codec's frames."""
        return self._tx is self.mav and self.mav.signing.secret_key is None

    def keep_signing_clock(self, timestamp: int) -> None:
        """Move the signing timestamp up to ``timestamp`` [10 us since 2015-01-01 UTC] if it
        is behind (never back): a long-running station's frames then carry the wall time, so
        a verifier that keys streams by (link id, system, component) sees them newer than
        those of a station started later with the same ids. No effect without signing."""
        signing = self._tx.signing
        if signing.sign_outgoing and timestamp > signing.timestamp:
            signing.timestamp = min(timestamp, (1 << 48) - 1)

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
        head = _ODOMETRY_HEAD.pack(check_time_usec(time_usec))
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
            f32 = OdometryFloats._make(to_f32(floats, _F32_STATE, "ODOMETRY"))
            return self.pack(_odometry_of_floats(time_usec, f32, reset_counter % 256))
        mav = self.mav
        try:
            payload = _ODOMETRY_TIME_STATE.pack(time_usec, *floats)
        except (OverflowError, struct.error):  # refused below, or a time_usec not an int
            data = _f32_bytes(floats, _F32_STATE, "ODOMETRY")
            payload = _ODOMETRY_HEAD.pack(check_time_usec(time_usec)) + data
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
            check_time_usec(time_usec),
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
