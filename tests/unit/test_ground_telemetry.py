"""Unit tests of :mod:`ground.telemetry`: synthetic MAVLink messages in, each field out.

Messages are built with pymavlink's common dialect (through :mod:`link.messages` builders
where the controller uses them), packed by a sending endpoint that carries its sysid, compid
and sequence number, and parsed back, exactly as the monitor receives them.
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as ml

from base import quat
from base.frames import attitude_enu_flu_to_ned_frd
from base.loop import ReferenceSample, VehicleState
from ground.telemetry import (
    LINK_TIMEOUT_S,
    STATUSTEXT_KEPT,
    GroundState,
    LinkState,
    mav_result_name,
    mav_state_name,
    severity_name,
)
from link import ids, messages
from link.codec import Codec


class Sender:
    """One MAVLink endpoint: packs with its ids and sequence numbers, the ground parses."""

    def __init__(self, system_id: int = 1, component_id: int = 1) -> None:
        self.codec = Codec(system_id, component_id)
        self.rx = Codec(255, 190)

    def frames(self, msg: ml.MAVLink_message) -> list[ml.MAVLink_message]:
        parsed = self.rx.parse(self.codec.pack(msg))
        assert len(parsed) == 1
        return parsed

    def to(self, state: GroundState, now_s: float, *msgs: ml.MAVLink_message) -> None:
        for msg in msgs:
            for parsed in self.frames(msg):
                state.update(parsed, now_s)


def flying_state() -> VehicleState:
    q = quat.from_axis_angle((0.0, 0.0, 1.0), 0.3)
    return VehicleState(p_w=(1.0, 2.0, 3.0), v_w=(0.1, 0.2, 0.3), q_wb=q, omega_b=(0.1, 0, 0))


def test_heartbeat_gives_armed_mode_and_status() -> None:
    ground, ctl = GroundState(), Sender()
    assert ground.link(0.0) == LinkState.WAITING
    assert ground.armed is None and ground.heartbeat_age_s(0.0) is None
    ctl.to(ground, 1.0, messages.heartbeat(True, ids.MAV_STATE_ACTIVE, 7))
    assert ground.armed is True
    assert ground.custom_mode == 7
    assert ground.system_status == ids.MAV_STATE_ACTIVE
    assert mav_state_name(ground.system_status) == "ACTIVE"
    assert ground.link(1.5) == LinkState.UP
    assert ground.heartbeat_age_s(1.5) == pytest.approx(0.5)
    ctl.to(ground, 2.0, messages.heartbeat(False, ids.MAV_STATE_STANDBY, 0))
    assert ground.armed is False
    assert mav_state_name(ground.system_status) == "STANDBY"


def test_heartbeat_of_another_component_is_not_the_vehicle() -> None:
    ground = GroundState()
    Sender(1, ids.SIMULATOR_COMPONENT_ID).to(ground, 0.0, messages.vehicle_heartbeat())
    Sender(255, 190).to(ground, 0.0, messages.gcs_heartbeat())
    assert ground.link(0.1) == LinkState.WAITING
    assert ground.armed is None
    assert ground.counts["HEARTBEAT"] == 2  # counted in the rates all the same


def test_link_lost_after_timeout_and_recovered() -> None:
    ground, ctl = GroundState(), Sender()
    ctl.to(ground, 10.0, messages.heartbeat(True, ids.MAV_STATE_ACTIVE, 0))
    assert ground.link(10.0 + LINK_TIMEOUT_S - 0.01) == LinkState.UP
    assert ground.link(10.0 + LINK_TIMEOUT_S + 0.01) == LinkState.LOST
    assert ground.heartbeat_age_s(14.0) == pytest.approx(4.0)
    assert ground.link(20.0) == LinkState.LOST
    assert ground.link_losses == 1  # one transition, however often asked
    ctl.to(ground, 21.0, messages.heartbeat(True, ids.MAV_STATE_ACTIVE, 0))
    assert ground.link(21.0) == LinkState.UP
    assert ground.link(30.0) == LinkState.LOST
    assert ground.link_losses == 2


def test_sys_status_health() -> None:
    ground, ctl = GroundState(), Sender()
    ctl.to(ground, 0.0, messages.sys_status(healthy=True))
    assert ground.sensors_healthy is True
    ctl.to(ground, 0.1, messages.sys_status(healthy=False))
    assert ground.sensors_healthy is False


def test_position_attitude_reference_and_errors() -> None:
    ground, ctl = GroundState(), Sender()
    s = flying_state()
    ref = ReferenceSample(
        p_w=(1.0, 2.0, 2.0), v_w=(0.0, 0.0, 0.0), a_w=(0.0, 0.0, 0.0),
        jerk_w=(0.0, 0.0, 0.0), snap_w=(0.0, 0.0, 0.0),
    )  # fmt: skip
    ctl.to(
        ground,
        0.0,
        messages.local_position_ned(0, s),
        messages.attitude_quaternion(0, s),
        messages.position_target_local_ned(0, ref),
    )
    assert ground.p_ned == pytest.approx((2.0, 1.0, -3.0))  # NED = (north, east, down)
    assert ground.p_enu == pytest.approx((1.0, 2.0, 3.0))
    assert ground.v_ned == pytest.approx((0.2, 0.1, -0.3), abs=1e-6)
    assert ground.pd_enu == pytest.approx((1.0, 2.0, 2.0))
    assert ground.position_error_m == pytest.approx(1.0)  # computed until pos_err arrives
    assert ground.q_enu_flu == pytest.approx(s.q_wb, abs=1e-6)
    assert ground.q_ned_frd == pytest.approx(attitude_enu_flu_to_ned_frd(s.q_wb), abs=1e-6)
    roll, pitch, yaw = ground.euler_deg  # type: ignore[misc]
    # paper yaw 0.3 rad about up (from east toward north) = NED yaw 90 deg - 0.3 rad
    assert (roll, pitch) == pytest.approx((0.0, 0.0), abs=1e-4)
    assert yaw == pytest.approx(90.0 - math.degrees(0.3), abs=1e-4)
    assert ground.omega_frd == pytest.approx((0.1, 0.0, 0.0), abs=1e-6)

    ctl.to(ground, 0.1, messages.named_value_float(100, "pos_err", 0.75))
    assert ground.position_error_m == pytest.approx(0.75)  # the controller's own figure wins


def test_negated_quaternion_keeps_its_sign() -> None:
    ground, ctl = GroundState(), Sender()
    s = flying_state()
    flipped = VehicleState(s.p_w, s.v_w, quat.negate(s.q_wb), s.omega_b)
    ctl.to(ground, 0.0, messages.attitude_quaternion(0, flipped))
    assert ground.q_enu_flu == pytest.approx(quat.negate(s.q_wb), abs=1e-6)


def test_attitude_target_thrust_and_q0() -> None:
    ground, ctl = GroundState(), Sender()
    q0 = quat.from_axis_angle((1.0, 0.0, 0.0), 0.2)
    ctl.to(ground, 0.0, messages.attitude_target(0, q0, (0.0, 0.0, 0.0), 0.49))
    assert ground.thrust_normalized == pytest.approx(0.49)
    assert ground.q0_ned_frd == pytest.approx(attitude_enu_flu_to_ned_frd(q0), abs=1e-6)


def test_named_values_tracker_internals() -> None:
    ground, ctl = GroundState(), Sender()
    values = {"t": 4.25, "h": -1.0, "V2": 123.5, "jumps": 1.0, "pos_err": 0.5, "w_err": 0.125}
    ctl.to(ground, 0.0, *(messages.named_value_float(0, k, v) for k, v in values.items()))
    assert ground.t_s == pytest.approx(4.25)
    assert ground.h == -1
    v2 = ground.V2
    assert v2 == pytest.approx(123.5)
    assert ground.jumps == 1
    assert ground.position_error_m == pytest.approx(0.5)
    assert ground.w_err_rad_s == pytest.approx(0.125)
    assert ground.named["V2"] == pytest.approx(123.5)


def test_a_quadx_controllers_mixer_saturation_shares() -> None:
    ground, ctl = GroundState(), Sender()
    assert ground.saturation == {}  # ideal actuators: no mixer, nothing shown
    shares = dict(
        zip(messages.MIXER_SATURATION_NAMES, (0.5, 0.25, 0, 0, 0.75, 0.125, 0), strict=True)
    )
    ctl.to(ground, 0.0, *(messages.named_value_float(0, k, v) for k, v in shares.items()))
    assert ground.saturation == shares  # each a float32 on the wire: these are exact


def test_jump_statustext_gives_time_and_count() -> None:
    ground, ctl = GroundState(), Sender()
    ctl.to(ground, 0.0, *messages.statustext(6, "jump at t=0.000s: h +1 -> -1"))
    assert ground.jumps == 1
    assert ground.last_jump_t_s == 0.0
    ctl.to(ground, 0.1, messages.named_value_float(0, "jumps", 1.0))
    assert ground.jumps == 1
    ctl.to(ground, 5.0, *messages.statustext(6, "jump at t=4.812s: h -1 -> +1"))
    assert ground.last_jump_t_s == pytest.approx(4.812)
    assert ground.jumps == 2  # told by its text before the counter: counted once
    ctl.to(ground, 5.1, messages.named_value_float(0, "jumps", 2.0))
    assert ground.jumps == 2
    ctl.to(ground, 5.2, messages.named_value_float(0, "jumps", 3.0))  # a text lost
    assert ground.jumps == 3
    assert [t.severity for t in ground.status_texts] == [6, 6]
    assert severity_name(ground.status_texts[-1].severity) == "INFO"


def test_a_new_flight_counts_its_jumps_from_one() -> None:
    """A jump's time going back (or the controller's counter going down) is a new flight on
    the same ports: its jumps are counted from one, not on top of the last flight's."""
    ground, ctl = GroundState(), Sender()
    ctl.to(ground, 0.0, *messages.statustext(6, "jump at t=0.000s: h +1 -> -1"))
    ctl.to(ground, 1.0, *messages.statustext(6, "jump at t=64.520s: h -1 -> +1"))
    ctl.to(ground, 1.1, messages.named_value_float(0, "jumps", 2.0))
    assert ground.jumps == 2
    ctl.to(ground, 9.0, *messages.statustext(6, "jump at t=0.000s: h +1 -> -1"))
    assert ground.last_jump_t_s == 0.0 and ground.jumps == 2  # the old counter, until...
    ctl.to(ground, 9.1, messages.named_value_float(0, "jumps", 1.0))
    assert ground.jumps == 1
    ctl.to(ground, 12.0, *messages.statustext(6, "jump at t=3.000s: h -1 -> +1"))
    assert ground.jumps == 2


