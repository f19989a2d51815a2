"""The in-process simulation's steps as one compiled loop, a block of steps per call.

:func:`runtime.sim.simulate` without a per-step callback flies each step by calling the
kernels from Python: the controller's fused step
(:func:`tracking.flat.controller_step`), the actuators and eq. (2)
(:func:`plant.actuators.actuate`), the noise and the wire's float32. Calling them and
boxing their tuples costs some 18 us a step (a 60 s flight without its log: 0.27 s), against
about 4 us of math (0.06 s in this loop). :func:`fly_steps`
makes the same calls, in the same order with the same arguments, inside one compiled loop,
and writes each step's record (the log's step record, with the actuation applied) into an
array: the same flight and the same log, bit for bit (tested), in a fraction of the time.

It flies what the block-wise log covers: ideal actuators without a disturbance (a quad-X
vehicle logs its rotors, a disturbed one its wrench, at every step from Python).
"""

from __future__ import annotations

import math

import numpy as np

from base import vec3
from base._jit import kernel
from base.loop import MeasuredState
from base.quat import Quat
from link.actuator_controls import command_roundtrip_kernel
from link.odometry import state_roundtrip_kernel
from plant.actuators import ActuatorModel, actuate
from plant.dynamics import State, unpack
from plant.noise import NoiseVector, measured
from plant.params import VehicleModel
from plant.rotors import Rotors
from tracking import flat
from tracking.estimator import Estimate
from tracking.sampled import StepMemory, Wrench

STOPPED_NONFINITE = 1
"""``stopped`` of :func:`fly_steps`: the tracker's command at the last row was not finite
(that row holds the record as the tracker returned it; nothing was applied)."""

Memory = tuple[State, Rotors, Quat, bool, float, Wrench, Estimate]
"""What the loop carries from step to step: the vehicle's state and rotors, the tracker's
``q0``, whether it has one, ``h``, the motors' wrench it models and its estimator's state."""


@kernel
def fly_steps(
    memory: Memory,
    k_first: int,
    rows: int,
    n_steps: int,
    period_us: int,
    kind: int,
    coeffs: tuple[float, ...],
    gains_vector: np.ndarray,
    in_flight: np.ndarray,
    model: VehicleModel,
    act: ActuatorModel,
    dt_phys_s: float,
    substeps: int,
    noise: NoiseVector,
    noise_on: bool,
    quantize_wire: bool,
    thrust_scale_n: float,
    torque_scale_nm: tuple[float, float, float],
    records: np.ndarray,
) -> tuple[Memory, int, int, int]:
    """Steps ``k_first .. k_first + rows - 1`` (at most up to ``n_steps``), each record into a
    row of ``records``: ``(memory, rows written, saturated steps, stopped)``.

    Each step is :func:`runtime.sim.simulate`'s: the state measured (``noise`` when
    ``noise_on``), through the wire's float32 with ``quantize_wire``, the controller's step in
    lockstep (no Assumption 2 watch: margin 0), its command through the wire, then
    ``substeps`` physics steps under it (none after the last sample, ``k = n_steps``). The row
    is the step record with the actuation applied in place of the command's (the ``applied``
    section of ``flat.STEP_LAYOUT``: thrust, torque, 1 if the actuators limited it). A
    non-finite command stops the loop at its row (``stopped`` = :data:`STOPPED_NONFINITE`).
    """
    x, rotors, q0, has_q0, h, motors, estimate = memory
    flight = flat.FlightSetup(kind, coeffs, gains_vector, 0.0)  # lockstep: no watch
    c, m = flat.THRUST_AT, flat.TORQUE_AT
    a, a_torque, a_saturated = flat.APPLIED_AT, flat.APPLIED_TORQUE_AT, flat.SATURATED_AT
    q0_at, h_at = flat.Q0_AT, flat.H_AT
    saturated = 0
    for i in range(rows):
        k = k_first + i
        if k > n_steps:
            return (x, rotors, q0, has_q0, h, motors, estimate), i, saturated, 0
        t_us = k * period_us
        t_s = t_us / 1e6
        p, v, q, w = unpack(x)
        if noise_on:
            p, v, q, w = measured(p, v, q, w, k, noise)
        if quantize_wire:
            p, v, q, w = state_roundtrip_kernel(p, v, q, w)
        before = StepMemory(q0, has_q0, h, motors, estimate)
        _, record, motors, estimate = flat.controller_step(
            MeasuredState(p, v, q, w), flight, t_s, 0.0, in_flight, before
        )
        T, M = record[c], (record[m], record[m + 1], record[m + 2])
        if not (math.isfinite(T) and vec3.is_finite(M)):
            for j in range(len(record)):
                records[i, j] = record[j]
            return (x, rotors, q0, has_q0, h, motors, estimate), i + 1, saturated, STOPPED_NONFINITE
        if quantize_wire:
            T, M = command_roundtrip_kernel(T, M, thrust_scale_n, torque_scale_nm)
        n = substeps if k < n_steps else 0
        x, rotors, thrust, torque, flags = actuate(x, rotors, T, M, model, act, dt_phys_s, n)
        saturated += flags != 0
        q0 = (record[q0_at], record[q0_at + 1], record[q0_at + 2], record[q0_at + 3])
        has_q0 = True
        h = float(int(record[h_at]))
        for j in range(len(record)):
            records[i, j] = record[j]
        records[i, a] = thrust
        records[i, a_torque] = torque[0]
        records[i, a_torque + 1] = torque[1]
        records[i, a_torque + 2] = torque[2]
        records[i, a_saturated] = 1.0 if flags else 0.0
    return (x, rotors, q0, has_q0, h, motors, estimate), rows, saturated, 0
