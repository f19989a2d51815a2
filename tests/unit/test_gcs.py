"""The ground-station protocol logic of :mod:`link.gcs`, through real MAVLink 2 bytes.

Every request is packed by a ground-station encoder (sysid 255, compid 190) and decoded by the
vehicle's parser before :meth:`GroundStationServer.handle`; every reply is packed by the
vehicle's encoder (sysid 1, compid 1) and decoded by the ground station's parser, so the tests
see what a ground station would receive and prove that the replies serialize.
"""

from __future__ import annotations

import dataclasses
import math
import struct
from typing import Any

import pytest
from pymavlink.dialects.v20 import common

from link.gcs import (
    COUNTER_KEYS,
    DEFAULT_CAPABILITIES,
    GroundStationServer,
    encode_version,
    statustext,
)
from tracking.mavlink_params import PARAMS, TRACKER_PARAMETERS
from tracking.params import TrackerParams

GCS_SYS, GCS_COMP = 255, common.MAV_COMP_ID_MISSIONPLANNER
LOOP_DT_S = 0.004  # a 250 Hz controller loop


def f32(x: float) -> float:
    """``x`` rounded to float32, as PARAM_SET carries it."""
    return struct.unpack("<f", struct.pack("<f", x))[0]


class Link:
    """A ground station and a :class:`GroundStationServer` joined by MAVLink 2 bytes."""

    def __init__(self, server: GroundStationServer) -> None:
        self.server = server
        self.gcs_tx = common.MAVLink(None, srcSystem=GCS_SYS, srcComponent=GCS_COMP)
        self.gcs_rx = common.MAVLink(None)
        self.fc_tx = common.MAVLink(None, srcSystem=1, srcComponent=1)
        self.fc_rx = common.MAVLink(None)

    def send(self, msg: common.MAVLink_message, now_s: float = 0.0, **kw: Any) -> list[Any]:
        """Send ``msg`` from the ground station; the decoded replies it receives."""
        decoded = self.fc_rx.parse_buffer(bytes(msg.pack(self.gcs_tx)))
        assert decoded is not None and len(decoded) == 1
        assert decoded[0].get_srcSystem() == GCS_SYS
        replies = self.server.handle(decoded[0], now_s, **kw)
        out = []
        for reply in replies:
            got = self.gcs_rx.parse_buffer(bytes(reply.pack(self.fc_tx)))
            assert got is not None and len(got) == 1, reply
            assert got[0].get_type() == reply.get_type()
            assert (got[0].get_srcSystem(), got[0].get_srcComponent()) == (1, 1)
            out.append(got[0])
        return out


def types(replies: list[Any]) -> list[str]:
    return [m.get_type() for m in replies]


def text_of(replies: list[Any]) -> str:
    """The STATUSTEXT of ``replies`` reassembled from its chunks."""
    chunks = [m for m in replies if m.get_type() == "STATUSTEXT"]
    assert chunks
    assert len({m.id for m in chunks}) == 1
    assert [m.chunk_seq for m in chunks] == list(range(len(chunks)))
    return "".join(m.text for m in chunks)


def cmd_long(command: int, *params: float, target: tuple[int, int] = (1, 1)) -> Any:
    p = [*params, *([0.0] * (7 - len(params)))]
    return common.MAVLink_command_long_message(*target, command, 0, *p)


def cmd_int(command: int, *params: float) -> Any:
    p = [*params, *([0.0] * (4 - len(params)))]
    return common.MAVLink_command_int_message(1, 1, 0, command, 0, 0, *p, 0, 0, 0.0)


def param_set(name: str, value: float, target: tuple[int, int] = (1, 1)) -> Any:
    return common.MAVLink_param_set_message(
        *target, name.encode(), value, common.MAV_PARAM_TYPE_REAL32
    )


def param_read(name: str = "", index: int = -1) -> Any:
    return common.MAVLink_param_request_read_message(1, 1, name.encode(), index)


@pytest.fixture
def calls() -> dict[str, list[Any]]:
    return {"params": [], "arm": [], "request": []}


@pytest.fixture
def link(calls: dict[str, list[Any]]) -> Link:
    def on_params(p: TrackerParams) -> None:
        calls["params"].append(p)

    def on_arm(armed: bool) -> tuple[bool, str]:
        calls["arm"].append(armed)
        return True, ""

    def on_request(msg_id: int) -> bool:
        calls["request"].append(msg_id)
        return msg_id == common.MAVLINK_MSG_ID_HOME_POSITION

    server = GroundStationServer(
        TrackerParams(),
        TRACKER_PARAMETERS,
        on_params=on_params,
        on_arm=on_arm,
        on_request_message=on_request,
        version="0.1.0",
    )
    return Link(server)


