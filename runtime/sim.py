"""In-process simulation: the vehicle (``plant``) and the tracker (``tracking``) in one loop.

No network: at each controller period the tracker sees the exact vehicle state, its command
is held (zero-order hold) over ``substeps`` RK4 steps of eq. (2). The tracker is the same
:func:`tracking.core.control` the controller process runs (in lockstep: no latency,
each command acts from its own state's time).

Timing: sample ``k`` is at ``t_k = k * period_us`` microseconds (integer, as MAVLink's
``time_usec`` carries it), ``t_s = t_us / 1e6``; the run has samples ``k = 0 .. n_steps`` and the
vehicle is propagated between them, so the last command is logged but not applied.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from base.errors import HytrackError
from base.quat import IDENTITY
from logs import schemas
from logs.logsink import RULES, STATE, STATE_RECORD, STATE_TOPICS, STEP, pack_step
from logs.runlog import RecordLog
from logs.steplog import StepWriter, log_step
from logs.writer import TelemetryWriter
from plant.actuators import ActuatorModel, actuate, hover_rotors, rotors_message
from plant.disturbance import disturbance_message
from plant.dynamics import pack, unpack
from plant.noise import measured
from runtime.config import RunConfig
from tracking.core import (
    NO_COMMANDS_IN_FLIGHT,
    Diagnostics,
    ReferenceSample,
    TrackerMemory,
    VehicleState,
    control,
    hover_wrench,
    initial_memory,
)
from tracking.estimator import NO_ESTIMATE, estimate_array, estimate_from
from tracking.flat import controller_step_into
from tracking.gains import gains_vector
from tracking.reference import evaluate as reference_at

if TYPE_CHECKING:
    from runtime.simsteps import Memory

LOG_BLOCK_STEPS = 250
"""Steps the in-process run hands its log at a time (1 s of simulated time at 250 Hz)."""


class NonFiniteCommandError(HytrackError):
    """The tracker produced a NaN or infinite command; the run stops rather than apply it."""


@dataclass
class SimResult:
    """What a finished run reports (the MCAP log holds everything else)."""

    steps: int = 0
    jumps: list[tuple[float, int, int]] = field(default_factory=list)
    """``(t_s, h_before, h_after)`` of each jump."""
    final_state: VehicleState | None = None
    final_memory: TrackerMemory | None = None
    final_diagnostics: Diagnostics | None = None
    saturated_steps: int = 0


ProgressCallback = Callable[[int, float, Diagnostics], None]
"""Called after each step with ``(k, t_s, diagnostics)``."""
RecordCallback = Callable[[int, float, tuple[float, ...]], None]
"""Called after each step with ``(k, t_s, step record)`` (:mod:`tracking.flat`)."""
BlockCallback = Callable[[int, float, np.ndarray], None]
"""Called after each block of steps with ``(k, t_s, records)``: the block's last step and its
time, and its step records as rows (one row a step; the array is reused for the next block,
so it is valid during the call)."""


def warm_up(config: RunConfig, *, pair: bool = True, quantize_wire: bool = True) -> None:
    """Compile (or load from the cache) every kernel a run uses, outside any timing: the
    in-process simulation's, and with ``pair`` the pair's fused steps
    (:func:`tracking.flat.controller_step_into`, :func:`plant.hotstep.advance`).
    ``quantize_wire``: the simulation through the wire's float32 round trip (its conversion
    kernels loaded too; the pair needs them). An in-process run (``hytrack sim``) loads only
    what it flies: every kernel load costs start-up time."""
    one_step = replace(config, duration_s=config.control_dt_s)
    # the pair calls the steps from Python: it needs their kernels, not the compiled loop's
    result = _simulate_flat(one_step, None, quantize_wire, None, compiled=not pair)
    if not pair:
        return
    from link import wire  # the pair's modules: not imported by an in-process run
    from plant.hotstep import advance, step_constants

    v = config.vehicle
    constants = step_constants(
        v.model(), wire.ActuatorScale.from_vehicle(v), ActuatorModel.from_params(v),
        v.physics_dt_s, config.disturbance.vector(),
    )  # fmt: skip
    ic = config.initial
    x0 = pack(ic.p_w, ic.v_w, ic.q_wb, ic.omega_b)
    advance(x0, hover_rotors(v), (0.5, 0.0, 0.0, 0.0), constants, 1, 0)
    _warm_up_turns(config, constants, x0, hover_rotors(v))
    state, memory = result.final_state, result.final_memory
    assert state is not None and memory is not None and memory.q0_wb is not None
    controller_step_into(
        state.p_w, state.v_w, state.q_wb, state.omega_b,
        config.reference.kind, config.reference.coeffs(), config.control_dt_s,
        memory.q0_wb, True, float(memory.h), gains_vector(config.tracker.gains),
        config.failsafe.min_thrust_accel_m_s2, 0.0, NO_COMMANDS_IN_FLIGHT,
        hover_wrench(config.tracker), estimate_array(memory.estimate or NO_ESTIMATE),
        estimate_array(),
    )  # fmt: skip


def _warm_up_turns(config: RunConfig, constants: np.ndarray, x0: Any, rotors: Any) -> None:
    """The lockstep turns of both processes (:mod:`runtime.controller_turn`,
    :mod:`runtime.vehicle_turn`), called with the argument types the processes give them."""
    from link import wire
    from runtime.controller_turn import ControllerTurn
    from runtime.vehicle_turn import VehicleTurn

    scale = wire.ActuatorScale.from_vehicle(config.vehicle)
    reference = (config.reference.kind, config.reference.coeffs())
    turn = ControllerTurn(
        reference, config.failsafe.min_thrust_accel_m_s2, scale.thrust_scale_n,
        scale.torque_scale_nm,
    )  # fmt: skip
    turn.run(0, 0, -1, gains_vector(config.tracker.gains), estimate_array(), estimate_array())
    noise = None if config.noise.is_off else config.noise.vector()
    v_turn = VehicleTurn(constants, config.substeps, config.control_period_us, noise)
    v_turn.run(0, 0, 0, x0, rotors)


def simulate(
    config: RunConfig,
    *,
    writer: TelemetryWriter | StepWriter | None = None,
    on_step: ProgressCallback | None = None,
    on_record: RecordCallback | None = None,
    on_block: BlockCallback | None = None,
    quantize_wire: bool = False,
) -> SimResult:
    """Fly ``config`` in one process; log every sample to ``writer`` if given.

    ``on_step`` gets each step's :class:`Diagnostics` (the readable path, one step at a time
    from Python); without it the run takes the controller's fused step and its flat record
    (bit for bit the same flight and log, several times faster), and ``on_record`` gets the
    record of each step if given; ``on_block`` gets them a block at a time (as rows), which
    lets the steps run in one compiled loop (:mod:`runtime.simsteps`) where ``on_record``
    would need Python at every step.

    With ``quantize_wire`` the tracker sees the state as the controller process decodes it
    from ODOMETRY, and the vehicle applies the command as it decodes HIL_ACTUATOR_CONTROLS
    (float32 on the wire, :mod:`link.wire`): a lockstep pair then flies exactly this.
    """
    if on_step is None and (writer is None or isinstance(writer, TelemetryWriter)):
        return _simulate_flat(config, writer, quantize_wire, on_record, on_block=on_block)
    if quantize_wire:
        from link import wire

        scale = wire.ActuatorScale.from_vehicle(config.vehicle)
    tracker = config.tracker
    model = config.vehicle.model()
    act = ActuatorModel.from_params(config.vehicle)
    rotors = hover_rotors(config.vehicle)
    kind, coeffs = config.reference.kind, config.reference.coeffs()
    dt_phys = config.vehicle.physics_dt_s
    substeps = config.substeps
    period_us = config.control_period_us
    ic = config.initial
    x = pack(ic.p_w, ic.v_w, ic.q_wb, ic.omega_b)
    memory = initial_memory(ic.h)
    result = SimResult()
    # a TelemetryWriter takes the pair's step record (the same messages, packed fast); any
    # other StepWriter (write, write_log) gets the messages as dicts
    step_log = RecordLog(writer, "sim") if isinstance(writer, TelemetryWriter) else None
    rule = RULES.index(tracker.jump_rule)
    noise, noise_on = config.noise.vector(), not config.noise.is_off
    disturbance = config.disturbance.vector()
    disturbed = not config.disturbance.is_off
    next_view_us = 0
    truth = step_log is not None and noise_on  # the true state beside the measured one
    truth_topic = STATE_TOPICS.index(schemas.GROUND_TRUTH)

    for k in range(config.n_steps + 1):
        t_us = k * period_us
        t_s = t_us / 1e6
        p, v, q, w = measured(*unpack(x), k, noise) if noise_on else unpack(x)
        if truth:
            step_log.write(STATE, STATE_RECORD.pack(t_us, truth_topic, *x))  # type: ignore[union-attr]
        state = VehicleState(p, v, q, w)
        if quantize_wire:
            state = wire.state_roundtrip(state)
        ref = ReferenceSample(*reference_at(kind, coeffs, t_s))
        command, memory, diag = control(state, t_s, config.reference, memory, tracker)
        if not (math.isfinite(command.thrust_n) and all(map(math.isfinite, command.torque_b_nm))):
            raise NonFiniteCommandError(
                f"tracker produced a non-finite command at t = {t_s:.6f} s: {command}"
            )
        applied = wire.command_roundtrip(command, scale) if quantize_wire else command
        # the actuators over the next period (none after the last sample: logged, not applied)
        n = substeps if k < config.n_steps else 0
        T, M = applied.thrust_n, applied.torque_b_nm
        if disturbed:  # (off, the call without it: unboxing it costs a microsecond)
            actuated = actuate(x, rotors, T, M, model, act, dt_phys, n, k * substeps, disturbance)
        else:
            actuated = actuate(x, rotors, T, M, model, act, dt_phys, n)
        x_next, rotors, thrust, torque, flags = actuated
        saturated = flags != 0
        result.saturated_steps += saturated
        if disturbed and writer is not None:
            message = disturbance_message(t_s, k * substeps, dt_phys, disturbance)
            writer.write(schemas.DISTURBANCE, t_us * 1000, message)
        if writer is not None and act.quadx and n:
            message = rotors_message(
                t_s, rotors, applied.thrust_n, applied.torque_b_nm, flags, act.rotors
            )
            writer.write(schemas.ROTORS, t_us * 1000, message)
        if diag.jumped:
            result.jumps.append((t_s, diag.h_before, diag.h))
        if step_log is not None:
            applied_now = (thrust, torque, saturated)
            step_log.write(STEP, pack_step(t_us, rule, state, ref, command, applied_now, diag))
        elif writer is not None:
            next_view_us = log_step(
                writer, t_us, state, ref, command, (thrust, torque, saturated), diag,
                tracker.jump_rule, next_view_us,
            )  # fmt: skip
        if on_step is not None:
            on_step(k, t_s, diag)
        x = x_next
        result.final_diagnostics = diag
    result.final_state = VehicleState(*unpack(x))
    result.steps = config.n_steps + 1
    result.final_memory = memory
    return result


def _simulate_flat(
    config: RunConfig,
    writer: TelemetryWriter | None,
    quantize_wire: bool,
    on_record: RecordCallback | None,
    *,
    on_block: BlockCallback | None = None,
    compiled: bool = True,
) -> SimResult:
    """:func:`simulate` without a per-step callback: the controller's fused step
    (:func:`tracking.flat.controller_step`, bit for bit :func:`control`) and its flat
    step record straight into the log, no dataclasses per step (tested equal). Without
    ``on_record``, and where the log takes blocks of steps (ideal actuators, no disturbance),
    the steps run in one compiled loop (:mod:`runtime.simsteps`) unless ``compiled`` is
    false: the same flight and log."""
    from logs.logsink import STEP_RECORD, step_objects
    from tracking import flat

    thrust_scale, torque_scale = 1.0, (1.0, 1.0, 1.0)  # (unused off the wire)
    if quantize_wire:
        from link import wire  # the wire's modules only when the run goes through its float32

        scale = wire.ActuatorScale.from_vehicle(config.vehicle)
        thrust_scale, torque_scale = scale.thrust_scale_n, scale.torque_scale_nm
    model = config.vehicle.model()
    act = ActuatorModel.from_params(config.vehicle)
    rotors = hover_rotors(config.vehicle)
    kind, coeffs = config.reference.kind, config.reference.coeffs()
    dt_phys, substeps, period_us = (
        config.vehicle.physics_dt_s,
        config.substeps,
        config.control_period_us,
    )
    gains = gains_vector(config.tracker.gains)
    ic = config.initial
    x = pack(ic.p_w, ic.v_w, ic.q_wb, ic.omega_b)
    q0, has_q0, h = IDENTITY, False, float(ic.h)
    motors = hover_wrench(config.tracker)
    estimate = NO_ESTIMATE
    step_log = RecordLog(writer, "sim") if writer is not None else None
    rule = RULES.index(config.tracker.jump_rule)
    noise, noise_on = config.noise.vector(), not config.noise.is_off
    disturbance = config.disturbance.vector()
    disturbed = not config.disturbance.is_off
    c, m, j = flat.THRUST_AT, flat.TORQUE_AT, flat.JUMPED_AT
    a, a_stop = flat.APPLIED_AT, flat.APPLIED_STOP
    q0_at, h_at = flat.Q0_AT, flat.H_AT
    result = SimResult()
    record: tuple[float, ...] = ()
    n_steps = config.n_steps
    # the step records go to the log a block at a time (RecordLog.write_steps: the same
    # messages); a quad-X run writes /sitl/rotors, a disturbed one /sitl/disturbance, before
    # each step's messages: one at a time
    # with noise the true state goes to /sitl/ground_truth before each step's messages, as
    # the vehicle process logs it: one step at a time, from Python
    truth = step_log is not None and noise_on
    truth_topic = STATE_TOPICS.index(schemas.GROUND_TRUTH)
    blocks = step_log is not None and not act.quadx and not disturbed and not truth
    if compiled and on_record is None and not act.quadx and not disturbed and not truth:
        memory = (x, rotors, q0, has_q0, h, motors, estimate)
        fixed = (
            n_steps, period_us, kind, coeffs, gains, NO_COMMANDS_IN_FLIGHT, model, act, dt_phys,
            substeps, noise, noise_on, quantize_wire, thrust_scale, torque_scale,
        )  # fmt: skip
        return _simulate_compiled(memory, fixed, n_steps, period_us, step_log, rule, on_block)
    times_us: list[int] = []
    records: list[tuple[float, ...]] = []
    # the estimator's state in arrays, swapped each step (controller_step_into)
    est_now, est_next = estimate_array(estimate), estimate_array()
    for k in range(n_steps + 1):
        t_us = k * period_us
        t_s = t_us / 1e6
        p, v, q, w = measured(*unpack(x), k, noise) if noise_on else unpack(x)
        if truth:
            step_log.write(STATE, STATE_RECORD.pack(t_us, truth_topic, *x))  # type: ignore[union-attr]
        if quantize_wire:
            p, v, q, w = wire.state_roundtrip_kernel(p, v, q, w)
        # no Assumption 2 watch in one process (margin 0: the tracker runs unless |F| is NaN)
        _, record, motors = controller_step_into(
            p, v, q, w, kind, coeffs, t_s, q0, has_q0, h, gains, 0.0, 0.0, NO_COMMANDS_IN_FLIGHT,
            motors, est_now, est_next,
        )  # fmt: skip
        est_now, est_next = est_next, est_now
        T, M = record[c], (record[m], record[m + 1], record[m + 2])
        if not (math.isfinite(T) and all(map(math.isfinite, M))):
            if step_log is not None and records:  # the steps before it are not lost
                step_log.write_steps(rule, times_us, records)
            raise NonFiniteCommandError(
                f"tracker produced a non-finite command at t = {t_s:.6f} s: {T}, {M}"
            )
        if quantize_wire:
            T, M = wire.command_roundtrip_kernel(T, M, thrust_scale, torque_scale)
        n = substeps if k < n_steps else 0
        if disturbed:  # (off, the call without it: unboxing it costs a microsecond)
            actuated = actuate(x, rotors, T, M, model, act, dt_phys, n, k * substeps, disturbance)
        else:
            actuated = actuate(x, rotors, T, M, model, act, dt_phys, n)
        x, rotors, thrust, torque, flags = actuated
        result.saturated_steps += flags != 0
        if disturbed and writer is not None:
            message = disturbance_message(t_s, k * substeps, dt_phys, disturbance)
            writer.write(schemas.DISTURBANCE, t_us * 1000, message)
        if writer is not None and act.quadx and n:
            writer.write(
                schemas.ROTORS, t_us * 1000, rotors_message(t_s, rotors, T, M, flags, act.rotors)
            )
        # the memory, as flat.memory_of(record, motors, estimate) holds it
        q0, has_q0 = (record[q0_at], record[q0_at + 1], record[q0_at + 2], record[q0_at + 3]), True
        h = float(int(record[h_at]))
        if record[j] != 0.0:
            result.jumps.append((t_s, int(record[flat.H_BEFORE_AT]), int(record[h_at])))
        if step_log is not None:
            applied = (thrust, *torque, 1.0 if flags else 0.0)
            record = record[:a] + applied + record[a_stop:]
            if blocks:
                times_us.append(t_us)
                records.append(record)
                if len(records) >= LOG_BLOCK_STEPS:
                    step_log.write_steps(rule, times_us, records)
                    times_us, records = [], []
            else:
                step_log.write(STEP, STEP_RECORD.pack(t_us, rule, *record))
        if on_record is not None:
            on_record(k, t_s, record)
        if on_block is not None:
            on_block(k, t_s, np.array([record]))
    if step_log is not None and records:
        step_log.write_steps(rule, times_us, records)
    result.final_state = VehicleState(*unpack(x))
    result.steps = config.n_steps + 1
    result.final_memory = flat.memory_of(record, motors, estimate_from(est_now))
    result.final_diagnostics = step_objects(record)[4]
    return result


def _simulate_compiled(
    memory: Memory,
    fixed: tuple[Any, ...],
    n_steps: int,
    period_us: int,
    step_log: RecordLog | None,
    rule: int,
    on_block: BlockCallback | None,
) -> SimResult:
    """:func:`_simulate_flat`'s steps through :func:`runtime.simsteps.fly_steps` from
    ``memory``, with its arguments after the block's (``fixed``), a block of
    :data:`LOG_BLOCK_STEPS` per call, each block to the log (and ``on_block``) as it comes."""
    from logs.logsink import STEP_WIDTH, step_objects
    from runtime.simsteps import STOPPED_NONFINITE, fly_steps
    from tracking import flat

    result = SimResult()
    records = np.empty((LOG_BLOCK_STEPS, STEP_WIDTH))
    last: list[float] = []
    for first in range(0, n_steps + 1, LOG_BLOCK_STEPS):
        memory, m, saturated, stopped = fly_steps(memory, first, LOG_BLOCK_STEPS, *fixed, records)
        result.saturated_steps += saturated
        block = records[:m]
        times_us = [(first + i) * period_us for i in range(m)]
        last = block[-1].tolist()  # Python floats (numpy's repr is not theirs)
        if stopped == STOPPED_NONFINITE:
            if step_log is not None and m > 1:  # the steps before it are not lost
                step_log.write_steps(rule, times_us[:-1], block[:-1])
            c, m = flat.THRUST_AT, flat.TORQUE_AT
            raise NonFiniteCommandError(
                f"tracker produced a non-finite command at t = {times_us[-1] / 1e6:.6f} s:"
                f" {last[c]}, {tuple(last[m : m + 3])}"
            )
        for i in np.flatnonzero(block[:, flat.JUMPED_AT] != 0.0):
            row = block[i]
            result.jumps.append(
                (times_us[i] / 1e6, int(row[flat.H_BEFORE_AT]), int(row[flat.H_AT]))
            )
        if step_log is not None:
            step_log.write_steps(rule, times_us, block)
        if on_block is not None:
            on_block(first + m - 1, times_us[-1] / 1e6, block)
    x, motors, estimate = memory[0], memory[5], memory[6]
    result.final_state = VehicleState(*unpack(x))
    result.steps = n_steps + 1
    result.final_memory = flat.memory_of(tuple(last), motors, estimate)
    result.final_diagnostics = step_objects(tuple(last))[4]
    return result