def test_statustexts_keep_the_last_ones_and_join_chunks() -> None:
    ground, ctl = GroundState(), Sender()
    for i in range(STATUSTEXT_KEPT + 3):
        ctl.to(ground, float(i), *messages.statustext(4, f"text {i}"))
    assert [t.text for t in ground.status_texts] == [
        f"text {i}" for i in range(3, STATUSTEXT_KEPT + 3)
    ]
    long_text = "fault: " + "x" * 93  # 100 characters: two full chunks and an empty one
    chunks = messages.statustext(3, long_text)
    assert len(chunks) == 3
    ctl.to(ground, 20.0, *chunks)
    assert ground.status_texts[-1].text == long_text
    assert ground.status_texts[-1].severity == 3
    assert severity_name(3) == "ERROR"


def test_command_ack_result() -> None:
    ground, ctl = GroundState(), Sender()
    ground.command_sent(ids.MAV_CMD_COMPONENT_ARM_DISARM, "arm", 1.0)
    assert ground.last_command is not None
    assert ground.last_command.describe(1.1) == "arm: waiting"
    assert ground.command_text(5.0) == "arm: no answer (sent with the link WAITING)"
    ctl.to(ground, 1.2, messages.command_ack(ids.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    assert ground.last_command.result == 1
    assert ground.last_command.describe(5.0) == "arm: TEMPORARILY_REJECTED"
    assert mav_result_name(ids.MAV_RESULT_ACCEPTED) == "ACCEPTED"


def test_rates_over_a_sliding_window() -> None:
    ground, ctl = GroundState(), Sender()
    for i in range(100):  # 50 Hz for 2 s
        ctl.to(ground, i * 0.02, messages.named_value_float(0, "t", i * 0.02))
    for i in range(2):  # 1 Hz
        ctl.to(ground, i * 1.0, messages.heartbeat(True, ids.MAV_STATE_ACTIVE, 0))
    rates = ground.rates_hz(1.99)
    assert rates["NAMED_VALUE_FLOAT"] == pytest.approx(50.0)
    assert rates["HEARTBEAT"] == pytest.approx(1.0)
    assert ground.rates_hz(3.0)["NAMED_VALUE_FLOAT"] == pytest.approx(24.5)  # half left
    assert ground.rates_hz(10.0) == {"NAMED_VALUE_FLOAT": 0.0, "HEARTBEAT": 0.0}


def test_loss_from_sequence_gaps_per_source() -> None:
    ground, ctl, other = GroundState(), Sender(), Sender(1, ids.SIMULATOR_COMPONENT_ID)
    msg = messages.named_value_float(0, "t", 0.0)
    for i in range(10):
        ctl.to(ground, i * 0.01, msg)
        other.to(ground, i * 0.01, msg)  # another source, its own sequence
    assert ground.lost == 0
    for _ in range(5):
        ctl.codec.pack(msg)  # five frames that never arrive
    ctl.to(ground, 0.2, msg)
    assert ground.lost == 5
    assert ground.sources[(1, 1)].lost == 5
    assert ground.sources[(1, ids.SIMULATOR_COMPONENT_ID)].lost == 0
    assert ground.received == 21
    assert ground.loss_fraction == pytest.approx(5 / 26)


def test_loss_counts_gaps_across_the_sequence_wrap() -> None:
    ground, ctl = GroundState(), Sender()
    msg = messages.named_value_float(0, "t", 0.0)
    ctl.codec.mav.seq = 250
    ctl.to(ground, 0.0, msg)  # seq 250
    ctl.codec.mav.seq = 3
    ctl.to(ground, 0.01, msg)  # 251..255, 0..2 missing
    assert ground.lost == 8


def test_restarted_sender_is_not_loss() -> None:
    ground, ctl = GroundState(), Sender()
    msg = messages.named_value_float(0, "t", 0.0)
    ctl.codec.mav.seq = 100
    ctl.to(ground, 0.0, msg)
    restarted = Sender()  # sequence from 0 again, after a silence longer than the timeout
    restarted.to(ground, 0.0 + LINK_TIMEOUT_S + 1.0, msg)
    assert ground.lost == 0


def test_a_parameter_write_is_answered_by_its_echo() -> None:
    ground, ctl = GroundState(), Sender()
    ground.param_sent("HT_KP", 1.1, 1.0)  # 1.1 is not a float32: the echo is its rounding
    echo = ml.MAVLink_param_value_message(b"HT_KP", 1.1, ml.MAV_PARAM_TYPE_REAL32, 9, 0)
    ctl.to(ground, 1.2, echo)
    assert ground.command_text(1.3) == "HT_KP = 1.1: ACCEPTED"
    assert ground.params["HT_KP"] == pytest.approx(1.1, rel=1e-7)
    ground.param_sent("HT_KSAT", 1e6, 2.0)
    other = ml.MAVLink_param_value_message(b"HT_KP", 1.0, ml.MAV_PARAM_TYPE_REAL32, 9, 0)
    ctl.to(ground, 2.1, other)  # another parameter's value is no answer
    assert ground.command_text(2.2) == "HT_KSAT = 1e+06: waiting"
    kept = ml.MAVLink_param_value_message(b"HT_KSAT", 5.0, ml.MAV_PARAM_TYPE_REAL32, 9, 3)
    ctl.to(ground, 2.3, kept)
    assert ground.command_text(2.4) == "HT_KSAT = 1e+06: refused, stays 5"


def _signed_sender(key: bytes, link_id: int = 0) -> Sender:
    ctl = Sender()
    ctl.codec.sign_outgoing(key, link_id=link_id, timestamp=1000)
    return ctl


def test_signing_as_the_station_sees_it_and_why_commands_go_unanswered() -> None:
    from link import signing

    key, other = bytes(range(1, 33)), bytes(range(2, 34))
    heartbeat = messages.heartbeat(False, ids.MAV_STATE_STANDBY, 0)
    for sender, station_key, seen in (
        (Sender(), None, signing.UNSIGNED),
        (_signed_sender(key), None, signing.SIGNED),
        (_signed_sender(key), key, signing.VERIFIED),
        (_signed_sender(key), other, signing.OTHER_KEY),
    ):
        (frame,) = sender.frames(heartbeat)
        assert signing.frame_signing(frame, station_key) == seen

    def station(seen: str, signs: bool) -> GroundState:
        ground = GroundState(signs=signs)
        (frame,) = Sender().frames(heartbeat)
        ground.update(frame, 0.5, seen)
        ground.command_sent(ids.MAV_CMD_COMPONENT_ARM_DISARM, "arm", 1.0)
        return ground

    plain = station(signing.SIGNED, False)
    assert plain.command_text(1.1) == "arm: waiting"
    assert plain.command_text(5.0) == (
        "arm: refused, unsigned: the controller signs its link (MAVLink 2 signing) and refuses"
        " unsigned commands; start hytrack ground with --signing-key FILE"
    )
    assert "NO KEY" in plain.signing_text()
    wrong = station(signing.OTHER_KEY, True)
    assert wrong.command_text(5.0).startswith("arm: refused, bad signature: ")
    assert "ANOTHER KEY" in wrong.signing_text()
    good = station(signing.VERIFIED, True)
    assert good.signing_problem is None and good.command_text(5.0) == "arm: no answer"
    assert station(signing.UNSIGNED, False).signing_text() == "off"


def test_the_signing_clock_follows_the_wall_clock_and_never_goes_back() -> None:
    codec = Codec(254, 190)
    codec.keep_signing_clock(5000)  # no signing: nothing to move
    codec.sign_outgoing(bytes(range(1, 33)), link_id=3, timestamp=1000)
    rx = Codec(1, 1)

    def stamp() -> int:
        (frame,) = rx.parse(codec.pack(messages.gcs_heartbeat()))
        return int.from_bytes(bytes(frame.get_msgbuf())[-12:-6], "little")

    assert stamp() == 1000
    codec.keep_signing_clock(900)  # behind: kept
    assert stamp() == 1001
    codec.keep_signing_clock(50_000)
    assert stamp() == 50_000


def test_a_replayed_jump_text_is_dropped_where_the_original_arrived() -> None:
    ground, late, ctl = GroundState(), GroundState(), Sender()
    text = "jump at t=0.000s: h +1 -> -1"
    ctl.to(ground, 1.0, *messages.statustext(6, text))
    for station in (ground, late):
        ctl.to(station, 2.0, *messages.statustext(6, text + messages.REPLAYED))
    assert [t.text for t in ground.status_texts] == [text]
    assert [t.text for t in late.status_texts] == [text + messages.REPLAYED]
    assert late.last_jump_t_s == 0.0 and late.jumps == 1


def test_a_command_sent_without_a_controller_is_not_called_refused() -> None:
    from link import signing

    ground, ctl = GroundState(), Sender()
    (frame,) = ctl.frames(messages.heartbeat(True, ids.MAV_STATE_ACTIVE, 0))
    ground.update(frame, 1.0, signing.SIGNED)  # it signed, and this station has no key
    ctl.to(ground, 2.0, messages.heartbeat(False, ids.MAV_STATE_POWEROFF, 0))
    ground.command_sent(ids.MAV_CMD_COMPONENT_ARM_DISARM, "arm", 3.0)
    assert ground.command_text(9.0) == "arm: no answer (sent with the link ENDED)"
