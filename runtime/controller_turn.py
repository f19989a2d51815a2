"""The controller's lockstep turn as one compiled call: the state's datagram in, the command's
datagram out.

In lockstep the vehicle waits for each command, so everything between "a state arrived" and
"its command left" is on the pair's critical path. From Python it was the codec's decoding
into Python objects, the step (:func:`tracking.flat.controller_step_into`), the tracker's
memory and command as dataclasses, the checks, and the codec's encoding: about 20 us a step
(``benchmarks/bench_pair.py``). :func:`controller_turn` does the same in one call over
preallocated buffers (:class:`ControllerTurn`): reads the ODOMETRY frame
(:func:`link.hotframes.read_odometry`: the codec's checks), converts it to the paper's frames
as :func:`link.odometry.state_from_odometry` does, runs the tracker step
(:func:`tracking.flat.controller_step`: the reference, Assumption 2's ``|F|``, eqs. (6)-(14)
with the sampled-data compensation and the estimator), checks the command and writes the
HIL_ACTUATOR_CONTROLS frame (:func:`link.actuator_controls.encode_command_floats`'s rounding).
The step record goes to an array the log takes as it is, the memory to arrays; the Python
bookkeeping (log, counters, link watch) follows after the command has left.

The turn takes only the usual case: armed, a lone valid state newer than the last one,
Assumption 2 holding, a finite command. For anything else it changes nothing and says why
(:data:`NOT_HOT`, :data:`NOT_NEW`, :data:`NOT_TRACKED`): the controller's Python path then
handles the same datagram as before (refusals counted, a resent state answered again, the safe
command). Same bytes on the wire and in the log as that path, bit for bit (tested).
"""

from __future__ import annotations

import numpy as np

from base._jit import kernel
from base.loop import MeasuredState
from base.quat import IDENTITY
from link.actuator_controls import controls_of_command
from link.hotframes import (
    ACTUATOR_BYTES,
    MAX_FRAME_BYTES,
    ODOMETRY_BYTES,
    actuator_payload_template,
    read_odometry,
    write_actuator_controls,
)
from link.odometry import _wire_to_state
from link.pair import CONTROLLER_COMPID, CONTROLLER_SYSID, VEHICLE_COMPID, VEHICLE_SYSID
from link.udp import MAX_DATAGRAM
from tracking.core import NO_COMMANDS_IN_FLIGHT
from tracking.estimator import estimate_from, write_estimate
from tracking.flat import (
    H_AT,
    Q0_AT,
    STEP_LAYOUT,
    THRUST_AT,
    TORQUE_AT,
    FlightSetup,
    controller_step,
)
from tracking.reference import N_COEFFS
from tracking.sampled import StepMemory, Wrench

TAKEN = 0
"""The command was written (:attr:`ControllerTurn.out`), the record and memory updated."""
NOT_HOT = 1
"""Not a lone valid state the controller takes: the codec's path reads (and counts) it."""
NOT_NEW = 2
"""A valid state no newer than the last one answered (resent or stale): the Python path's."""
NOT_TRACKED = 3
"""Assumption 2 does not hold, or the command is not finite (or beyond float32): the Python
path's safe command or refusal."""

MEMORY_FLOATS = 10
"""The tracker's memory between turns: ``q0`` (4), ``has_q0``, ``h``, the motors' wrench (4)."""
_HAS_Q0, _H, _APPLIED = 4, 5, 6

SETUP_FLOATS = 6 + N_COEFFS
"""What stays the same over a flight: reference kind, Assumption 2 margin [m/s^2], thrust scale
[N], torque scales [N m] (3), the reference's coefficients."""

