"""What the controller tells ground stations of its steps: one time stamp per step, window
peaks, the state's time while disarmed, and the jump texts again for a station that comes
late (the controller driven in-process over real loopback sockets)."""

from __future__ import annotations

import time

import pytest

from base.loop import VehicleState
from flightctl.app import Controller, ControllerOptions
from link import ids, messages
from link.codec import Codec
from link.pair import PairPorts
from link.udp import UdpEndpoint, free_base_port, wait_readable
from runtime.config import load


@pytest.fixture
def controller():
    config = load(None, scenario="paper", duration_s=1.0)
    ctl = Controller(config, ControllerOptions(ports=PairPorts.from_base(free_base_port())))
    try:
        yield ctl
    finally:
        ctl.link.close()
        ctl.gcs.close()


def _state(controller: Controller, k: int) -> VehicleState:
    i = controller.config.initial
    return VehicleState(p_w=(i.p_w[0] + 0.01 * k, *i.p_w[1:]), v_w=i.v_w, q_wb=i.q_wb,
                        omega_b=(0.1 * k, 0.0, 0.0))  # fmt: skip


def _named(controller: Controller) -> dict[str, tuple[int, float]]:
    batch = controller._telemetry(ids.NAMED_VALUE_FLOAT_ID, time.monotonic())
    return {m.name: (m.time_boot_ms, m.value) for m in batch}


def test_each_batch_is_stamped_with_its_step_and_carries_the_window_peaks(controller) -> None:
    controller.armed = True
    errors = []
    for k in range(1, 11):  # 4 ms steps; the state's rate error grows, then shrinks
        controller.control(4000 * k, _state(controller, k if k < 6 else 12 - k))
        errors.append(controller.last_diag.omega_error_rad_s)
    named = _named(controller)
    assert {ms for ms, _ in named.values()} == {40}  # the step's time [ms], not the wall's
    assert named["w_peak"][1] == pytest.approx(max(errors), rel=1e-6)
    assert named["w_err"][1] == pytest.approx(errors[-1], rel=1e-6)
    assert max(errors) > errors[-1]  # a peak a sample of the last step would miss
    position = controller._telemetry(ids.LOCAL_POSITION_NED_ID, time.monotonic())
    target = controller._telemetry(ids.POSITION_TARGET_LOCAL_NED_ID, time.monotonic())
    assert position.time_boot_ms == target.time_boot_ms == 40
    controller.control(44_000, _state(controller, 1))  # the next window starts afresh
    assert _named(controller)["w_peak"][1] == pytest.approx(
        controller.last_diag.omega_error_rad_s, rel=1e-6
    )


def test_disarmed_the_time_goes_on_and_the_step_stays_where_it_was(controller) -> None:
    controller.armed = True
    controller.control(4000, _state(controller, 1))
    controller.armed = False
    controller.control(1_000_000, _state(controller, 2))  # the tracker does not run
    named = _named(controller)
    assert named["t"][1] == pytest.approx(1.0)  # the state's time
    assert named["pos_err"][0] == 4  # the last step's, stamped with its own time
    position = controller._telemetry(ids.LOCAL_POSITION_NED_ID, time.monotonic())
    assert position.time_boot_ms == 1000


def test_a_step_telemetry_turn_sends_the_steps_position_and_late_stations_get_the_jumps(
    controller,
) -> None:
    controller.armed = True
    controller.control(4000, _state(controller, 1))
    controller._jump_texts.append("jump at t=0.004s: h +1 -> -1")
    station = UdpEndpoint()
    try:
        station.send(Codec(255, 190).pack(messages.gcs_heartbeat()), controller.gcs.address)
        got: list = []
        deadline = time.monotonic() + 5
        rx = Codec(255, 190)
        while time.monotonic() < deadline and not any(
            m.get_type() == "NAMED_VALUE_FLOAT" for m in got
        ):
            wait_readable([controller.gcs], 0.01)
            controller._serve_gcs(time.monotonic())
            for data, _ in station.receive():
                got += rx.parse(data)
        texts = [m.text for m in got if m.get_type() == "STATUSTEXT"]
        assert "jump at t=0.004s: h +1 -> -1" + messages.REPLAYED in texts
        kinds = [m.get_type() for m in got]
        first_named = kinds.index("NAMED_VALUE_FLOAT")
        assert "LOCAL_POSITION_NED" in kinds[:first_named]
        stamps = {m.time_boot_ms for m in got if m.get_type() in ("LOCAL_POSITION_NED",
                                                                 "NAMED_VALUE_FLOAT")}  # fmt: skip
        assert stamps == {4}
    finally:
        station.close()


def test_arming_is_told_at_once_not_at_the_next_1_hz_heartbeat(controller) -> None:
    controller._last_state_s = time.monotonic()  # a vehicle state just came
    now = 100.0
    controller.server.due(now)  # every periodic message has just gone out
    assert ids.HEARTBEAT_ID not in controller.server.due(now + 0.01)
    assert controller._on_arm(True) == (True, "")
    assert ids.HEARTBEAT_ID in controller.server.due(now + 0.02)
    heartbeat = controller._telemetry(ids.HEARTBEAT_ID, time.monotonic())
    assert heartbeat.base_mode & ids.MAV_MODE_FLAG_SAFETY_ARMED
