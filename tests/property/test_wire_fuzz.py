"""The decoders under random input: nothing but WireError escapes, and every refusal has the
reason its input deserves (seeded, so a failure reproduces)."""

from __future__ import annotations

import math
import random
import struct
from collections import Counter

import pytest
from pymavlink.dialects.v20 import common as ml

from link import actuator_controls, bounds, ids, messages, odometry, rejections
from link.codec import _FAST_DECODER, Codec

SEED = 5150
SPECIAL = [
    math.nan, math.inf, -math.inf, 1e30, -1e30, 3.4e38, 1e-45, -0.0, 0.0, 1.0, -7.5,
    2e6, 999.0, 1001.0, 1e6,
]  # fmt: skip
SCALE = actuator_controls.ActuatorScale(30.0, (1.0, 1.0, 0.5))
_F32 = struct.Struct("<f")


def f32(x: float) -> float:
    """``x`` as the wire carries it (binary32), as pymavlink packs it."""
    try:
        return _F32.unpack(_F32.pack(x))[0]
    except OverflowError:
        return math.copysign(math.inf, x)


def mutate(frame: bytes, rng: random.Random) -> bytes:
    buf = bytearray(frame)
    for _ in range(rng.randint(1, 4)):
        op = rng.randrange(4)
        if op == 0 and buf:
            buf[rng.randrange(len(buf))] ^= 1 << rng.randrange(8)
        elif op == 1:
            buf = buf[: rng.randrange(len(buf) + 1)]
        elif op == 2:
            buf += rng.randbytes(rng.randint(1, 20))
        else:
            i = rng.randrange(len(buf) + 1)
            buf[i:i] = rng.randbytes(rng.randint(1, 8))
    return bytes(buf)


def random_valid_frame(rng: random.Random) -> bytes:
    """A well-formed, CRC-correct MAVLink 2 frame of a hot message with random payload bytes."""
    cls = rng.choice([ml.MAVLink_odometry_message, ml.MAVLink_hil_actuator_controls_message])
    n = rng.randint(1, cls.unpacker.size)
    ids = rng.choice([(1, 191), (1, 1), (rng.randrange(256), rng.randrange(256))])
    msg_id = cls.id
    header = bytes((0xFD, n, 0, 0, rng.randrange(256), *ids, msg_id & 0xFF, msg_id >> 8, 0))
    body = header[1:] + rng.randbytes(n)
    crc = int(ml.x25crc(body + bytes((cls.crc_extra,))).crc)
    return header[:1] + body + struct.pack("<H", crc)


def hot_frames(rng: random.Random) -> list[bytes]:
    codec = Codec(1, 191)
    odometry = ml.MAVLink_odometry_message(
        rng.randrange(1 << 40), ml.MAV_FRAME_LOCAL_NED, ml.MAV_FRAME_BODY_FRD,
        1.0, 2.0, 3.0, [0.6, 0.0, 0.8, 0.0], 0.1, 0.2, 0.3, 0.01, 0.02, 0.03,
        [math.nan] + [0.0] * 20, [math.nan] + [0.0] * 20, 0, ml.MAV_ESTIMATOR_TYPE_NAIVE, 100,
    )  # fmt: skip
    controls = ml.MAVLink_hil_actuator_controls_message(
        rng.randrange(1 << 40), [0.5, 0.1, -0.1, 0.0] + [0.0] * 12, 128, 1
    )
    return [codec.pack(odometry), codec.pack(controls), codec.pack(messages.gcs_heartbeat())]


def decode(msg: ml.MAVLink_message) -> str | None:
    """Run the receive-path decoder of ``msg``; None if accepted, else the refusal reason."""
    try:
        if msg.get_msgId() == ids.ODOMETRY_ID:
            _, state = odometry.state_from_odometry(msg)
            values = (*state.p_w, *state.v_w, *state.q_wb, *state.omega_b)
            assert all(map(math.isfinite, values))
            assert abs(math.hypot(*state.q_wb) - 1.0) < 1e-12
        elif msg.get_msgId() == ids.HIL_ACTUATOR_CONTROLS_ID:
            _, command, _, _ = actuator_controls.command_from_actuator_controls(msg, SCALE)
            assert all(map(math.isfinite, (command.thrust_n, *command.torque_b_nm)))
    except rejections.WireError as exc:
        assert exc.reason in rejections.REJECT_REASONS
        return exc.reason
    return None


