"""The floor under the lockstep pair: two processes doing only each step's own work.

A vehicle and a controller process exchange ODOMETRY and HIL_ACTUATOR_CONTROLS over loopback
UDP in lockstep, both on CPU 0, with the pair's own codec and compiled steps
(:func:`sitl.model.hotstep.advance`, :func:`flightctl.tracker.flat.controller_step`) and nothing
else: no log, no ground stations, no link watch, no resends, blocking sockets. What the real
pair costs beyond this is the price of those features (and of Python around them); measured in
the same run as the pair, it is the baseline :mod:`bench_pair` reports the pair against.

    .venv/bin/python benchmarks/bare_pair.py     # prints us per control step
"""

from __future__ import annotations

import os
import socket
import sys
import time

from base.quat import IDENTITY
from flightctl.tracker import flat
from flightctl.tracker.core import NO_COMMANDS_IN_FLIGHT, hover_wrench
from flightctl.tracker.estimator import NO_ESTIMATE
from flightctl.tracker.gains import gains_vector
from link import actuator_controls, odometry
from link.codec import Codec
from link.pair import CONTROLLER_COMPID, CONTROLLER_SYSID, VEHICLE_COMPID, VEHICLE_SYSID
from runtime.config import RunConfig, load
from runtime.sim import warm_up
from sitl.model.actuators import ActuatorModel, hover_rotors
from sitl.model.dynamics import pack
from sitl.model.hotstep import advance, step_constants


def _controller(config: RunConfig, sock: socket.socket, vehicle: tuple, steps: int) -> None:
    codec = Codec(CONTROLLER_SYSID, CONTROLLER_COMPID, accept_from=(VEHICLE_SYSID, VEHICLE_COMPID))
    scale = actuator_controls.ActuatorScale.from_vehicle(config.vehicle)
    gains = gains_vector(config.tracker.gains)
    kind, coeffs = config.reference.kind, config.reference.coeffs()
    margin = config.failsafe.min_thrust_accel_m_s2
    q0, has_q0, h = IDENTITY, False, float(config.initial.h)
    motors, estimate = hover_wrench(config.tracker), NO_ESTIMATE
    for _ in range(steps + 1):
        frames = codec.parse_hot_frames(sock.recv(2048))
        assert frames is not None
        t_us, s = odometry.state_from_odometry_fields(frames[0][1])
        _, r, motors, estimate = flat.controller_step(
            s.p_w, s.v_w, s.q_wb, s.omega_b, kind, coeffs, t_us / 1e6, q0, has_q0, h, gains,
            margin, 0.0, NO_COMMANDS_IN_FLIGHT, motors, estimate,
        )  # fmt: skip
        memory = flat.memory_of(r, motors, estimate)
        q0, has_q0, h = memory.q0_wb, True, float(memory.h)
        command = flat.command_of(r)
        sock.sendto(codec.pack_actuator_controls(t_us, command, True, True, scale), vehicle)


def bare_pair_step_us(config: RunConfig, steps: int) -> float:
    """Wall time per control step [us] of the bare pair flying ``config`` for ``steps``."""
    warm_up(config)
    v_sock, c_sock = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
    for s in (v_sock, c_sock):
        s.bind(("127.0.0.1", 0))
    pid = os.fork()
    os.sched_setaffinity(0, {0})
    if pid == 0:
        try:
            _controller(config, c_sock, v_sock.getsockname(), steps)
        finally:
            os._exit(0)
    v = config.vehicle
    constants = step_constants(
        v.model(),
        actuator_controls.ActuatorScale.from_vehicle(v),
        ActuatorModel.from_params(v),
        v.physics_dt_s,
    )
    rotors = hover_rotors(v)
    codec = Codec(VEHICLE_SYSID, VEHICLE_COMPID, accept_from=(CONTROLLER_SYSID, CONTROLLER_COMPID))
    ic = config.initial
    x = pack(ic.p_w, ic.v_w, ic.q_wb, ic.omega_b)
    floats = odometry.state_to_wire_floats(ic.p_w, ic.v_w, ic.q_wb, ic.omega_b)
    controller = c_sock.getsockname()
    period_us = config.control_period_us
    start = time.perf_counter()
    for k in range(steps + 1):
        v_sock.sendto(codec.pack_odometry_floats(k * period_us, floats), controller)
        hot = codec.parse_hot(v_sock.recv(2048))
        assert hot is not None
        if k < steps:
            controls = actuator_controls.controls_from_actuator_fields(hot[1])[1]
            x, rotors, floats, _ = advance(x, rotors, controls, constants, config.substeps)
    wall = time.perf_counter() - start
    os.waitpid(pid, 0)
    os.sched_setaffinity(0, set(range(os.cpu_count() or 1)))
    return wall / steps * 1e6


if __name__ == "__main__":
    config = load(None, duration_s=20.0)
    step = bare_pair_step_us(config, config.n_steps)
    print(f"bare pair on CPU 0: {step:.1f} us per control step", file=sys.stdout)
