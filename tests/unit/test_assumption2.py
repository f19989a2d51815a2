"""The run-time watch of Assumption 2: |F| of eq. (6) below the margin is a fault, not a crash."""

from __future__ import annotations

import math
import socket
import time
from collections.abc import Iterator
from dataclasses import replace

import pytest

from base import quat
from base.loop import ReferenceSample, VehicleState
from flightctl.app import Controller, ControllerOptions
from link import ids
from link.pair import PairPorts
from runtime.config import build
from runtime.failsafe import brake_hover
from tracking.assumption2 import desired_thrust_accel_m_s2, holds
from tracking.core import initial_memory, step

HOVER_REF = ReferenceSample((0.0, 0.0, 1.0), (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3)


def _free_ports(n: int) -> list[int]:
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
    for s in socks:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in socks]
    for s in socks:
        s.close()
    return ports


def test_the_norm_is_the_trackers_own_thrust_of_eq_6() -> None:
    """Same |F| as the tracker's T0 / m, on states near and far from the reference."""
    params = build({}).tracker
    for p, v in (((2.0, 0.0, 1.0), (0.0, 0.0, 0.0)), ((-3.0, 4.0, 9.0), (1.0, -2.0, 3.0))):
        state = VehicleState(p, v, quat.IDENTITY, (0.1, 0.0, -0.2))
        _, _, diag = step(state, HOVER_REF, initial_memory(1), params)
        f = desired_thrust_accel_m_s2(state, HOVER_REF, params.gains)
        assert f == pytest.approx(diag.T0_n / params.mass_kg, rel=1e-12)


def test_free_fall_reference_breaks_it_and_nan_never_holds() -> None:
    """pd'' = -g e3 with no error: F = u0 + g e3 + pd'' = 0, the thrust direction is undefined."""
    params = build({}).tracker
    falling = replace(HOVER_REF, a_w=(0.0, 0.0, -params.gravity_m_s2))
    state = VehicleState((0.0, 0.0, 1.0), (0.0,) * 3, quat.IDENTITY, (0.0,) * 3)
    f = desired_thrust_accel_m_s2(state, falling, params.gains)
    assert f == 0.0 and not holds(f, 1.0)
    assert not holds(math.nan, 1.0) and holds(9.81, 1.0)


@pytest.fixture
def controller() -> Iterator[Controller]:
    vehicle, ctl, gcs, out = _free_ports(4)
    config = build({"scenario": "hover", "failsafe": {"min_thrust_accel_m_s2": 1.0}})
    c = Controller(config, ControllerOptions(ports=PairPorts("127.0.0.1", vehicle, ctl, gcs, out)))
    c.armed = True
    try:
        yield c
    finally:
        c.link.close()
        c.gcs.close()


def test_a_ground_station_raising_k_trips_the_watch_and_the_tracker_restarts(
    controller: Controller,
) -> None:
    """K = 9.8 (HT_KSAT allows any K < g), the vehicle 10 m above, 0.3 m aside, climbing: u0_z ~ -K,
    so |F| falls far below the 1 m/s^2 margin (g - K = 0.01 at full saturation). The controller
    commands brake-and-hover instead of the tracker, reports once, and the tracker resumes with
    its memory when |F| is back."""
    c = controller
    events: list[tuple[str, str]] = []
    c._event = lambda event, detail: events.append((event, detail))  # type: ignore[method-assign]
    ref0 = c.config.reference.at(0.0)
    p_high = (ref0[0][0] + 0.3, ref0[0][1], ref0[0][2] + 10.0)
    high = VehicleState(p_high, (0.0, 0.0, 5.0), quat.IDENTITY, (0.0,) * 3)
    c.control(0, high)  # the tracker runs with the loaded K = 5
    assert c.report.steps == 1 and c.memory is not None
    c._on_params(replace(c.params, K=9.8))
    for k in range(1, 4):
        c.control(4000 * k, high)
    assert c.report.assumption2_faults == 1 and c.report.assumption2_steps == 3
    assert c.report.steps == 1  # the tracker did not run
    p = c.params
    assert c.last_command == brake_hover(
        high.v_w, high.q_wb, high.omega_b, p.mass_kg, p.gravity_m_s2, p.inertia_kg_m2
    )
    memory = c.memory
    assert memory is not None and memory.q0_wb is not None  # kept, not reset
    c.vehicle_watch, _ = c.vehicle_watch.received(time.monotonic())  # states are arriving
    assert c.assumption2_fault and c.system_status() == ids.MAV_STATE_CRITICAL
    f = desired_thrust_accel_m_s2(high, HOVER_REF, p.gains)  # pd'' = 0 for hover
    assert f < 0.5
    faults = [d for e, d in events if e == "assumption2_fault"]
    assert len(faults) == 1 and f"|F| = {f:.4g} m/s^2 < 1" in faults[0]
    on_ref = VehicleState(ref0[0], ref0[1], quat.IDENTITY, (0.0,) * 3)
    c.control(16000, on_ref)
    assert not c.assumption2_fault and c.report.steps == 2
    assert c.system_status() == ids.MAV_STATE_ACTIVE
    assert c.memory is not None and c.memory.q0_wb != memory.q0_wb  # carried on to this state
    assert [e for e, _ in events].count("assumption2_cleared") == 1
