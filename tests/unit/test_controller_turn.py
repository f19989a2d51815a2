"""The controller's compiled lockstep turn is the Python path's turn: the same command bytes,
step record, memory and estimate, bit for bit; what it does not take, it leaves untouched."""

from __future__ import annotations

import math
import random

import numpy as np
from test_wire_fast import random_state

from base.loop import VehicleState
from link import actuator_controls, odometry
from link.codec import Codec
from link.pair import CONTROLLER_COMPID, CONTROLLER_SYSID, VEHICLE_COMPID, VEHICLE_SYSID
from runtime.config import build
from runtime.controller_turn import NOT_HOT, NOT_NEW, NOT_TRACKED, TAKEN, ControllerTurn
from tracking import flat
from tracking.core import NO_COMMANDS_IN_FLIGHT, hover_wrench
from tracking.estimator import estimate_array
from tracking.gains import gains_vector

VEHICLE, CONTROLLER = (VEHICLE_SYSID, VEHICLE_COMPID), (CONTROLLER_SYSID, CONTROLLER_COMPID)


def near(rng: random.Random, state: VehicleState, scale: float) -> VehicleState:
    """A state a little away from ``state`` (a flight's next sample, roughly)."""
    q = [c + rng.gauss(0, scale * 0.05) for c in state.q_wb]
    n = math.sqrt(sum(c * c for c in q))
    return VehicleState(
        tuple(c + rng.gauss(0, scale * 0.02) for c in state.p_w),  # type: ignore[arg-type]
        tuple(c + rng.gauss(0, scale * 0.05) for c in state.v_w),  # type: ignore[arg-type]
        tuple(c / n for c in q),  # type: ignore[arg-type]
        tuple(c + rng.gauss(0, scale * 0.2) for c in state.omega_b),  # type: ignore[arg-type]
    )


def python_turn(codec, frame, config, memory, estimate, estimate_next):  # type: ignore[no-untyped-def]
    """The controller's Python path for one lone state: decode, step, memory, encode."""
    ((_, fields),) = codec.parse_hot_frames(frame)
    t_us, s = odometry.state_from_odometry_fields(fields)
    q0, h, motors = memory
    _, record, motors_next = flat.controller_step_into(
        s.p_w, s.v_w, s.q_wb, s.omega_b, config.reference.kind, config.reference.coeffs(),
        t_us / 1e6, q0 if q0 is not None else (1.0, 0.0, 0.0, 0.0), q0 is not None, float(h),
        gains_vector(config.tracker.gains), config.failsafe.min_thrust_accel_m_s2, 0.0,
        NO_COMMANDS_IN_FLIGHT, motors, estimate, estimate_next,
    )  # fmt: skip
    scale = actuator_controls.ActuatorScale.from_vehicle(config.vehicle)
    packet = codec.pack_actuator_controls(t_us, flat.command_of(record), True, True, scale)
    after = flat.memory_of(record, motors_next)
    return packet, record, (after.q0_wb, after.h, motors_next)


def test_the_turn_is_the_python_path_bit_for_bit() -> None:
    rng = random.Random(20261224)
    for vehicle in ({}, {"preset": "iris"}):
        config = build({"vehicle": vehicle})
        scale = actuator_controls.ActuatorScale.from_vehicle(config.vehicle)
        turn = ControllerTurn(
            (config.reference.kind, config.reference.coeffs()),
            config.failsafe.min_thrust_accel_m_s2, scale.thrust_scale_n, scale.torque_scale_nm,
        )  # fmt: skip
        hover = hover_wrench(config.tracker)
        turn.set_memory(None, config.initial.h, hover)
        memory = (None, config.initial.h, hover)
        vehicle_codec = Codec(*VEHICLE)
        python_codec = Codec(*CONTROLLER, accept_from=VEHICLE)
        ic = config.initial
        state = VehicleState(ic.p_w, ic.v_w, ic.q_wb, ic.omega_b)
        est_py, est_py_next = estimate_array(), estimate_array()
        est, est_next = estimate_array(), estimate_array()
        vector = gains_vector(config.tracker.gains)
        jumps = 0
        for k in range(1, 400):
            state = near(rng, state, 1.0 if k % 50 == 0 else 0.1)
            frame = vehicle_codec.pack_odometry(k * 4000, state)
            turn.received[: len(frame)] = np.frombuffer(frame, np.uint8)
            seq = python_codec.mav.seq
            packet, record, memory = python_turn(
                python_codec, frame, config, memory, est_py, est_py_next
            )
            status, t_us, n = turn.run(
                len(frame), seq, (k - 1) * 4000 if k > 1 else -1, vector, est, est_next
            )
            assert (status, t_us) == (TAKEN, k * 4000)
            assert turn.out[:n].tobytes() == packet
            assert turn.record.tobytes() == np.array(record).tobytes()
            assert turn.memory_values() == memory
            assert est_next.tobytes() == est_py_next.tobytes()
            jumps += record[flat.JUMPED_AT] != 0.0
            est, est_next = est_next, est
            est_py, est_py_next = est_py_next, est_py
        assert jumps > 0, "the jump branch is exercised"


def test_what_the_turn_does_not_take_it_leaves_as_it_was() -> None:
    config = build({})
    scale = actuator_controls.ActuatorScale.from_vehicle(config.vehicle)
    reference = (config.reference.kind, config.reference.coeffs())
    turn = ControllerTurn(reference, 1.0, 30.0, scale.torque_scale_nm)
    turn.set_memory((1.0, 0.0, 0.0, 0.0), -1, (14.7, 0.0, 0.0, 0.0))
    ic = config.initial
    frame = Codec(*VEHICLE).pack_odometry(8000, VehicleState(ic.p_w, ic.v_w, ic.q_wb, ic.omega_b))
    est, est_next = estimate_array(), estimate_array()
    vector = gains_vector(config.tracker.gains)

    def run(data: bytes, last: int, margin: float = 1.0) -> int:
        turn.received[: len(data)] = np.frombuffer(data, np.uint8)
        turn.setup[1] = margin
        before = (turn.memory.copy(), turn.record.copy(), est_next.copy())
        status = turn.run(len(data), 0, last, vector, est, est_next)[0]
        if status != TAKEN:
            after = (turn.memory, turn.record, est_next)
            assert all(a.tobytes() == b.tobytes() for a, b in zip(before, after, strict=True))
        return status

    assert run(frame[:-2], -1) == NOT_HOT  # cut
    assert run(frame + frame, -1) == NOT_HOT  # two frames
    assert run(Codec(9, 9).pack_odometry(8000, random_state(random.Random(1))), -1) == NOT_HOT
    assert run(frame, 8000) == NOT_NEW  # resent
    assert run(frame, 12000) == NOT_NEW  # stale
    assert run(frame, -1, margin=1e9) == NOT_TRACKED  # Assumption 2 does not hold
    assert run(frame, 4000) == TAKEN
