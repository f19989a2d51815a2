"""The tracker as pure functions:

    step(state, reference, memory, params) -> (command, memory, diagnostics)
    control(state, t_s, trajectory, memory, params, latency_s, in_flight) -> (same)

State, reference and memory in; command, new memory and diagnostics out; no I/O, no clock,
no hidden state. ``memory`` holds the controller's own states of the paper: the reference
attitude ``q0`` and the logic variable ``h`` (Section III-IV). All values are SI, in the
paper's frames (world z up, thrust along body +z); see :mod:`base.quat`.

:func:`step` is the paper's law at one instant: the command for the state it is given.
:func:`control` is what the controller runs at each sample: with ``tracker.compensation =
"predictive"`` (the default) the law evaluated where its command will act, over the hold
interval and the latency (:mod:`tracking.sampled`); with ``"none"``, :func:`step`.
It needs the trajectory (``pd`` at other times than the sample), not one reference sample.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from base.loop import Command, MeasuredState, ReferenceSample, VehicleState
from base.quat import IDENTITY, Quat
from base.vec3 import Vec3
from tracking import law, sampled
from tracking.estimator import NO_ESTIMATE, Estimate, mass_in_use
from tracking.sampled import StepMemory

if TYPE_CHECKING:
    from tracking.params import TrackerParams


@dataclass(frozen=True, slots=True)
class TrackerMemory:
    """The controller's states: ``q0`` (None before the first step) and ``h`` in {-1, +1};
    for the prediction, the motors' wrench at the sample (None: hover, where a vehicle's
    motors start; :mod:`~.sampled`, the motors); and the estimator's state (None: before its
    first sample; :mod:`~.estimator`)."""

    q0_wb: Quat | None
    h: int
    applied: sampled.Wrench | None = None
    estimate: Estimate | None = None


def hover_wrench(params: TrackerParams) -> sampled.Wrench:
    """``(m g, 0, 0, 0)``: the motors of a vehicle at rest in hover."""
    return (params.mass_kg * params.gravity_m_s2, 0.0, 0.0, 0.0)


def initial_memory(h: int = 1) -> TrackerMemory:
    """Memory of a controller that has not run yet: ``q0`` is set at the first step."""
    if h not in (-1, 1):
        raise ValueError(f"h must be -1 or +1, got {h!r}")
    return TrackerMemory(q0_wb=None, h=h)


@dataclass(frozen=True, slots=True)
class Diagnostics:
    """What one step computed, for telemetry and tests (frames as in :mod:`~.law`)."""

    h: int
    """``h`` after the jump logic of this step."""
    h_before: int
    jumped: bool
    jump_gap: float
    """``V2(h_before) - min V2`` under the jump rule, compared with ``delta`` (13)."""
    V0: float
    V1: float
    V2: float
    """Physical ``V2`` with the ``h`` in use after this step."""
    V2_before: float
    """Physical ``V2`` with ``h_before``."""
    p0_w: Vec3
    v0_w: Vec3
    q0_wb: Quat
    q1: Quat
    omega0_b: Vec3
    omega0_dot_b: Vec3
    omega1_star_w: Vec3
    omega1_star_dot_w: Vec3
    omega1_w: Vec3
    u2_w: Vec3
    T0_n: float
    thrust_dir_w: Vec3
    """``r3 = R0 e3`` (6b)."""
    position_error_m: float
    omega_error_rad_s: float
    horizon_s: float = 0.0
    """Sampled-data compensation (:mod:`~tracking.sampled`): from the sample to
    where the command was evaluated [s]; 0 for the plain law."""
    latency_s: float = 0.0
    """The latency the prediction covered [s]."""
    compensation_level: int = sampled.LEVEL_OFF
    """0: the half period trusted; ``n``: halved ``n`` times; -1: the base point; -2: off."""
    correction_rad_s: float = 0.0
    """The prediction's last correction of the body rate [rad/s]."""
    contraction: float = 0.0
    """Its ratio to the correction before."""
    accel_estimate_w: Vec3 = (0.0, 0.0, 0.0)
    """The estimate of the unmodelled translational acceleration the law used [m/s^2],
    world (:mod:`~tracking.estimator`; zero without one)."""
    alpha_estimate_b: Vec3 = (0.0, 0.0, 0.0)
    """The estimate of the unmodelled angular acceleration the law used [rad/s^2], body."""
    mass_estimate_kg: float = 0.0
    """The mass the law used [kg]: the estimate, or the model's without one."""
    inertia_factor_b: Vec3 = (1.0, 1.0, 1.0)
    """Each body axis's inertia the law used, as a factor of the model's [-]."""


