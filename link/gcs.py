"""The controller's side of the ground-station link, as pure logic: no sockets, no clock.

Why one file of over 600 lines: one protocol, answered message by message (parameters,
commands, message intervals, missions, file transfer, TIMESYNC) by one server whose state they
share (the parameters, the schedule, the counters); the parameters themselves are the
caller's (:class:`ParameterTable`).

:class:`GroundStationServer` answers what a ground station (QGroundControl, MAVProxy, MAVSDK)
sends to the autopilot (sysid 1, compid 1 = ``MAV_COMP_ID_AUTOPILOT1``) and schedules the periodic
telemetry. The process shell owns the sockets and the clock, builds the telemetry messages and
passes the time in; :meth:`GroundStationServer.handle` returns the replies (pymavlink MAVLink 2
message objects, ready to pack) and :meth:`GroundStationServer.due` the ids of the telemetry
messages to send now.

Parameters
----------
The parameters are the caller's (a :class:`ParameterTable`: the controller's are the tracker's
``HT_*``, :mod:`tracking.mavlink_params`), served by the parameter protocol:
PARAM_REQUEST_LIST, PARAM_REQUEST_READ, PARAM_SET, each answered with PARAM_VALUE.

Commands
--------
COMMAND_LONG and COMMAND_INT (params 1 to 4 only, so the same handling) are answered with
COMMAND_ACK addressed to the sender:

==================================================  =============================================
command                                             answer
==================================================  =============================================
COMPONENT_ARM_DISARM (400), param1 1 arm, 0 disarm  ``on_arm(armed)``: ACCEPTED, or
                                                    TEMPORARILY_REJECTED and a STATUSTEXT with the
                                                    reason; other param1 DENIED; no ``on_arm``:
                                                    UNSUPPORTED. param2 = 21196 (force) is
                                                    accepted but does not bypass ``on_arm``.
REQUEST_MESSAGE (512), param1 message id            148: ACCEPTED + AUTOPILOT_VERSION;
                                                    244 (param2 = id): ACCEPTED + MESSAGE_INTERVAL;
                                                    a scheduled telemetry id: ACCEPTED and the id
                                                    is in the next :meth:`~GroundStationServer.due`;
                                                    other ids: ``on_request_message(id)`` True ->
                                                    ACCEPTED, else UNSUPPORTED.
REQUEST_AUTOPILOT_CAPABILITIES (520)                ACCEPTED + AUTOPILOT_VERSION
SET_MESSAGE_INTERVAL (511), param1 id, param2 us    -1 off, 0 default, > 0 interval [us]:
                                                    ACCEPTED; an id that is not scheduled or
                                                    another value: DENIED. param3 (response
                                                    target) is ignored: streams are broadcast.
GET_MESSAGE_INTERVAL (510), param1 id               ACCEPTED + MESSAGE_INTERVAL (interval_us -1
                                                    off, 0 not available, else the interval)
anything else                                       UNSUPPORTED
==================================================  =============================================

Missions, TIMESYNC
------------------
We fly a reference, not missions: MISSION_REQUEST_LIST gets MISSION_COUNT 0 (the mission type
echoed), an upload (MISSION_COUNT > 0, MISSION_ITEM, MISSION_ITEM_INT) MISSION_ACK
``MAV_MISSION_UNSUPPORTED``; an empty upload (MISSION_COUNT 0) and MISSION_CLEAR_ALL are
consistent with our empty mission and get ``MAV_MISSION_ACCEPTED`` (QGC's "clear" then succeeds);
MISSION_REQUEST(_INT) gets ``MAV_MISSION_INVALID_SEQUENCE``. A TIMESYNC request (``tc1 = 0``) is
answered with ``tc1`` = our time in ns and ``ts1`` echoed; replies (``tc1 != 0``) are ignored.

File transfer (MAVLink FTP) is not served (no ``MAV_PROTOCOL_CAPABILITY_FTP``), but clients
try it regardless: MAVProxy's default modules fetch the parameters by FTP first and fall back
to PARAM_REQUEST_LIST only after two timeouts (about 10 s). Every FILE_TRANSFER_PROTOCOL
request therefore gets a NAK at once (opcode 129, ``req_opcode`` the request's, ``seq`` + 1,
error ``UnknownCommand``), and the client falls back straight away; ACK/NAK replies are ignored.

Identity
--------
Messages addressed to another system (``target_system`` not 0 or ours) or component
(``target_component`` not 0 or ours) are ignored and counted; messages without target fields
(HEARTBEAT, TIMESYNC) are broadcasts. See :attr:`GroundStationServer.counters`.
"""

