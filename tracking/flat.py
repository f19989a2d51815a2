"""The controller's per-state math as one compiled call returning flat float tuples.

:func:`tracking.core.step` returns frozen dataclasses built from the nested
named tuples of :func:`tracking.law.step`: clear to read and test, but building
those objects costs about as much as the math itself (the step from Python: ~35 us, the
compiled law alone: ~17 us, most of it boxing nested tuples). A lockstep pair runs one step
per control period on the critical path, so the controller process calls this instead:

* :func:`controller_step`: the reference at ``t``, ``|F|`` of eq. (6) for the Assumption 2
  watch and the controller step (:func:`tracking.sampled.step`: the hybrid law with
  its sampled-data compensation) at the same inputs, in one call,
  returned as one tuple of floats laid out as the log's step record (:data:`STEP_LAYOUT`,
  the one declaration of its fields): state, reference, command, applied actuation,
  diagnostics.
  The shell packs it for the log and reads the command and memory from it; dataclasses are
  built from it only when someone asks (ground-station telemetry).
  :func:`controller_step_into` is the same step for a caller in Python, with the
  estimator's state in arrays.

Nothing here is new math: each value is the one ``core.control`` puts in its dataclasses
(``tests/unit/test_tracker_flat.py`` checks bit equality over random states, both jump rules,
with and without ``q0``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from base._jit import kernel
from base.loop import MeasuredState, ReferenceSample, VehicleState
from base.quat import Quat
from base.records import BOOL, FLOAT, INT, QUAT, VEC3, RecordLayout
from base.vec3 import Vec3, sub
from tracking import law, reference, sampled
from tracking.assumption2 import thrust_accel_norm
from tracking.core import Command, Diagnostics, TrackerMemory
from tracking.estimator import Estimate, estimate_from, mass_in_use, write_estimate
from tracking.gains import gains_from_vector
from tracking.sampled import StepMemory, Wrench

STATE_LAYOUT = RecordLayout(
    (
        ("p_w", VEC3, "m"),
        ("v_w", VEC3, "m/s"),
        ("q_wb", QUAT, "-"),
        ("omega_b", VEC3, "rad/s"),
    )
)
"""A :class:`~base.loop.VehicleState` as floats (the 13-tuple of :mod:`plant.dynamics`)."""

STEP_LAYOUT = RecordLayout(
    (
        ("state", STATE_LAYOUT),
        (
            "reference",
            RecordLayout(
                (
                    ("p_w", VEC3, "m"),
                    ("v_w", VEC3, "m/s"),
                    ("a_w", VEC3, "m/s^2"),
                    ("jerk_w", VEC3, "m/s^3"),
                    ("snap_w", VEC3, "m/s^4"),
                )
            ),
        ),
        ("command", RecordLayout((("thrust_n", FLOAT, "N"), ("torque_b_nm", VEC3, "N m")))),
        (
            "applied",
            RecordLayout(
                (("thrust_n", FLOAT, "N"), ("torque_b_nm", VEC3, "N m"), ("saturated", BOOL, "-"))
            ),
        ),
        (
            "diagnostics",
            RecordLayout(
                (
                    ("h", INT, "-"),
                    ("h_before", INT, "-"),
                    ("jumped", BOOL, "-"),
                    ("jump_gap", FLOAT, "-"),
                    ("V0", FLOAT, "-"),
                    ("V1", FLOAT, "-"),
                    ("V2", FLOAT, "-"),
                    ("V2_before", FLOAT, "-"),
                    ("p0_w", VEC3, "m"),
                    ("v0_w", VEC3, "m/s"),
                    ("q0_wb", QUAT, "-"),
                    ("q1", QUAT, "-"),
                    ("omega0_b", VEC3, "rad/s"),
                    ("omega0_dot_b", VEC3, "rad/s^2"),
                    ("omega1_star_w", VEC3, "rad/s"),
                    ("omega1_star_dot_w", VEC3, "rad/s^2"),
                    ("omega1_w", VEC3, "rad/s"),
                    ("u2_w", VEC3, "rad/s^2"),
                    ("T0_n", FLOAT, "N"),
                    ("thrust_dir_w", VEC3, "-"),
                    ("position_error_m", FLOAT, "m"),
                    ("omega_error_rad_s", FLOAT, "rad/s"),
                    ("horizon_s", FLOAT, "s"),
                    ("latency_s", FLOAT, "s"),
                    ("compensation_level", INT, "-"),
                    ("correction_rad_s", FLOAT, "rad/s"),
                    ("contraction", FLOAT, "-"),
                    ("accel_estimate_w", VEC3, "m/s^2"),
                    ("alpha_estimate_b", VEC3, "rad/s^2"),
                    ("mass_estimate_kg", FLOAT, "kg"),
                    ("inertia_factor_b", VEC3, "-"),
                )
            ),
        ),
    )
)
"""The step record of :func:`controller_step`, declared once: the state, the reference (``pd``
and four derivatives), the command, the actuation applied as the controller knows it (the
command, not saturated; the log's records hold the actuators' own), then
:class:`~tracking.core.Diagnostics` field by field (``h``, ``jumped`` and
``compensation_level`` exact as floats; ``V0 .. V2_before`` are the Lyapunov functions'
values). The sections' rows are the fields of :class:`~base.loop.VehicleState`,
:class:`~base.loop.ReferenceSample`, :class:`~base.loop.Command` and ``Diagnostics`` in order
(checked at import); the log (:mod:`logs.logsink`, :mod:`logs.runlog`) reads and
writes the record through it."""
STEP_LAYOUT.section("state").check_fields_of(VehicleState)
STEP_LAYOUT.section("reference").check_fields_of(ReferenceSample)
STEP_LAYOUT.section("command").check_fields_of(Command)
STEP_LAYOUT.section("diagnostics").check_fields_of(Diagnostics)

STEP_WIDTH = STEP_LAYOUT.width
"""Floats in a step record."""
STATE_AT = STEP_LAYOUT.at("state")
"""Offsets into the record (from :data:`STEP_LAYOUT`): the state ``p, v, q, omega`` ..."""
REFERENCE_AT = STEP_LAYOUT.at("reference")
"""... ``pd`` and four derivatives ..."""
COMMAND_AT = STEP_LAYOUT.at("command")
"""... the command: thrust [N], torque body [N m] ..."""
THRUST_AT = STEP_LAYOUT.at("command.thrust_n")
TORQUE_AT = STEP_LAYOUT.at("command.torque_b_nm")
APPLIED_AT = STEP_LAYOUT.at("applied")
"""... the actuation applied: thrust [N], torque body [N m], saturated (0/1) ..."""
APPLIED_TORQUE_AT = STEP_LAYOUT.at("applied.torque_b_nm")
DIAGNOSTICS_AT = STEP_LAYOUT.at("diagnostics")
"""... then :class:`~tracking.core.Diagnostics` field by field."""
H_AT = STEP_LAYOUT.at("diagnostics.h")
H_BEFORE_AT = STEP_LAYOUT.at("diagnostics.h_before")
JUMPED_AT = STEP_LAYOUT.at("diagnostics.jumped")
Q0_AT = STEP_LAYOUT.at("diagnostics.q0_wb")
"""``q0_wb`` after the step: with ``h``, the tracker's memory."""
POSITION_ERROR_AT = STEP_LAYOUT.at("diagnostics.position_error_m")
"""``|p - pd|`` [m] (Fig. 2)."""
OMEGA_ERROR_AT = STEP_LAYOUT.at("diagnostics.omega_error_rad_s")
"""``|omega - omega0|`` [rad/s] (Fig. 1)."""
SATURATED_AT = STEP_LAYOUT.at("applied.saturated")
"""1 if the actuators limited the command (0 in the controller's own record)."""
APPLIED_STOP = STEP_LAYOUT.stop("applied")


