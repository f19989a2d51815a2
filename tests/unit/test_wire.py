"""Unit tests of the link's messages (:mod:`link.odometry`, :mod:`link.actuator_controls`,
:mod:`link.messages`) and :mod:`link.codec`: known NED/FRD values on the wire, exact round trips.

Every wire value is checked on bytes decoded by a *separate* plain pymavlink parser, so the
test does not trust the codec it tests.
"""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as ml

from base import quat
from base.frames import attitude_ned_frd_to_enu_flu
from base.loop import Command, ReferenceSample, VehicleState
from base.quat import Quat
from base.vec3 import Vec3
from link import actuator_controls, ids, messages, odometry, rejections
from link.codec import Codec

RNG_SEED = 20130617
N_SAMPLES = 300
H = 1.0 / math.sqrt(2.0)
SCALE = actuator_controls.ActuatorScale(thrust_scale_n=30.0, torque_scale_nm=(0.5, 0.5, 0.25))
LEVEL = VehicleState(
    p_w=(0.0, 0.0, 0.0), v_w=(0.0, 0.0, 0.0), q_wb=quat.IDENTITY, omega_b=(0.0,) * 3
)


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def on_wire(
    msg: ml.MAVLink_message, system_id: int = 1, component_id: int = 1
) -> ml.MAVLink_message:
    """Pack with the codec, decode with an independent plain pymavlink parser."""
    frame = Codec(system_id, component_id).pack(msg)
    plain = ml.MAVLink(None)
    decoded = plain.parse_buffer(frame)
    assert decoded is not None and len(decoded) == 1
    assert frame[0] == ml.PROTOCOL_MARKER_V2
    return decoded[0]


def state(p: Vec3 = (0.0, 0.0, 0.0), v: Vec3 = (0.0, 0.0, 0.0), q: Quat = quat.IDENTITY,
          w: Vec3 = (0.0, 0.0, 0.0)) -> VehicleState:  # fmt: skip
    return VehicleState(p_w=p, v_w=v, q_wb=q, omega_b=w)


def bits(*values: float) -> bytes:
    """Exact identity of doubles, telling -0.0 from 0.0."""
    return struct.pack(f"<{len(values)}d", *values)


def state_bits(s: VehicleState) -> bytes:
    return bits(*s.p_w, *s.v_w, *s.q_wb, *s.omega_b)


def command_bits(c: Command) -> bytes:
    return bits(c.thrust_n, *c.torque_b_nm)


def random_states(seed: int, n: int = N_SAMPLES) -> list[VehicleState]:
    rng = np.random.default_rng(seed)
    qs = rng.normal(size=(n, 4))
    qs /= np.linalg.norm(qs, axis=1, keepdims=True)  # both signs of eta
    p = rng.normal(scale=50.0, size=(n, 3))
    v = rng.normal(scale=5.0, size=(n, 3))
    w = rng.normal(scale=3.0, size=(n, 3))
    out = [
        state(tuple(p[i]), tuple(v[i]), tuple(qs[i]), tuple(w[i]))  # type: ignore[arg-type]
        for i in range(n)
    ]
    out.append(state((-0.0, 0.0, -0.0), (0.0, -0.0, 0.0), (-1.0, 0.0, -0.0, 0.0), (-0.0,) * 3))
    return out


def random_commands(seed: int, n: int = N_SAMPLES) -> list[Command]:
    rng = np.random.default_rng(seed)
    t = rng.uniform(-5.0, 60.0, size=n)
    tau = rng.normal(scale=0.5, size=(n, 3))
    return [Command(float(t[i]), tuple(tau[i])) for i in range(n)]  # type: ignore[arg-type]


# --- known values on the wire -----------------------------------------------------------------


