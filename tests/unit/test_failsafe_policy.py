"""runtime.failsafe: the [failsafe] table, the link watch, and the failsafe commands."""

from __future__ import annotations

import math

import pytest

from base import quat
from base.errors import ConfigError
from base.vec3 import norm
from plant.dynamics import pack, unpack
from plant.integrate import propagate
from plant.params import VehicleParams
from runtime.config import build
from runtime.failsafe import (
    FailsafeParams,
    LinkChange,
    LinkWatch,
    brake_hover,
    open_loop_hover,
)

VEHICLE = VehicleParams()
M, G, J = VEHICLE.mass_kg, VEHICLE.gravity_m_s2, VEHICLE.inertia_kg_m2
STILL = (0.0, 0.0, 0.0)


# --- configuration ---------------------------------------------------------------------------


def test_defaults_and_round_trip_through_the_run_config() -> None:
    c = build({})
    assert c.failsafe == FailsafeParams(0.1, 0.25, 30.0, 1.0)
    assert c.to_dict()["failsafe"] == {
        "hold_s": 0.1,
        "failsafe_s": 0.25,
        "give_up_s": 30.0,
        "min_thrust_accel_m_s2": 1.0,
    }
    again = build({"failsafe": {"hold_s": 0.05, "failsafe_s": 0.5, "give_up_s": 5}})
    assert (again.failsafe.hold_s, again.failsafe.failsafe_s, again.failsafe.give_up_s) == (
        0.05,
        0.5,
        5.0,
    )


@pytest.mark.parametrize(
    ("table", "parameter", "fragment"),
    [
        ({"hold_s": 0.0}, "failsafe.hold_s", "(0, 10] s"),
        ({"hold_s": 11.0}, "failsafe.hold_s", "(0, 10] s"),
        ({"failsafe_s": -1.0}, "failsafe.failsafe_s", "(0, 60] s"),
        ({"failsafe_s": math.inf}, "failsafe.failsafe_s", "finite number"),
        ({"give_up_s": 0.2}, "failsafe.give_up_s", "(0.25, 86400] s (longer than"),
        ({"give_up_s": "long"}, "failsafe.give_up_s", "finite number"),
        ({"min_thrust_accel_m_s2": 0.0}, "failsafe.min_thrust_accel_m_s2", "(0, inf)"),
        ({"min_thrust_accel_m_s2": 5.0}, "failsafe.min_thrust_accel_m_s2", "(0, 1.31) m/s^2"),
        ({"hold": 0.1}, "failsafe.hold", "failsafe"),
    ],
)
def test_bad_values_are_refused_naming_the_parameter_and_range(
    table: dict, parameter: str, fragment: str
) -> None:
    with pytest.raises(ConfigError) as info:
        build({"failsafe": table})
    assert info.value.parameter == parameter
    assert fragment in str(info.value)


def test_the_margin_must_be_below_the_bound_assumption_2_guarantees() -> None:
    """g - K - a_up - max|pd''_z|: 9.81 - 5 - 3.5 - 0 = 1.31 for hover with the estimator's
    upward bound (tracking.estimator); without an estimator 4.81; a smaller K or
    bound leaves more room."""
    build({"scenario": "hover", "failsafe": {"min_thrust_accel_m_s2": 1.3}})
    with pytest.raises(ConfigError, match="min_thrust_accel_m_s2"):
        build({"scenario": "hover", "failsafe": {"min_thrust_accel_m_s2": 1.32}})
    plain = {"estimator": "none"}
    build({"scenario": "hover", "tracker": plain, "failsafe": {"min_thrust_accel_m_s2": 4.8}})
    with pytest.raises(ConfigError, match="min_thrust_accel_m_s2"):
        build({"scenario": "hover", "tracker": plain, "failsafe": {"min_thrust_accel_m_s2": 4.82}})
    lower = {"K": 4.0, "estimator_max_lift_m_s2": 1.0}
    build({"scenario": "hover", "tracker": lower, "failsafe": {"min_thrust_accel_m_s2": 4.8}})


# --- link watch --------------------------------------------------------------------------------


def test_a_peer_that_never_talked_is_not_lost() -> None:
    w = LinkWatch(0.25)
    w, change = w.tick(1000.0)
    assert change is None and not w.lost and w.silent_s(1000.0) == math.inf


def test_lost_once_after_the_timeout_then_recovered_with_the_outage() -> None:
    w, _ = LinkWatch(0.25).received(10.0)
    w, change = w.tick(10.25)
    assert change is None and not w.due(10.25)  # exactly the timeout: not yet
    assert w.due(10.2501)
    w, change = w.tick(10.2501)
    assert change == LinkChange("lost", pytest.approx(0.2501)) and w.lost and w.losses == 1
    w, again = w.tick(12.0)
    assert again is None  # one report per outage
    w, change = w.received(13.5)
    assert change is not None and change.kind == "recovered"
    assert change.silent_s == pytest.approx(3.5) and not w.lost
    w, change = w.received(13.6)
    assert change is None
    w, change = w.tick(14.0)
    assert change is not None and change.kind == "lost" and w.losses == 2