Record = tuple[float, ...]
"""The floats of a step record (:data:`STEP_LAYOUT`)."""


def command_of(record: Record) -> Command:
    """The command a step record holds."""
    m = TORQUE_AT
    return Command(record[THRUST_AT], (record[m], record[m + 1], record[m + 2]))


def memory_of(
    record: Record, applied: Wrench | None = None, estimate: Estimate | None = None
) -> TrackerMemory:
    """The tracker's memory after the step: ``q0`` and ``h`` from the record, with the
    motors' wrench and the estimator's state :func:`controller_step` returned beside it."""
    q = Q0_AT
    q0 = (record[q], record[q + 1], record[q + 2], record[q + 3])
    return TrackerMemory(q0_wb=q0, h=int(record[H_AT]), applied=applied, estimate=estimate)


def with_zero_command(record: Record) -> Record:
    """The record with its command and applied actuation zeroed (a refused command), the
    state, reference and diagnostics kept."""
    return record[:COMMAND_AT] + (0.0,) * (DIAGNOSTICS_AT - COMMAND_AT) + record[DIAGNOSTICS_AT:]


class FlightSetup(NamedTuple):
    """What :func:`controller_step` takes that stays the same over a flight."""

    reference_kind: int
    """The reference's kind (:func:`tracking.reference.evaluate`)."""
    reference_coeffs: tuple[float, ...]
    """And its coefficients."""
    gains_vector: np.ndarray
    """The tracker's gains (:func:`tracking.gains.gains_vector`)."""
    min_thrust_accel_m_s2: float
    """The Assumption 2 margin on ``|F|`` of eq. (6) [m/s^2]."""


