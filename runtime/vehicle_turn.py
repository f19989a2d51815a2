"""The vehicle's lockstep turn as one compiled call: the command's datagram in, the next
state's datagram out.

Between "the answer to our state arrived" and "the next state left" the vehicle's work is on
the lockstep pair's critical path. From Python it was the codec's decoding of the command, the
fused step (:func:`plant.hotstep.advance`), the wire check and the codec's ODOMETRY encoding,
with the Python objects between them. :func:`vehicle_turn` does the same over preallocated
buffers (:class:`VehicleTurn`): reads the HIL_ACTUATOR_CONTROLS frame
(:func:`link.hotframes.read_actuator_controls`: the codec's checks and the vehicle's), takes it
only when it answers the state sent and is armed, advances one control period (the actuators,
eq. (2), the wire floats), checks that the wire carries the new state
(:func:`link.odometry.floats_fit_the_wire`) and writes its ODOMETRY frame.

Anything else (another message, a refused command, an answer to an older state, a disarmed
answer, a state the wire cannot carry) changes nothing and says so (:data:`NOT_HOT`,
:data:`NOT_ANSWER`, :data:`NOT_FLYABLE`): the vehicle's Python path handles the same datagram
as before (counted, held, or the divergence reported). The same bytes on the wire as that
path, bit for bit (tested), with or without ``[noise]`` (the measured state is sent then).
"""

from __future__ import annotations

import numpy as np

from base._jit import kernel
from link.bounds import MAX_POSITION_M, MAX_RATE_RAD_S, MAX_SPEED_M_S
from link.hotframes import (
    ACTUATOR_BYTES,
    buffer,
    odometry_payload_template,
    read_actuator_controls,
    write_odometry,
)
from link.odometry import state_to_wire_floats
from link.udp import MAX_DATAGRAM
from plant.dynamics import State, unpack
from plant.hotstep import advance
from plant.noise import NoiseVector, measured
from plant.rotors import Rotors

TAKEN = 0
"""The period was flown and the new state written (:attr:`VehicleTurn.out`)."""
NOT_HOT = 1
"""Not a lone valid command the vehicle takes: the codec's path reads (and counts) it."""
NOT_ANSWER = 2
"""A valid command that does not answer the state sent, or a disarmed one: the Python path's."""
NOT_FLYABLE = 3
"""The new state leaves what the wire carries: the Python path flies it again and reports."""


@kernel
def _fits_the_wire(f: tuple[float, ...]) -> bool:
    """:func:`link.odometry.floats_fit_the_wire` (bounds, false for NaN; ``q`` finite)."""
    p_max, v_max, w_max = MAX_POSITION_M, MAX_SPEED_M_S, MAX_RATE_RAD_S
    return (
        abs(f[0]) <= p_max and abs(f[1]) <= p_max and abs(f[2]) <= p_max
        and abs(f[7]) <= v_max and abs(f[8]) <= v_max and abs(f[9]) <= v_max
        and abs(f[10]) <= w_max and abs(f[11]) <= w_max and abs(f[12]) <= w_max
        and np.isfinite(f[3]) and np.isfinite(f[4]) and np.isfinite(f[5])
        and np.isfinite(f[6])
    )  # fmt: skip


@kernel
def vehicle_turn(
    received: np.ndarray,
    n: int,
    controller_ids: tuple[int, int],
    own_ids: tuple[int, int],
    seq: int,
    t_us: int,
    period_us: int,
    x: State,
    rotors: Rotors,
    constants: np.ndarray,
    substeps: int,
    k: int,
    noise: NoiseVector,
    noise_on: bool,
    scratch: np.ndarray,
    payload: np.ndarray,
    out: np.ndarray,
) -> tuple[int, int, State, Rotors, int, tuple[float, float, float, float]]:
    """``(status, bytes written to out, x, rotors, actuator flags, controls[0..3])`` for the
    datagram ``received[:n]`` answering the state of ``t_us`` [us], control step ``k``.

    On :data:`TAKEN`: the state and rotors one control period later (``substeps`` physics
    steps from physics step ``k * substeps``, :func:`plant.hotstep.advance`) and the ODOMETRY
    of the state at ``t_us + period_us`` in ``out`` (sequence number ``seq``): the true state,
    or with ``noise_on`` the state measured at step ``k + 1`` (:func:`plant.noise.measured`);
    otherwise ``x`` and ``rotors`` as they were and nothing written but ``scratch``.
    """
    answered, armed, controls = read_actuator_controls(
        received, n, controller_ids[0], controller_ids[1], scratch
    )
    if answered < 0:
        return NOT_HOT, 0, x, rotors, 0, controls
    if answered != t_us or not armed:
        return NOT_ANSWER, 0, x, rotors, 0, controls
    x_next, rotors_next, floats, flags = advance(
        x, rotors, controls, constants, substeps, k * substeps
    )
    if noise_on:  # the wire floats of the measured state, not the true one
        p_w, v_w, q_wb, omega_b = unpack(x_next)
        floats = state_to_wire_floats(*measured(p_w, v_w, q_wb, omega_b, k + 1, noise))
    if not _fits_the_wire(floats):
        return NOT_FLYABLE, 0, x, rotors, 0, controls
    written = write_odometry(out, seq, own_ids[0], own_ids[1], t_us + period_us, floats, payload)
    return TAKEN, written, x_next, rotors_next, flags, controls


class VehicleTurn:
    """The buffers of :func:`vehicle_turn` for one vehicle, and the call.

    ``received`` takes the datagram (``socket.recv_into``: any datagram fits, so the Python
    path gets it whole when the turn does not take it), ``out[:length]`` is the next state.
    """

    def __init__(
        self,
        controller_ids: tuple[int, int],
        own_ids: tuple[int, int],
        constants: np.ndarray,
        substeps: int,
        period_us: int,
        noise: NoiseVector | None = None,
    ) -> None:
        self.controller_ids = controller_ids
        self.own_ids = own_ids
        self.noise_on = noise is not None
        self.noise: NoiseVector = noise if noise is not None else (0.0, 0.0, 0.0, 0.0, 0.0)
        self.constants = constants
        self.substeps = substeps
        self.period_us = period_us
        self.received = np.zeros(MAX_DATAGRAM, np.uint8)
        self.scratch = np.zeros(ACTUATOR_BYTES + 7, np.uint8)
        self.payload = odometry_payload_template()
        self.out = buffer()

    def run(
        self, n: int, seq: int, k: int, x: State, rotors: Rotors
    ) -> tuple[int, int, State, Rotors, int, tuple[float, float, float, float]]:
        """:func:`vehicle_turn` of ``received[:n]`` answering the state of control step ``k``."""
        return vehicle_turn(  # type: ignore[no-any-return]
            self.received, n, self.controller_ids, self.own_ids, seq, k * self.period_us,
            self.period_us, x, rotors, self.constants, self.substeps, k, self.noise,
            self.noise_on, self.scratch, self.payload, self.out,
        )  # fmt: skip
