"""The vehicle's fused lockstep step equals the separate calls it replaces, bit for bit."""

from __future__ import annotations

import math
import random

import pytest

from base.loop import Command
from link import actuator_controls, bounds, odometry
from link.codec import Codec
from plant.actuators import ActuatorLimits, ActuatorModel, actuate, apply_limits, hover_rotors
from plant.disturbance import DisturbanceParams
from plant.dynamics import pack, unpack
from plant.hotstep import advance, step_constants
from plant.integrate import propagate
from runtime.config import build, load


def test_advance_is_decode_limits_propagate_and_wire_floats() -> None:
    rng = random.Random(20261214)
    vehicle = load(None, duration_s=1.0).vehicle
    model = vehicle.model()
    scale = actuator_controls.ActuatorScale(30.0, (0.8, 0.6, 0.4))
    sender, receiver = Codec(1, 191), Codec(1, 1)
    limited = ActuatorLimits(25.0, (0.3, 0.2, 0.1))
    unlimited = ActuatorLimits.from_params(vehicle)
    saturated = 0
    for i in range(200):
        q = [rng.gauss(0, 1) for _ in range(4)]
        n = math.sqrt(sum(c * c for c in q))
        x = pack(
            tuple(rng.uniform(-5, 5) for _ in range(3)),
            tuple(rng.uniform(-3, 3) for _ in range(3)),
            tuple(c / n for c in q),
            tuple(rng.uniform(-4, 4) for _ in range(3)),
        )
        command = Command(rng.uniform(-2, 35), tuple(rng.uniform(-0.5, 0.5) for _ in range(3)))
        frame = sender.pack(actuator_controls.actuator_controls(4000, command, True, True, scale))
        _, fields = receiver.parse_hot(frame)
        _, decoded, _, _ = actuator_controls.command_from_actuator_fields(fields, scale)
        _, controls, _, _ = actuator_controls.controls_from_actuator_fields(fields)
        limits = limited if i % 2 else unlimited
        thrust, torque, _ = apply_limits(
            decoded.thrust_n, decoded.torque_b_nm, limits.max_thrust_n, limits.max_torque_nm
        )
        saturated += thrust != decoded.thrust_n or torque != decoded.torque_b_nm
        substeps = 1 + i % 4
        expected_x = propagate(x, thrust, torque, model, 0.001, substeps)
        expected_f = odometry.state_to_wire_floats(*unpack(expected_x))
        act = ActuatorModel(limits, False, vehicle.quadx)
        constants = step_constants(model, scale, act, 0.001)
        rotors = hover_rotors(vehicle)
        got_x, got_rotors, got_f, _ = advance(x, rotors, controls, constants, substeps)
        assert got_x == expected_x  # == on floats: bit for bit (no NaN here)
        assert got_f == expected_f
        assert got_rotors == rotors  # ideal actuators: the rotors are not used
    assert saturated > 20, "the limits were not exercised"


def test_advance_with_a_quadx_is_decode_actuate_and_wire_floats() -> None:
    rng = random.Random(7)
    vehicle = build({"vehicle": {"preset": "iris"}}, duration_s=1.0).vehicle
    model = vehicle.model()
    act = ActuatorModel.from_params(vehicle)
    assert act.quadx
    scale = actuator_controls.ActuatorScale(30.0, (2.6, 2.6, 0.24))
    sender, receiver = Codec(1, 191), Codec(1, 1)
    constants = step_constants(model, scale, act, 0.001)
    rotors = hover_rotors(vehicle)
    for _ in range(50):
        x = pack((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0),
                 tuple(rng.uniform(-2, 2) for _ in range(3)))  # fmt: skip
        command = Command(rng.uniform(5, 32), tuple(rng.uniform(-3, 3) for _ in range(3)))
        _, fields = receiver.parse_hot(
            sender.pack(actuator_controls.actuator_controls(4000, command, True, True, scale))
        )
        _, decoded, _, _ = actuator_controls.command_from_actuator_fields(fields, scale)
        _, controls, _, _ = actuator_controls.controls_from_actuator_fields(fields)
        want = actuate(x, rotors, decoded.thrust_n, decoded.torque_b_nm, model, act, 0.001, 4)
        got_x, got_rotors, got_f, flags = advance(x, rotors, controls, constants, 4)
        assert (got_x, got_rotors, flags) == (want[0], want[1], want[4])
        assert got_f == odometry.state_to_wire_floats(*unpack(want[0]))
        rotors = got_rotors


