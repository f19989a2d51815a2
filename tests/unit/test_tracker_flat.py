"""The controller's fused step (tracking.flat) is core.control, bit for bit."""

from __future__ import annotations

import math
import random
from dataclasses import replace

import numpy as np
from test_wire_fast import random_state as random_unit_state

from base.loop import Command, MeasuredState, ReferenceSample, VehicleState
from base.vec3 import sub
from logs.logsink import step_objects
from runtime.config import build
from tracking import flat, reference
from tracking.assumption2 import desired_thrust_accel_m_s2, thrust_accel_norm
from tracking.core import (
    SentCommand,
    control,
    hover_wrench,
    in_flight_table,
    initial_memory,
    step,
)
from tracking.estimator import (
    ESTIMATE_FLOATS,
    NO_ESTIMATE,
    Estimate,
    estimate_array,
    estimate_from,
)
from tracking.gains import gains_from_vector, gains_vector
from tracking.reference import evaluate
from tracking.sampled import StepMemory


def random_state(rng: random.Random) -> VehicleState:
    """Near the paper's reference: errors of metres, rates of a few rad/s (jumps happen)."""
    return random_unit_state(rng, 3.0, 2.0, 6.0)


def test_gains_vector_round_trip() -> None:
    for rule in ("paper", "measured"):
        gains = build({"tracker": {"jump_rule": rule}}).tracker.gains
        assert gains_from_vector(gains_vector(gains)) == gains


def random_in_flight(rng: random.Random, t_s: float, latency_s: float) -> list[SentCommand]:
    """Commands sent for the last few samples, acting from before ``t_s`` to ``t_s + d``."""
    commands, at = [], t_s - rng.uniform(0.0, 0.004)
    while at < t_s + latency_s:
        torque = (rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-0.5, 0.5))
        commands.append(SentCommand(at, Command(rng.uniform(10.0, 20.0), torque)))
        at += rng.uniform(0.001, 0.005)
    rng.shuffle(commands)  # the table sorts them
    return commands


def test_controller_step_is_core_control_bit_for_bit() -> None:
    rng = random.Random(20261214)
    jumps = levels = 0
    ideal, iris = {}, {"preset": "iris"}  # the iris: the prediction models its motors
    cases = [("paper", "none", 250.0, ideal), ("measured", "none", 250.0, ideal)]
    cases += [("paper", "predictive", 250.0, ideal), ("measured", "predictive", 50.0, ideal)]
    cases += [("paper", "predictive", 250.0, iris), ("paper", "none", 100.0, iris)]
    cases += [("geometric", "predictive", 250.0, ideal)]  # the baseline (tracker.geometric)
    for rule, compensation, rate_hz, vehicle in cases:
        tracker = {"jump_rule": rule, "compensation": compensation, "rate_hz": rate_hz}
        if compensation == "none":  # the paper's law: no estimator either
            tracker["estimator"] = "none"
        if rule == "geometric":
            tracker.update(jump_rule="paper", kind="geometric")
        config = build({"tracker": tracker, "vehicle": vehicle})
        params = config.tracker
        kind, coeffs = config.reference.kind, config.reference.coeffs()
        vector = gains_vector(params.gains)
        memory = initial_memory(1)
        for i in range(300):
            state = random_state(rng)
            t_s = rng.uniform(0.0, 30.0)
            if i % 7 == 0:
                memory = initial_memory(rng.choice((-1, 1)))  # a start: q0 from the state
            latency = 0.0 if i % 2 else rng.uniform(0.0, 0.012)
            in_flight = random_in_flight(rng, t_s, latency) if latency else []
            ref = ReferenceSample(*evaluate(kind, coeffs, t_s))
            command, new_memory, diag = control(
                state, t_s, config.reference, memory, params,
                latency_s=latency, in_flight=in_flight,
            )  # fmt: skip
            if compensation == "none":  # the paper's law (which keeps no motors' wrench)
                plain = replace(new_memory, applied=None, estimate=None)
                assert (command, plain, diag) == step(state, ref, memory, params)
            if vehicle is ideal:  # ideal actuators: the wrench is the command (no pull)
                assert new_memory.applied == (max(command.thrust_n, 0.0), *command.torque_b_nm)
            levels += diag.compensation_level > 0
            has_q0 = memory.q0_wb is not None
            motors = memory.applied if memory.applied is not None else hover_wrench(params)
            estimate = memory.estimate if memory.estimate is not None else NO_ESTIMATE
            f_norm, record, motors_next, estimate_next = flat.controller_step(
                MeasuredState(state.p_w, state.v_w, state.q_wb, state.omega_b),
                flat.FlightSetup(kind, coeffs, vector, 1.0), t_s, latency,
                in_flight_table(in_flight),
                StepMemory(
                    memory.q0_wb if has_q0 else (1.0, 0.0, 0.0, 0.0), has_q0, float(memory.h),
                    motors, estimate,
                ),
            )  # fmt: skip
            # the same step with the estimator's state in arrays, as the controller process
            # calls it: the same record and next estimate, the input array unchanged
            now, after = estimate_array(estimate), estimate_array()
            kept = now.copy()
            array_out = flat.controller_step_into(
                state.p_w, state.v_w, state.q_wb, state.omega_b, kind, coeffs, t_s,
                memory.q0_wb if has_q0 else (1.0, 0.0, 0.0, 0.0), has_q0, float(memory.h),
                vector, 1.0, latency, in_flight_table(in_flight), motors, now, after,
            )  # fmt: skip
            assert _bits(array_out) == _bits((f_norm, record, motors_next))
            assert estimate_from(after) == estimate_next and _bits(now) == _bits(kept)
            applied = (command.thrust_n, command.torque_b_nm, False)
            assert step_objects(record) == (state, ref, command, applied, diag)
            # the watch sees the estimate of the sample before (zero at a start)
            p0, v0 = sub(state.p_w, ref.p_w), sub(state.v_w, ref.v_w)
            assert f_norm == thrust_accel_norm(p0, v0, ref.a_w, params.gains, estimate.accel_w)
            assert flat.memory_of(record, motors_next, estimate_next) == new_memory
            assert flat.command_of(record) == command
            zeroed = step_objects(flat.with_zero_command(record))
            assert zeroed[2] == Command(0.0, (0.0, 0.0, 0.0))
            assert zeroed[:2] == (state, ref) and zeroed[4] == diag
            assert bool(record[flat.JUMPED_AT]) == diag.jumped
            jumps += diag.jumped
            memory = new_memory
    assert jumps > 10  # the jump branch is exercised
    assert levels > 50  # and shortened horizons (50 Hz: the prediction is not always trusted)


