"""The other messages of the link: the standard views of a state, and the telemetry and
commands of the ground-station link. Builders: values in, pymavlink message objects out.

Ground-station views
--------------------
ATTITUDE_QUATERNION, ATTITUDE (Euler angles, display only), LOCAL_POSITION_NED, HEARTBEAT,
SYS_STATUS, POSITION_TARGET_LOCAL_NED, ATTITUDE_TARGET, NAMED_VALUE_FLOAT, DEBUG_FLOAT_ARRAY,
STATUSTEXT, COMMAND_ACK, AUTOPILOT_VERSION, TIMESYNC: see each builder.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence

from pymavlink.dialects.v20 import common as ml

from base import quat
from base.frames import attitude_enu_flu_to_ned_frd, enu_to_ned, flu_to_frd, ned_to_geodetic
from base.loop import ReferenceSample, VehicleState
from base.quat import Quat
from base.vec3 import Vec3
from link.fields import _ms, check_time_usec
from link.ids import CONTROLLER_COMPONENT_ID
from link.rejections import WireError

_FORCE_ARM_MAGIC = 21196
"""``param2`` of MAV_CMD_COMPONENT_ARM_DISARM that forces arming/disarming."""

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


PARAM_ID_LEN = 16
"""Bytes of a parameter name on the wire (``param_id``)."""


def param_set(
    name: str,
    value: float,
    *,
    target_system: int = 1,
    target_component: int = CONTROLLER_COMPONENT_ID,
) -> ml.MAVLink_param_set_message:
    """PARAM_SET (#23) of a float parameter (``MAV_PARAM_TYPE_REAL32``); the controller answers
    with PARAM_VALUE: the new value, or the old one when it refuses (with a STATUSTEXT)."""
    return ml.MAVLink_param_set_message(
        target_system,
        target_component,
        _ascii_name(name, PARAM_ID_LEN),
        float(value),
        ml.MAV_PARAM_TYPE_REAL32,
    )


def param_request_list(
    *, target_system: int = 1, target_component: int = CONTROLLER_COMPONENT_ID
) -> ml.MAVLink_param_request_list_message:
    """PARAM_REQUEST_LIST (#21): every parameter as PARAM_VALUE (a read: no signing needed)."""
    return ml.MAVLink_param_request_list_message(target_system, target_component)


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


REPLAYED = " (replayed)"
"""Ends a STATUSTEXT the controller sends again to a ground station it hears for the first
time (the jumps it may have missed); a station that has the original drops the copy."""

MIXER_SATURATION_NAMES = ("sat_r1", "sat_r2", "sat_r3", "sat_r4", "sat_yaw", "sat_thr", "sat_rp")
"""NAMED_VALUE_FLOAT names of a quad-X vehicle's mixer saturation, shares in [0, 1] of the
control periods so far: rotors 1-4 saturated; the mixer gave up yaw, moved the collective
thrust, scaled roll/pitch (``plant/rotors.py``; counted by :mod:`runtime.saturation`)."""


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
        check_time_usec(time_usec), _ascii_name(name, 10), array_id, padded
    )


STEP_ARRAY_NAME = "ht_step"
"""DEBUG_FLOAT_ARRAY ``name`` of one tracker step as the controller tells ground stations."""
STEP_ARRAY_ID = 1
STEP_ARRAY_FIELDS = (
    "p_n_m", "p_e_m", "p_d_m",
    "pd_n_m", "pd_e_m", "pd_d_m",
    "pos_err_m", "w_err_rad_s", "pos_peak_m", "w_peak_rad_s",
    "h", "V2", "thrust",
    "m_model_kg", "m_est_kg", "push_n_n", "push_e_n", "push_d_n",
    "torque_x_nm", "torque_y_nm", "torque_z_nm", "j_fx", "j_fy", "j_fz",
)  # fmt: skip
"""The floats of :func:`step_array`, in order: the step's position and reference (NED, as
on the wire) [m], ``|p - pd|`` and ``|omega - omega0|`` at the step, their largest values
over the steps since the previous array (peaks a 10 Hz sample would miss), ``h``, ``V2``,
thrust over full scale; then what the tracker believes of the vehicle (the estimator,
``tracking.estimator``): its model's mass and the mass it uses [kg], the
unmodelled force it estimates (NED) [N] and torque (FRD) [N m], and each body axis's inertia
as a factor of its model's. One message, so one instant: a station shows them together."""


STEP_ARRAY_ESTIMATE_FIELDS = STEP_ARRAY_FIELDS[STEP_ARRAY_FIELDS.index("m_model_kg") :]
"""The estimator's part of :data:`STEP_ARRAY_FIELDS`: zeros where a sender has none (a
model mass of 0 reads as "not told")."""


def step_array(time_usec: int, values: dict[str, float]) -> ml.MAVLink_debug_float_array_message:
    """DEBUG_FLOAT_ARRAY ``ht_step`` of the tracker step at ``time_usec`` (its simulated
    time [us]) with the values of :data:`STEP_ARRAY_FIELDS` (a missing one is refused, but
    for :data:`STEP_ARRAY_ESTIMATE_FIELDS`, which are then 0)."""
    data = [
        values.get(k, 0.0) if k in STEP_ARRAY_ESTIMATE_FIELDS else values[k]
        for k in STEP_ARRAY_FIELDS
    ]
    return debug_float_array(time_usec, STEP_ARRAY_NAME, STEP_ARRAY_ID, data)


def step_values(msg: ml.MAVLink_message) -> tuple[int, dict[str, float]] | None:
    """``(time_usec, values)`` of a :func:`step_array` message, None for any other."""
    if msg.get_type() != "DEBUG_FLOAT_ARRAY":
        return None
    name = msg.name if isinstance(msg.name, str) else msg.name.decode("ascii", "replace")
    if name.split("\x00", 1)[0] != STEP_ARRAY_NAME or msg.array_id != STEP_ARRAY_ID:
        return None
    data = list(msg.data)[: len(STEP_ARRAY_FIELDS)]  # the rest is padding
    if len(data) < len(STEP_ARRAY_FIELDS):
        return None
    return int(msg.time_usec), dict(zip(STEP_ARRAY_FIELDS, map(float, data), strict=True))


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
