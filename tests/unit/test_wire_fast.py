"""The codec's direct decoder of hot frames gives exactly what pymavlink's parser gives."""

from __future__ import annotations

import math
import random

from pymavlink.dialects.v20 import common as ml

from flightctl import wire
from flightctl.tracker.core import Command, VehicleState


def comparable(msg: ml.MAVLink_message) -> dict:
    """``to_dict`` with NaN (the unknown covariance) made comparable."""
    out = {}
    for key, value in msg.to_dict().items():
        if isinstance(value, list):
            value = ["nan" if isinstance(v, float) and math.isnan(v) else v for v in value]
        out[key] = value
    return out


def random_state(rng: random.Random) -> VehicleState:
    q = [rng.gauss(0, 1) for _ in range(4)]
    n = math.sqrt(sum(x * x for x in q))
    return VehicleState(
        tuple(rng.uniform(-50, 50) for _ in range(3)),  # type: ignore[arg-type]
        tuple(rng.uniform(-9, 9) for _ in range(3)),  # type: ignore[arg-type]
        tuple(x / n for x in q),  # type: ignore[arg-type]
        tuple(rng.uniform(-9, 9) for _ in range(3)),  # type: ignore[arg-type]
    )


def test_fast_decoder_equals_pymavlink_for_hot_messages() -> None:
    rng = random.Random(20261214)
    sender = wire.Codec(1, 191)
    receiver = wire.Codec(1, 1)
    reference = ml.MAVLink(None, srcSystem=1, srcComponent=1)
    reference.robust_parsing = True
    scale = wire.ActuatorScale(30.0, (1.0, 1.0, 0.5))
    zero = VehicleState((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for i in range(500):
        state = zero if i % 10 == 0 else random_state(rng)  # zeros: MAVLink 2 truncation
        command = Command(rng.uniform(0, 40), (rng.uniform(-2, 2), 0.0, rng.uniform(-1, 1)))
        for msg in (
            wire.odometry(rng.randrange(1 << 50), state),
            wire.actuator_controls(rng.randrange(1 << 50), command, i % 2 == 0, True, scale),
        ):
            frame = sender.pack(msg)
            fast = wire._FAST_DECODER.decode(frame)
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
    sender = wire.Codec(1, 191)
    state = VehicleState((1.0, 2.0, 3.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    frame = bytearray(sender.pack(wire.odometry(7, state)))
    two = bytes(frame) * 2
    assert wire._FAST_DECODER.decode(two) is None  # several frames: the full parser
    assert len(wire.Codec(1, 1).parse(two)) == 2
    corrupt = bytearray(frame)
    corrupt[20] ^= 0xFF
    assert wire._FAST_DECODER.decode(bytes(corrupt)) is None  # bad CRC
    receiver = wire.Codec(1, 1)
    assert receiver.parse(bytes(corrupt)) == [] and receiver.bad_frames >= 1
    signed = bytearray(frame)
    signed[2] = 1  # incompat flag: signed
    assert wire._FAST_DECODER.decode(bytes(signed)) is None
    heartbeat = sender.pack(wire.vehicle_heartbeat())
    assert wire._FAST_DECODER.decode(heartbeat) is None  # not a hot message
