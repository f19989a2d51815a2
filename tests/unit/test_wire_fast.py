"""The codec's direct encoder and decoder of hot frames give exactly what pymavlink gives."""

from __future__ import annotations

import math
import random

import pytest
from pymavlink.dialects.v20 import common as ml

from base.loop import Command, VehicleState
from link import actuator_controls, ids, messages, odometry, rejections
from link.codec import _FAST_DECODER, Codec


def comparable(msg: ml.MAVLink_message) -> dict:
    """``to_dict`` with NaN (the unknown covariance) made comparable."""
    out = {}
    for key, value in msg.to_dict().items():
        if isinstance(value, list):
            value = ["nan" if isinstance(v, float) and math.isnan(v) else v for v in value]
        out[key] = value
    return out


def random_state(
    rng: random.Random, p_m: float = 50.0, v_m_s: float = 9.0, omega_rad_s: float = 9.0
) -> VehicleState:
    """A state with components uniform in +-the given bounds and a uniform random attitude."""
    q = [rng.gauss(0, 1) for _ in range(4)]
    n = math.sqrt(sum(x * x for x in q))
    return VehicleState(
        tuple(rng.uniform(-p_m, p_m) for _ in range(3)),  # type: ignore[arg-type]
        tuple(rng.uniform(-v_m_s, v_m_s) for _ in range(3)),  # type: ignore[arg-type]
        tuple(x / n for x in q),  # type: ignore[arg-type]
        tuple(rng.uniform(-omega_rad_s, omega_rad_s) for _ in range(3)),  # type: ignore[arg-type]
    )


