"""Batch flights: many initial conditions through the same compiled kernels.

Global-convergence studies fly hundreds of initial conditions. Each flight here runs the very
kernels :func:`runtime.sim.simulate` calls one step at a time from Python
(:func:`tracking.sampled.step`, :func:`plant.integrate.propagate`,
:func:`tracking.reference.evaluate`, :func:`plant.actuators.apply_limits`), but
inside one compiled loop; threads spread the flights over the cores (the kernels release the GIL).
A batch flight and an in-process simulation of the same configuration give the same numbers
to the last bit (tested).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from base import quat
from base._jit import kernel
from base.loop import MeasuredState
from base.quat import Quat
from base.vec3 import dot, sub
from link.wire import ActuatorScale, command_roundtrip_kernel, state_roundtrip_kernel
from plant.actuators import ActuatorModel, actuate, hover_rotors
from plant.disturbance import DisturbanceVector
from plant.dynamics import pack
from plant.noise import NoiseVector, measured
from plant.params import VehicleModel
from plant.rotors import Rotors
from runtime.config import RunConfig
from tracking import law, reference, sampled
from tracking.estimator import NO_ESTIMATE
from tracking.gains import Gains
from tracking.sampled import StepMemory

N_OUT = 23
"""Columns of a flight summary row, see :class:`BatchResult`."""
HISTORY = 64
"""Commands a flight remembers for its prediction through the latency (rows of the table)."""


class BatchSetup(NamedTuple):
    """What every flight of a batch shares (:func:`fly_batch` documents each)."""

    gains: Gains
    model: VehicleModel
    act: ActuatorModel
    rotors0: Rotors
    kind: int
    coeffs: tuple[float, ...]
    rate_hz: float
    dt_phys_s: float
    substeps: int
    n_steps: int
    latency_steps: int
    quantize_wire: bool
    noise: NoiseVector
    """The noise's levels; each flight takes its own seed (:func:`_fly_range`)."""
    disturbance: DisturbanceVector
    """The disturbance; each flight takes its own gust seed."""
    thrust_scale_n: float
    torque_scale_nm: tuple[float, float, float]
    late_window_s: float
    ball_m: float


@kernel
def _shift_in(history: np.ndarray, count: int, row: tuple[float, ...]) -> int:
    """Append ``row`` to the oldest-first ``history`` (dropping the oldest when full)."""
    if count == history.shape[0]:
        for i in range(count - 1):
            for j in range(history.shape[1]):
                history[i, j] = history[i + 1, j]
        count -= 1
    for j in range(history.shape[1]):
        history[count, j] = row[j]
    return count + 1


@kernel
def _active(history: np.ndarray, count: int, t_s: float) -> int:
    """The row of the command acting at ``t_s``: the last applied by then (-1 if none)."""
    active = -1
    for i in range(count):
        if history[i, 0] <= t_s + 1e-12:
            active = i
    return active