# -- parameters ---------------------------------------------------------------------------


def test_param_table_names_fit_the_wire_and_are_unique() -> None:
    names = [spec.name for spec in PARAMS]
    assert len(set(names)) == len(names)
    assert all(len(n) <= 16 and n == n.upper() for n in names)
    fields = {f.name for f in dataclasses.fields(TrackerParams)}
    assert {spec.field for spec in PARAMS} <= fields


def test_param_request_list_returns_every_param_with_consistent_index_and_count(
    link: Link,
) -> None:
    replies = link.send(common.MAVLink_param_request_list_message(1, 1))
    assert types(replies) == ["PARAM_VALUE"] * len(PARAMS) == ["PARAM_VALUE"] * 10
    assert {m.param_count for m in replies} == {10}
    assert sorted(m.param_index for m in replies) == list(range(10))
    assert {m.param_type for m in replies} == {common.MAV_PARAM_TYPE_REAL32}
    by_name = {m.param_id: m for m in replies}
    for m in replies:
        assert PARAMS[m.param_index].name == m.param_id
    expected = {
        "HT_KP": 1.0,
        "HT_KV": 2.0,
        "HT_B": 1.0,
        "HT_KSAT": 5.0,
        "HT_K": 2.0,
        "HT_GAMMA": 20.0,
        "HT_DELTA": 1.0,
        "HT_JUMP_RULE": 0.0,
        "HT_RATE_HZ": 250.0,
        "HT_COMP": 1.0,
    }
    assert {k: v.param_value for k, v in by_name.items()} == expected


def test_param_read_by_name_and_by_index(link: Link) -> None:
    (by_name,) = link.send(param_read("HT_DELTA"))
    assert (by_name.param_id, by_name.param_value, by_name.param_index) == ("HT_DELTA", 1.0, 6)
    (lower,) = link.send(param_read("ht_ksat"))
    assert (lower.param_id, lower.param_value) == ("HT_KSAT", 5.0)
    (by_index,) = link.send(param_read("ignored", 3))
    assert (by_index.param_id, by_index.param_value, by_index.param_count) == ("HT_KSAT", 5.0, 10)


def test_param_read_of_unknown_name_or_index_gets_param_error(link: Link) -> None:
    (err,) = link.send(param_read("HT_NOPE"))
    assert err.get_type() == "PARAM_ERROR"
    assert (err.param_id, err.error) == ("HT_NOPE", common.MAV_PARAM_ERROR_DOES_NOT_EXIST)
    assert (err.target_system, err.target_component) == (GCS_SYS, GCS_COMP)
    (err,) = link.send(param_read("", 10))
    assert (err.get_type(), err.param_index) == ("PARAM_ERROR", 10)
    assert link.server.counters["param_unknown"] == 2


def test_valid_set_updates_params_echoes_the_new_value_and_calls_back(
    link: Link, calls: dict[str, list[Any]]
) -> None:
    replies = link.send(param_set("HT_KP", 0.1))
    assert types(replies) == ["PARAM_VALUE"]
    (pv,) = replies
    assert (pv.param_id, pv.param_index, pv.param_count) == ("HT_KP", 0, 10)
    # The float32 sent, kept exactly: the echo packs to the bits the ground station wrote.
    assert link.server.params.kp == f32(0.1) != 0.1
    assert pv.param_value == f32(0.1)
    assert len(calls["params"]) == 1 and calls["params"][0] is link.server.params
    assert calls["params"][0].kp == f32(0.1)
    assert link.server.counters["param_set"] == 1
    # A retried set of the same value is answered again but does not call back again.
    assert types(link.send(param_set("HT_KP", 0.1))) == ["PARAM_VALUE"]
    assert len(calls["params"]) == 1


def test_gamma_is_a_scalar_times_identity_and_reads_as_mean_of_diagonal(link: Link) -> None:
    (pv,) = link.send(param_set("HT_GAMMA", 10.0))
    assert pv.param_value == 10.0
    assert link.server.params.Gamma == ((10.0, 0.0, 0.0), (0.0, 10.0, 0.0), (0.0, 0.0, 10.0))
    aniso = TrackerParams(Gamma=((10.0, 0.0, 0.0), (0.0, 20.0, 0.0), (0.0, 0.0, 60.0)))
    (pv,) = Link(GroundStationServer(aniso, TRACKER_PARAMETERS)).send(param_read("HT_GAMMA"))
    assert pv.param_value == 30.0


