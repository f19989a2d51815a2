"""The compiled hot frames (link.hotframes) are the codec's bytes, and read what it reads."""

from __future__ import annotations

import random

import numpy as np
from pymavlink.dialects.v20 import common as ml
from test_wire_fast import random_state

from base.loop import Command, VehicleState
from link import actuator_controls, hotframes, odometry
from link.codec import Codec

SCALE = actuator_controls.ActuatorScale(30.0, (1.0, 1.0, 0.5))


def into(data: bytes) -> tuple[np.ndarray, int]:
    buf = np.zeros(65536, np.uint8)
    buf[: len(data)] = np.frombuffer(data, np.uint8)
    return buf, len(data)


def test_crc_is_pymavlinks() -> None:
    rng = random.Random(7)
    for _ in range(50):
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
        extra = rng.randrange(256)
        crc = ml.x25crc(data + bytes((extra,))).crc
        buf, n = into(data)
        assert hotframes.crc16(buf, 0, n, extra) == crc


def test_odometry_written_is_the_codecs_frame_byte_for_byte() -> None:
    rng = random.Random(20261224)
    codec = Codec(1, 191)
    payload = hotframes.odometry_payload_template()
    out = hotframes.buffer()
    zero = VehicleState((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for i in range(300):
        state = zero if i % 10 == 0 else random_state(rng)
        floats = odometry.state_to_wire_floats(state.p_w, state.v_w, state.q_wb, state.omega_b)
        t_us = rng.randrange(1 << 50)
        seq = codec.mav.seq
        expected = codec.pack_odometry_floats(t_us, floats)
        n = hotframes.write_odometry(out, seq, 1, 191, t_us, floats, payload)
        assert out[:n].tobytes() == expected


def test_actuator_controls_written_is_the_codecs_frame_byte_for_byte() -> None:
    rng = random.Random(3)
    codec = Codec(1, 1)
    payload = hotframes.actuator_payload_template(armed=True, lockstep=True)
    out = hotframes.buffer()
    for _ in range(300):
        command = Command(rng.uniform(0, 40), tuple(rng.uniform(-2, 2) for _ in range(3)))
        controls = actuator_controls.encode_command_floats(command, SCALE)
        t_us, seq = rng.randrange(1 << 50), codec.mav.seq
        expected = codec.pack_actuator_controls(t_us, command, True, True, SCALE)
        n = hotframes.write_actuator_controls(out, seq, 1, 1, t_us, controls, payload)
        assert out[:n].tobytes() == expected


def test_odometry_read_is_what_the_codec_reads_and_the_rest_is_left_to_it() -> None:
    rng = random.Random(11)
    sender, receiver = Codec(1, 191), Codec(1, 1, accept_from=(1, 191))
    scratch = np.zeros(hotframes.ODOMETRY_BYTES + 7, np.uint8)
    for _ in range(200):
        state = random_state(rng)
        t_us = rng.randrange(1 << 50)
        frame = sender.pack_odometry(t_us, state)
        buf, n = into(frame)
        got_t, floats = hotframes.read_odometry(buf, n, 1, 191, scratch)
        ((_, fields),) = receiver.parse_hot_frames(frame)
        expected_t, expected = odometry.state_from_odometry_fields(fields)
        assert got_t == expected_t
        assert odometry._wire_to_state(floats) == (
            expected.p_w,
            expected.v_w,
            expected.q_wb,
            expected.omega_b,
        )
        # anything else is not read here: a bad CRC, a stranger, a cut frame, two frames
        bad = bytearray(frame)
        bad[20] ^= 0x40
        for other in (
            bytes(bad),
            frame[:-1],
            frame + frame,
            b"",
            Codec(2, 191).pack_odometry(t_us, state),
        ):
            buf, n = into(other)
            assert hotframes.read_odometry(buf, n, 1, 191, scratch)[0] == -1
    # states the decoder refuses: out of range, a quaternion far from unit norm, NaN
    msg = odometry.odometry(5, VehicleState((0.0,) * 3, (0.0,) * 3, (1.0, 0, 0, 0), (0.0,) * 3))
    msg.q = [1.01, 0.0, 0.0, 0.0]
    nan = odometry.odometry(5, VehicleState((0.0,) * 3, (0.0,) * 3, (1.0, 0, 0, 0), (0.0,) * 3))
    nan.vx = float("nan")
    wrong_frame = odometry.odometry(5, random_state(rng))
    wrong_frame.frame_id = ml.MAV_FRAME_LOCAL_ENU
    frames = [sender.pack(m) for m in (msg, nan, wrong_frame)]
    frames.append(sender.pack_odometry_floats(5, (2e6,) + (0.0,) * 2 + (1.0,) + (0.0,) * 9))
    for frame in frames:
        buf, n = into(frame)
        assert hotframes.read_odometry(buf, n, 1, 191, scratch)[0] == -1


def test_actuator_controls_read_is_what_the_vehicle_takes() -> None:
    rng = random.Random(5)
    sender, receiver = Codec(1, 1), Codec(1, 191, accept_from=(1, 1))
    scratch = np.zeros(hotframes.ACTUATOR_BYTES + 7, np.uint8)
    for i in range(200):
        command = Command(rng.uniform(0, 40), tuple(rng.uniform(-2, 2) for _ in range(3)))
        armed = i % 3 != 0
        frame = sender.pack_actuator_controls(rng.randrange(1 << 50), command, armed, True, SCALE)
        buf, n = into(frame)
        got = hotframes.read_actuator_controls(buf, n, 1, 1, scratch)
        _, fields = receiver.parse_hot(frame)
        t_us, controls, was_armed, _ = actuator_controls.controls_from_actuator_fields(fields)
        assert got == (t_us, was_armed, tuple(controls))
    huge = sender.pack_actuator_controls(9, Command(1e7 * 30.0, (0.0, 0.0, 0.0)), True, True, SCALE)
    buf, n = into(huge)
    assert hotframes.read_actuator_controls(buf, n, 1, 1, scratch)[0] == -1


def test_times_read_are_ints_and_the_largest_are_left_to_the_codec() -> None:
    scratch = np.zeros(hotframes.ODOMETRY_BYTES + 7, np.uint8)
    state = VehicleState((1.0, 2.0, 3.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for t_us, expected in (
        (0, 0),
        (123456789, 123456789),
        ((1 << 63) + 5, -1),
        ((1 << 64) - 1, -1),
    ):
        buf, n = into(Codec(1, 191).pack_odometry(t_us, state))
        got = hotframes.read_odometry(buf, n, 1, 191, scratch)[0]
        assert type(got) is int and got == expected
