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
from link.hotframes import (
    ACTUATOR_BYTES,
    MAX_FRAME_BYTES,
    ODOMETRY_BYTES,
    odometry_payload_template,
    read_actuator_controls,
    within_bounds,
    write_odometry,
)
from link.odometry import state_to_wire_floats
from link.pair import CONTROLLER_COMPID, CONTROLLER_SYSID, VEHICLE_COMPID, VEHICLE_SYSID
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
    return (
        within_bounds(f) and np.isfinite(f[3]) and np.isfinite(f[4]) and np.isfinite(f[5])
        and np.isfinite(f[6])
    )  # fmt: skip


_PERIOD, _SUBSTEPS, _NOISE_ON, _NOISE = 0, 1, 2, 3
SETUP_FLOATS = _NOISE + 5
"""What stays the same over a flight: the control period [us], the physics steps in it,
whether the state is sent measured and the noise (:data:`plant.noise.NoiseVector`)."""

# One byte array holds the scratch payload, the state's payload and its frame: each array
# costs the call from Python (numba's dispatcher) about 0.05 us.
_PAYLOAD_AT = 8 * ((ACTUATOR_BYTES + 7) // 8)
_OUT_AT = 8 * ((_PAYLOAD_AT + ODOMETRY_BYTES + 7) // 8)
FRAME_BYTES = _OUT_AT + MAX_FRAME_BYTES


@kernel
def vehicle_turn(
    received: np.ndarray,
    n: int,
    seq: int,
    k: int,
    x: State,
    rotors: Rotors,
    constants: np.ndarray,
    setup: np.ndarray,
    frames: np.ndarray,
) -> tuple[int, int, State, Rotors, int, tuple[float, float, float, float]]:
    """``(status, bytes of the state's frame, x, rotors, actuator flags, controls[0..3])``
    for the datagram ``received[:n]`` (from the controller's ids, :mod:`link.pair`) answering
    the state of control step ``k``.

    On :data:`TAKEN`: the state and rotors one control period later (the setup's substeps of
    eq. (2) from physics step ``k * substeps``, :func:`plant.hotstep.advance`) and the
    ODOMETRY of the state of step ``k + 1`` written (sequence number ``seq``): the true state,
    or with noise the state measured at step ``k + 1`` (:func:`plant.noise.measured`);
    otherwise ``x`` and ``rotors`` as they were and nothing written but the scratch.
    """
    scratch = frames[:_PAYLOAD_AT]
    payload = frames[_PAYLOAD_AT : _PAYLOAD_AT + ODOMETRY_BYTES]
    out = frames[_OUT_AT:]
    period_us, substeps = int(setup[_PERIOD]), int(setup[_SUBSTEPS])
    answered, armed, controls = read_actuator_controls(
        received, n, CONTROLLER_SYSID, CONTROLLER_COMPID, scratch
    )
    if answered < 0:
        return NOT_HOT, 0, x, rotors, 0, controls
    if answered != k * period_us or not armed:
        return NOT_ANSWER, 0, x, rotors, 0, controls
    x_next, rotors_next, floats, flags = advance(
        x, rotors, controls, constants, substeps, k * substeps
    )
    if setup[_NOISE_ON] != 0.0:  # the wire floats of the measured state, not the true one
        a = _NOISE
        noise = (setup[a], setup[a + 1], setup[a + 2], setup[a + 3], setup[a + 4])
        p_w, v_w, q_wb, omega_b = unpack(x_next)
        floats = state_to_wire_floats(*measured(p_w, v_w, q_wb, omega_b, k + 1, noise))
    if not _fits_the_wire(floats):
        return NOT_FLYABLE, 0, x, rotors, 0, controls
    t_next = (k + 1) * period_us
    written = write_odometry(out, seq, VEHICLE_SYSID, VEHICLE_COMPID, t_next, floats, payload)
    return TAKEN, written, x_next, rotors_next, flags, controls


class VehicleTurn:
    """The buffers of :func:`vehicle_turn` for one vehicle, and the call.

    ``received`` takes the datagram (``socket.recv_into``: any datagram fits, so the Python
    path gets it whole when the turn does not take it), ``out[:length]`` is the next state.
    """

    def __init__(
        self,
        constants: np.ndarray,
        substeps: int,
        period_us: int,
        noise: NoiseVector | None = None,
    ) -> None:
        self.constants = constants
        self.setup = np.zeros(SETUP_FLOATS)
        self.setup[_PERIOD], self.setup[_SUBSTEPS] = period_us, substeps
        if noise is not None:
            self.setup[_NOISE_ON] = 1.0
            self.setup[_NOISE : _NOISE + 5] = noise
        self.received = np.zeros(MAX_DATAGRAM, np.uint8)
        self.frames = np.zeros(FRAME_BYTES, np.uint8)
        self.frames[_PAYLOAD_AT : _PAYLOAD_AT + ODOMETRY_BYTES] = odometry_payload_template()
        self.out = self.frames[_OUT_AT:]

    def run(
        self, n: int, seq: int, k: int, x: State, rotors: Rotors
    ) -> tuple[int, int, State, Rotors, int, tuple[float, float, float, float]]:
        """:func:`vehicle_turn` of ``received[:n]`` answering the state of control step ``k``."""
        return vehicle_turn(  # type: ignore[no-any-return]
            self.received, n, seq, k, x, rotors, self.constants, self.setup, self.frames
        )