def test_compensation_is_coded_0_none_1_predictive(link: Link) -> None:
    """A ground station switches the sampled-data compensation in flight (A/B in one run)."""
    (pv,) = link.send(param_set("HT_COMP", 0.0))
    assert (pv.param_value, link.server.params.compensation) == (0.0, "none")
    assert link.server.params.gains.compensation == 0
    replies = link.send(param_set("HT_COMP", 2.0))
    assert "tracker.compensation" in text_of(replies)
    assert link.server.params.compensation == "none"
    (pv,) = link.send(param_set("HT_COMP", 1.0))
    assert link.server.params.compensation == "predictive"


def test_jump_rule_is_coded_0_paper_1_measured(link: Link) -> None:
    (pv,) = link.send(param_set("HT_JUMP_RULE", 1.0))
    assert (pv.param_value, link.server.params.jump_rule) == (1.0, "measured")
    replies = link.send(param_set("HT_JUMP_RULE", 0.5))
    assert types(replies)[0] == "PARAM_VALUE" and replies[0].param_value == 1.0
    assert "tracker.jump_rule" in text_of(replies)
    assert link.server.params.jump_rule == "measured"


def test_invalid_set_is_refused_with_old_value_and_statustext(
    link: Link, calls: dict[str, list[Any]]
) -> None:
    before = link.server.params
    assert 4 * before.k == 8.0
    replies = link.send(param_set("HT_DELTA", 100.0))
    assert types(replies)[0] == "PARAM_VALUE"
    assert set(types(replies)[1:]) == {"STATUSTEXT"}
    assert (replies[0].param_id, replies[0].param_value, replies[0].param_index) == (
        "HT_DELTA",
        1.0,
        6,
    )
    text = text_of(replies)
    assert "HT_DELTA" in text and "tracker.delta" in text and "(0, 8)" in text
    assert all(m.severity == common.MAV_SEVERITY_WARNING for m in replies[1:])
    assert link.server.params is before
    assert calls["params"] == []
    assert link.server.counters["param_refused"] == 1


def test_coupled_ranges_are_checked_against_the_other_params(link: Link) -> None:
    replies = link.send(param_set("HT_KV", 0.5))  # b = 1 must stay < kv
    assert replies[0].param_value == 2.0 and "tracker.b" in text_of(replies)
    assert link.server.params.kv == 2.0


@pytest.mark.parametrize("value", [math.nan, math.inf, -1.0, 0.0])
def test_nonpositive_or_nonfinite_gains_are_refused(link: Link, value: float) -> None:
    replies = link.send(param_set("HT_KSAT", value))
    assert replies[0].param_value == 5.0
    assert "tracker.K" in text_of(replies)
    assert link.server.params.K == 5.0


def test_rate_is_read_only(link: Link, calls: dict[str, list[Any]]) -> None:
    replies = link.send(param_set("HT_RATE_HZ", 500.0))
    assert replies[0].param_value == 250.0
    assert "read-only" in text_of(replies)
    assert link.server.params.rate_hz == 250.0 and calls["params"] == []


def test_set_of_unknown_param_gets_param_error_and_statustext(link: Link) -> None:
    replies = link.send(param_set("HT_NOPE", 1.0))
    assert types(replies) == ["PARAM_ERROR", "STATUSTEXT"]
    assert "HT_NOPE" in text_of(replies)


# -- commands -----------------------------------------------------------------------------


def test_arm_and_disarm_are_acked_accepted(link: Link, calls: dict[str, list[Any]]) -> None:
    (ack,) = link.send(cmd_long(common.MAV_CMD_COMPONENT_ARM_DISARM, 1.0))
    assert ack.get_type() == "COMMAND_ACK"
    assert (ack.command, ack.result) == (400, common.MAV_RESULT_ACCEPTED)
    assert (ack.target_system, ack.target_component) == (GCS_SYS, GCS_COMP)
    (ack,) = link.send(cmd_long(common.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 21196.0))
    assert ack.result == common.MAV_RESULT_ACCEPTED
    (ack,) = link.send(cmd_int(common.MAV_CMD_COMPONENT_ARM_DISARM, 1.0))
    assert ack.result == common.MAV_RESULT_ACCEPTED
    assert calls["arm"] == [True, False, True]