# One float64 array holds the setup, the memory and the step record, one byte array the
# scratch payload, the command's payload and its frame: each array costs the call from Python
# (numba's dispatcher) about 0.05 us, and the turn runs tens of thousands of times a second.
_MEMORY_AT = SETUP_FLOATS
_RECORD_AT = _MEMORY_AT + MEMORY_FLOATS
WORK_FLOATS = _RECORD_AT + STEP_LAYOUT.width
_PAYLOAD_AT = 8 * ((ODOMETRY_BYTES + 7) // 8)
_OUT_AT = 8 * ((_PAYLOAD_AT + ACTUATOR_BYTES + 7) // 8)
FRAME_BYTES = _OUT_AT + MAX_FRAME_BYTES

_IN_LOCKSTEP = NO_COMMANDS_IN_FLIGHT
"""Lockstep: every command acts from its own state's time (none in flight)."""


@kernel
def _coeffs(setup: np.ndarray) -> tuple[float, ...]:
    c = setup[6:]
    return (c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11])


@kernel
def controller_turn(
    received: np.ndarray,
    n: int,
    seq: int,
    last_t_us: int,
    work: np.ndarray,
    gains_vector: np.ndarray,
    estimate: np.ndarray,
    estimate_next: np.ndarray,
    frames: np.ndarray,
) -> tuple[int, int, int]:
    """``(status, time_usec [us], bytes of the command's frame)`` for the datagram
    ``received[:n]`` (from the vehicle's ids, :mod:`link.pair`).

    ``last_t_us``: the time of the last state answered (-1: none). ``work``: the setup, the
    memory and the step record (:class:`ControllerTurn` names the parts), ``frames``: the
    scratch payload, the command's payload and its frame. On :data:`TAKEN` the command's frame
    is written (sequence number ``seq``), the step record (:data:`tracking.flat.STEP_LAYOUT`),
    the memory after the step and the estimator's state in ``estimate_next``; otherwise
    nothing was written but the scratch.
    """
    setup = work[:SETUP_FLOATS]
    memory = work[_MEMORY_AT:_RECORD_AT]
    record = work[_RECORD_AT:]
    scratch = frames[:_PAYLOAD_AT]
    payload = frames[_PAYLOAD_AT : _PAYLOAD_AT + ACTUATOR_BYTES]
    out = frames[_OUT_AT:]
    t_us, f = read_odometry(received, n, VEHICLE_SYSID, VEHICLE_COMPID, scratch)
    if t_us < 0:
        return NOT_HOT, 0, 0
    if t_us <= last_t_us:
        return NOT_NEW, t_us, 0
    p_w, v_w, q_wb, omega_b = _wire_to_state(f)
    has_q0 = memory[_HAS_Q0] != 0.0
    q0 = (memory[0], memory[1], memory[2], memory[3]) if has_q0 else IDENTITY
    a = _APPLIED
    applied: Wrench = (memory[a], memory[a + 1], memory[a + 2], memory[a + 3])
    step_memory = StepMemory(q0, has_q0, memory[_H], applied, estimate_from(estimate))
    flight = FlightSetup(int(setup[0]), _coeffs(setup), gains_vector, setup[1])
    state = MeasuredState(p_w, v_w, q_wb, omega_b)
    f_norm, r, applied_next, est = controller_step(
        state, flight, t_us / 1e6, 0.0, _IN_LOCKSTEP, step_memory
    )
    if not f_norm >= setup[1]:
        return NOT_TRACKED, t_us, 0
    thrust, torque = r[THRUST_AT], (r[TORQUE_AT], r[TORQUE_AT + 1], r[TORQUE_AT + 2])
    controls = controls_of_command(thrust, torque, setup[2], (setup[3], setup[4], setup[5]))
    if not (
        np.isfinite(thrust) and np.isfinite(torque[0]) and np.isfinite(torque[1])
        and np.isfinite(torque[2]) and np.isfinite(controls[0]) and np.isfinite(controls[1])
        and np.isfinite(controls[2]) and np.isfinite(controls[3])
    ):  # fmt: skip
        return NOT_TRACKED, t_us, 0
    written = write_actuator_controls(
        out, seq, CONTROLLER_SYSID, CONTROLLER_COMPID, t_us, controls, payload
    )
    for i in range(len(r)):
        record[i] = r[i]
    for i in range(4):
        memory[i] = r[Q0_AT + i]
        memory[a + i] = applied_next[i]
    memory[_HAS_Q0] = 1.0
    memory[_H] = r[H_AT]
    write_estimate(est, estimate_next)
    return TAKEN, t_us, written


class ControllerTurn:
    """The buffers of :func:`controller_turn` for one controller, and the call.

    ``received`` takes the datagram (``socket.recv_into``: any datagram fits, so the Python
    path gets it whole when the turn does not take it), ``out[:length]`` is the command; the
    setup, the memory and the record are views into the one array the kernel takes.
    """

    def __init__(
        self,
        reference: tuple[int, tuple[float, ...]],
        margin_m_s2: float,
        thrust_scale_n: float,
        torque_scale_nm: tuple[float, float, float],
    ) -> None:
        kind, coeffs = reference
        if len(coeffs) != N_COEFFS:
            raise ValueError(f"a reference has {N_COEFFS} coefficients, got {len(coeffs)}")
        self.work = np.zeros(WORK_FLOATS)
        self.setup = self.work[:SETUP_FLOATS]
        self.setup[:] = (float(kind), margin_m_s2, thrust_scale_n, *torque_scale_nm, *coeffs)
        self.memory = self.work[_MEMORY_AT:_RECORD_AT]
        self.record = self.work[_RECORD_AT:]
        self.received = np.zeros(MAX_DATAGRAM, np.uint8)
        self.frames = np.zeros(FRAME_BYTES, np.uint8)
        self.frames[_PAYLOAD_AT : _PAYLOAD_AT + ACTUATOR_BYTES] = actuator_payload_template(
            armed=True, lockstep=True
        )
        self.out = self.frames[_OUT_AT:]

    def run(
        self,
        n: int,
        seq: int,
        last_t_us: int,
        gains_vector: np.ndarray,
        estimate: np.ndarray,
        estimate_next: np.ndarray,
    ) -> tuple[int, int, int]:
        """:func:`controller_turn` of ``received[:n]`` (``last_t_us`` -1: no state answered
        yet): ``(status, time_usec, length)``."""
        return controller_turn(  # type: ignore[no-any-return]
            self.received, n, seq, last_t_us, self.work, gains_vector, estimate,
            estimate_next, self.frames,
        )  # fmt: skip

    def set_memory(self, q0_wb: tuple[float, ...] | None, h: int, applied: Wrench) -> None:
        """The memory the next turn starts from (``q0`` None: set from the first state)."""
        m = self.memory
        m[0:4] = IDENTITY if q0_wb is None else q0_wb
        m[_HAS_Q0] = 0.0 if q0_wb is None else 1.0
        m[_H] = float(h)
        m[_APPLIED : _APPLIED + 4] = applied

    def memory_values(self) -> tuple[tuple[float, float, float, float] | None, int, Wrench]:
        """``(q0 or None, h, motors' wrench)`` the last turn left."""
        m = [float(v) for v in self.memory]
        q0 = (m[0], m[1], m[2], m[3]) if m[_HAS_Q0] != 0.0 else None
        a = _APPLIED
        return q0, round(m[_H]), (m[a], m[a + 1], m[a + 2], m[a + 3])