@kernel
def fly(
    x0: tuple[float, ...],
    h0: float,
    setup: BatchSetup,
    noise: NoiseVector,
    disturbance: DisturbanceVector,
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """One flight of ``setup``, with this flight's ``noise`` and ``disturbance`` (their seeds
    its own); returns the final 13-state and a summary row (:class:`BatchResult`).

    The controller step is :func:`tracking.sampled.step` (the law, with the
    compensation ``gains.compensation`` chooses). Each command acts from ``latency_steps``
    physics steps after its state's time (0: lockstep, as :func:`runtime.sim.simulate`); the
    prediction is told that latency and the commands in flight exactly. With
    ``quantize_wire`` the state and the command pass the wire's float32 as in the pair; the
    state is measured with ``noise`` first (:mod:`plant.noise`, the vehicle's); the
    vehicle flies under ``disturbance`` (:mod:`plant.disturbance`).
    A flight that leaves the ``ball_m`` ball around the reference (or turns NaN) stops there.
    """
    gains, model, act = setup.gains, setup.model, setup.act
    kind, coeffs, rate_hz, n_steps = setup.kind, setup.coeffs, setup.rate_hz, setup.n_steps
    dt_phys_s, substeps, latency_steps = setup.dt_phys_s, setup.substeps, setup.latency_steps
    quantize_wire, ball_m = setup.quantize_wire, setup.ball_m
    x = x0
    h = h0
    q0 = quat.IDENTITY
    has_q0 = False
    jumps = 0
    max_pos = 0.0
    t_pos_01 = 0.0  # last time the position error was >= 0.1 m (then it stays below)
    t_pos_001 = 0.0
    t_omega_001 = 0.0
    pos_err = 0.0
    omega_err = 0.0
    late_pos = 0.0
    late_omega = 0.0
    escaped = False
    period = 1.0 / rate_hz
    latency = latency_steps * dt_phys_s
    late_from = n_steps * period - setup.late_window_s
    history = np.zeros((HISTORY, 5))
    count = 0
    rotors = setup.rotors0
    motors = (gains.mass_kg * gains.g, 0.0, 0.0, 0.0)  # the tracker's model: hover at the start
    estimate = NO_ESTIMATE
    saturated = 0
    q1_start = quat.IDENTITY
    q1_last = quat.IDENTITY
    travelled = 0.0
    height_loss = 0.0
    peak_thrust = 0.0
    peak_rate = 0.0
    late_torque_sq = 0.0  # sums over the late window: |torque|^2, |omega|^2 (true), samples
    late_rate_sq = 0.0
    late_count = 0
    # with noise the flight is judged on the true state (without, the measured one is the
    # truth: the same figures, bit for bit, as before the truth was kept apart)
    judge_truth = noise[0] > 0.0 or noise[1] > 0.0 or noise[2] > 0.0 or noise[3] > 0.0
    for k in range(n_steps + 1):
        t = k / rate_hz
        p_true = (x[0], x[1], x[2])
        v = (x[3], x[4], x[5])
        q = (x[6], x[7], x[8], x[9])
        w_true = (x[10], x[11], x[12])
        peak_rate = max(peak_rate, law.norm(w_true))  # the true rate, not the measured one
        p, v, q, w = measured(p_true, v, q, w_true, k, noise)
        if quantize_wire:
            p, v, q, w = state_roundtrip_kernel(p, v, q, w)
        memory = StepMemory(q0, has_q0, h, motors, estimate)
        out = sampled.step(
            MeasuredState(p, v, q, w), kind, coeffs, t, latency, history[:count], memory, gains
        )
        motors, estimate = out.applied_next, out.estimate
        terms = out.measured.terms
        q0 = terms.q0
        has_q0 = True
        h = out.measured.law.h
        if out.measured.jumped:
            jumps += 1
        p0 = terms.p0
        if judge_truth:  # p - pd and omega - omega0 of the true state
            p0 = sub(p_true, reference.evaluate(kind, coeffs, t)[0])
            w = w_true
        pos_err = law.norm(p0)
        omega_err = law.omega_error(w, terms.omega0)
        if k == 0:
            q1_start = terms.q1
        else:
            travelled += rotation_between(q1_last, terms.q1)
        q1_last = terms.q1
        height_loss = max(height_loss, -p0[2])
        max_pos = max(max_pos, pos_err)
        if pos_err >= 0.1:
            t_pos_01 = t
        if pos_err >= 0.01:
            t_pos_001 = t
        if omega_err >= 0.01:
            t_omega_001 = t
        if t >= late_from - 1e-9:
            late_pos = max(late_pos, pos_err)
            late_omega = max(late_omega, omega_err)
        if not pos_err < ball_m:  # NaN too
            escaped = True
            break
        thrust, torque = out.thrust_n, out.torque_b_nm
        if quantize_wire:
            thrust, torque = command_roundtrip_kernel(
                thrust, torque, setup.thrust_scale_n, setup.torque_scale_nm
            )
        peak_thrust = max(peak_thrust, thrust)
        if t >= late_from - 1e-9:
            late_torque_sq += dot(torque, torque)
            late_rate_sq += dot(w_true, w_true)
            late_count += 1
        if k == n_steps:
            break
        if latency_steps == 0:
            x, rotors, _, _, flags = actuate(
                x, rotors, thrust, torque, model, act, dt_phys_s, substeps, k * substeps,
                disturbance,
            )  # fmt: skip
            saturated += flags != 0
            continue
        count = _shift_in(history, count, (t + latency, thrust, torque[0], torque[1], torque[2]))
        for j in range(substeps):
            a = _active(history, count, t + j * dt_phys_s)
            if a < 0:
                cmd = (gains.mass_kg * gains.g, (0.0, 0.0, 0.0))  # before the first command
            else:
                cmd = (history[a, 1], (history[a, 2], history[a, 3], history[a, 4]))
            x, rotors, _, _, flags = actuate(
                x, rotors, cmd[0], cmd[1], model, act, dt_phys_s, 1, k * substeps + j, disturbance
            )
            saturated += flags != 0 and j == 0
    dt = 1.0 / rate_hz
    row = (
        pos_err,
        omega_err,
        max_pos,
        float(jumps),
        h,
        t_pos_01 + dt if max_pos >= 0.1 else 0.0,
        t_pos_001 + dt,
        t_omega_001 + dt,
        1.0 if math.isfinite(pos_err) else 0.0,
        float(n_steps) * dt,
        late_pos,
        late_omega,
        1.0 if escaped else 0.0,
        float(saturated),
        travelled,
        turn_from(q1_start, q1_last),
        rotation_between(quat.IDENTITY, q1_start),
        q1_start[0],
        height_loss,
        peak_thrust,
        peak_rate,
        math.sqrt(late_torque_sq / late_count) if late_count else math.nan,
        math.sqrt(late_rate_sq / late_count) if late_count else math.nan,
    )
    return x, row


@kernel
def rotation_between(a: Quat, b: Quat) -> float:
    """The angle [rad, 0..pi] of the rotation from ``a`` to ``b`` (either sign of either)."""
    dot = abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3])
    return 2.0 * math.acos(min(1.0, dot))