class Trajectory(Protocol):
    """A reference trajectory as the kernels take it (:mod:`tracking.reference`)."""

    @property
    def kind(self) -> int: ...

    def coeffs(self) -> tuple[float, ...]: ...


@dataclass(frozen=True, slots=True)
class SentCommand:
    """A command already sent, for the prediction: when it starts to act and what it is."""

    apply_at_s: float
    """On the samples' clock (simulated time) [s]."""
    command: Command


def in_flight_table(commands: Sequence[SentCommand]) -> np.ndarray:
    """The kernel's table of commands in flight (:func:`~.sampled.through_in_flight`),
    sorted by ``apply_at_s``."""
    table = np.empty((len(commands), sampled.IN_FLIGHT_COLUMNS))
    for i, c in enumerate(sorted(commands, key=lambda c: c.apply_at_s)):
        table[i] = (c.apply_at_s, c.command.thrust_n, *c.command.torque_b_nm)
    return table


NO_COMMANDS_IN_FLIGHT = np.empty((0, sampled.IN_FLIGHT_COLUMNS))
"""Lockstep: every command acts from its own state's time."""


def step(
    state: VehicleState,
    reference: ReferenceSample,
    memory: TrackerMemory,
    params: TrackerParams,
) -> tuple[Command, TrackerMemory, Diagnostics]:
    """Run one sample of the hybrid tracker (Section IV, eqs. (6)-(14), Appendix A): the
    paper's law at one instant, without the sampled-data compensation or the estimator.

    Parameters
    ----------
    state
        The measured vehicle state.
    reference
        ``pd`` and its derivatives at the same instant.
    memory
        ``q0`` from the previous step (None at the first) and ``h``.
    params
        Validated tracker parameters.

    Returns
    -------
    command
        ``T = T0`` and the torque of the input transformation of Section IV.
    memory
        ``q0`` carried to this step and ``h`` after the jump logic (13).
    diagnostics
        See :class:`Diagnostics`.
    """
    has_q0 = memory.q0_wb is not None
    out = law.step(
        state.p_w,
        state.v_w,
        state.q_wb,
        state.omega_b,
        reference.p_w,
        reference.v_w,
        reference.a_w,
        reference.jerk_w,
        reference.snap_w,
        memory.q0_wb if has_q0 else IDENTITY,
        has_q0,
        float(memory.h),
        params.gains,
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0),
    )
    command = Command(thrust_n=out.law.thrust_n, torque_b_nm=out.law.torque_b_nm)
    diagnostics = _diagnostics(state, out, None, NO_ESTIMATE, params)
    return command, TrackerMemory(q0_wb=out.terms.q0, h=diagnostics.h), diagnostics