def test_random_and_mutated_datagrams_never_raise_and_are_counted() -> None:
    rng = random.Random(SEED)
    frames = hot_frames(rng)
    codec = Codec(1, 1)
    plain = ml.MAVLink(None)
    plain.robust_parsing = True
    fast_hits = hot_hits = 0
    reasons: Counter[str | None] = Counter()
    for i in range(6000):
        if i % 3 == 0:
            data = rng.randbytes(rng.randrange(300))
        elif i % 3 == 1:
            data = random_valid_frame(rng)
        else:
            data = mutate(rng.choice(frames), rng)
        before = sum(codec.rejected().values())
        msgs = codec.parse(data)  # must not raise
        for msg in msgs:
            assert not isinstance(msg, ml.MAVLink_bad_data | ml.MAVLink_unknown)
            decode(msg)  # must not raise anything but WireError
        if not msgs and data:
            assert sum(codec.rejected().values()) > before, data
        reasons.update(decode(m) for m in msgs)
        fast = _FAST_DECODER.decode(data)
        if fast is not None:  # the direct decoder agrees with pymavlink's parser
            fast_hits += 1
            plain.buf, plain.buf_index = bytearray(), 0
            plain.expected_length = ml.HEADER_LEN_V1 + 2
            (slow,) = plain.parse_buffer(data)
            assert repr(fast.to_dict()) == repr(slow.to_dict())  # NaN covariances included
        hot = codec.parse_hot_frames(data)
        if hot is not None:  # the fast path takes only what parse takes whole, frame by frame
            hot_hits += 1
            assert [m for m, _ in hot] == [m.get_msgId() for m in msgs]
            assert sum(codec.rejected().values()) == before
    assert fast_hits > 1000 and hot_hits > 1000
    assert {None, "nonfinite", "out_of_range", "bad_field"} <= set(reasons), reasons
    assert [m.get_type() for m in codec.parse(frames[0])] == ["ODOMETRY"]  # still in sync


def _expected_state_reason(f: list[float]) -> str | None:
    """What state_from_odometry should say about the 13 wire floats (float32 already)."""
    if not all(map(math.isfinite, f)):
        return "nonfinite"
    if (
        max(map(abs, f[0:3])) > bounds.MAX_POSITION_M
        or max(map(abs, f[7:10])) > bounds.MAX_SPEED_M_S
        or max(map(abs, f[10:13])) > bounds.MAX_RATE_RAD_S
    ):
        return "out_of_range"
    norm = math.sqrt(sum(x * x for x in f[3:7]))
    if not abs(norm - 1.0) <= odometry.QUAT_NORM_TOLERANCE:
        return "quaternion"
    return None


def test_odometry_values_are_refused_for_the_right_reason() -> None:
    rng = random.Random(SEED + 1)
    sender, receiver = Codec(1, 191), Codec(1, 1, accept_from=(1, 191))
    seen = set()
    for _ in range(4000):
        q = [0.6, 0.0, 0.8, 0.0]
        f = [rng.uniform(-10, 10) for _ in range(3)] + q + [rng.uniform(-5, 5) for _ in range(6)]
        for _ in range(rng.randint(0, 2)):
            f[rng.randrange(13)] = rng.choice(SPECIAL)
        if rng.random() < 0.2:  # scale q off the unit sphere
            s = rng.choice([0.0, 0.5, 0.9995, 1.0005, 2.0])
            f[3:7] = [x * s for x in f[3:7]]
        msg = ml.MAVLink_odometry_message(
            1, ml.MAV_FRAME_LOCAL_NED, ml.MAV_FRAME_BODY_FRD, *f[0:3], f[3:7], *f[7:13],
            [math.nan] + [0.0] * 20, [math.nan] + [0.0] * 20, 0, 0, 100,
        )  # fmt: skip
        try:
            frame = sender.pack(msg)
        except rejections.WireError:
            continue  # beyond float32: cannot even be sent
        (received,) = receiver.parse(frame)
        want = _expected_state_reason([f32(x) for x in f])
        assert decode(received) == want, f
        seen.add(want)
    assert seen == {None, "nonfinite", "out_of_range", "quaternion"}


def test_actuator_values_are_refused_for_the_right_reason() -> None:
    rng = random.Random(SEED + 2)
    sender, receiver = Codec(1, 1), Codec(1, 191, accept_from=(1, 1))
    seen = set()
    for _ in range(3000):
        c = [rng.uniform(-2, 2) for _ in range(4)] + [0.0] * 12
        for _ in range(rng.randint(0, 2)):
            c[rng.randrange(16)] = rng.choice(SPECIAL)
        try:
            frame = sender.pack(ml.MAVLink_hil_actuator_controls_message(1, c, 128, 1))
        except rejections.WireError:
            continue
        (received,) = receiver.parse(frame)
        c32 = [f32(x) for x in c]
        if not all(map(math.isfinite, c32)):
            want = "nonfinite"
        elif max(map(abs, c32[:4])) > actuator_controls.MAX_CONTROL:
            want = "out_of_range"
        else:
            want = None
        assert decode(received) == want, c
        seen.add(want)
    assert seen == {None, "nonfinite", "out_of_range"}


@pytest.mark.parametrize("fast", [True, False], ids=["direct decoder", "pymavlink parser"])
def test_frames_from_another_source_are_dropped_and_counted(fast: bool) -> None:
    rng = random.Random(SEED + 3)
    odometry = hot_frames(rng)[0]
    (msg,) = Codec(1, 1).parse(odometry)
    receiver = Codec(1, 1, accept_from=(1, 191))
    for source in ((2, 191), (1, 190), (255, 190)):
        frame = Codec(*source).pack(msg)
        data = frame if fast else frame + b"\x00"  # trailing byte: not the direct decoder's
        assert receiver.parse(data) == []
    assert receiver.wrong_source == 3
    assert [m.get_type() for m in receiver.parse(odometry)] == ["ODOMETRY"]
    assert Codec(1, 1).parse(frame) != []  # no filter: accepted
