"""MAVLink FTP requests get an immediate NAK from :class:`link.gcs.GroundStationServer`.

MAVProxy's default modules ask for the parameters by FTP first; without an answer they wait
for two timeouts before falling back to PARAM_REQUEST_LIST. The request is packed by a ground
station's encoder and the reply decoded by its parser, as on the wire.
"""

from __future__ import annotations

import struct

from pymavlink.dialects.v20 import common

from link.gcs import COUNTER_KEYS, GroundStationServer
from tracking.mavlink_params import TRACKER_PARAMETERS
from tracking.params import TrackerParams

HEADER = struct.Struct("<HBBBBBBI")  # seq, session, opcode, size, req_opcode, burst, pad, offset
OPEN_FILE_RO = 4
TERMINATE_SESSION = 1


def ftp(opcode: int, seq: int, session: int = 3, data: bytes = b"") -> common.MAVLink_message:
    payload = (HEADER.pack(seq, session, opcode, len(data), 0, 0, 0, 0) + data).ljust(251, b"\0")
    return common.MAVLink_file_transfer_protocol_message(0, 1, 1, list(payload))


def exchange(server: GroundStationServer, msg: common.MAVLink_message) -> list:
    gcs = common.MAVLink(None, srcSystem=255, srcComponent=190)
    (decoded,) = common.MAVLink(None).parse_buffer(bytes(msg.pack(gcs)))
    out = []
    for reply in server.handle(decoded, 0.0):
        fc = common.MAVLink(None, srcSystem=1, srcComponent=1)
        out += common.MAVLink(None).parse_buffer(bytes(reply.pack(fc)))
    return out


def test_open_of_the_parameter_file_is_refused_at_once() -> None:
    server = GroundStationServer(TrackerParams(), TRACKER_PARAMETERS)
    (reply,) = exchange(server, ftp(OPEN_FILE_RO, seq=41, data=b"@PARAM/param.pck"))
    assert reply.get_type() == "FILE_TRANSFER_PROTOCOL"
    assert (reply.target_network, reply.target_system, reply.target_component) == (0, 255, 190)
    seq, session, opcode, size, req_opcode, burst, _, offset = HEADER.unpack_from(
        bytes(reply.payload)
    )
    assert (seq, session, opcode, size, req_opcode, burst, offset) == (42, 3, 129, 1, 4, 0, 0)
    assert reply.payload[HEADER.size] == 7  # UnknownCommand
    assert server.counters["ftp_refused"] == 1


def test_sequence_wraps_and_every_request_opcode_is_answered() -> None:
    server = GroundStationServer(TrackerParams(), TRACKER_PARAMETERS)
    (reply,) = exchange(server, ftp(TERMINATE_SESSION, seq=0xFFFF))
    assert HEADER.unpack_from(bytes(reply.payload))[:5] == (0, 3, 129, 1, TERMINATE_SESSION)


def test_ack_and_nak_are_replies_and_get_no_answer() -> None:
    server = GroundStationServer(TrackerParams(), TRACKER_PARAMETERS)
    assert exchange(server, ftp(128, seq=5)) == []
    assert exchange(server, ftp(129, seq=6)) == []
    assert server.counters["ftp_refused"] == 0
    assert "ftp_refused" in COUNTER_KEYS


def test_a_request_for_another_system_is_ignored() -> None:
    server = GroundStationServer(TrackerParams(), TRACKER_PARAMETERS)
    msg = ftp(OPEN_FILE_RO, seq=1)
    msg.target_system = 7
    assert exchange(server, msg) == []
    assert server.counters["wrong_target_system"] == 1