@kernel
def turn_from(a: Quat, b: Quat) -> float:
    """The angle [rad, 0..2 pi] that takes the unit quaternion ``a`` to ``b`` on S^3: ``2 pi``
    when ``b = -a`` (the same rotation, reached by a full turn: what unwinding does)."""
    dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
    return 2.0 * math.acos(max(-1.0, min(1.0, dot)))


@kernel
def _fly_range(
    start: int,
    stop: int,
    x0s: np.ndarray,
    h0s: np.ndarray,
    setup: BatchSetup,
    noise_seeds: np.ndarray,
    gust_seeds: np.ndarray,
    final: np.ndarray,
    rows: np.ndarray,
) -> None:
    """Flights ``start`` to ``stop`` into ``final`` and ``rows``, each with its seeds."""
    n, d = setup.noise, setup.disturbance
    for i in range(start, stop):
        flight_noise = (n[0], n[1], n[2], n[3], noise_seeds[i])
        flight_disturbance = (d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7], d[8], gust_seeds[i])
        r = x0s[i]
        x0 = (r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], r[9], r[10], r[11], r[12])
        x, row = fly(x0, h0s[i], setup, flight_noise, flight_disturbance)
        for j in range(13):
            final[i, j] = x[j]
        for j in range(N_OUT):
            rows[i, j] = row[j]