@kernel
def controller_step(
    state: MeasuredState,
    flight: FlightSetup,
    t_s: float,
    latency_s: float,
    in_flight: np.ndarray,
    memory: StepMemory,
) -> tuple[float, tuple[float, ...], Wrench, Estimate]:
    """``(|F|, record, applied_next, estimate_next)`` for the measured ``state`` at ``t_s``:
    one sample of the hybrid tracker (Section IV, eqs. (6)-(14), Appendix A) as the flat step
    record, the motors' wrench at the next sample (:mod:`tracking.sampled`; ``memory.applied``
    at this one) and the estimator's state after it (:mod:`tracking.estimator`;
    ``memory.estimate`` before).

    The reference is :func:`tracking.reference.evaluate` at ``t_s``; ``|F|`` of eq. (6) is
    :func:`tracking.assumption2.thrust_accel_norm`; when it is below
    ``flight.min_thrust_accel_m_s2`` (or NaN) the tracker does not run (Assumption 2 watch)
    and the record holds the state and reference, NaN elsewhere. Otherwise the record holds
    what :func:`tracking.sampled.step` computed with ``latency_s`` and the commands
    ``in_flight``, each value where :func:`tracking.core.control` reports it.
    """
    gains = gains_from_vector(flight.gains_vector)
    kind, coeffs = flight.reference_kind, flight.reference_coeffs
    d = reference.evaluate(kind, coeffs, t_s)
    # the watch sees the estimate of the sample before (the tracker updates it when it runs)
    p0, v0 = sub(state.p_w, d[0]), sub(state.v_w, d[1])
    f_norm = thrust_accel_norm(p0, v0, d[2], gains, memory.estimate.accel_w)
    if not f_norm >= flight.min_thrust_accel_m_s2:
        n3, n4 = (_NAN, _NAN, _NAN), (_NAN, _NAN, _NAN, _NAN)
        n6 = n3 + n3
        n5 = (_NAN, _NAN, _NAN, _NAN, _NAN)
        unfilled = _record(
            state, d, n4, n4, n4, n3, n3, n4, n4, n3, n3, n3, n3, n3, n3, n6, n5, n3, n3, _NAN,
            n3,
        )  # fmt: skip
        return f_norm, unfilled, memory.applied, memory.estimate
    step = sampled.step(state, kind, coeffs, t_s, latency_s, in_flight, memory, gains)
    out, comp = step.measured, step.compensation
    terms, fb = out.terms, out.law
    command = (step.thrust_n,) + step.torque_b_nm  # noqa: RUF005 (numba: no star)
    head = (fb.h, out.h_before, 1.0 if out.jumped else 0.0, out.gap)
    energies = (terms.V0, fb.V1, fb.V2, out.V2_before)
    tail = (terms.thrust.T0,) + terms.thrust.r3  # noqa: RUF005
    position_error_m = law.norm(terms.p0)
    tail = tail + (position_error_m, law.omega_error(state.omega_b, terms.omega0))  # noqa: RUF005
    compensation = (
        comp.horizon_s, comp.latency_s, float(comp.level), comp.correction_rad_s, comp.contraction
    )  # fmt: skip
    est = step.estimate
    record = _record(
        state, d, command, head, energies,
        terms.p0, terms.v0, terms.q0, terms.q1, terms.omega0, terms.omega0_d,
        fb.omega1_star, fb.omega1_star_d, fb.omega1, fb.u2, tail, compensation,
        est.accel_w, est.alpha_b, mass_in_use(gains, est), est.inertia_factor_b,
    )  # fmt: skip
    return f_norm, record, step.applied_next, est