def test_caught_up_takes_a_newer_reception_and_leaves_changes_to_received() -> None:
    w, _ = LinkWatch(0.25).received(10.0)
    assert w.caught_up(None) is w and w.caught_up(9.0) is w and w.caught_up(10.0) is w
    up = w.caught_up(10.2)
    assert up == w.received(10.2)[0] and not up.due(10.4)
    lost, _ = w.tick(11.0)
    assert lost.caught_up(11.5) is lost  # the recovery is received()'s to tell
    from dataclasses import replace

    done = replace(w, finished=True)
    assert done.caught_up(12.0) is done


def test_a_finished_peer_is_never_reported_lost() -> None:
    from dataclasses import replace

    w, _ = LinkWatch(0.1).received(0.0)
    w = replace(w, finished=True)
    w, change = w.tick(100.0)
    assert change is None and not w.lost


# --- failsafe commands -------------------------------------------------------------------------


def test_open_loop_hover_is_weight_and_no_torque() -> None:
    c = open_loop_hover(M, G)
    assert c.thrust_n == M * G and c.torque_b_nm == (0.0, 0.0, 0.0)


def test_level_and_still_is_exact_hover() -> None:
    c = brake_hover(STILL, quat.IDENTITY, (0.0, 0.0, 0.0), M, G, J)
    assert c.thrust_n == pytest.approx(M * G, rel=1e-15)
    assert norm(c.torque_b_nm) == 0.0


def test_tilt_and_rate_are_opposed_and_the_sign_of_q_does_not_matter() -> None:
    q = quat.from_axis_angle((1.0, 0.0, 0.0), math.radians(30.0))  # rolled right about body x
    c = brake_hover(STILL, q, STILL, M, G, J)
    assert c.torque_b_nm[0] < 0 and abs(c.torque_b_nm[1]) < 1e-12 and abs(c.torque_b_nm[2]) < 1e-12
    assert c.thrust_n == pytest.approx(M * G * math.cos(math.radians(30.0)))  # m a . R e3
    flipped = brake_hover(STILL, quat.negate(q), STILL, M, G, J)
    assert flipped == c  # q and -q are the same attitude
    spinning = brake_hover(STILL, quat.IDENTITY, (0.0, 0.0, 2.0), M, G, J)
    assert spinning.torque_b_nm[2] < 0  # yaw rate damped, yaw itself free
    sinking = brake_hover((0.0, 0.0, -1.0), quat.IDENTITY, STILL, M, G, J)
    assert sinking.thrust_n == pytest.approx(M * (G + 2.0))  # sink rate damped
    assert brake_hover((0.0, 0.0, 50.0), quat.IDENTITY, STILL, M, G, J).thrust_n == 0.0


def test_moving_it_tilts_back_to_brake_at_most_30_degrees() -> None:
    east = brake_hover((5.0, 0.0, 0.0), quat.IDENTITY, STILL, M, G, J)
    assert east.torque_b_nm[1] < 0 and abs(east.torque_b_nm[0]) < 1e-12  # body z toward -x
    at_limit = quat.from_axis_angle((0.0, 1.0, 0.0), -math.radians(30.0))
    braking = brake_hover((50.0, 0.0, 0.0), at_limit, STILL, M, G, J)
    assert norm(braking.torque_b_nm) < 1e-9  # already tilted as far as it may
    assert braking.thrust_n == pytest.approx(M * G / math.cos(math.radians(30.0)))


def test_upside_down_thrust_is_off_and_it_turns_over() -> None:
    inverted = quat.from_axis_angle((0.0, 1.0, 0.0), math.pi)
    c = brake_hover(STILL, inverted, STILL, M, G, J)
    assert c.thrust_n == 0.0 and norm(c.torque_b_nm) > 1.0  # turned over, not stuck


@pytest.mark.parametrize("tilt_deg", [60.0, 179.0])
def test_brake_hover_stops_and_levels_the_vehicle_on_the_model(tilt_deg: float) -> None:
    """Closed loop on eq. (2): from a steep tilt, a spin and 3.7 m/s, stopped and level in 5 s."""
    model = VEHICLE.model()
    q = quat.from_axis_angle((0.6, 0.8, 0.0), math.radians(tilt_deg))
    x = pack((0.0, 0.0, 10.0), (3.0, -2.0, -1.0), q, (1.0, -1.0, 3.0))
    for _ in range(1250):  # 5 s at 250 Hz, 4 physics steps each
        _, v, q_wb, omega_b = unpack(x)
        c = brake_hover(v, q_wb, omega_b, M, G, J)
        x = propagate(x, c.thrust_n, c.torque_b_nm, model, 0.001, 4)
    _, v, q_wb, omega_b = unpack(x)
    up = quat.rotate(q_wb, (0.0, 0.0, 1.0))
    assert math.degrees(math.acos(min(1.0, up[2]))) < 1.0
    assert norm(omega_b) < 0.05
    assert norm(v) < 0.1