def test_fast_decoder_equals_pymavlink_for_hot_messages() -> None:
    rng = random.Random(20261214)
    sender = Codec(1, 191)
    receiver = Codec(1, 1)
    reference = ml.MAVLink(None, srcSystem=1, srcComponent=1)
    reference.robust_parsing = True
    scale = actuator_controls.ActuatorScale(30.0, (1.0, 1.0, 0.5))
    zero = VehicleState((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for i in range(500):
        state = zero if i % 10 == 0 else random_state(rng)  # zeros: MAVLink 2 truncation
        command = Command(rng.uniform(0, 40), (rng.uniform(-2, 2), 0.0, rng.uniform(-1, 1)))
        for msg in (
            odometry.odometry(rng.randrange(1 << 50), state),
            actuator_controls.actuator_controls(
                rng.randrange(1 << 50), command, i % 2 == 0, True, scale
            ),
            messages.attitude_quaternion(rng.randrange(1 << 32), state),
            messages.local_position_ned(rng.randrange(1 << 32), state),
        ):
            frame = sender.pack(msg)
            fast = _FAST_DECODER.decode(frame)
            slow = reference.parse_buffer(frame)[0]
            assert fast is not None
            assert comparable(fast) == comparable(slow)
            assert (fast.get_srcSystem(), fast.get_srcComponent(), fast.get_seq()) == (
                slow.get_srcSystem(),
                slow.get_srcComponent(),
                slow.get_seq(),
            )
            assert receiver.parse(frame)[0].get_type() == slow.get_type()


def test_fast_decoder_declines_what_it_does_not_check() -> None:
    sender = Codec(1, 191)
    state = VehicleState((1.0, 2.0, 3.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    frame = bytearray(sender.pack(odometry.odometry(7, state)))
    two = bytes(frame) * 2
    assert _FAST_DECODER.decode(two) is None  # several frames: the full parser
    assert len(Codec(1, 1).parse(two)) == 2
    corrupt = bytearray(frame)
    corrupt[20] ^= 0xFF
    assert _FAST_DECODER.decode(bytes(corrupt)) is None  # bad CRC
    receiver = Codec(1, 1)
    assert receiver.parse(bytes(corrupt)) == [] and receiver.bad_frames >= 1
    signed = bytearray(frame)
    signed[2] = 1  # incompat flag: signed
    assert _FAST_DECODER.decode(bytes(signed)) is None
    heartbeat = sender.pack(messages.vehicle_heartbeat())
    assert _FAST_DECODER.decode(heartbeat) is None  # not a hot message


def test_fast_encoders_write_pymavlinks_bytes() -> None:
    """Codec.pack_odometry / pack_actuator_controls == Codec.pack(builder(...)), seq included."""
    rng = random.Random(7)
    fast = Codec(1, 191)
    slow = Codec(1, 191)
    scale = actuator_controls.ActuatorScale(30.0, (1.0, 1.0, 0.5))
    zero_state = VehicleState((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0,) * 3)
    for i in range(600):  # > 256 frames: the sequence number wraps on both
        state = zero_state if i % 10 == 0 else random_state(rng)
        t_us = rng.randrange(1 << 60) if i % 7 else 0
        assert fast.pack_odometry(t_us, state, reset_counter=i) == slow.pack(
            odometry.odometry(t_us, state, reset_counter=i)
        )
        command = (
            Command(0.0, (0.0, 0.0, 0.0))
            if i % 5 == 0
            else (Command(rng.uniform(0, 40), (rng.uniform(-2, 2), rng.uniform(-2, 2), 0.1)))
        )
        armed, lockstep = i % 2 == 0, i % 3 == 0
        assert fast.pack_actuator_controls(t_us, command, armed, lockstep, scale) == slow.pack(
            actuator_controls.actuator_controls(t_us, command, armed, lockstep, scale)
        )


def test_fast_encoders_refuse_what_the_builders_refuse() -> None:
    codec = Codec(1, 1)
    scale = actuator_controls.ActuatorScale(30.0, (1.0, 1.0, 0.5))
    bad_state = VehicleState((math.nan, 0.0, 0.0), (0.0,) * 3, (1.0, 0.0, 0.0, 0.0), (0.0,) * 3)
    huge_state = VehicleState((1e300, 0.0, 0.0), (0.0,) * 3, (1.0, 0.0, 0.0, 0.0), (0.0,) * 3)
    for state in (bad_state, huge_state):
        with pytest.raises(rejections.WireError):
            codec.pack_odometry(0, state)
    with pytest.raises(rejections.WireError):
        codec.pack_actuator_controls(0, Command(math.inf, (0.0,) * 3), True, True, scale)
    with pytest.raises(rejections.WireError):
        codec.pack_odometry(-1, VehicleState((0.0,) * 3, (0.0,) * 3, (1.0, 0, 0, 0), (0.0,) * 3))
    assert codec.mav.seq == 0  # nothing refused used up a sequence number


def outcome(decode, *args):  # type: ignore[no-untyped-def]
    """What a decoder returns, or the reason and text of its refusal."""
    try:
        return decode(*args)
    except rejections.WireError as exc:
        return ("refused", exc.reason, str(exc))


def odometry_variants(rng: random.Random) -> list[ml.MAVLink_odometry_message]:
    """Good states and every refusal the decoder knows (frames, NaN, ranges, quaternion)."""
    out = [odometry.odometry(rng.randrange(1 << 50), random_state(rng)) for _ in range(200)]
    good = odometry.odometry(4000, random_state(rng))
    for field, value in (
        ("frame_id", ml.MAV_FRAME_LOCAL_ENU),
        ("child_frame_id", ml.MAV_FRAME_BODY_NED),
        ("x", math.nan),
        ("vy", math.inf),
        ("z", 2e6),
        ("vx", -2e3),
        ("yawspeed", 5e3),
        ("q", [0.5, 0.5, 0.5, 0.6]),
        ("q", [math.nan, 0.0, 0.0, 0.0]),
    ):
        msg = odometry.odometry(4000, random_state(rng))
        msg.__dict__.update(good.__dict__)
        setattr(msg, field, value)
        out.append(msg)
    return out


def test_hot_fields_decode_like_the_message_path() -> None:
    """parse_hot + *_fields: the same state, command or refusal as parse + the message
    decoders, for every frame the fast path takes; anything else is left to parse."""
    rng = random.Random(7)
    sender = Codec(1, 191)
    receiver = Codec(1, 1, accept_from=(1, 191))
    scale = actuator_controls.ActuatorScale(30.0, (1.0, 1.0, 0.5))
    frames = [sender.pack(m) for m in odometry_variants(rng)]
    for i in range(200):
        command = Command(rng.uniform(0, 40), (rng.uniform(-2, 2), 0.0, rng.uniform(-1, 1)))
        frames.append(
            sender.pack(
                actuator_controls.actuator_controls(i, command, i % 2 == 0, i % 3 == 0, scale)
            )
        )
    bad = actuator_controls.actuator_controls(5, Command(1.0, (0.0, 0.0, 0.0)), True, True, scale)
    for controls in ([math.nan] + [0.0] * 15, [2e6] + [0.0] * 15, [0.0] * 15 + [math.inf]):
        bad.controls = controls
        frames.append(sender.pack(bad))
    reasons = set()
    for frame in frames:
        hot = receiver.parse_hot(frame)
        assert hot is not None
        msg_id, fields = hot
        (msg,) = receiver.parse(frame)
        assert msg_id == msg.get_msgId()
        if msg_id == ids.ODOMETRY_ID:
            fast = outcome(odometry.state_from_odometry_fields, fields)
            assert fast == outcome(odometry.state_from_odometry, msg)
        else:
            fast = outcome(actuator_controls.command_from_actuator_fields, fields, scale)
            assert fast == outcome(actuator_controls.command_from_actuator_controls, msg, scale)
        if fast[0] == "refused":
            reasons.add(fast[1])
    assert reasons == {"bad_field", "nonfinite", "out_of_range", "quaternion"}
    # not for the fast path: another source, signed, two frames, other messages, garbage
    other = Codec(2, 1).pack(odometry.odometry(1, random_state(rng)))
    assert receiver.parse_hot(other) is None
    assert receiver.parse(other) == [] and receiver.wrong_source == 1
    assert receiver.parse_hot(frames[0] + frames[1]) is None
    assert receiver.parse_hot(sender.pack(messages.vehicle_heartbeat(ml.MAV_STATE_ACTIVE))) is None
    assert receiver.parse_hot(b"\xfd\x01") is None
    assert receiver.parse_hot(frames[0][:-1] + bytes((frames[0][-1] ^ 1,))) is None


def test_hot_frames_of_a_datagram_of_several() -> None:
    """The vehicle's state with its standard views in one datagram: every frame's fields,
    as parse decodes them; any bad, foreign, signed or unknown frame: None (parse then)."""
    rng = random.Random(3)
    sender = Codec(1, 191)
    receiver = Codec(1, 1, accept_from=(1, 191))
    state = random_state(rng)
    datagram = (
        sender.pack_odometry(4000, state)
        + sender.pack(messages.attitude_quaternion(4, state))
        + sender.pack(messages.local_position_ned(4, state))
    )
    hot = receiver.parse_hot_frames(datagram)
    assert hot is not None
    msgs = receiver.parse(datagram)
    assert [m for m, _ in hot] == [m.get_msgId() for m in msgs]
    assert [f[0] for _, f in hot] == [
        m.time_usec if hasattr(m, "time_usec") else m.time_boot_ms for m in msgs
    ]
    assert odometry.state_from_odometry_fields(hot[0][1]) == odometry.state_from_odometry(msgs[0])
    assert receiver.parse_hot_frames(datagram[:-1]) is None  # cut: the last frame is bad
    corrupt = bytearray(datagram)
    corrupt[-5] ^= 0xFF
    assert receiver.parse_hot_frames(bytes(corrupt)) is None
    foreign = Codec(2, 1).pack(messages.local_position_ned(4, state))
    assert receiver.parse_hot_frames(datagram + foreign) is None
    beat = sender.pack(messages.vehicle_heartbeat(ml.MAV_STATE_ACTIVE))
    assert receiver.parse_hot_frames(datagram + beat) is None
    assert receiver.parse_hot_frames(datagram + b"\0") is None


def test_odometry_from_wire_floats_is_pack_odometrys_bytes() -> None:
    """pack_odometry_floats(t, state_to_wire_floats(state)) == pack_odometry(t, state), signed
    too, and floats_fit_the_wire is state_fits_the_wire."""
    rng = random.Random(11)
    key = bytes(range(32))
    pairs = [(Codec(1, 191), Codec(1, 191)) for _ in range(2)]
    for fast, slow in pairs[1:]:
        fast.sign_outgoing(key, link_id=3, timestamp=1000)
        slow.sign_outgoing(key, link_id=3, timestamp=1000)
    zero = VehicleState((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0,) * 3)
    for i in range(300):  # > 256 frames: the sequence number wraps
        state = zero if i % 10 == 0 else random_state(rng)
        floats = odometry.state_to_wire_floats(state.p_w, state.v_w, state.q_wb, state.omega_b)
        assert odometry.floats_fit_the_wire(floats) is odometry.state_fits_the_wire(state)
        t_us = rng.randrange(1 << 60)
        for fast, slow in pairs:
            assert fast.pack_odometry_floats(t_us, floats, reset_counter=i) == slow.pack_odometry(
                t_us, state, reset_counter=i
            )
    far = VehicleState((0.0, 2e6, 0.0), (0.0,) * 3, (1.0, 0.0, 0.0, 0.0), (0.0,) * 3)
    nan = VehicleState((math.nan, 0.0, 0.0), (0.0,) * 3, (1.0, 0.0, 0.0, 0.0), (0.0,) * 3)
    for state in (far, nan):
        floats = odometry.state_to_wire_floats(state.p_w, state.v_w, state.q_wb, state.omega_b)
        assert not odometry.floats_fit_the_wire(floats)
    codec = pairs[0][0]
    with pytest.raises(rejections.WireError, match="non-finite"):
        codec.pack_odometry_floats(0, floats)  # NaN: refused as pack_odometry does
    huge = VehicleState((1e300, 0.0, 0.0), (0.0,) * 3, (1.0, 0.0, 0.0, 0.0), (0.0,) * 3)
    floats = odometry.state_to_wire_floats(huge.p_w, huge.v_w, huge.q_wb, huge.omega_b)
    with pytest.raises(rejections.WireError, match="float32 range"):
        codec.pack_odometry_floats(0, floats)
    floats = odometry.state_to_wire_floats(zero.p_w, zero.v_w, zero.q_wb, zero.omega_b)
    with pytest.raises(rejections.WireError, match="time_usec"):
        codec.pack_odometry_floats(-1, floats)
    assert codec.mav.seq == 300 % 256  # nothing refused used up a sequence number
    as_float = Codec(1, 191).pack_odometry_floats(4000.0, floats)  # type: ignore[arg-type]
    assert as_float == Codec(1, 191).pack_odometry(4000, zero)  # time_usec taken as int


def test_controls_decode_like_the_command_decoder() -> None:
    """controls_from_actuator_fields refuses exactly what command_from_actuator_fields does,
    and command_of_controls of what it takes is that command, bit for bit."""
    rng = random.Random(5)
    sender = Codec(1, 191)
    receiver = Codec(1, 1)
    scale = actuator_controls.ActuatorScale(30.0, (1.0, 0.7, 0.5))
    messages = []
    for i in range(300):
        command = Command(rng.uniform(-5, 40), tuple(rng.uniform(-3, 3) for _ in range(3)))
        messages.append(
            actuator_controls.actuator_controls(i, command, i % 2 == 0, i % 3 == 0, scale)
        )
    for k, value in ((0, math.nan), (3, -2e6), (2, math.inf), (9, math.nan), (15, -math.inf)):
        bad = actuator_controls.actuator_controls(
            7, Command(1.0, (0.0, 0.0, 0.0)), True, True, scale
        )
        bad.controls = [0.0] * 16
        bad.controls[k] = value
        messages.append(bad)
    refused = set()
    for msg in messages:
        _, fields = receiver.parse_hot(sender.pack(msg))
        expected = outcome(actuator_controls.command_from_actuator_fields, fields, scale)
        got = outcome(actuator_controls.controls_from_actuator_fields, fields)
        if expected[0] == "refused":
            assert got == expected
            refused.add(expected[1])
            continue
        t_us, controls, armed, lockstep = got
        assert (t_us, armed, lockstep) == (expected[0], expected[2], expected[3])
        thrust_n, torque_b_nm = actuator_controls.command_of_controls(
            controls, scale.thrust_scale_n, scale.torque_scale_nm
        )
        assert Command(thrust_n, torque_b_nm) == expected[1]
    assert refused == {"nonfinite", "out_of_range"}


def test_round_trip_kernels_are_the_message_path_bit_for_bit() -> None:
    """The batch flights' float32 wire (hytrack.batch) is the pair's, to the last bit."""
    rng = random.Random(20261217)
    scale = actuator_controls.ActuatorScale(30.0, (2.0, 2.0, 0.5))
    for _ in range(2000):
        s = random_state(rng)
        assert odometry.state_roundtrip(s) == VehicleState(
            *odometry.state_roundtrip_kernel(s.p_w, s.v_w, s.q_wb, s.omega_b)
        )
        c = Command(rng.uniform(0, 40), tuple(rng.uniform(-9, 9) for _ in range(3)))  # type: ignore[arg-type]
        back = actuator_controls.command_roundtrip(c, scale)
        got = actuator_controls.command_roundtrip_kernel(
            c.thrust_n, c.torque_b_nm, scale.thrust_scale_n, scale.torque_scale_nm
        )
        assert (back.thrust_n, back.torque_b_nm) == got