@dataclass(frozen=True)
class BatchResult:
    """Per-flight figures, one entry per initial condition (arrays of length N).

    The errors, settling times and the height lost are those of the true state when the
    configuration measures with noise (``[noise]``), of the state the tracker saw (which is
    then the same) otherwise."""

    final_state: np.ndarray
    """(N, 13): ``p_w, v_w, q_wb, omega_b`` at the end (where an escaped flight stopped)."""
    position_error_m: np.ndarray
    """Final ``|p - pd|``."""
    omega_error_rad_s: np.ndarray
    """Final ``|omega - omega0|``."""
    max_position_error_m: np.ndarray
    jumps: np.ndarray
    final_h: np.ndarray
    t_below_0_1_m_s: np.ndarray
    """Time after which ``|p - pd| < 0.1 m`` for good."""
    t_below_0_01_m_s: np.ndarray
    t_omega_below_0_01_s: np.ndarray
    finite: np.ndarray
    duration_s: np.ndarray
    late_max_position_error_m: np.ndarray
    """Largest ``|p - pd|`` over the last ``late_window_s`` of the flight."""
    late_max_omega_error_rad_s: np.ndarray
    """Largest ``|omega - omega0|`` over the same window."""
    escaped: np.ndarray
    """The flight left the ``ball_m`` ball around the reference (or turned NaN): diverged."""
    saturated_steps: np.ndarray
    """Control periods whose command the actuators could not make as it was (clamped, or the
    mixer gave something up: :func:`plant.actuators.actuate`'s flags)."""
    rotation_travelled_rad: np.ndarray
    """Length of the error rotation's path, ``q1 = q ⊗ q0^-1`` of the measured state: the sum of
    the angles between consecutive samples (rotations, so either sign of ``q1``)."""
    net_turn_rad: np.ndarray
    """Angle on S^3 from ``q1`` at the start to ``q1`` at the end, ``2 acos(q1(0) . q1(T))`` in
    [0, 2 pi]: near ``2 pi`` for a law that unwinds from ``q1(0)`` near ``-1``."""
    initial_error_angle_rad: np.ndarray
    """Angle of the error rotation at the start, ``2 acos|eta1(0)|`` in [0, pi]."""
    initial_eta1: np.ndarray
    """``eta1(0)``, the scalar part of ``q1`` at the start (its sign matters for ``h(0)``)."""
    height_loss_m: np.ndarray
    """Largest drop below the reference's height, ``max(-(p - pd)_z)`` (0 if never below)."""
    peak_thrust_n: np.ndarray
    """Largest thrust commanded (as sent: after the wire with ``quantize_wire``)."""
    peak_rate_rad_s: np.ndarray
    """Largest ``|omega|`` of the true state."""
    late_torque_rms_nm: np.ndarray
    """Root mean square of ``|M|``, the commanded torque, over the last ``late_window_s``
    (what measurement noise costs the actuators; NaN for a flight stopped before it)."""
    late_rate_rms_rad_s: np.ndarray
    """Root mean square of the true ``|omega|`` over the same window (how the vehicle shakes)."""


def fly_batch(
    config: RunConfig,
    x0s: np.ndarray,
    h0s: np.ndarray,
    *,
    workers: int | None = None,
    latency_s: float = 0.0,
    quantize_wire: bool = False,
    late_window_s: float = 5.0,
    ball_m: float = 20.0,
    noise_seeds: np.ndarray | None = None,
    gust_seeds: np.ndarray | None = None,
) -> BatchResult:
    """Fly ``config`` from each initial state ``x0s[i]`` (paper frame, 13-state) and ``h0s[i]``.

    ``latency_s`` (rounded to the physics step) delays each command after its state, as a
    real-time link does; ``quantize_wire`` passes state and command through the wire's
    float32 (:func:`link.wire.state_roundtrip`, :func:`~link.wire.command_roundtrip`).
    ``workers`` threads (default: one per core) share the flights. ``noise_seeds[i]``, when
    given, seeds flight ``i``'s measurement noise in place of ``[noise] seed``, and
    ``gust_seeds[i]`` its gusts in place of ``[disturbance] seed`` (integers below 2^53, so
    that the float the kernel carries holds them exactly).
    """
    x0s = np.ascontiguousarray(x0s, dtype=np.float64)
    if x0s.ndim != 2 or x0s.shape[1] != 13:
        raise ValueError(f"x0s must have shape (N, 13), got {x0s.shape}")
    h0s = np.ascontiguousarray(h0s, dtype=np.float64)
    latency_steps = round(latency_s / config.vehicle.physics_dt_s)
    if latency_steps < 0 or latency_s > (HISTORY - 2) * config.control_dt_s:
        raise ValueError(f"latency_s must be in [0, {(HISTORY - 2) * config.control_dt_s:g}] s")
    n = x0s.shape[0]
    seeds = _per_flight(noise_seeds, config.noise.vector()[4], n, "noise_seeds")
    gusts = _per_flight(gust_seeds, config.disturbance.vector()[9], n, "gust_seeds")
    final = np.empty((n, 13))
    rows = np.empty((n, N_OUT))
    scale = ActuatorScale.from_vehicle(config.vehicle)
    setup = BatchSetup(
        config.tracker.gains,
        config.vehicle.model(),
        ActuatorModel.from_params(config.vehicle),
        hover_rotors(config.vehicle),
        config.reference.kind,
        config.reference.coeffs(),
        config.tracker.rate_hz,
        config.vehicle.physics_dt_s,
        config.substeps,
        config.n_steps,
        latency_steps,
        quantize_wire,
        config.noise.vector(),
        config.disturbance.vector(),
        scale.thrust_scale_n,
        scale.torque_scale_nm,
        late_window_s,
        ball_m,
    )
    args = (x0s, h0s, setup, seeds, gusts, final, rows)
    # Kernels release the GIL (nogil), so threads over disjoint ranges use every core.
    n_workers = max(1, min(workers or os.cpu_count() or 1, n))
    if n_workers == 1:
        _fly_range(0, n, *args)
    else:
        # the pool's queue hands each range to the next idle thread
        with ThreadPoolExecutor(n_workers) as pool:
            futures = [pool.submit(_fly_range, a, b, *args) for a, b in _ranges(n, n_workers)]
            for f in futures:
                f.result()
    return BatchResult(final, *(rows[:, j] for j in range(N_OUT)))