from __future__ import annotations

import importlib.metadata
import math
import re
import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from pymavlink.dialects.v20 import common

from base.errors import ConfigError

Message = common.MAVLink_message
"""A pymavlink message object (MAVLink 2 dialect ``common``)."""

ParamsCallback = Callable[[Any], None]
"""``on_params(new_params)``: called after an accepted PARAM_SET that changed a value."""
ArmCallback = Callable[[bool], tuple[bool, str]]
"""``on_arm(armed) -> (accepted, reason)``: ``armed`` True to arm, False to disarm."""
RequestMessageCallback = Callable[[int], bool]
"""``on_request_message(msg_id) -> bool``: True if the shell will send that message once."""

SYSTEM_ID = 1
COMPONENT_ID = common.MAV_COMP_ID_AUTOPILOT1
ARM_FORCE_MAGIC = 21196.0
"""COMPONENT_ARM_DISARM param2 value that asks to force arming/disarming."""

DEFAULT_RATES_HZ: Mapping[int, float] = {
    common.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    common.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    common.MAVLINK_MSG_ID_ATTITUDE: 50.0,
    common.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
    common.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
    common.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 10.0,
    common.MAVLINK_MSG_ID_ATTITUDE_TARGET: 10.0,
    common.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: 10.0,
    common.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
}
"""Default telemetry rates [Hz] by message id. A rate of 0 means off until a ground station
enables it with SET_MESSAGE_INTERVAL (only ids in the table can be scheduled)."""

DEFAULT_CAPABILITIES = (
    common.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | common.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | common.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
)
"""AUTOPILOT_VERSION capabilities: what this module implements. MAVLINK2 (we speak only v2),
PARAM_FLOAT (float parameters), COMMAND_INT (handled like COMMAND_LONG). No mission, fence,
FTP, terrain or setpoint bits: those protocols are not served. The shell may add bits it
implements (e.g. ``SET_POSITION_TARGET_LOCAL_NED``) through the constructor."""

FTP_OPCODE_ACK = 128
FTP_OPCODE_NAK = 129
FTP_ERROR_UNKNOWN_COMMAND = 7
_FTP_HEADER = struct.Struct("<HBBBBBBI")
"""MAVLink FTP payload header: seq, session, opcode, size, req_opcode, burst_complete,
padding, offset; the data follow (the payload is 251 bytes)."""
_FTP_PAYLOAD_LEN = 251

STATUSTEXT_LEN = 50
"""Bytes of text in one STATUSTEXT; longer texts are sent in chunks (``id``, ``chunk_seq``)."""

_INTERVAL_TOLERANCE = 1e-4
"""A message is due when ``now - last >= (1 - tol) interval``: float sums of the loop period
(k * 0.004 s) must not miss a tick by one ulp and jitter by a whole loop period."""


@dataclass(frozen=True, slots=True)
class ParamSpec:
    """One MAVLink parameter and the field of the caller's parameters behind it."""

    name: str
    """``param_id`` on the wire (at most 16 characters)."""
    field: str
    """The field behind it (the controller's: a TrackerParams field, also the TOML key
    ``tracker.<field>``)."""
    unit: str
    description: str
    read_only: bool = False


P = TypeVar("P")
"""The caller's parameters: a frozen value, replaced on each accepted set."""


