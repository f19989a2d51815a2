"""A pymavlink ground station (``mavutil`` with ``setup_signing``) probing a controller that
signs its ground-station link. Run by ``test_signing.py`` in its own process, because mavutil
picks MAVLink 2 from the environment (``MAVLINK20``) when it is imported.

    MAVLINK20=1 python signing_client.py GCS_PORT KEY_FILE WRONG_KEY_FILE

Prints one JSON object with what it saw.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from pymavlink import mavutil

ARM_DISARM = 400
TIMEOUT_S = 0.5
"""How long to wait for an answer that must not come [s]; the state read afterwards (armed,
HT_KP) is what shows that a refused command had no effect."""
ANSWER_S = 10.0
"""How long to wait for an answer that must come (a loaded machine is slow) [s]."""


def connect(port: int, key: bytes | None, link_id: int) -> mavutil.mavfile:
    conn = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{port}", source_system=255, source_component=190, dialect="common"
    )
    if key is not None:
        conn.setup_signing(key, sign_outgoing=True, link_id=link_id)
    conn.mav.heartbeat_send(6, 8, 0, 0, 4)  # MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID: a peer now
    return conn


def arm_packet(conn: mavutil.mavfile, arm: bool) -> bytes:
    msg = conn.mav.command_long_encode(1, 1, ARM_DISARM, 0, float(arm), 0, 0, 0, 0, 0, 0)
    return bytes(msg.pack(conn.mav))


def wait_for(conn: mavutil.mavfile, kind: str, timeout_s: float = TIMEOUT_S, **match: object):
    end = time.monotonic() + timeout_s
    while (left := end - time.monotonic()) > 0:
        msg = conn.recv_match(type=kind, blocking=True, timeout=left)
        if msg is not None and all(getattr(msg, k) == v for k, v in match.items()):
            return msg
    return None


def armed(conn: mavutil.mavfile) -> bool | None:
    """The controller's armed bit from its next heartbeat."""
    hb = wait_for(conn, "HEARTBEAT", ANSWER_S)
    return None if hb is None else bool(hb.base_mode & 128)


def kp(conn: mavutil.mavfile) -> float | None:
    """HT_KP as the controller reads it (asked up to three times, as ground stations retry)."""
    for _ in range(3):
        conn.mav.param_request_read_send(1, 1, b"HT_KP", -1)
        reply = wait_for(conn, "PARAM_VALUE", ANSWER_S / 3, param_id="HT_KP")
        if reply is not None:
            return float(reply.param_value)
    return None


def set_kp(conn: mavutil.mavfile, value: float) -> float | None:
    """The echo of a signed PARAM_SET of HT_KP (sent up to three times)."""
    for _ in range(3):
        conn.mav.param_set_send(1, 1, b"HT_KP", value, 9)
        reply = wait_for(conn, "PARAM_VALUE", ANSWER_S / 3, param_id="HT_KP")
        if reply is not None:
            return float(reply.param_value)
    return None


def main() -> int:
    port = int(sys.argv[1])
    key = Path(sys.argv[2]).read_bytes()
    wrong = Path(sys.argv[3]).read_bytes()
    good = connect(port, key, link_id=7)
    bad = connect(port, wrong, link_id=8)
    plain = connect(port, None, link_id=0)
    out: dict[str, object] = {}
    t0 = time.monotonic()
    deadline = time.monotonic() + 60.0
    hb = None
    while time.monotonic() < deadline:  # the vehicle link is up: STANDBY
        hb = wait_for(good, "HEARTBEAT", 1.0)
        if hb is not None and hb.get_srcComponent() == 1 and hb.system_status == 3:
            break
        for conn in (good, bad, plain):
            conn.mav.heartbeat_send(6, 8, 0, 0, 4)
    assert hb is not None, "no heartbeat"
    out["telemetry_signed"] = bool(hb._signed)  # pymavlink verified it with the key
    out["telemetry_link_id"] = hb._link_id if hb._signed else None

    plain.write(arm_packet(plain, True))
    out["unsigned_arm_ack"] = wait_for(plain, "COMMAND_ACK") is not None
    bad.write(arm_packet(bad, True))
    out["wrong_key_arm_ack"] = wait_for(bad, "COMMAND_ACK") is not None
    out["armed_after_refused"] = armed(good)

    plain.mav.param_set_send(1, 1, b"HT_KP", 1.5, 9)
    out["unsigned_param_set_reply"] = wait_for(plain, "PARAM_VALUE") is not None
    out["kp_after_unsigned_set"] = kp(good)
    out["kp_read_unsigned"] = kp(plain)  # read-only requests work without the key
    out["signed_param_set_reply"] = set_kp(good, 1.25)
    out["kp_back"] = set_kp(good, 1.0)

    disarm = arm_packet(good, False)
    good.write(disarm)
    ack = wait_for(good, "COMMAND_ACK", ANSWER_S)
    out["signed_disarm_ack"] = None if ack is None else int(ack.result)
    good.write(arm_packet(good, True))
    ack = wait_for(good, "COMMAND_ACK", ANSWER_S)
    out["signed_arm_ack"] = None if ack is None else int(ack.result)
    out["armed_after_signed_arm"] = armed(good)
    good.write(disarm)  # the same bytes again: same timestamp
    out["replayed_disarm_ack"] = wait_for(good, "COMMAND_ACK") is not None
    out["armed_after_replay"] = armed(good)
    out["wall_s"] = time.monotonic() - t0
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