@pytest.mark.parametrize("preset", [None, "iris"])
def test_advance_flies_the_disturbance_as_actuate_does(preset: str | None) -> None:
    """The disturbance rides in the step constants; ``step0`` is the physics step index."""
    rng = random.Random(11)
    vehicle = build({} if preset is None else {"vehicle": {"preset": preset}}).vehicle
    model, act = vehicle.model(), ActuatorModel.from_params(vehicle)
    d = DisturbanceParams((0.3, 0.0, -0.1), (0.0, 0.01, 0.0), 0.2, 0.003, 1.0, 4).vector()
    scale = actuator_controls.ActuatorScale(30.0, (2.6, 2.6, 0.24))
    constants = step_constants(model, scale, act, 0.001, d)
    x, rotors = (
        pack((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.1, 0.0, 0.0)),
        (hover_rotors(vehicle)),
    )
    for k in range(30):
        controls = (rng.uniform(0.3, 0.7), rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), 0.0)
        thrust, torque = actuator_controls.command_of_controls(controls, 30.0, (2.6, 2.6, 0.24))
        want = actuate(x, rotors, thrust, torque, model, act, 0.001, 4, 4 * k, d)
        got_x, got_rotors, got_f, flags = advance(x, rotors, controls, constants, 4, 4 * k)
        assert (got_x, got_rotors, flags) == (want[0], want[1], want[4])
        assert got_f == odometry.state_to_wire_floats(*unpack(want[0]))
        assert got_x != actuate(x, rotors, thrust, torque, model, act, 0.001, 4)[0]
        x, rotors = got_x, got_rotors


def test_the_flat_state_is_the_logged_state_record() -> None:
    """OffloadedWriter.log_state_x(x) writes log_state's record of the same state: the
    plant.dynamics layout lists VehicleState's fields in order."""
    from base.loop import VehicleState
    from logs import logsink

    x = pack((1.0, 2.0, 3.0), (4.0, 5.0, 6.0), (0.5, -0.5, 0.5, -0.5), (7.0, 8.0, 9.0))
    record = logsink._STATE_RECORD.pack(4000, 0, *x)
    assert record == logsink._pack_state(4000, 0, VehicleState(*unpack(x)))


def test_a_step_that_leaves_the_wire_ends_the_run_as_the_old_check_did() -> None:
    """Vehicle.lockstep_step: a state beyond what ODOMETRY carries is not sent; the run is
    reported diverged (exit code 4), the same verdict as odometry.state_fits_the_wire."""
    from base.loop import VehicleState
    from link.pair import PairPorts
    from link.udp import free_base_port
    from sitl.app import Vehicle, VehicleOptions

    config = load(None, duration_s=1.0)
    vehicle = Vehicle(config, VehicleOptions(ports=PairPorts.from_base(free_base_port())))
    try:
        hover = (0.5, 0.0, 0.0, 0.0)  # half of full-scale thrust: 2 m g / 2
        assert vehicle.lockstep_step(hover) is not None and not vehicle.report.diverged
        assert vehicle.endpoint.sent == 1 and vehicle.k == 1
        speed = bounds.MAX_SPEED_M_S - 1e-3  # fits now, not after one more period of falling
        vehicle.x = pack((0.0, 0.0, 0.0), (0.0, 0.0, -speed), (1.0, 0.0, 0.0, 0.0), (0.0,) * 3)
        before = VehicleState(*unpack(vehicle.x))
        assert odometry.state_fits_the_wire(before)
        assert vehicle.lockstep_step((0.0, 0.0, 0.0, 0.0)) is None
        assert vehicle.report.diverged and vehicle.endpoint.sent == 1  # nothing sent
        assert not odometry.state_fits_the_wire(VehicleState(*unpack(vehicle.x)))
    finally:
        vehicle.endpoint.close()
