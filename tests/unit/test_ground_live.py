"""Unit tests of :mod:`ground.live` and :mod:`logs.live`: what is republished, and garbage."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as ml

from ground.live import GROUND_TRACKER, GROUND_TRACKER_SCHEMA, GroundLive
from ground.telemetry import GroundState
from link import ids, messages
from logs import schemas
from logs.live import parse_address

pytest.importorskip("foxglove")


class Recorder:
    """Stands in for the server's channels: what would be sent, by topic."""

    def __init__(self, live: GroundLive) -> None:
        self.sent: list[tuple[str, int, dict]] = []
        real = live.server.publish

        def publish(topic: str, t_ns: int, message: dict) -> bool:
            ok = real(topic, t_ns, message)
            if ok:
                self.sent.append((topic, t_ns, message))
            return ok

        live.server.publish = publish  # type: ignore[method-assign]


def feed(state: GroundState, *msgs: object, now_s: float = 1.0) -> None:
    tx, rx = ml.MAVLink(None, srcSystem=1, srcComponent=1), ml.MAVLink(None)
    for msg in msgs:
        for parsed in rx.parse_buffer(msg.pack(tx)) or []:  # type: ignore[attr-defined]
            state.update(parsed, now_s)


def step(ms: int, pos_err: float) -> list[object]:
    values = {
        "p_n_m": 1.0 + pos_err, "p_e_m": 2.0, "p_d_m": -3.0,
        "pd_n_m": 1.0, "pd_e_m": 2.0, "pd_d_m": -3.0,
        "pos_err_m": pos_err, "w_err_rad_s": 0.5, "pos_peak_m": pos_err,
        "w_peak_rad_s": 3.0, "h": -1.0, "V2": 1.0, "thrust": 0.5,
    }  # fmt: skip
    return [
        ml.MAVLink_local_position_ned_message(ms, 1.0 + pos_err, 2.0, -3.0, 0, 0, 0),
        ml.MAVLink_attitude_quaternion_message(ms, 1.0, 0.0, 0.0, 0.0, 0, 0, 0, [0, 0, 0, 0]),
        ml.MAVLink_attitude_target_message(ms, 0, [1.0, 0, 0, 0], 0, 0, 0, 0.5),
        messages.named_value_float(ms, "t", ms / 1000),
        messages.step_array(ms * 1000, values),
    ]


def test_a_step_its_poses_and_texts_are_republished_once_in_the_papers_frames() -> None:
    live = GroundLive("127.0.0.1", 0)
    try:
        rec, state = Recorder(live), GroundState()
        feed(state, *step(1500, 0.25), *messages.statustext(6, "jump at t=0.000s: h +1 -> -1"))
        live.update(state, 7_000_000_000)
        live.update(state, 7_000_000_000)  # nothing new: nothing again
        topics = [t for t, _, _ in rec.sent]
        assert sorted(topics) == sorted(
            [schemas.VEHICLE_POSE, schemas.TRANSFORM, schemas.REFERENCE_POSE, GROUND_TRACKER,
             schemas.LOG]
        )  # fmt: skip
        by = {t: (t_ns, m) for t, t_ns, m in rec.sent}
        t_ns, tracker = by[GROUND_TRACKER]
        assert t_ns == 7_000_000_000 and tracker["t_s"] == 1.5  # received at; the step's time
        assert tracker["p_w_m"] == pytest.approx([2.0, 1.25, 3.0])  # ENU
        assert tracker["position_error_m"] == 0.25 and tracker["omega_error_peak_rad_s"] == 3.0
        assert schemas.validate(GROUND_TRACKER_SCHEMA, tracker) == []
        pose = by[schemas.VEHICLE_POSE][1]
        assert schemas.validate_message(schemas.VEHICLE_POSE, pose) == []
        assert by[schemas.LOG][1]["message"] == "jump at t=0.000s: h +1 -> -1"
    finally:
        live.close()


def test_garbage_from_a_spoofed_controller_is_dropped_not_raised() -> None:
    live = GroundLive("127.0.0.1", 0)
    try:
        rec, state = Recorder(live), GroundState()
        nan = math.nan
        feed(
            state,
            ml.MAVLink_local_position_ned_message(100, nan, math.inf, 0, 0, 0, 0),
            ml.MAVLink_attitude_quaternion_message(100, nan, 0, 0, 0, 0, 0, 0, [0, 0, 0, 0]),
        )
        live.update(state, 7_000_000_000)  # no exception
        assert rec.sent == [] and live.server.dropped == 2
    finally:
        live.close()


@pytest.mark.parametrize(
    ("text", "expected"),
    [("8766", ("127.0.0.1", 8766)), ("0.0.0.0:1", ("0.0.0.0", 1)), ("[::1]:5", ("::1", 5))],
)
def test_foxglove_addresses(text: str, expected: tuple[str, int]) -> None:
    assert parse_address(text) == expected


@pytest.mark.parametrize("text", ["", ":", "host:", "x:99999", "h:port"])
def test_bad_foxglove_addresses(text: str) -> None:
    with pytest.raises(ValueError):
        parse_address(text)


def test_a_heartbeat_alone_publishes_nothing() -> None:
    live = GroundLive("127.0.0.1", 0)
    try:
        rec, state = Recorder(live), GroundState()
        feed(state, messages.heartbeat(True, ids.MAV_STATE_ACTIVE, 0))
        live.update(state, 7_000_000_000)
        assert rec.sent == []
    finally:
        live.close()


def test_the_start_line_warns_beyond_loopback() -> None:
    from logs.live import LiveServer

    here = LiveServer("127.0.0.1", 0, topics={})
    try:
        assert here.notice("hytrack").startswith("hytrack: Foxglove live at ws://127.0.0.1:")
        assert "not loopback" not in here.notice("hytrack")
    finally:
        here.close()
    anywhere = LiveServer("0.0.0.0", 0, topics={})
    try:
        assert "0.0.0.0 is not loopback" in anywhere.notice("hytrack ground")
    finally:
        anywhere.close()
