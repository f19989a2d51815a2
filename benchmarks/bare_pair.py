"""The floors under the lockstep pair: a bare ping-pong, and the bare pair with the step's work.

* :func:`ping_pong_us`: two Python processes over loopback UDP, one ~200-byte datagram each way
  per round (an ODOMETRY frame is 309 bytes, a HIL_ACTUATOR_CONTROLS 93): the round trip of two
  interpreters and the kernel, with nothing computed. No pair can step faster than this.
* :func:`bare_pair_step_us`: a vehicle and a controller process exchanging ODOMETRY and
  HIL_ACTUATOR_CONTROLS, each side's step the pair's own compiled turn
  (:mod:`runtime.controller_turn`, :mod:`runtime.vehicle_turn`: the frame read, the step, the
  answer written) and nothing else: no log, no ground stations, no link watch, no resends.

Both wait as the pair does (poll for :data:`SPIN_S`, then sleep in ``select``, polling only
while it catches the answers: the lockstep loops' ``LOCKSTEP_SPIN_S`` and
:class:`link.udp.AdaptiveSpin`) and run where the scheduler puts them, as ``hytrack fly`` does by
default (``pin_cpu`` puts both processes on one CPU; they then sleep instead of polling, as the
pair does with ``--pin-cpu``). What the real pair costs beyond the bare pair is the price of its
features; beyond the ping-pong, the price of its work too. :mod:`bench_pair` measures all three
in the same run.

    .venv/bin/python benchmarks/bare_pair.py     # prints us per round trip and per control step
"""

from __future__ import annotations

import os
import select
import socket
import sys
import time
from collections.abc import Callable

from link import actuator_controls, odometry
from link.codec import Codec
from link.pair import VEHICLE_COMPID, VEHICLE_SYSID
from link.udp import AdaptiveSpin
from plant.actuators import ActuatorModel, hover_rotors
from plant.dynamics import pack, unpack
from plant.hotstep import step_constants
from runtime.config import RunConfig, load
from runtime.controller_turn import TAKEN, ControllerTurn
from runtime.sim import warm_up
from runtime.vehicle_turn import TAKEN as STEPPED
from runtime.vehicle_turn import VehicleTurn
from tracking.core import hover_wrench
from tracking.estimator import estimate_array
from tracking.gains import gains_vector

SPIN_S = 0.0003
"""Polling before sleeping [s], as the pair's lockstep loops (``LOCKSTEP_SPIN_S``)."""
PAYLOAD_BYTES = 200


def _receiver(sock: socket.socket, spin_s: float) -> Callable[[bytearray], int]:
    """``recv(buffer)``: the next datagram into ``buffer`` (its length), polling up to
    ``spin_s`` [s] before sleeping in ``select`` while polling pays, as the pair's lockstep
    loops do (:class:`link.udp.AdaptiveSpin`; ``spin_s = 0``: sleep at once)."""
    sock.setblocking(False)
    recv_into, clock = sock.recv_into, time.perf_counter
    policy = AdaptiveSpin(spin_s)

    def recv(buffer: bytearray) -> int:
        poll_s = policy.next_spin_s()
        end = clock() + poll_s
        while True:
            try:
                n = recv_into(buffer)
            except BlockingIOError:
                if clock() >= end:
                    select.select([sock], [], [])
                    n = recv_into(buffer)
                    if poll_s > 0.0:
                        policy.turn(False)
                    return n
                continue
            if poll_s > 0.0:
                policy.turn(True)
            return n

    return recv


def _pair_of_sockets() -> tuple[socket.socket, socket.socket]:
    a, b = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
    for s in (a, b):
        s.bind(("127.0.0.1", 0))
    return a, b


def _fork(child: Callable[[], None], pin_cpu: int | None) -> int:
    """Run ``child`` in a forked process; both on ``pin_cpu`` when given."""
    pid = os.fork()
    if pin_cpu is not None:
        os.sched_setaffinity(0, {pin_cpu})
    if pid == 0:
        try:
            child()
        finally:
            os._exit(0)
    return pid


def _join(pid: int, pin_cpu: int | None) -> None:
    os.waitpid(pid, 0)
    if pin_cpu is not None:
        os.sched_setaffinity(0, set(range(os.cpu_count() or 1)))


