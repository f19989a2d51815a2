"""What the controller tells ground stations of its steps: each step in one message with its
simulated time, window peaks, the state's time while disarmed, an arm told at once, and the
jump texts again for a station that comes late (the controller driven in-process over real
loopback sockets)."""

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


def _batch(controller: Controller) -> tuple[dict[str, float], int, dict[str, float]]:
    """The named values, and the step array's time [us] and values, of one batch."""
    batch = controller._telemetry(ids.NAMED_VALUE_FLOAT_ID, time.monotonic())
    steps = [found for m in batch if (found := messages.step_values(m)) is not None]
    assert len(steps) == 1
    named = {m.name: m.value for m in batch if m.get_type() == "NAMED_VALUE_FLOAT"}
    return named, *steps[0]


def test_each_batch_carries_its_step_in_one_message_and_the_window_peaks(controller) -> None:
    controller.armed = True
    errors = []
    for k in range(1, 11):  # 4 ms steps; the state's rate error grows, then shrinks
        controller.control(4000 * k, _state(controller, k if k < 6 else 12 - k))
        errors.append(controller.last_diag.omega_error_rad_s)
    named, t_us, step = _batch(controller)
    assert t_us == 40_000  # the step's simulated time
    assert step["w_peak_rad_s"] == pytest.approx(max(errors), rel=1e-6)
    assert named["w_peak"] == pytest.approx(max(errors), rel=1e-6)
    assert step["w_err_rad_s"] == pytest.approx(errors[-1], rel=1e-6)
    assert max(errors) > errors[-1]  # a peak a sample of the last step would miss
    p = [step[k] for k in ("p_n_m", "p_e_m", "p_d_m")]
    pd = [step[k] for k in ("pd_n_m", "pd_e_m", "pd_d_m")]
    gap = sum((a - b) ** 2 for a, b in zip(p, pd, strict=True)) ** 0.5
    assert gap == pytest.approx(step["pos_err_m"], abs=1e-6)  # one instant: they agree
    controller.control(44_000, _state(controller, 1))  # the next window starts afresh
    assert _batch(controller)[2]["w_peak_rad_s"] == pytest.approx(
        controller.last_diag.omega_error_rad_s, rel=1e-6
    )


def test_disarmed_the_time_goes_on_and_the_step_stays_where_it_was(controller) -> None:
    controller.armed = True
    controller.control(4000, _state(controller, 1))
    controller.armed = False
    controller.control(1_000_000, _state(controller, 2))  # the tracker does not run
    named, t_us, _ = _batch(controller)
    assert named["t"] == pytest.approx(1.0)  # the state's time
    assert t_us == 4000  # the last step's, with its own time


def test_a_station_heard_for_the_first_time_gets_the_jumps_again(controller) -> None:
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
            m.get_type() == "DEBUG_FLOAT_ARRAY" for m in got
        ):
            wait_readable([controller.gcs], 0.01)
            controller._serve_gcs(time.monotonic())
            for data, _ in station.receive():
                got += rx.parse(data)
        texts = [m.text for m in got if m.get_type() == "STATUSTEXT"]
        assert "jump at t=0.004s: h +1 -> -1" + messages.REPLAYED in texts
        (step,) = [messages.step_values(m) for m in got if m.get_type() == "DEBUG_FLOAT_ARRAY"]
        assert step is not None and step[0] == 4000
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
