"""Seeded bad datagrams for the pair's two link ports, each tagged with why it is bad.

Nothing here is acceptable to the receiving process: random bytes, truncated frames, valid
frames with a broken CRC, frames of unknown message ids, valid hot frames from the wrong
system/component, and valid hot frames from the right source whose values are NaN, infinite,
absurd (1e30, beyond the decoders' bounds), a non-unit quaternion or a wrong frame id.
"""

from __future__ import annotations

import math
import random
from collections import Counter
from collections.abc import Callable

from pymavlink.dialects.v20 import common as ml

from link import actuator_controls, ids, messages, odometry, rejections
from link.codec import Codec
from link.pair import CONTROLLER_COMPID, CONTROLLER_SYSID, VEHICLE_COMPID, VEHICLE_SYSID

VEHICLE_SOURCE = (VEHICLE_SYSID, VEHICLE_COMPID)
CONTROLLER_SOURCE = (CONTROLLER_SYSID, CONTROLLER_COMPID)
NAN, INF = math.nan, math.inf
_UNKNOWN_IDS = [i for i in range(1, 1 << 16) if i not in ml.mavlink_map]


def _odometry(rng: random.Random, **override: object) -> ml.MAVLink_odometry_message:
    fields: dict[str, object] = {
        "time_usec": rng.randrange(1 << 40),
        "frame_id": ml.MAV_FRAME_LOCAL_NED,
        "child_frame_id": ml.MAV_FRAME_BODY_FRD,
        "x": rng.uniform(-5, 5),
        "y": rng.uniform(-5, 5),
        "z": rng.uniform(-5, 5),
        "q": [1.0, 0.0, 0.0, 0.0],
        "vx": 0.0,
        "vy": 0.0,
        "vz": 0.0,
        "rollspeed": 0.0,
        "pitchspeed": 0.0,
        "yawspeed": 0.0,
        "pose_covariance": [NAN] + [0.0] * 20,
        "velocity_covariance": [NAN] + [0.0] * 20,
        "reset_counter": 0,
        "estimator_type": ml.MAV_ESTIMATOR_TYPE_NAIVE,
        "quality": 100,
    }
    fields.update(override)
    return ml.MAVLink_odometry_message(**fields)  # type: ignore[arg-type]


def _actuators(rng: random.Random, controls: list[float]) -> ml.MAVLink_message:
    mode = ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | ml.MAV_MODE_FLAG_SAFETY_ARMED
    return ml.MAVLink_hil_actuator_controls_message(rng.randrange(1 << 40), controls, mode, 1)


def _bad_odometry(rng: random.Random, kind: str) -> ml.MAVLink_message:
    """An ODOMETRY from the vehicle's ids that the controller must refuse for ``kind``."""
    bad = rng.choice([NAN, INF, -INF])
    if kind == "nonfinite":
        name = rng.choice(["x", "y", "z", "vx", "vy", "vz", "rollspeed", "yawspeed", "q"])
        if name == "q":
            q = [1.0, 0.0, 0.0, 0.0]
            q[rng.randrange(4)] = bad
            return _odometry(rng, q=q)
        return _odometry(rng, **{name: bad})
    if kind == "out_of_range":
        name, value = rng.choice(
            [("x", 1e30), ("z", -2e6), ("vy", 5e3), ("pitchspeed", 1e30), ("yawspeed", -2e3)]
        )
        return _odometry(rng, **{name: value})
    if kind == "quaternion":
        s = rng.choice([0.0, 0.5, 0.99, 1.01, 1.5, 1e30])
        return _odometry(rng, q=[s * 0.6, 0.0, s * 0.8, 0.0])
    if kind == "bad_field":
        return _odometry(rng, frame_id=ml.MAV_FRAME_BODY_FRD)
    raise ValueError(kind)


def _bad_actuators(rng: random.Random, kind: str) -> ml.MAVLink_message:
    """A HIL_ACTUATOR_CONTROLS from the controller's ids the vehicle must refuse for ``kind``."""
    controls = [0.5, 0.0, 0.0, 0.0] + [0.0] * 12
    if kind == "nonfinite":
        controls[rng.randrange(16)] = rng.choice([NAN, INF, -INF])
    elif kind == "out_of_range":
        controls[rng.randrange(4)] = rng.choice([1e30, -1e30, 2e6])
    else:
        raise ValueError(kind)
    return _actuators(rng, controls)