@dataclass(frozen=True)
class ParameterTable(Generic[P]):
    """The parameters a ground station reads and sets, and how they map to the caller's."""

    specs: tuple[ParamSpec, ...]
    """In ``param_index`` order."""
    value_of: Callable[[P, ParamSpec], float]
    """The value of a parameter in the caller's parameters (float64; the wire rounds it)."""
    with_value: Callable[[P, ParamSpec, float], P]
    """The caller's parameters with one set, validated; raises :class:`ConfigError`."""
    key_prefix: str = ""
    """Put before ``ParamSpec.field`` to name the configuration key in messages
    (``"tracker."``)."""


def encode_version(version: str) -> int:
    """A PEP 440 version as AUTOPILOT_VERSION ``flight_sw_version``.

    The 4 bytes are, from MSB to LSB, major, minor, patch and ``FIRMWARE_VERSION_TYPE``:
    ``.devN`` DEV, ``aN`` ALPHA, ``bN`` BETA, ``rcN`` RC, otherwise OFFICIAL. Numbers above 255
    are clipped; an unparsable version gives 0.
    """
    match = re.match(r"^\s*v?(\d+)(?:\.(\d+))?(?:\.(\d+))?(.*)$", version)
    if match is None:
        return 0
    major, minor, patch = (min(int(g or 0), 255) for g in match.group(1, 2, 3))
    rest = match.group(4).lower()
    if "dev" in rest:
        kind = common.FIRMWARE_VERSION_TYPE_DEV
    elif re.match(r"^[.\-_]?(rc|c|pre|preview)\d*", rest):
        kind = common.FIRMWARE_VERSION_TYPE_RC
    elif re.match(r"^[.\-_]?(b|beta)\d*", rest):
        kind = common.FIRMWARE_VERSION_TYPE_BETA
    elif re.match(r"^[.\-_]?(a|alpha)\d*", rest):
        kind = common.FIRMWARE_VERSION_TYPE_ALPHA
    else:
        kind = common.FIRMWARE_VERSION_TYPE_OFFICIAL
    return (major << 24) | (minor << 16) | (patch << 8) | kind


def package_version() -> str:
    """The installed ``hytrack`` distribution's version ("0.0.0" when not installed)."""
    try:
        return importlib.metadata.version("hytrack")
    except importlib.metadata.PackageNotFoundError:
        return "0.0.0"


def statustext(text: str, severity: int, chunk_id: int) -> list[Message]:
    """STATUSTEXT messages carrying ``text`` (non-ASCII characters become ``?``).

    A text of at most :data:`STATUSTEXT_LEN` bytes is one message with ``id = 0``. A longer one
    is split into chunks sharing ``id = chunk_id`` (1 to 65535) with ``chunk_seq`` 0, 1, ...;
    a receiver knows the last chunk by its NUL padding, so a text filling its last chunk exactly
    is followed by an empty chunk.
    """
    raw = text.encode("ascii", errors="replace")
    if len(raw) <= STATUSTEXT_LEN:
        return [common.MAVLink_statustext_message(severity, raw, 0, 0)]
    chunks = [raw[i : i + STATUSTEXT_LEN] for i in range(0, len(raw), STATUSTEXT_LEN)]
    if len(chunks[-1]) == STATUSTEXT_LEN:
        chunks.append(b"")
    return [
        common.MAVLink_statustext_message(severity, chunk, chunk_id, seq)
        for seq, chunk in enumerate(chunks)
    ]


def _param_name(raw: str | bytes) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return raw.split("\x00", 1)[0].upper()


def _message_id(x: float) -> int | None:
    """A command parameter holding a message id, or None if it is not an integer id."""
    if not math.isfinite(x) or x != int(x) or not 0 <= x < 1 << 24:
        return None
    return int(x)


COUNTER_KEYS = (
    "wrong_target_system",
    "wrong_target_component",
    "bad_data",
    "unhandled",
    "param_set",
    "param_refused",
    "param_unknown",
    "command_unsupported",
    "command_rejected",
    "mission_refused",
    "timesync_reply",
    "ftp_refused",
)
"""Keys of :attr:`GroundStationServer.counters` (all present from the start)."""


