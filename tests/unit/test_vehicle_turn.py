"""The vehicle's compiled lockstep turn is the Python path's turn: the same state, rotors and
ODOMETRY bytes, bit for bit; what it does not take, it leaves untouched."""

from __future__ import annotations

import random

import numpy as np

from base.loop import Command
from link import actuator_controls, odometry
from link.codec import Codec
from link.pair import CONTROLLER_COMPID, CONTROLLER_SYSID, VEHICLE_COMPID, VEHICLE_SYSID
from plant.actuators import ActuatorModel, hover_rotors
from plant.dynamics import pack, unpack
from plant.hotstep import advance, step_constants
from plant.noise import measured
from runtime.config import build
from runtime.vehicle_turn import NOT_ANSWER, NOT_FLYABLE, NOT_HOT, TAKEN, VehicleTurn

VEHICLE, CONTROLLER = (VEHICLE_SYSID, VEHICLE_COMPID), (CONTROLLER_SYSID, CONTROLLER_COMPID)


def setup(vehicle: dict, disturbance: dict | None = None, noise: dict | None = None):  # type: ignore[no-untyped-def]
    config = build({"vehicle": vehicle, "disturbance": disturbance or {}, "noise": noise or {}})
    v = config.vehicle
    scale = actuator_controls.ActuatorScale.from_vehicle(v)
    constants = step_constants(
        v.model(), scale, ActuatorModel.from_params(v), v.physics_dt_s,
        config.disturbance.vector(),
    )  # fmt: skip
    measured = None if config.noise.is_off else config.noise.vector()
    turn = VehicleTurn(constants, config.substeps, config.control_period_us, measured)
    return config, scale, constants, turn


def test_the_turn_is_the_python_path_bit_for_bit() -> None:
    rng = random.Random(20261224)
    noise = {"position_m": 0.01, "velocity_m_s": 0.02, "attitude_rad": 0.005, "seed": 3}
    for vehicle, disturbance, noisy in (
        ({}, None, None),
        ({"preset": "iris"}, {"gust_force_n": 0.3}, None),
        ({}, None, noise),
    ):
        config, scale, constants, turn = setup(vehicle, disturbance, noisy)
        controller, vehicle_codec = Codec(*CONTROLLER), Codec(*VEHICLE, accept_from=CONTROLLER)
        ic = config.initial
        x = pack(ic.p_w, ic.v_w, ic.q_wb, ic.omega_b)
        rotors = hover_rotors(config.vehicle)
        period, substeps = config.control_period_us, config.substeps
        for k in range(300):
            hover = config.vehicle.mass_kg * 9.81
            command = Command(
                hover * rng.uniform(0.5, 1.5), tuple(rng.gauss(0, 0.05) for _ in "xyz")
            )
            frame = controller.pack_actuator_controls(k * period, command, True, True, scale)
            # the Python path
            _, fields = vehicle_codec.parse_hot(frame)
            _, controls, _, _ = actuator_controls.controls_from_actuator_fields(fields)
            x_py, rotors_py, floats, flags_py = advance(
                x, rotors, controls, constants, substeps, k * substeps
            )
            if noisy is not None:  # the state as measured at the step the state is for
                floats = odometry.state_to_wire_floats(
                    *measured(*unpack(x_py), k + 1, config.noise.vector())
                )
            assert odometry.floats_fit_the_wire(floats)
            seq = vehicle_codec.mav.seq
            packet = vehicle_codec.pack_odometry_floats((k + 1) * period, floats)
            # the turn
            turn.received[: len(frame)] = np.frombuffer(frame, np.uint8)
            status, n, x_new, rotors_new, flags, sent = turn.run(len(frame), seq, k, x, rotors)
            assert status == TAKEN and sent == tuple(controls)
            assert (x_new, rotors_new, flags) == (x_py, rotors_py, flags_py)
            assert turn.out[:n].tobytes() == packet
            x, rotors = x_new, rotors_new


def test_what_the_turn_does_not_take_it_leaves_as_it_was() -> None:
    config, scale, _, turn = setup({})
    controller = Codec(*CONTROLLER)
    ic = config.initial
    x = pack(ic.p_w, ic.v_w, ic.q_wb, ic.omega_b)
    rotors = hover_rotors(config.vehicle)
    hover = Command(14.7, (0.0, 0.0, 0.0))

    def run(data: bytes, k: int = 1) -> int:
        turn.received[: len(data)] = np.frombuffer(data, np.uint8)
        out_before = turn.out.copy()
        status, _, x_new, rotors_new, _, _ = turn.run(len(data), 0, k, x, rotors)
        if status != TAKEN:
            assert (x_new, rotors_new) == (x, rotors)
            assert turn.out.tobytes() == out_before.tobytes()
        return status

    frame = controller.pack_actuator_controls(4000, hover, True, True, scale)
    assert run(frame[:-1]) == NOT_HOT
    assert run(frame + frame) == NOT_HOT
    assert run(Codec(5, 5).pack_actuator_controls(4000, hover, True, True, scale)) == NOT_HOT
    assert run(frame, k=2) == NOT_ANSWER  # an answer to another state
    disarmed = controller.pack_actuator_controls(4000, hover, False, True, scale)
    assert run(disarmed) == NOT_ANSWER
    blow_up = Command(1e6 * scale.thrust_scale_n, (0.0, 0.0, 0.0))  # a state beyond the wire's
    assert run(controller.pack_actuator_controls(4000, blow_up, True, True, scale)) == NOT_FLYABLE
    assert run(frame) == TAKEN