def test_arm_refused_by_the_controller_is_rejected_with_its_reason() -> None:
    server = GroundStationServer(
        TrackerParams(), TRACKER_PARAMETERS, on_arm=lambda armed: (False, "no vehicle state")
    )
    replies = Link(server).send(cmd_long(common.MAV_CMD_COMPONENT_ARM_DISARM, 1.0))
    assert types(replies) == ["COMMAND_ACK", "STATUSTEXT"]
    assert replies[0].result == common.MAV_RESULT_TEMPORARILY_REJECTED
    assert text_of(replies) == "no vehicle state"
    assert server.counters["command_rejected"] == 1


def test_arm_with_bad_param1_is_denied_and_without_callback_unsupported(link: Link) -> None:
    (ack,) = link.send(cmd_long(common.MAV_CMD_COMPONENT_ARM_DISARM, 2.0))
    assert ack.result == common.MAV_RESULT_DENIED
    (ack,) = Link(GroundStationServer(TrackerParams(), TRACKER_PARAMETERS)).send(
        cmd_long(common.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    )
    assert ack.result == common.MAV_RESULT_UNSUPPORTED


@pytest.mark.parametrize(
    "request_msg",
    [
        cmd_long(common.MAV_CMD_REQUEST_MESSAGE, common.MAVLINK_MSG_ID_AUTOPILOT_VERSION),
        cmd_int(common.MAV_CMD_REQUEST_MESSAGE, common.MAVLINK_MSG_ID_AUTOPILOT_VERSION),
        cmd_long(common.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1.0),
    ],
)
def test_autopilot_version_on_request(link: Link, request_msg: Any) -> None:
    replies = link.send(request_msg)
    assert types(replies) == ["COMMAND_ACK", "AUTOPILOT_VERSION"]
    ack, av = replies
    assert (ack.command, ack.result) == (request_msg.command, common.MAV_RESULT_ACCEPTED)
    assert av.capabilities == DEFAULT_CAPABILITIES
    assert av.capabilities & common.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert av.capabilities & common.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    assert not av.capabilities & common.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    # 0.1.0, a release: (major, minor, patch, FIRMWARE_VERSION_TYPE_OFFICIAL) from MSB to LSB.
    assert av.flight_sw_version == 0x000100FF


@pytest.mark.parametrize(
    ("version", "encoded"),
    [
        ("0.1.0", 0x000100FF),
        ("1.2.3", 0x010203FF),
        ("2.0", 0x020000FF),
        ("1.4.0rc2", 0x010400C0),
        ("1.4.0b1", 0x01040080),
        ("1.4.0a1", 0x01040040),
        ("1.4.0.dev3", 0x01040000),
        ("1.4.0+local", 0x010400FF),
        ("nonsense", 0),
    ],
)
def test_encode_version(version: str, encoded: int) -> None:
    assert encode_version(version) == encoded


def test_request_message_for_other_ids_goes_to_the_hook_or_is_unsupported(
    link: Link, calls: dict[str, list[Any]]
) -> None:
    (ack,) = link.send(cmd_long(common.MAV_CMD_REQUEST_MESSAGE, 242))  # HOME_POSITION
    assert ack.result == common.MAV_RESULT_ACCEPTED
    (ack,) = link.send(cmd_long(common.MAV_CMD_REQUEST_MESSAGE, 300))
    assert ack.result == common.MAV_RESULT_UNSUPPORTED
    assert calls["request"] == [242, 300]
    (ack,) = link.send(cmd_long(common.MAV_CMD_REQUEST_MESSAGE, 1.5))
    assert ack.result == common.MAV_RESULT_DENIED


def test_request_message_for_a_telemetry_id_makes_it_due_once(link: Link) -> None:
    server = link.server
    off = common.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
    link.send(cmd_long(common.MAV_CMD_SET_MESSAGE_INTERVAL, off, -1.0))
    server.due(0.0)
    assert off not in server.due(0.5)
    (ack,) = link.send(cmd_long(common.MAV_CMD_REQUEST_MESSAGE, off))
    assert ack.result == common.MAV_RESULT_ACCEPTED
    assert off in server.due(0.501)
    assert off not in server.due(0.6)


def test_unknown_command_is_unsupported(link: Link) -> None:
    (ack,) = link.send(cmd_long(common.MAV_CMD_NAV_TAKEOFF, 0.0))
    assert (ack.command, ack.result) == (common.MAV_CMD_NAV_TAKEOFF, common.MAV_RESULT_UNSUPPORTED)
    (ack,) = link.send(cmd_int(common.MAV_CMD_DO_REPOSITION))
    assert ack.result == common.MAV_RESULT_UNSUPPORTED
    assert link.server.counters["command_unsupported"] == 2


# -- scheduler ----------------------------------------------------------------------------


def count_due(server: GroundStationServer, t0_s: float, t1_s: float) -> dict[int, int]:
    """How often each id is due over ``[t0, t1)`` at the 250 Hz loop (times k * dt)."""
    counts: dict[int, int] = {}
    for k in range(round(t0_s / LOOP_DT_S), round(t1_s / LOOP_DT_S)):
        for msg_id in server.due(k * LOOP_DT_S):
            counts[msg_id] = counts.get(msg_id, 0) + 1
    return counts


def test_default_rates() -> None:
    counts = count_due(GroundStationServer(TrackerParams(), TRACKER_PARAMETERS), 0.0, 10.0)
    hz = {msg_id: n / 10.0 for msg_id, n in counts.items()}
    assert hz == {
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


def test_fixed_loop_gives_evenly_spaced_emissions() -> None:
    server = GroundStationServer(
        TrackerParams(), TRACKER_PARAMETERS, rates_hz={common.MAVLINK_MSG_ID_ATTITUDE: 50.0}
    )
    ticks = [k for k in range(500) if server.due(k * LOOP_DT_S)]
    assert ticks == list(range(0, 500, 5))


def test_set_message_interval_changes_due(link: Link) -> None:
    server = link.server
    att = common.MAVLINK_MSG_ID_ATTITUDE
    assert count_due(server, 0.0, 1.0)[att] == 50
    (ack,) = link.send(cmd_long(common.MAV_CMD_SET_MESSAGE_INTERVAL, att, 100_000.0))
    assert ack.result == common.MAV_RESULT_ACCEPTED
    assert count_due(server, 1.0, 2.0)[att] == 10
    replies = link.send(cmd_long(common.MAV_CMD_GET_MESSAGE_INTERVAL, att))
    assert types(replies) == ["COMMAND_ACK", "MESSAGE_INTERVAL"]
    assert (replies[1].message_id, replies[1].interval_us) == (att, 100_000)
    (ack,) = link.send(cmd_int(common.MAV_CMD_SET_MESSAGE_INTERVAL, att, -1.0))
    assert ack.result == common.MAV_RESULT_ACCEPTED
    assert att not in count_due(server, 2.0, 3.0)
    assert server.interval_us(att) == -1
    link.send(cmd_long(common.MAV_CMD_SET_MESSAGE_INTERVAL, att, 0.0))  # back to default
    assert count_due(server, 3.0, 4.0)[att] == 50
    assert server.interval_us(att) == 20_000


def test_set_message_interval_refuses_unscheduled_ids_and_bad_intervals(link: Link) -> None:
    (ack,) = link.send(cmd_long(common.MAV_CMD_SET_MESSAGE_INTERVAL, 242, 1e6))
    assert ack.result == common.MAV_RESULT_DENIED
    (ack,) = link.send(cmd_long(common.MAV_CMD_SET_MESSAGE_INTERVAL, 30, -5.0))
    assert ack.result == common.MAV_RESULT_DENIED
    (_, interval) = link.send(cmd_long(common.MAV_CMD_REQUEST_MESSAGE, 244, 242))
    assert (interval.message_id, interval.interval_us) == (242, 0)  # not available


def test_no_burst_after_a_pause() -> None:
    server = GroundStationServer(TrackerParams(), TRACKER_PARAMETERS)
    count_due(server, 0.0, 1.0)
    after_pause = server.due(11.0)
    assert len(after_pause) == len(set(after_pause)) == 9
    assert server.due(11.0 + LOOP_DT_S) == []
    counts = count_due(server, 11.0 + 2 * LOOP_DT_S, 12.0)
    assert counts[common.MAVLINK_MSG_ID_ATTITUDE] == 49
    assert common.MAVLINK_MSG_ID_HEARTBEAT not in counts


# -- missions, timesync, identity ----------------------------------------------------------


@pytest.mark.parametrize(
    "mission_type", [common.MAV_MISSION_TYPE_MISSION, common.MAV_MISSION_TYPE_FENCE]
)
def test_mission_list_is_empty(link: Link, mission_type: int) -> None:
    (count,) = link.send(common.MAVLink_mission_request_list_message(1, 1, mission_type))
    assert count.get_type() == "MISSION_COUNT"
    assert (count.count, count.mission_type) == (0, mission_type)
    assert (count.target_system, count.target_component) == (GCS_SYS, GCS_COMP)


def test_mission_upload_is_unsupported(link: Link) -> None:
    (ack,) = link.send(common.MAVLink_mission_count_message(1, 1, 3, 0))
    assert (ack.get_type(), ack.type) == ("MISSION_ACK", common.MAV_MISSION_UNSUPPORTED)
    item = common.MAVLink_mission_item_int_message(1, 1, 0, 6, 16, 0, 1, 0, 0, 0, 0, 0, 0, 10, 0)
    (ack,) = link.send(item)
    assert ack.type == common.MAV_MISSION_UNSUPPORTED
    (ack,) = link.send(common.MAVLink_mission_count_message(1, 1, 0, 0))
    assert ack.type == common.MAV_MISSION_ACCEPTED  # an empty mission is what we have
    (ack,) = link.send(common.MAVLink_mission_clear_all_message(1, 1, 0))
    assert ack.type == common.MAV_MISSION_ACCEPTED
    assert link.server.counters["mission_refused"] == 2


def test_timesync_request_is_answered_and_replies_ignored(link: Link) -> None:
    (reply,) = link.send(common.MAVLink_timesync_message(0, 123_456_789), now_s=12.5)
    assert reply.get_type() == "TIMESYNC"
    assert (reply.tc1, reply.ts1) == (12_500_000_000, 123_456_789)
    (reply,) = link.send(common.MAVLink_timesync_message(0, 7), now_s=1.0, time_ns=42)
    assert reply.tc1 == 42
    assert link.send(common.MAVLink_timesync_message(5, 7)) == []
    assert link.server.counters["timesync_reply"] == 1


def test_messages_for_another_system_or_component_are_ignored_and_counted(
    link: Link, calls: dict[str, list[Any]]
) -> None:
    server = link.server
    assert link.send(param_set("HT_KP", 3.0, target=(2, 1))) == []
    assert link.send(cmd_long(common.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, target=(2, 1))) == []
    assert link.send(common.MAVLink_param_request_list_message(1, 154)) == []
    assert server.params.kp == 1.0 and calls == {"params": [], "arm": [], "request": []}
    assert server.counters["wrong_target_system"] == 2
    assert server.counters["wrong_target_component"] == 1
    # Broadcast (0, 0) is for us.
    (ack,) = link.send(cmd_long(common.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, target=(0, 0)))
    assert ack.result == common.MAV_RESULT_ACCEPTED


def test_other_instance_identity() -> None:
    link = Link(GroundStationServer(TrackerParams(), TRACKER_PARAMETERS, system_id=3))
    assert link.send(common.MAVLink_param_request_list_message(1, 1)) == []
    assert len(link.send(common.MAVLink_param_request_list_message(3, 1))) == len(PARAMS)


def test_gcs_heartbeat_is_noted_and_unhandled_types_counted(link: Link) -> None:
    hb = common.MAVLink_heartbeat_message(
        common.MAV_TYPE_GCS, common.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3
    )
    assert link.send(hb, now_s=4.0) == []
    assert link.server.last_gcs_heartbeat_s == 4.0
    assert link.send(common.MAVLink_system_time_message(0, 0)) == []
    assert link.server.counters["unhandled"] == 1
    assert set(link.server.counters) == set(COUNTER_KEYS)


# -- statustext ---------------------------------------------------------------------------


def test_long_statustext_is_chunked() -> None:
    encoder = common.MAVLink(None, srcSystem=1, srcComponent=1)
    short = statustext("x" * 50, common.MAV_SEVERITY_INFO, 9)
    assert [(m.id, m.chunk_seq) for m in short] == [(0, 0)]
    text = "".join(chr(ord("a") + i % 26) for i in range(120))
    chunks = statustext(text, common.MAV_SEVERITY_INFO, 9)
    decoded = [common.MAVLink(None).parse_char(bytes(m.pack(encoder))) for m in chunks]
    assert [(m.id, m.chunk_seq) for m in decoded] == [(9, 0), (9, 1), (9, 2)]
    assert "".join(m.text for m in decoded) == text
    exact = statustext("y" * 100, common.MAV_SEVERITY_INFO, 2)
    assert [m.text for m in exact] == ["y" * 50, "y" * 50, ""]  # NUL marks the last chunk