class GroundStationServer:
    """The autopilot's answers to a ground station and its telemetry schedule.

    Deterministic: the time is an argument (``now_s``, seconds of any monotonic clock, sim or
    wall, the same for :meth:`handle` and :meth:`due`); nothing is read from the environment.

    Parameters
    ----------
    params
        The parameters in use (the controller's: its TrackerParams); :attr:`params` holds the
        current ones.
    table
        The parameters as a ground station names them, and how they map to ``params``
        (:data:`tracking.mavlink_params.TRACKER_PARAMETERS`).
    on_params
        ``on_params(new_params)``, called when a PARAM_SET is accepted and changes a value (not
        for a repeated set of the same value, as a ground station retrying does).
    on_arm
        ``on_arm(armed) -> (accepted, reason)`` for COMPONENT_ARM_DISARM; a refusal is answered
        TEMPORARILY_REJECTED with a STATUSTEXT of ``reason``. None: arming is UNSUPPORTED.
    on_request_message
        ``on_request_message(msg_id) -> bool`` for REQUEST_MESSAGE ids this class does not
        answer or schedule itself; True means the shell sends the message (ACCEPTED).
    rates_hz
        Telemetry rates [Hz] by message id (default :data:`DEFAULT_RATES_HZ`); 0 = off by
        default. Only these ids can be scheduled; :meth:`due` returns them in this order.
    system_id, component_id
        Our identity (1 and ``MAV_COMP_ID_AUTOPILOT1``; instance ``i`` of several: ``i + 1``).
    version
        Our version for AUTOPILOT_VERSION (default: the installed package's version).
    capabilities
        AUTOPILOT_VERSION capability bits (default :data:`DEFAULT_CAPABILITIES`).

    Attributes
    ----------
    counters : dict[str, int]
        Events by reason (:data:`COUNTER_KEYS`): messages ignored because addressed to another
        system or component, undecodable (``bad_data``) or of a type we do not answer
        (``unhandled``); parameter sets accepted, refused and to unknown names or indices;
        commands answered UNSUPPORTED or refused (DENIED/TEMPORARILY_REJECTED); mission uploads
        refused; TIMESYNC replies ignored; file-transfer requests refused.
    last_gcs_heartbeat_s : float or None
        ``now_s`` of the last HEARTBEAT from a ground station (``MAV_TYPE_GCS``).
    """

    def __init__(
        self,
        params: Any,
        table: ParameterTable[Any],
        *,
        on_params: ParamsCallback | None = None,
        on_arm: ArmCallback | None = None,
        on_request_message: RequestMessageCallback | None = None,
        rates_hz: Mapping[int, float] | None = None,
        system_id: int = SYSTEM_ID,
        component_id: int = COMPONENT_ID,
        version: str | None = None,
        capabilities: int = DEFAULT_CAPABILITIES,
    ) -> None:
        self._params = params
        self._table = table
        self._by_name = {spec.name: (i, spec) for i, spec in enumerate(table.specs)}
        self._on_params = on_params
        self._on_arm = on_arm
        self._on_request_message = on_request_message
        self.system_id = system_id
        self.component_id = component_id
        self.version = package_version() if version is None else version
        self.capabilities = capabilities
        self.counters: dict[str, int] = dict.fromkeys(COUNTER_KEYS, 0)
        self.last_gcs_heartbeat_s: float | None = None
        self._statustext_id = 0
        rates = DEFAULT_RATES_HZ if rates_hz is None else rates_hz
        self._default_interval_s: dict[int, float | None] = {}
        for msg_id, rate in rates.items():
            if not (math.isfinite(rate) and rate >= 0.0):
                raise ValueError(f"rate of message {msg_id} must be >= 0 Hz, got {rate!r}")
            self._default_interval_s[int(msg_id)] = 1.0 / rate if rate > 0.0 else None
        self._interval_s = dict(self._default_interval_s)
        self._last_s: dict[int, float | None] = dict.fromkeys(self._interval_s)
        self._once: list[int] = []

    # -- state -----------------------------------------------------------------------------

    @property
    def params(self) -> Any:
        """The current parameters (after the accepted sets)."""
        return self._params

    def param_values(self) -> list[Message]:
        """PARAM_VALUE for every parameter, in index order (the PARAM_REQUEST_LIST answer)."""
        return [self._param_value(i) for i in range(len(self._table.specs))]

    def autopilot_version(self) -> Message:
        """AUTOPILOT_VERSION: :attr:`capabilities` and ``flight_sw_version`` of :attr:`version`.

        No hardware: board, vendor, product and uid are 0; the custom versions are zeros.
        """
        zeros8 = [0] * 8
        return common.MAVLink_autopilot_version_message(
            capabilities=self.capabilities,
            flight_sw_version=encode_version(self.version),
            middleware_sw_version=0,
            os_sw_version=0,
            board_version=0,
            flight_custom_version=zeros8,
            middleware_custom_version=zeros8,
            os_custom_version=zeros8,
            vendor_id=0,
            product_id=0,
            uid=0,
        )

    # -- scheduler -------------------------------------------------------------------------

    def interval_us(self, msg_id: int) -> int:
        """The current interval of ``msg_id`` as MESSAGE_INTERVAL gives it [us].

        -1: scheduled but off; 0: not available (not schedulable); else the interval.
        """
        if msg_id not in self._interval_s:
            return 0
        interval = self._interval_s[msg_id]
        if interval is None:
            return -1
        return max(1, min(round(interval * 1e6), 2**31 - 1))

    def set_message_interval(self, msg_id: int, interval_us: float) -> int:
        """SET_MESSAGE_INTERVAL semantics; returns the ``MAV_RESULT``.

        ``interval_us`` -1 turns the message off, 0 restores the default rate, > 0 sets the
        interval [us]. ACCEPTED, or DENIED for an id not in the rate table or another value.
        A new interval counts from the last emission: a message turned on (or slowed down
        less than its elapsed time) is due at the next :meth:`due`.
        """
        if msg_id not in self._interval_s or not math.isfinite(interval_us):
            return common.MAV_RESULT_DENIED
        if interval_us == -1.0:
            self._interval_s[msg_id] = None
        elif interval_us == 0.0:
            self._interval_s[msg_id] = self._default_interval_s[msg_id]
        elif interval_us > 0.0:
            self._interval_s[msg_id] = interval_us * 1e-6  # us -> s
        else:
            return common.MAV_RESULT_DENIED
        return common.MAV_RESULT_ACCEPTED

    def send_soon(self, msg_id: int) -> None:
        """Have the next :meth:`due` include ``msg_id`` once (a HEARTBEAT right after the armed
        state changed), without disturbing its periodic phase."""
        self._once.append(msg_id)

    def due(self, now_s: float) -> list[int]:
        """The ids of the telemetry messages to send at ``now_s``, in rate-table order.

        A periodic message is due when its interval has elapsed since its last emission (the
        first call emits every enabled message). Each id appears at most once per call: after a
        pause longer than two intervals the phase restarts at ``now_s`` instead of catching up
        in a burst; otherwise the next emission is ``last + interval`` so that the average rate
        is exact whatever the call period. A clock that goes back restarts the phase. Ids asked
        for once with REQUEST_MESSAGE follow, without disturbing the periodic phase.
        """
        out: list[int] = []
        for msg_id, interval in self._interval_s.items():
            if interval is None:
                continue
            last = self._last_s[msg_id]
            if last is None or now_s < last:
                self._last_s[msg_id] = now_s
            elif now_s - last >= interval * (1.0 - _INTERVAL_TOLERANCE):
                behind = now_s - last >= 2.0 * interval * (1.0 - _INTERVAL_TOLERANCE)
                self._last_s[msg_id] = now_s if behind else last + interval
            else:
                continue
            out.append(msg_id)
        out.extend(msg_id for msg_id in dict.fromkeys(self._once) if msg_id not in out)
        self._once.clear()
        return out

    # -- incoming messages -----------------------------------------------------------------

    def handle(self, msg: Message, now_s: float, *, time_ns: int | None = None) -> list[Message]:
        """The replies to one message from a ground station (possibly none).

        Parameters
        ----------
        msg
            A decoded message (its header's source system/component address the acks).
        now_s
            Our time [s] (the clock of :meth:`due`).
        time_ns
            Our time [ns] for TIMESYNC, if the shell has it as an integer (float seconds of
            wall time lose sub-microsecond digits); default ``round(now_s * 1e9)``.
        """
        if msg.get_type() == "BAD_DATA":
            self.counters["bad_data"] += 1
            return []
        target_system = getattr(msg, "target_system", 0)
        if target_system not in (0, self.system_id):
            self.counters["wrong_target_system"] += 1
            return []
        target_component = getattr(msg, "target_component", 0)
        if target_component not in (0, self.component_id):
            self.counters["wrong_target_component"] += 1
            return []
        msg_id = msg.get_msgId()
        if msg_id == common.MAVLINK_MSG_ID_HEARTBEAT:
            if msg.type == common.MAV_TYPE_GCS:
                self.last_gcs_heartbeat_s = now_s
            return []
        if msg_id == common.MAVLINK_MSG_ID_PARAM_REQUEST_LIST:
            return self.param_values()
        if msg_id == common.MAVLINK_MSG_ID_PARAM_REQUEST_READ:
            return self._param_read(msg)
        if msg_id == common.MAVLINK_MSG_ID_PARAM_SET:
            return self._param_set(msg)
        if msg_id in (common.MAVLINK_MSG_ID_COMMAND_LONG, common.MAVLINK_MSG_ID_COMMAND_INT):
            return self._command(msg)
        if msg_id == common.MAVLINK_MSG_ID_TIMESYNC:
            return self._timesync(msg, round(now_s * 1e9) if time_ns is None else time_ns)
        if msg_id == common.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL:
            return self._ftp_nak(msg)
        mission = self._mission(msg)
        if mission is not None:
            return mission
        self.counters["unhandled"] += 1
        return []

    # -- parameters --------------------------------------------------------------------------

    def _param_value(self, index: int) -> Message:
        spec = self._table.specs[index]
        return common.MAVLink_param_value_message(
            param_id=spec.name.encode("ascii"),
            param_value=self._table.value_of(self._params, spec),
            param_type=common.MAV_PARAM_TYPE_REAL32,
            param_count=len(self._table.specs),
            param_index=index,
        )

    def _param_error(self, msg: Message, name: str, index: int) -> Message:
        self.counters["param_unknown"] += 1
        return common.MAVLink_param_error_message(
            target_system=msg.get_srcSystem(),
            target_component=msg.get_srcComponent(),
            param_id=name[:16].encode("ascii", errors="replace"),
            param_index=max(-1, min(index, 2**15 - 1)),
            error=common.MAV_PARAM_ERROR_DOES_NOT_EXIST,
        )

    def _param_read(self, msg: Message) -> list[Message]:
        # PARAM_REQUEST_READ: param_index -1 means "by name".
        if msg.param_index == -1:
            name = _param_name(msg.param_id)
            if name not in self._by_name:
                return [self._param_error(msg, name, -1)]
            return [self._param_value(self._by_name[name][0])]
        if not 0 <= msg.param_index < len(self._table.specs):
            return [self._param_error(msg, "", msg.param_index)]
        return [self._param_value(msg.param_index)]

    def _param_set(self, msg: Message) -> list[Message]:
        name = _param_name(msg.param_id)
        if name not in self._by_name:
            error = self._param_error(msg, name, -1)
            return [error, *self._statustext(f"{name}: no such parameter")]
        index, spec = self._by_name[name]
        # param_value arrived as a float32; keep that value exactly (as a float64).
        value = float(msg.param_value)
        try:
            if spec.read_only:
                raise ConfigError(
                    f"{self._table.key_prefix}{spec.field}",
                    "is read-only over MAVLink (set it in the run configuration)",
                )
            new = self._table.with_value(self._params, spec, value)
        except ConfigError as err:
            self.counters["param_refused"] += 1
            return [self._param_value(index), *self._statustext(f"{name} refused: {err}")]
        self.counters["param_set"] += 1
        changed = new != self._params
        self._params = new
        if changed and self._on_params is not None:
            self._on_params(new)
        return [self._param_value(index)]

    # -- commands ----------------------------------------------------------------------------

    def _ack(self, msg: Message, result: int) -> Message:
        if result == common.MAV_RESULT_UNSUPPORTED:
            self.counters["command_unsupported"] += 1
        elif result in (common.MAV_RESULT_DENIED, common.MAV_RESULT_TEMPORARILY_REJECTED):
            self.counters["command_rejected"] += 1
        return common.MAVLink_command_ack_message(
            command=msg.command,
            result=result,
            progress=0,
            result_param2=0,
            target_system=msg.get_srcSystem(),
            target_component=msg.get_srcComponent(),
        )

    def _command(self, msg: Message) -> list[Message]:
        cmd = msg.command
        if cmd == common.MAV_CMD_COMPONENT_ARM_DISARM:
            return self._arm_disarm(msg)
        if cmd == common.MAV_CMD_REQUEST_MESSAGE:
            return self._request_message(msg)
        if cmd == common.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return [self._ack(msg, common.MAV_RESULT_ACCEPTED), self.autopilot_version()]
        if cmd == common.MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id = _message_id(msg.param1)
            if msg_id is None:
                return [self._ack(msg, common.MAV_RESULT_DENIED)]
            return [self._ack(msg, self.set_message_interval(msg_id, msg.param2))]
        if cmd == common.MAV_CMD_GET_MESSAGE_INTERVAL:
            msg_id = _message_id(msg.param1)
            if msg_id is None:
                return [self._ack(msg, common.MAV_RESULT_DENIED)]
            return [self._ack(msg, common.MAV_RESULT_ACCEPTED), self._message_interval(msg_id)]
        return [self._ack(msg, common.MAV_RESULT_UNSUPPORTED)]

    def _arm_disarm(self, msg: Message) -> list[Message]:
        if self._on_arm is None:
            return [self._ack(msg, common.MAV_RESULT_UNSUPPORTED)]
        if msg.param1 not in (0.0, 1.0):
            return [self._ack(msg, common.MAV_RESULT_DENIED)]
        arm = msg.param1 == 1.0
        # param2 == ARM_FORCE_MAGIC (force) does not bypass on_arm: without vehicle state the
        # controller cannot fly, forced or not.
        accepted, reason = self._on_arm(arm)
        if accepted:
            return [self._ack(msg, common.MAV_RESULT_ACCEPTED)]
        text = reason or ("arming refused" if arm else "disarming refused")
        return [
            self._ack(msg, common.MAV_RESULT_TEMPORARILY_REJECTED),
            *self._statustext(text),
        ]

    def _request_message(self, msg: Message) -> list[Message]:
        msg_id = _message_id(msg.param1)
        if msg_id is None:
            return [self._ack(msg, common.MAV_RESULT_DENIED)]
        if msg_id == common.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return [self._ack(msg, common.MAV_RESULT_ACCEPTED), self.autopilot_version()]
        if msg_id == common.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
            about = _message_id(msg.param2)
            if about is None:
                return [self._ack(msg, common.MAV_RESULT_DENIED)]
            return [self._ack(msg, common.MAV_RESULT_ACCEPTED), self._message_interval(about)]
        if msg_id in self._interval_s:
            self._once.append(msg_id)
            return [self._ack(msg, common.MAV_RESULT_ACCEPTED)]
        if self._on_request_message is not None and self._on_request_message(msg_id):
            return [self._ack(msg, common.MAV_RESULT_ACCEPTED)]
        return [self._ack(msg, common.MAV_RESULT_UNSUPPORTED)]

    def _message_interval(self, msg_id: int) -> Message:
        return common.MAVLink_message_interval_message(
            message_id=msg_id, interval_us=self.interval_us(msg_id)
        )

    # -- missions, timesync, statustext ----------------------------------------------------

    def _mission_ack(self, msg: Message, result: int) -> Message:
        return common.MAVLink_mission_ack_message(
            target_system=msg.get_srcSystem(),
            target_component=msg.get_srcComponent(),
            type=result,
            mission_type=getattr(msg, "mission_type", common.MAV_MISSION_TYPE_MISSION),
        )

    def _mission(self, msg: Message) -> list[Message] | None:
        """The answer to a mission-protocol message, or None if ``msg`` is not one."""
        msg_id = msg.get_msgId()
        if msg_id == common.MAVLINK_MSG_ID_MISSION_REQUEST_LIST:
            return [
                common.MAVLink_mission_count_message(
                    target_system=msg.get_srcSystem(),
                    target_component=msg.get_srcComponent(),
                    count=0,
                    mission_type=msg.mission_type,
                )
            ]
        if (msg_id == common.MAVLINK_MSG_ID_MISSION_COUNT and msg.count == 0) or (
            msg_id == common.MAVLINK_MSG_ID_MISSION_CLEAR_ALL
        ):
            return [self._mission_ack(msg, common.MAV_MISSION_ACCEPTED)]
        if msg_id in (
            common.MAVLINK_MSG_ID_MISSION_COUNT,
            common.MAVLINK_MSG_ID_MISSION_ITEM,
            common.MAVLINK_MSG_ID_MISSION_ITEM_INT,
        ):
            self.counters["mission_refused"] += 1
            return [self._mission_ack(msg, common.MAV_MISSION_UNSUPPORTED)]
        if msg_id in (
            common.MAVLINK_MSG_ID_MISSION_REQUEST,
            common.MAVLINK_MSG_ID_MISSION_REQUEST_INT,
        ):
            return [self._mission_ack(msg, common.MAV_MISSION_INVALID_SEQUENCE)]
        if msg_id == common.MAVLINK_MSG_ID_MISSION_ACK:
            return []  # the end of a download of our empty mission
        return None

    def _ftp_nak(self, msg: Message) -> list[Message]:
        """A NAK (UnknownCommand) for a MAVLink FTP request: we serve no files."""
        payload = bytes(msg.payload)
        seq, session, opcode = _FTP_HEADER.unpack_from(payload)[:3]
        if opcode in (FTP_OPCODE_ACK, FTP_OPCODE_NAK):
            self.counters["unhandled"] += 1  # a reply, not a request
            return []
        self.counters["ftp_refused"] += 1
        header = _FTP_HEADER.pack((seq + 1) & 0xFFFF, session, FTP_OPCODE_NAK, 1, opcode, 0, 0, 0)
        data = (header + bytes([FTP_ERROR_UNKNOWN_COMMAND])).ljust(_FTP_PAYLOAD_LEN, b"\0")
        return [
            common.MAVLink_file_transfer_protocol_message(
                target_network=0,
                target_system=msg.get_srcSystem(),
                target_component=msg.get_srcComponent(),
                payload=list(data),
            )
        ]

    def _timesync(self, msg: Message, time_ns: int) -> list[Message]:
        if msg.tc1 != 0:
            self.counters["timesync_reply"] += 1
            return []
        return [common.MAVLink_timesync_message(tc1=time_ns, ts1=msg.ts1)]

    def _statustext(self, text: str) -> list[Message]:
        if len(text.encode("ascii", errors="replace")) > STATUSTEXT_LEN:
            self._statustext_id = self._statustext_id % 65535 + 1
        return statustext(text, common.MAV_SEVERITY_WARNING, self._statustext_id)
