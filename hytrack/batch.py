"""Batch flights: many initial conditions through the same compiled kernels.

Global-convergence studies fly hundreds of initial conditions. Each flight here runs the very
kernels :func:`hytrack.sim.simulate` calls one step at a time from Python
(:func:`flightctl.tracker.law.step`, :func:`sitl.integrate.propagate`,
:func:`flightctl.reference.evaluate`, :func:`sitl.actuators.apply_limits`), but inside one
compiled loop; threads spread the flights over the cores (the kernels release the GIL).
A batch flight and an in-process simulation of the same configuration give the same numbers
to the last bit (tested).
"""

from __future__ import annotations

import itertools
import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from flightctl import quat
from flightctl._jit import kernel
from flightctl.reference import evaluate as reference_at
from flightctl.tracker import law
from flightctl.tracker.gains import Gains
from hytrack.config import RunConfig
from sitl.actuators import ActuatorLimits, apply_limits
from sitl.dynamics import pack
from sitl.integrate import propagate
from sitl.params import VehicleModel

N_OUT = 10
"""Columns of a flight summary row, see :class:`BatchResult`."""


@kernel
def fly(
    x0: tuple[float, ...],
    h0: float,
    gains: Gains,
    model: VehicleModel,
    max_thrust_n: float,
    max_torque_nm: tuple[float, float, float],
    kind: int,
    coeffs: tuple[float, ...],
    rate_hz: float,
    dt_phys_s: float,
    substeps: int,
    n_steps: int,
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """One flight; returns the final 13-state and a summary row (:class:`BatchResult`)."""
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
    for k in range(n_steps + 1):
        t = k / rate_hz
        ref = reference_at(kind, coeffs, t)
        p = (x[0], x[1], x[2])
        v = (x[3], x[4], x[5])
        q = (x[6], x[7], x[8], x[9])
        w = (x[10], x[11], x[12])
        out = law.step(p, v, q, w, ref[0], ref[1], ref[2], ref[3], ref[4], q0, has_q0, h, gains)
        q0 = out.terms.q0
        has_q0 = True
        h = out.law.h
        if out.jumped:
            jumps += 1
        pos_err = law.norm(out.terms.p0)
        omega_err = law.omega_error(w, out.terms.omega0)
        max_pos = max(max_pos, pos_err)
        if pos_err >= 0.1:
            t_pos_01 = t
        if pos_err >= 0.01:
            t_pos_001 = t
        if omega_err >= 0.01:
            t_omega_001 = t
        applied = apply_limits(out.law.thrust_n, out.law.torque_b_nm, max_thrust_n, max_torque_nm)
        if k < n_steps:
            x = propagate(x, applied[0], applied[1], model, dt_phys_s, substeps)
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
    )
    return x, row


@kernel
def _fly_range(
    start: int,
    stop: int,
    x0s: np.ndarray,
    h0s: np.ndarray,
    gains: Gains,
    model: VehicleModel,
    max_thrust_n: float,
    max_torque_nm: tuple[float, float, float],
    kind: int,
    coeffs: tuple[float, ...],
    rate_hz: float,
    dt_phys_s: float,
    substeps: int,
    n_steps: int,
    final: np.ndarray,
    rows: np.ndarray,
) -> None:
    for i in range(start, stop):
        r = x0s[i]
        x0 = (r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], r[9], r[10], r[11], r[12])
        x, row = fly(
            x0,
            h0s[i],
            gains,
            model,
            max_thrust_n,
            max_torque_nm,
            kind,
            coeffs,
            rate_hz,
            dt_phys_s,
            substeps,
            n_steps,
        )
        for j in range(13):
            final[i, j] = x[j]
        for j in range(N_OUT):
            rows[i, j] = row[j]


@dataclass(frozen=True)
class BatchResult:
    """Per-flight figures, one entry per initial condition (arrays of length N)."""

    final_state: np.ndarray
    """(N, 13): ``p_w, v_w, q_wb, omega_b`` at the end."""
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


def fly_batch(
    config: RunConfig, x0s: np.ndarray, h0s: np.ndarray, *, workers: int | None = None
) -> BatchResult:
    """Fly ``config`` from each initial state ``x0s[i]`` (paper frame, 13-state) and ``h0s[i]``.

    ``workers`` threads (default: one per core) share the flights.
    """
    x0s = np.ascontiguousarray(x0s, dtype=np.float64)
    if x0s.ndim != 2 or x0s.shape[1] != 13:
        raise ValueError(f"x0s must have shape (N, 13), got {x0s.shape}")
    h0s = np.ascontiguousarray(h0s, dtype=np.float64)
    n = x0s.shape[0]
    final = np.empty((n, 13))
    rows = np.empty((n, N_OUT))
    limits = ActuatorLimits.from_params(config.vehicle)
    args = (
        x0s,
        h0s,
        config.tracker.gains,
        config.vehicle.model(),
        limits.max_thrust_n,
        limits.max_torque_nm,
        config.reference.kind,
        config.reference.coeffs(),
        config.tracker.rate_hz,
        config.vehicle.physics_dt_s,
        config.substeps,
        config.n_steps,
        final,
        rows,
    )
    # Kernels release the GIL (nogil), so threads over disjoint ranges use every core.
    n_workers = max(1, min(workers or os.cpu_count() or 1, n))
    bounds = np.linspace(0, n, n_workers + 1).astype(int)
    if n_workers == 1:
        _fly_range(0, n, *args)
    else:
        with ThreadPoolExecutor(n_workers) as pool:
            futures = [
                pool.submit(_fly_range, int(a), int(b), *args)
                for a, b in itertools.pairwise(bounds)
            ]
            for f in futures:
                f.result()
    return BatchResult(final, *(rows[:, j] for j in range(N_OUT - 1)))


def initial_state(config: RunConfig) -> np.ndarray:
    """The configuration's own initial state as a 13-vector."""
    ic = config.initial
    return np.array(pack(ic.p_w, ic.v_w, ic.q_wb, ic.omega_b))