def control(
    state: VehicleState,
    t_s: float,
    trajectory: Trajectory,
    memory: TrackerMemory,
    params: TrackerParams,
    *,
    latency_s: float = 0.0,
    in_flight: Sequence[SentCommand] = (),
) -> tuple[Command, TrackerMemory, Diagnostics]:
    """One controller sample at ``t_s`` (:mod:`tracking.sampled`).

    Parameters
    ----------
    state
        The measured vehicle state at ``t_s``.
    t_s
        Its time [s] (simulated time, the clock of ``apply_at_s``).
    trajectory
        ``pd(t)`` for the law at ``t_s`` and at the prediction's horizon.
    memory
        ``q0`` (None at the first step) and ``h``.
    params
        Validated tracker parameters; ``params.compensation`` chooses the law.
    latency_s
        ``d``: from the sample until its command starts to act [s] (0 in lockstep).
    in_flight
        The commands already sent that may act in ``[t_s, t_s + latency_s]``.

    Returns
    -------
    command, memory, diagnostics
        As :func:`step`; the diagnostics are of the measured state (the hybrid logic runs
        there), with the compensation's fields filled in.
    """
    has_q0 = memory.q0_wb is not None
    table = in_flight_table(in_flight) if in_flight else NO_COMMANDS_IN_FLIGHT
    memory_before = StepMemory(
        memory.q0_wb if has_q0 else IDENTITY,
        has_q0,
        float(memory.h),
        memory.applied if memory.applied is not None else hover_wrench(params),
        memory.estimate if memory.estimate is not None else NO_ESTIMATE,
    )
    measured = MeasuredState(state.p_w, state.v_w, state.q_wb, state.omega_b)
    out = sampled.step(
        measured, trajectory.kind, trajectory.coeffs(), t_s, latency_s, table, memory_before,
        params.gains,
    )  # fmt: skip
    diagnostics = _diagnostics(state, out.measured, out.compensation, out.estimate, params)
    command = Command(thrust_n=out.thrust_n, torque_b_nm=out.torque_b_nm)
    after = TrackerMemory(
        q0_wb=out.measured.terms.q0, h=diagnostics.h, applied=out.applied_next,
        estimate=out.estimate,
    )  # fmt: skip
    return command, after, diagnostics


def _diagnostics(
    state: VehicleState,
    out: law.StepOutput,
    comp: sampled.Compensation | None,
    estimate: Estimate,
    params: TrackerParams,
) -> Diagnostics:
    """The diagnostics of a step at the measured ``state`` (and of its compensation and
    estimate)."""
    terms, fb = out.terms, out.law
    extra = {}
    if comp is not None:
        extra = {
            "horizon_s": comp.horizon_s,
            "latency_s": comp.latency_s,
            "compensation_level": int(comp.level),
            "correction_rad_s": comp.correction_rad_s,
            "contraction": comp.contraction,
        }
    return Diagnostics(
        h=int(fb.h),
        h_before=int(out.h_before),
        jumped=out.jumped,
        jump_gap=out.gap,
        V0=terms.V0,
        V1=fb.V1,
        V2=fb.V2,
        V2_before=out.V2_before,
        p0_w=terms.p0,
        v0_w=terms.v0,
        q0_wb=terms.q0,
        q1=terms.q1,
        omega0_b=terms.omega0,
        omega0_dot_b=terms.omega0_d,
        omega1_star_w=fb.omega1_star,
        omega1_star_dot_w=fb.omega1_star_d,
        omega1_w=fb.omega1,
        u2_w=fb.u2,
        T0_n=terms.thrust.T0,
        thrust_dir_w=terms.thrust.r3,
        position_error_m=law.norm(terms.p0),
        omega_error_rad_s=law.omega_error(state.omega_b, terms.omega0),
        **extra,
        accel_estimate_w=estimate.accel_w,
        alpha_estimate_b=estimate.alpha_b,
        mass_estimate_kg=mass_in_use(params.gains, estimate),
        inertia_factor_b=estimate.inertia_factor_b,
    )


def initial_reference_attitude(
    state: VehicleState, reference: ReferenceSample, params: TrackerParams
) -> Quat:
    """``q0`` that :func:`step` sets at its first call from ``state`` (``R0(0)``, yaw zero).

    The thrust direction (6b) depends on position and velocity only, so the attitude and
    rate of ``state`` do not matter here. Section V starts the vehicle at ``q(0) = -q0(0)``.
    """
    thrust = law.thrust_reference(
        law.sub(state.p_w, reference.p_w),
        law.sub(state.v_w, reference.v_w),
        state.q_wb,
        state.omega_b,
        reference.a_w,
        reference.jerk_w,
        reference.snap_w,
        params.gains,
        (0.0, 0.0, 0.0),
    )
    return law.initial_q0(thrust.r3)