def test_odometry_known_position_attitude_and_header() -> None:
    s = state(p=(1.0, 2.0, 3.0))  # paper identity attitude: level, nose east
    m = on_wire(odometry.odometry(1_234_567, s, reset_counter=3), system_id=7, component_id=191)
    assert m.get_type() == "ODOMETRY"
    assert (m.get_srcSystem(), m.get_srcComponent()) == (7, 191)
    assert m.time_usec == 1_234_567
    assert (m.frame_id, m.child_frame_id) == (ml.MAV_FRAME_LOCAL_NED, ml.MAV_FRAME_BODY_FRD)
    assert (m.x, m.y, m.z) == (2.0, 1.0, -3.0)  # ENU (1, 2, 3) is NED (2, 1, -3)
    # Level with nose east: yaw +90 deg in NED, q = (1/sqrt2, 0, 0, 1/sqrt2).
    assert m.q == pytest.approx([H, 0.0, 0.0, H], abs=1e-7)
    assert m.q[0] > 0 and m.q[3] > 0
    assert math.isnan(m.pose_covariance[0]) and math.isnan(m.velocity_covariance[0])
    assert m.pose_covariance[1:] == [0.0] * 20
    assert m.reset_counter == 3
    assert m.estimator_type == ml.MAV_ESTIMATOR_TYPE_NAIVE
    assert m.quality == 100