@kernel
def controller_step_into(
    p_w: Vec3,
    v_w: Vec3,
    q_wb: Quat,
    omega_b: Vec3,
    kind: int,
    coeffs: tuple[float, ...],
    t_s: float,
    q0_prev: Quat,
    has_q0: bool,
    h_prev: float,
    gains_vector: np.ndarray,
    min_thrust_accel_m_s2: float,
    latency_s: float,
    in_flight: np.ndarray,
    applied: Wrench,
    estimate: np.ndarray,
    estimate_next: np.ndarray,
) -> tuple[float, tuple[float, ...], Wrench]:
    """:func:`controller_step` for a caller in Python: the estimator's state comes in the
    array ``estimate`` and its state after the step is written to ``estimate_next`` (both
    :data:`~tracking.estimator.ESTIMATE_FLOATS` long, distinct; ``estimate`` is
    not changed), which saves the conversion of a named tuple at each call. Same values, bit
    for bit.

    The arguments are loose floats, tuples and arrays, not the records :func:`controller_step`
    takes, because a named tuple costs numba about 0.8 us to unbox at each call from Python:
    the records are built here, in compiled code, where they cost nothing."""
    state = MeasuredState(p_w, v_w, q_wb, omega_b)
    flight = FlightSetup(kind, coeffs, gains_vector, min_thrust_accel_m_s2)
    memory = StepMemory(q0_prev, has_q0, h_prev, applied, estimate_from(estimate))
    f_norm, record, applied_next, est = controller_step(
        state, flight, t_s, latency_s, in_flight, memory
    )
    write_estimate(est, estimate_next)
    return f_norm, record, applied_next


_NAN = float("nan")


@kernel
def _record(
    state: MeasuredState,
    d: tuple[Vec3, Vec3, Vec3, Vec3, Vec3],
    command: tuple[float, float, float, float],
    head: tuple[float, float, float, float],
    energies: tuple[float, float, float, float],
    p0: Vec3,
    v0: Vec3,
    q0: Quat,
    q1: Quat,
    omega0: Vec3,
    omega0_d: Vec3,
    omega1_star: Vec3,
    omega1_star_d: Vec3,
    omega1: Vec3,
    u2: Vec3,
    tail: tuple[float, float, float, float, float, float],
    compensation: tuple[float, float, float, float, float],
    accel_w: Vec3,
    alpha_b: Vec3,
    mass_kg: float,
    inertia_factor_b: Vec3,
) -> tuple[float, ...]:
    """The step record's floats in the order of :data:`STEP_LAYOUT` (its tests read them back
    field by field through it): state, reference, command, applied (the command, not
    saturated), ``h, h_before, jumped, jump_gap``, ``V0, V1, V2,
    V2_before``, the attitude and backstepping terms, ``T0, r3``, the two errors, the
    compensation's ``horizon_s, latency_s, level, correction_rad_s, contraction``, and the
    estimates of the unmodelled accelerations (:mod:`tracking.estimator`)."""
    return (
        state.p_w + state.v_w + state.q_wb + state.omega_b
        + d[0] + d[1] + d[2] + d[3] + d[4]
        + command + command + (0.0,)
        + head + energies
        + p0 + v0 + q0 + q1 + omega0 + omega0_d
        + omega1_star + omega1_star_d + omega1 + u2
        + tail + compensation + accel_w + alpha_b + (mass_kg,) + inertia_factor_b
    )  # fmt: skip