def _ranges(n: int, workers: int) -> Iterator[tuple[int, int]]:
    """Consecutive ranges of the ``n`` flights, about 8 per worker (at least one flight each),
    that idle workers take in turn: flights differ in cost (an escaped one stops early, a
    transient halves the prediction's horizon), so a fixed share per worker would leave cores
    idle while the slowest share finishes. Each flight's numbers do not depend on its range."""
    size = max(1, n // (8 * workers))
    return ((a, min(a + size, n)) for a in range(0, n, size))


def _per_flight(given: np.ndarray | None, default: float, n: int, name: str) -> np.ndarray:
    """A seed per flight: ``given`` (checked: ``n`` integers in [0, 2^53)) or ``default``."""
    if given is None:
        return np.full(n, float(default))
    seeds = np.ascontiguousarray(given, dtype=np.float64)
    if seeds.shape != (n,) or not np.all((seeds >= 0) & (seeds < 2.0**53) & (seeds % 1 == 0)):
        raise ValueError(f"{name} must be {n} integers in [0, 2^53)")
    return seeds


def initial_state(config: RunConfig) -> np.ndarray:
    """The configuration's own initial state as a 13-vector."""
    ic = config.initial
    return np.array(pack(ic.p_w, ic.v_w, ic.q_wb, ic.omega_b))


def random_hard_starts(
    config: RunConfig, n: int, seed: int = 20261214
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` seeded hard initial conditions around the reference's start: ``(x0s, h0s)``.

    Position ``pd(0)`` plus uniform in +-5 m per axis, velocity uniform in +-3 m/s, attitude
    uniform on S^3 (either sign, any tilt: upside down included), body rate uniform in
    +-6 rad/s, ``h`` +-1 with equal odds.
    """
    rng = np.random.default_rng(seed)
    pd0 = np.array(config.reference.at(0.0)[0])
    x0s = np.empty((n, 13))
    x0s[:, 0:3] = pd0 + rng.uniform(-5.0, 5.0, (n, 3))
    x0s[:, 3:6] = rng.uniform(-3.0, 3.0, (n, 3))
    q = rng.normal(size=(n, 4))
    x0s[:, 6:10] = q / np.linalg.norm(q, axis=1, keepdims=True)
    x0s[:, 10:13] = rng.uniform(-6.0, 6.0, (n, 3))
    h0s = rng.choice([-1.0, 1.0], size=n)
    return x0s, h0s