@pytest.mark.parametrize(
    ("q_wb", "v_enu", "v_frd"),
    [
        # Nose east (paper identity, NED yaw 90 deg): moving east is moving forward.
        (quat.IDENTITY, (1.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
        # Nose east: moving north is moving to the left (-right), up is -down.
        (quat.IDENTITY, (0.0, 1.0, 0.0), (0.0, -1.0, 0.0)),
        (quat.IDENTITY, (0.0, 0.0, 1.0), (0.0, 0.0, -1.0)),
        # Nose north (yaw +90 deg about ENU up): moving north is forward, east is right.
        (quat.from_axis_angle((0.0, 0.0, 1.0), math.pi / 2), (0.0, 2.0, 0.0), (2.0, 0.0, 0.0)),
        (quat.from_axis_angle((0.0, 0.0, 1.0), math.pi / 2), (3.0, 0.0, 0.0), (0.0, 3.0, 0.0)),
        # Upside down about the nose: world up is body FRD +z (body down points up).
        (quat.from_axis_angle((1.0, 0.0, 0.0), math.pi), (0.0, 0.0, 1.0), (0.0, 0.0, 1.0)),
    ],
)
def test_odometry_velocity_is_in_the_body_frd_frame(q_wb: Quat, v_enu: Vec3, v_frd: Vec3) -> None:
    m = on_wire(odometry.odometry(0, state(v=v_enu, q=q_wb)))
    assert (m.vx, m.vy, m.vz) == pytest.approx(v_frd, abs=1e-6)


def test_body_rates_flu_are_frd_on_every_message() -> None:
    s = state(w=(0.1, 0.2, 0.3))
    expected = pytest.approx((f32(0.1), f32(-0.2), f32(-0.3)), abs=0.0)
    odo = on_wire(odometry.odometry(0, s))
    assert (odo.rollspeed, odo.pitchspeed, odo.yawspeed) == expected
    aq = on_wire(messages.attitude_quaternion(5, s))
    assert (aq.rollspeed, aq.pitchspeed, aq.yawspeed) == expected
    att = on_wire(messages.attitude(5, s))
    assert (att.rollspeed, att.pitchspeed, att.yawspeed) == expected


def test_attitude_quaternion_known_value_and_sign() -> None:
    aq = on_wire(messages.attitude_quaternion(42, state()))
    assert aq.time_boot_ms == 42
    assert (aq.q1, aq.q2, aq.q3, aq.q4) == pytest.approx((H, 0.0, 0.0, H), abs=1e-7)
    neg = on_wire(messages.attitude_quaternion(42, state(q=quat.negate(quat.IDENTITY))))
    assert (neg.q1, neg.q2, neg.q3, neg.q4) == pytest.approx((-H, 0.0, 0.0, -H), abs=1e-7)


def test_attitude_euler_angles_nose_up_is_positive_pitch() -> None:
    # Nose east, then nose up by 0.3 rad: a rotation about world north (body left) by -0.3.
    q_wb = quat.from_axis_angle((0.0, 1.0, 0.0), -0.3)
    assert quat.rotate(q_wb, (1.0, 0.0, 0.0))[2] > 0  # the nose points up
    att = on_wire(messages.attitude(0, state(q=q_wb)))
    assert att.pitch == pytest.approx(0.3, abs=1e-6)
    assert att.yaw == pytest.approx(math.pi / 2, abs=1e-6)
    assert att.roll == pytest.approx(0.0, abs=1e-6)
    # FLU x = FRD x: a positive rotation about the nose is a positive roll (right wing down).
    att = on_wire(messages.attitude(0, state(q=quat.from_axis_angle((1.0, 0.0, 0.0), 0.2))))
    assert att.roll == pytest.approx(0.2, abs=1e-6)


def test_local_position_ned() -> None:
    m = on_wire(messages.local_position_ned(9, state(p=(1.0, 2.0, 3.0), v=(4.0, 5.0, 6.0))))
    assert m.time_boot_ms == 9
    assert (m.x, m.y, m.z) == (2.0, 1.0, -3.0)
    assert (m.vx, m.vy, m.vz) == (5.0, 4.0, -6.0)


def test_time_boot_ms_wraps_at_uint32() -> None:
    assert on_wire(messages.local_position_ned(2**32 + 5, state())).time_boot_ms == 5


# --- actuator command -------------------------------------------------------------------------


def test_actuator_controls_layout_armed_and_lockstep() -> None:
    cmd = Command(thrust_n=15.0, torque_b_nm=(0.1, 0.2, 0.3))
    m = on_wire(
        actuator_controls.actuator_controls(777, cmd, armed=True, lockstep=True, scale=SCALE)
    )
    assert m.get_type() == "HIL_ACTUATOR_CONTROLS"
    assert m.time_usec == 777
    assert m.controls[0] == 0.5  # 15 N over 30 N
    # Torque FLU (0.1, 0.2, 0.3) is FRD (0.1, -0.2, -0.3), over (0.5, 0.5, 0.25).
    assert m.controls[1:4] == [f32(0.2), f32(-0.4), f32(-1.2)]  # not clipped to 1
    assert m.controls[4:] == [0.0] * 12
    assert m.mode & ml.MAV_MODE_FLAG_SAFETY_ARMED
    assert m.flags & 1
    m = on_wire(
        actuator_controls.actuator_controls(778, cmd, armed=False, lockstep=False, scale=SCALE)
    )
    assert not m.mode & ml.MAV_MODE_FLAG_SAFETY_ARMED
    assert m.flags == 0


def test_command_from_actuator_controls_flags() -> None:
    cmd = Command(thrust_n=15.0, torque_b_nm=(0.1, 0.2, 0.3))
    for armed in (False, True):
        for lockstep in (False, True):
            m = on_wire(actuator_controls.actuator_controls(5, cmd, armed, lockstep, SCALE))
            t, back, a, ls = actuator_controls.command_from_actuator_controls(m, SCALE)
            assert (t, a, ls) == (5, armed, lockstep)
            assert back.thrust_n == 15.0
            assert back.torque_b_nm == pytest.approx((0.1, 0.2, 0.3), rel=1e-7)


def test_actuator_scale_is_validated() -> None:
    with pytest.raises(ValueError):
        actuator_controls.ActuatorScale(0.0, (1.0, 1.0, 1.0))
    with pytest.raises(ValueError):
        actuator_controls.ActuatorScale(1.0, (1.0, math.nan, 1.0))


# --- exact round trips ------------------------------------------------------------------------


def test_state_from_the_wire_is_state_roundtrip_bit_for_bit() -> None:
    codec_tx = Codec(1, 1)
    codec_rx = Codec(255, 190)
    for i, s in enumerate(random_states(RNG_SEED)):
        t = 1_000 * i + 17
        msgs = codec_rx.parse(codec_tx.pack(odometry.odometry(t, s)))
        assert len(msgs) == 1
        t_rx, s_rx = odometry.state_from_odometry(msgs[0])
        assert t_rx == t
        assert state_bits(s_rx) == state_bits(odometry.state_roundtrip(s)), i
        # The same through the independent parser.
        assert state_bits(odometry.state_from_odometry(on_wire(odometry.odometry(t, s)))[1]) == (
            state_bits(s_rx)
        )
    assert codec_rx.bad_frames == 0


def test_state_roundtrip_is_the_state_to_float32_precision() -> None:
    for s in random_states(RNG_SEED + 1):
        r = odometry.state_roundtrip(s)
        for a, b in ((r.p_w, s.p_w), (r.v_w, s.v_w), (r.q_wb, s.q_wb), (r.omega_b, s.omega_b)):
            scale = 1.0 + max(abs(x) for x in b)
            assert max(abs(x - y) for x, y in zip(a, b, strict=True)) < 4e-7 * scale
        assert quat.norm(r.q_wb) == pytest.approx(1.0, abs=1e-15)


def test_quaternion_sign_survives_the_wire() -> None:
    for s in random_states(RNG_SEED + 2, n=100):
        for q in (s.q_wb, quat.negate(s.q_wb)):
            _, back = odometry.state_from_odometry(on_wire(odometry.odometry(0, state(q=q))))
            # Same point of the double cover, not merely the same rotation.
            assert sum(a * b for a, b in zip(back.q_wb, q, strict=True)) > 0.999999
    # eta < 0 on the wire too (never normalized to eta >= 0).
    q_neg = quat.negate(quat.IDENTITY)
    m = on_wire(odometry.odometry(0, state(q=q_neg)))
    assert m.q[0] < 0
    assert odometry.state_from_odometry(m)[1].q_wb[0] < 0


def test_command_from_the_wire_is_command_roundtrip_bit_for_bit() -> None:
    tx, rx = Codec(1, 1), Codec(2, 1)
    for i, c in enumerate(random_commands(RNG_SEED + 3)):
        msgs = rx.parse(tx.pack(actuator_controls.actuator_controls(i, c, True, True, SCALE)))
        assert len(msgs) == 1
        t, back, armed, lockstep = actuator_controls.command_from_actuator_controls(msgs[0], SCALE)
        assert (t, armed, lockstep) == (i, True, True)
        assert command_bits(back) == command_bits(actuator_controls.command_roundtrip(c, SCALE)), i
        # And close to the command itself.
        assert back.thrust_n == pytest.approx(c.thrust_n, rel=1e-7, abs=1e-12)
        assert back.torque_b_nm == pytest.approx(c.torque_b_nm, rel=1e-7, abs=1e-12)


# --- refusals ---------------------------------------------------------------------------------


def _odometry_msg(**overrides: object) -> ml.MAVLink_odometry_message:
    msg = odometry.odometry(10, state(p=(1.0, 2.0, 3.0)))
    for name, value in overrides.items():
        setattr(msg, name, value)
    return msg


@pytest.mark.parametrize(
    "overrides",
    [
        {"frame_id": ml.MAV_FRAME_LOCAL_FRD},
        {"frame_id": ml.MAV_FRAME_LOCAL_ENU},
        {"child_frame_id": ml.MAV_FRAME_LOCAL_NED},
        {"child_frame_id": ml.MAV_FRAME_BODY_NED},
    ],
)
def test_wrong_frames_are_refused(overrides: dict[str, object]) -> None:
    msg = on_wire(_odometry_msg(**overrides))
    with pytest.raises(rejections.WireError, match="frame_id"):
        odometry.state_from_odometry(msg)


@pytest.mark.parametrize(
    "overrides",
    [
        {"x": math.nan},
        {"vz": math.inf},
        {"yawspeed": -math.inf},
        {"q": [math.nan, 0.0, 0.0, 1.0]},
    ],
)
def test_non_finite_odometry_is_refused(overrides: dict[str, object]) -> None:
    with pytest.raises(rejections.WireError, match="non-finite"):
        odometry.state_from_odometry(on_wire(_odometry_msg(**overrides)))


def test_quaternion_norm_is_checked_then_renormalized_keeping_the_sign() -> None:
    with pytest.raises(rejections.WireError, match="norm"):
        odometry.state_from_odometry(on_wire(_odometry_msg(q=[-1.01, 0.0, 0.0, 0.0])))
    with pytest.raises(rejections.WireError, match="norm"):
        odometry.state_from_odometry(on_wire(_odometry_msg(q=[0.0, 0.0, 0.0, 0.0])))
    _, s = odometry.state_from_odometry(on_wire(_odometry_msg(q=[-1.0005, 0.0, 0.0, 0.0])))
    assert quat.norm(s.q_wb) == pytest.approx(1.0, abs=1e-15)
    # q_ned_frd = -1 (sign kept through the renormalization) maps to -q_enu_flu(+1).
    expected = quat.negate(attitude_ned_frd_to_enu_flu((1.0, 0.0, 0.0, 0.0)))
    assert s.q_wb == pytest.approx(expected, abs=1e-15)


def test_other_message_types_are_refused() -> None:
    with pytest.raises(rejections.WireError, match="expected ODOMETRY"):
        odometry.state_from_odometry(messages.heartbeat(False, ml.MAV_STATE_STANDBY, 0))
    with pytest.raises(rejections.WireError, match="expected HIL_ACTUATOR_CONTROLS"):
        actuator_controls.command_from_actuator_controls(odometry.odometry(0, LEVEL), SCALE)


@pytest.mark.parametrize("index", [0, 3, 9])
def test_non_finite_actuator_controls_are_refused(index: int) -> None:
    msg = actuator_controls.actuator_controls(1, Command(10.0, (0.0, 0.0, 0.0)), True, False, SCALE)
    controls = list(msg.controls)
    controls[index] = math.nan
    msg.controls = controls
    with pytest.raises(rejections.WireError, match="non-finite"):
        actuator_controls.command_from_actuator_controls(on_wire(msg), SCALE)


def test_unencodable_values_are_refused() -> None:
    with pytest.raises(rejections.WireError, match="non-finite"):
        odometry.odometry(0, state(p=(math.nan, 0.0, 0.0)))
    with pytest.raises(rejections.WireError, match="float32 range"):
        odometry.odometry(0, state(v=(1e39, 0.0, 0.0)))
    with pytest.raises(rejections.WireError, match="non-finite"):
        actuator_controls.command_roundtrip(Command(math.inf, (0.0, 0.0, 0.0)), SCALE)
    with pytest.raises(rejections.WireError, match="time_usec"):
        odometry.odometry(-1, LEVEL)
    with pytest.raises(rejections.WireError, match="cannot pack"):
        Codec(1, 1).pack(ml.MAVLink_heartbeat_message(2, 0, 300, 0, 4, 3))


def test_wire_error_is_a_value_error() -> None:
    assert issubclass(rejections.WireError, ValueError)


# --- malformed input --------------------------------------------------------------------------


def _frames() -> list[bytes]:
    codec = Codec(1, 1)
    return [
        codec.pack(odometry.odometry(1, LEVEL)),
        codec.pack(messages.heartbeat(True, ml.MAV_STATE_ACTIVE, 4)),
        codec.pack(messages.local_position_ned(3, LEVEL)),
    ]


def test_several_frames_in_one_datagram_with_garbage_between() -> None:
    a, b, c = _frames()
    codec = Codec(255, 190)
    msgs = codec.parse(b"\x01\x02garbage" + a + b"\x00\x11" + b + c + b"\x07")
    assert [m.get_type() for m in msgs] == ["ODOMETRY", "HEARTBEAT", "LOCAL_POSITION_NED"]
    assert codec.bad_frames == 3  # three runs of bytes before a frame start


def test_bad_crc_is_counted_and_the_rest_still_parses() -> None:
    a, b, _ = _frames()
    corrupt = bytearray(a)
    corrupt[20] ^= 0x40  # a payload bit
    codec = Codec(255, 190)
    msgs = codec.parse(bytes(corrupt) + b)
    assert [m.get_type() for m in msgs] == ["HEARTBEAT"]
    assert codec.bad_frames == 1


def test_truncated_frame_is_not_glued_to_the_next_datagram() -> None:
    a, b, c = _frames()
    codec = Codec(255, 190)
    assert [m.get_type() for m in codec.parse(a + b[:7])] == ["ODOMETRY"]
    assert codec.bad_frames == 1
    assert [m.get_type() for m in codec.parse(c)] == ["LOCAL_POSITION_NED"]
    assert codec.bad_frames == 1
    # Plain pymavlink keeps the tail and loses the next datagram's frame.
    plain = ml.MAVLink(None)
    plain.robust_parsing = True
    plain.parse_buffer(a + b[:7])
    glued = plain.parse_buffer(c) or []
    assert "LOCAL_POSITION_NED" not in [m.get_type() for m in glued]


def test_unknown_message_ids_are_dropped_and_counted() -> None:
    frame = bytearray(_frames()[1])
    frame[7:10] = (0xFF, 0xFF, 0x00)  # msgid 65535: not in the common dialect
    codec = Codec(255, 190)
    assert codec.parse(bytes(frame)) == []
    assert (codec.unknown_frames, codec.bad_frames) == (1, 0)


def test_random_garbage_never_raises() -> None:
    rng = np.random.default_rng(RNG_SEED + 4)
    frames = _frames()
    codec = Codec(255, 190)
    for _ in range(2000):
        kind = rng.integers(3)
        if kind == 0:
            data = rng.bytes(int(rng.integers(0, 300)))
        elif kind == 1:  # a frame start followed by noise
            data = bytes([rng.choice([0xFD, 0xFE])]) + rng.bytes(int(rng.integers(0, 300)))
        else:  # a valid frame with a few bit flips
            buf = bytearray(frames[int(rng.integers(3))])
            for _ in range(int(rng.integers(1, 4))):
                buf[int(rng.integers(len(buf)))] ^= 1 << int(rng.integers(8))
            data = bytes(buf)
        for msg in codec.parse(data):
            assert msg.get_type() not in ("BAD_DATA",) and not msg.get_type().startswith("UNKN")
    assert codec.bad_frames > 1000
    # Still in sync afterwards.
    assert [m.get_type() for m in codec.parse(frames[0])] == ["ODOMETRY"]


def test_sequence_numbers_advance() -> None:
    codec = Codec(1, 1)
    seqs = [codec.pack(messages.heartbeat(False, ml.MAV_STATE_STANDBY, 0))[4] for _ in range(300)]
    assert seqs[:3] == [0, 1, 2] and seqs[256] == 0


# --- ground-station telemetry -----------------------------------------------------------------


def test_controller_heartbeat() -> None:
    m = on_wire(messages.heartbeat(True, ml.MAV_STATE_ACTIVE, 4))
    assert (m.type, m.autopilot) == (ml.MAV_TYPE_QUADROTOR, ml.MAV_AUTOPILOT_GENERIC)
    assert m.base_mode & ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert m.base_mode & ml.MAV_MODE_FLAG_HIL_ENABLED
    assert m.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED
    assert (m.custom_mode, m.system_status, m.mavlink_version) == (4, ml.MAV_STATE_ACTIVE, 3)
    m = on_wire(messages.heartbeat(False, ml.MAV_STATE_STANDBY, 0))
    assert not m.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED


def test_vehicle_heartbeat_is_not_a_vehicle_for_ground_stations() -> None:
    m = on_wire(messages.vehicle_heartbeat(), component_id=ids.SIMULATOR_COMPONENT_ID)
    # QGC ignores this type and compid != 1; MAVProxy ignores autopilot INVALID.
    assert m.type == ml.MAV_TYPE_ONBOARD_CONTROLLER
    assert m.autopilot == ml.MAV_AUTOPILOT_INVALID
    assert m.get_srcComponent() != 1
    assert m.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED == 0


def test_sys_status_bits_are_coherent() -> None:
    m = on_wire(messages.sys_status(load_permille=123))
    present, enabled, health = (
        m.onboard_control_sensors_present,
        m.onboard_control_sensors_enabled,
        m.onboard_control_sensors_health,
    )
    assert present == enabled == messages.SYS_STATUS_SENSORS
    assert health & present == present
    assert present & ml.MAV_SYS_STATUS_SENSOR_3D_GYRO and present & ml.MAV_SYS_STATUS_AHRS
    # No fence, but its health bit set: MAVProxy announces "fence breach" otherwise.
    assert not present & ml.MAV_SYS_STATUS_GEOFENCE
    assert health & ml.MAV_SYS_STATUS_GEOFENCE
    assert (m.load, m.voltage_battery, m.current_battery, m.battery_remaining) == (
        123,
        0xFFFF,
        -1,
        -1,
    )
    stale = on_wire(messages.sys_status(healthy=False))
    assert not stale.onboard_control_sensors_health & ml.MAV_SYS_STATUS_SENSOR_3D_GYRO
    assert stale.onboard_control_sensors_health & ml.MAV_SYS_STATUS_GEOFENCE


def test_position_target_is_ned_with_position_velocity_acceleration() -> None:
    ref = ReferenceSample(
        p_w=(1.0, 2.0, 3.0),
        v_w=(0.1, 0.2, 0.3),
        a_w=(-1.0, -2.0, -3.0),
        jerk_w=(9.0, 9.0, 9.0),
        snap_w=(9.0, 9.0, 9.0),
    )
    m = on_wire(messages.position_target_local_ned(11, ref))
    assert m.coordinate_frame == ml.MAV_FRAME_LOCAL_NED
    assert (m.x, m.y, m.z) == (2.0, 1.0, -3.0)
    assert (m.vx, m.vy, m.vz) == (f32(0.2), f32(0.1), f32(-0.3))
    assert (m.afx, m.afy, m.afz) == (-2.0, -1.0, 3.0)
    # Bits 0-8 (position, velocity, acceleration) clear, force bit clear, yaw and rate ignored.
    assert m.type_mask & 0x1FF == 0
    assert not m.type_mask & ml.POSITION_TARGET_TYPEMASK_FORCE_SET
    assert m.type_mask & ml.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    assert m.type_mask & ml.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE


def test_attitude_target_keeps_the_sign_and_converts_rates() -> None:
    m = on_wire(messages.attitude_target(3, quat.negate(quat.IDENTITY), (0.1, 0.2, 0.3), 0.45))
    assert m.q == pytest.approx([-H, 0.0, 0.0, -H], abs=1e-7)
    assert (m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate) == (
        f32(0.1),
        f32(-0.2),
        f32(-0.3),
    )
    assert m.thrust == f32(0.45)
    assert m.type_mask == 0


def test_named_value_float() -> None:
    m = on_wire(messages.named_value_float(8, "jumps", 3.0))
    assert (m.time_boot_ms, m.name, m.value) == (8, "jumps", 3.0)
    assert on_wire(messages.named_value_float(8, "abcdefghij", 1.0)).name == "abcdefghij"
    for bad in ("", "abcdefghijk", "Vé"):
        with pytest.raises(rejections.WireError):
            messages.named_value_float(0, bad, 1.0)


def test_debug_float_array() -> None:
    m = on_wire(messages.debug_float_array(99, "diag", 2, [1.0, -2.0, 0.5]))
    assert (m.time_usec, m.name, m.array_id) == (99, "diag", 2)
    assert m.data[:3] == [1.0, -2.0, 0.5] and m.data[3:] == [0.0] * 55
    with pytest.raises(rejections.WireError):
        messages.debug_float_array(0, "x", 0, [0.0] * 59)


def test_statustext_short_and_chunked() -> None:
    (one,) = messages.statustext(ml.MAV_SEVERITY_INFO, "armed")
    m = on_wire(one)
    assert (m.severity, m.text, m.id, m.chunk_seq) == (ml.MAV_SEVERITY_INFO, "armed", 0, 0)
    text = "".join(chr(ord("a") + i % 26) for i in range(120))
    chunks = [on_wire(c) for c in messages.statustext(ml.MAV_SEVERITY_WARNING, text)]
    assert [c.chunk_seq for c in chunks] == [0, 1, 2]
    assert len({c.id for c in chunks}) == 1 and chunks[0].id != 0
    assert "".join(c.text for c in chunks) == text
    # A multiple of 50 gets an empty last chunk (a NUL marks the end).
    exact = messages.statustext(ml.MAV_SEVERITY_INFO, "x" * 100, chunk_id=7)
    assert [(c.id, c.chunk_seq, c.text) for c in map(on_wire, exact)][-1] == (7, 2, "")
    assert on_wire(messages.statustext(ml.MAV_SEVERITY_INFO, "µ ok")[0]).text == "? ok"


def test_command_ack_autopilot_version_timesync() -> None:
    ack = on_wire(
        messages.command_ack(
            ml.MAV_CMD_COMPONENT_ARM_DISARM,
            ml.MAV_RESULT_ACCEPTED,
            target_system=255,
            target_component=190,
        )
    )
    assert (ack.command, ack.result) == (400, ml.MAV_RESULT_ACCEPTED)
    assert (ack.target_system, ack.target_component) == (255, 190)
    ver = on_wire(messages.autopilot_version((0, 1, 2), custom_version=b"d4dbe32", uid=5))
    assert ver.flight_sw_version == (0 << 24) | (1 << 16) | (2 << 8)
    assert ver.capabilities & ml.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert bytes(ver.flight_custom_version) == b"d4dbe32\x00"
    assert ver.uid == 5
    ts = on_wire(messages.timesync_reply(123_456_789_000, 42))
    assert (ts.tc1, ts.ts1) == (123_456_789_000, 42)


def test_actuator_scale_from_vehicle() -> None:
    from plant.params import VehicleParams

    limited = VehicleParams(max_thrust_n=28.0, max_torque_nm=(0.4, 0.4, 0.1))
    assert actuator_controls.ActuatorScale.from_vehicle(limited) == actuator_controls.ActuatorScale(
        28.0, (0.4, 0.4, 0.1)
    )
    unlimited = VehicleParams(mass_kg=1.5, gravity_m_s2=9.81)
    scale = actuator_controls.ActuatorScale.from_vehicle(unlimited)
    assert scale.thrust_scale_n == pytest.approx(2.0 * 1.5 * 9.81)
    assert scale.torque_scale_nm == (1.0, 1.0, 1.0)


def test_gcs_heartbeat_and_arm_command() -> None:
    hb = on_wire(messages.gcs_heartbeat(), system_id=255, component_id=190)
    assert (hb.type, hb.autopilot) == (ml.MAV_TYPE_GCS, ml.MAV_AUTOPILOT_INVALID)
    cmd = on_wire(messages.arm_command(True), system_id=255, component_id=190)
    assert cmd.get_type() == "COMMAND_LONG"
    assert (cmd.target_system, cmd.target_component) == (1, 1)
    assert (cmd.command, cmd.param1, cmd.param2) == (400, 1.0, 0.0)
    forced = on_wire(messages.arm_command(False, force=True))
    assert (forced.param1, forced.param2) == (0.0, 21196.0)


def test_message_ids_match_the_builders() -> None:
    assert odometry.odometry(0, LEVEL).get_msgId() == ids.ODOMETRY_ID == 331
    cmd = Command(0.0, (0.0, 0.0, 0.0))
    assert actuator_controls.actuator_controls(0, cmd, False, False, SCALE).get_msgId() == 93
    assert ids.HIL_ACTUATOR_CONTROLS_ID == 93
    assert messages.heartbeat(False, 3, 0).get_msgId() == ids.HEARTBEAT_ID
    assert messages.sys_status().get_msgId() == ids.SYS_STATUS_ID
    assert messages.attitude(0, LEVEL).get_msgId() == ids.ATTITUDE_ID
    assert messages.attitude_quaternion(0, LEVEL).get_msgId() == ids.ATTITUDE_QUATERNION_ID
    assert messages.local_position_ned(0, LEVEL).get_msgId() == ids.LOCAL_POSITION_NED_ID


def test_state_fits_the_wire_as_the_decoder_takes_it() -> None:
    """The vehicle's divergence check is the decoder's: body-frame velocity, as sent."""
    c, s = math.cos(math.pi / 8), math.sin(math.pi / 8)
    yawed = (c, 0.0, 0.0, s)  # 45 deg about z: world (900, 900, 0) is 1273 m/s along body x
    codec = Codec(1, 1)
    cases = {
        "hover": (
            VehicleState((1.0, 2.0, 3.0), (0.0,) * 3, (1.0, 0.0, 0.0, 0.0), (0.0,) * 3),
            True,
        ),
        "fast in body x": (VehicleState((0.0,) * 3, (900.0, 900.0, 0.0), yawed, (0.0,) * 3), False),
        "spinning": (VehicleState((0.0,) * 3, (0.0,) * 3, yawed, (0.0, 0.0, 1001.0)), False),
        "far": (VehicleState((0.0, 2e6, 0.0), (0.0,) * 3, yawed, (0.0,) * 3), False),
        "nan": (VehicleState((0.0,) * 3, (0.0,) * 3, (math.nan, 0.0, 0.0, 1.0), (0.0,) * 3), False),
    }
    for name, (state, fits) in cases.items():
        assert odometry.state_fits_the_wire(state) is fits, name
        if fits:
            odometry.state_from_odometry(codec.parse(codec.pack_odometry(0, state))[0])
        elif name != "nan":  # NaN cannot even be packed
            with pytest.raises(rejections.WireError):
                odometry.state_from_odometry(codec.parse(codec.pack_odometry(0, state))[0])