def _bits(values: object) -> bytes:
    """The float bits of nested tuples and arrays (NaN equal to NaN)."""
    flat_values: list[float] = []

    def walk(v: object) -> None:
        if isinstance(v, (tuple, list, np.ndarray)):
            for x in v:
                walk(x)
        else:
            flat_values.append(float(v))  # type: ignore[arg-type]

    walk(values)
    return np.array(flat_values).tobytes()


def test_the_estimate_laid_out_flat_reads_back_as_it_was() -> None:
    rng = np.random.default_rng(3)
    widths = [len(f) if isinstance(f, tuple) else 1 for f in NO_ESTIMATE]
    assert sum(widths) == ESTIMATE_FLOATS
    values = iter(rng.normal(size=ESTIMATE_FLOATS).tolist())
    est = Estimate(
        *(tuple(next(values) for _ in range(w)) if w > 1 else next(values) for w in widths)
    )
    a = estimate_array(est)
    assert a.tolist() == list(_floats_of(est)) and estimate_from(a) == est


def _floats_of(est: Estimate) -> list[float]:
    return [x for f in est for x in (f if isinstance(f, tuple) else (f,))]


def test_below_the_assumption2_margin_the_tracker_does_not_run() -> None:
    """|F| under the margin: the record keeps the state and reference, NaN in the rest."""
    params = build({}).tracker
    state = random_state(random.Random(1))
    line = reference.Line(state.p_w, (0.0, 0.0, 0.0))
    kind, coeffs = line.kind, line.coeffs()
    d = evaluate(kind, coeffs, 0.0)
    vector = gains_vector(params.gains)
    for margin, runs in ((1.0, True), (100.0, False)):
        f_norm, record, _, _ = flat.controller_step(
            MeasuredState(state.p_w, state.v_w, state.q_wb, state.omega_b),
            flat.FlightSetup(kind, coeffs, vector, margin), 0.0, 0.0, in_flight_table([]),
            StepMemory((1.0, 0.0, 0.0, 0.0), False, 1.0, hover_wrench(params), NO_ESTIMATE),
        )  # fmt: skip
        assert f_norm == desired_thrust_accel_m_s2(state, ReferenceSample(*d), params.gains)
        assert (f_norm >= margin) == runs
        head = (*state.p_w, *state.v_w, *state.q_wb, *state.omega_b, *sum(d, ()))
        assert tuple(record[: flat.COMMAND_AT]) == head
        rest = record[flat.COMMAND_AT :]
        assert len(record) == 98
        if runs:
            assert all(map(math.isfinite, rest))
        else:
            applied_saturated = flat.APPLIED_AT + 4 - flat.COMMAND_AT
            assert all(math.isnan(x) for i, x in enumerate(rest) if i != applied_saturated)