def ping_pong_us(rounds: int, *, pin_cpu: int | None = None, spin_s: float = SPIN_S) -> float:
    """Wall time per round trip [us] of one :data:`PAYLOAD_BYTES` datagram each way between
    two Python processes over loopback UDP, the median-free mean over ``rounds``."""
    a, b = _pair_of_sockets()
    spin = 0.0 if pin_cpu is not None else spin_s
    payload = bytes(range(256))[:PAYLOAD_BYTES]

    def echo() -> None:
        recv, buffer, back = _receiver(b, spin), bytearray(2048), a.getsockname()
        for _ in range(rounds):
            n = recv(buffer)
            b.sendto(memoryview(buffer)[:n], back)

    pid = _fork(echo, pin_cpu)
    recv, buffer, there = _receiver(a, spin), bytearray(2048), b.getsockname()
    start = time.perf_counter()
    for _ in range(rounds):
        a.sendto(payload, there)
        recv(buffer)
    wall = time.perf_counter() - start
    _join(pid, pin_cpu)
    a.close()
    b.close()
    return wall / rounds * 1e6


def _controller(
    config: RunConfig, sock: socket.socket, vehicle: tuple, steps: int, spin_s: float
) -> None:
    scale = actuator_controls.ActuatorScale.from_vehicle(config.vehicle)
    turn = ControllerTurn(
        (config.reference.kind, config.reference.coeffs()), config.failsafe.min_thrust_accel_m_s2,
        scale.thrust_scale_n, scale.torque_scale_nm,
    )  # fmt: skip
    turn.set_memory(None, config.initial.h, hover_wrench(config.tracker))
    gains = gains_vector(config.tracker.gains)
    estimate, estimate_next = estimate_array(), estimate_array()
    recv, last_t_us = _receiver(sock, spin_s), -1
    for seq in range(steps + 1):
        n = recv(turn.received)
        status, last_t_us, length = turn.run(
            n, seq % 256, last_t_us, gains, estimate, estimate_next
        )
        assert status == TAKEN
        sock.sendto(turn.out[:length].tobytes(), vehicle)
        estimate, estimate_next = estimate_next, estimate


def bare_pair_step_us(
    config: RunConfig, steps: int, *, pin_cpu: int | None = None, spin_s: float = SPIN_S
) -> float:
    """Wall time per control step [us] of the bare pair flying ``config`` for ``steps``."""
    warm_up(config)
    v_sock, c_sock = _pair_of_sockets()
    spin = 0.0 if pin_cpu is not None else spin_s
    pid = _fork(lambda: _controller(config, c_sock, v_sock.getsockname(), steps, spin), pin_cpu)
    v = config.vehicle
    constants = step_constants(
        v.model(),
        actuator_controls.ActuatorScale.from_vehicle(v),
        ActuatorModel.from_params(v),
        v.physics_dt_s,
    )
    period_us, substeps = config.control_period_us, config.substeps
    turn = VehicleTurn(constants, substeps, period_us)
    rotors = hover_rotors(v)
    ic = config.initial
    x = pack(ic.p_w, ic.v_w, ic.q_wb, ic.omega_b)
    codec = Codec(VEHICLE_SYSID, VEHICLE_COMPID)
    first = codec.pack_odometry_floats(0, odometry.state_to_wire_floats(*unpack(x)))
    controller = c_sock.getsockname()
    recv = _receiver(v_sock, spin)
    start = time.perf_counter()
    v_sock.sendto(first, controller)
    for k in range(steps + 1):
        n = recv(turn.received)
        if k < steps:
            status, length, x, rotors, _, _ = turn.run(n, (k + 1) % 256, k, x, rotors)
            assert status == STEPPED
            v_sock.sendto(turn.out[:length].tobytes(), controller)
    wall = time.perf_counter() - start
    _join(pid, pin_cpu)
    v_sock.close()
    c_sock.close()
    return wall / (steps + 1) * 1e6


if __name__ == "__main__":
    config = load(None, duration_s=20.0)
    print(f"bare ping-pong: {ping_pong_us(config.n_steps):.1f} us per round trip", file=sys.stdout)
    step = bare_pair_step_us(config, config.n_steps)
    print(f"bare pair: {step:.1f} us per control step", file=sys.stdout)