def _valid_hot(rng: random.Random, target: str) -> ml.MAVLink_message:
    if target == "ctl":
        return _odometry(rng)
    return _actuators(rng, [0.5, 0.01, -0.01, 0.0] + [0.0] * 12)


def datagrams(target: str, n: int, seed: int) -> list[tuple[str, bytes]]:
    """``n`` bad datagrams for the controller's vehicle-link port (``target = "ctl"``), the
    vehicle's port (``"sitl"``) or the ground-station port (``"gcs"``: garbage only), each as
    ``(kind, bytes)``."""
    rng = random.Random(f"{target}-{seed}")
    source = VEHICLE_SOURCE if target == "ctl" else CONTROLLER_SOURCE
    right = Codec(*source)
    strangers = [Codec(s, c) for s, c in ((2, source[1]), (source[0], 42), (255, 190))]
    value_kinds = ["nonfinite", "out_of_range"]
    if target == "ctl":
        value_kinds += ["quaternion", "bad_field"]
    kinds = ["random", "truncated", "bad_crc", "unknown_id"]
    if target != "gcs":
        kinds += ["wrong_source", *value_kinds]
    makers: dict[str, Callable[[], bytes]] = {
        "random": lambda: rng.randbytes(rng.randint(1, 120)),
        "truncated": lambda: _truncate(right.pack(_valid_hot(rng, target)), rng),
        "bad_crc": lambda: _break_crc(right.pack(_valid_hot(rng, target)), rng),
        "unknown_id": lambda: _unknown_id(right.pack(messages.gcs_heartbeat()), rng),
        "wrong_source": lambda: rng.choice(strangers).pack(_valid_hot(rng, target)),
    }
    out = []
    for i in range(n):
        kind = kinds[i % len(kinds)]
        if kind in makers:
            data = makers[kind]()
        elif target == "ctl":
            data = right.pack(_bad_odometry(rng, kind))
        else:
            data = right.pack(_bad_actuators(rng, kind))
        out.append((kind, data))
    rng.shuffle(out)
    return out


def _truncate(frame: bytes, rng: random.Random) -> bytes:
    return frame[: rng.randint(1, len(frame) - 1)]


def _break_crc(frame: bytes, rng: random.Random) -> bytes:
    buf = bytearray(frame)
    i = rng.choice([len(buf) - 2, len(buf) - 1, rng.randrange(10, len(buf) - 2)])
    buf[i] ^= rng.randint(1, 255)
    return bytes(buf)


def _unknown_id(frame: bytes, rng: random.Random) -> bytes:
    buf = bytearray(frame)
    msg_id = rng.choice(_UNKNOWN_IDS)
    buf[7:10] = bytes((msg_id & 0xFF, msg_id >> 8 & 0xFF, 0))
    return bytes(buf)


def replay(target: str, pool: list[tuple[str, bytes]]) -> tuple[Counter[str], int]:
    """What the receiving process counts for ``pool``, decoded here the way its receive path
    does: ``(counters by reason, hot messages accepted)``."""
    accept_from = {"ctl": VEHICLE_SOURCE, "sitl": CONTROLLER_SOURCE, "gcs": None}[target]
    codec = Codec(1, 1 if target != "sitl" else VEHICLE_COMPID, accept_from=accept_from)
    values: Counter[str] = Counter()
    accepted = 0
    scale = actuator_controls.ActuatorScale(30.0, (1.0, 1.0, 1.0))
    for _, data in pool:
        for msg in codec.parse(data):
            try:
                if target == "ctl" and msg.get_msgId() == ids.ODOMETRY_ID:
                    odometry.state_from_odometry(msg)
                    accepted += 1
                elif target == "sitl" and msg.get_msgId() == ids.HIL_ACTUATOR_CONTROLS_ID:
                    actuator_controls.command_from_actuator_controls(msg, scale)
                    accepted += 1
            except rejections.WireError as exc:
                values[exc.reason] += 1
    counts = Counter(codec.rejected())
    counts.update(values)
    return counts, accepted
