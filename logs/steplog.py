"""One controller step into the MCAP log: the same topics from the simulation and the process."""

from __future__ import annotations

from typing import Protocol

from base.loop import Command, ReferenceSample, VehicleState
from base.vec3 import Vec3
from logs import schemas, telemetry
from tracking.core import Diagnostics

VIEW_PERIOD_US = 20_000
"""The viewing topics (``/vehicle/pose``, ``/reference/pose``, ``/tf``: Foxglove's 3D panel)
are logged at most every 20 ms of simulated time (50 Hz), at the first step of each period:
they exist for viewing, and every value they hold is also on ``/vehicle/state``,
``/reference`` and ``/tracker`` at every step."""


def view_due(t_us: int, next_view_us: int) -> tuple[bool, int]:
    """Whether the step at ``t_us`` logs the viewing topics, and the next such time [us]."""
    if t_us < next_view_us:
        return False, next_view_us
    return True, t_us - t_us % VIEW_PERIOD_US + VIEW_PERIOD_US


class StepWriter(Protocol):
    def write(self, topic: str, log_time_ns: int, message: dict) -> None: ...

    def write_log(
        self, log_time_ns: int, level: schemas.LogLevel | int, message: str, *, name: str = ...
    ) -> None: ...


def log_step(
    writer: StepWriter,
    t_us: int,
    state: VehicleState,
    ref: ReferenceSample,
    command: Command,
    applied: tuple[float, Vec3, bool],
    diag: Diagnostics,
    rule: str,
    next_view_us: int = 0,
) -> int:
    """Write the step at ``t_us`` [us]: state, reference, command, tracker, the Foxglove poses
    and transform when due (:func:`view_due`, from ``next_view_us``), and on a jump the jump
    event and a ``/log`` line; returns the next viewing time [us].

    ``applied`` is ``(thrust_n, torque_b_nm, saturated)`` after the actuator model, where the
    writer knows it (the in-process simulation); the controller process logs its command.
    """
    t_s = t_us / 1e6
    t_ns = t_us * 1000
    write = writer.write
    thrust, torque, saturated = applied
    write(schemas.VEHICLE_STATE, t_ns, telemetry.vehicle_state_message(t_s, state))
    write(schemas.REFERENCE, t_ns, telemetry.reference_message(t_s, ref))
    write(schemas.COMMAND, t_ns, telemetry.command_message(t_s, command, thrust, torque, saturated))
    write(schemas.TRACKER, t_ns, telemetry.tracker_message(t_s, diag))
    due, next_view_us = view_due(t_us, next_view_us)
    if due:
        write(schemas.VEHICLE_POSE, t_ns, schemas.pose_in_frame(t_ns, state.p_w, state.q_wb))
        write(schemas.TRANSFORM, t_ns, schemas.frame_transform(t_ns, state.p_w, state.q_wb))
        write(schemas.REFERENCE_POSE, t_ns, schemas.pose_in_frame(t_ns, ref.p_w, diag.q0_wb))
    if diag.jumped:
        write(schemas.JUMP_EVENT, t_ns, telemetry.jump_message(t_s, diag, rule))
        writer.write_log(
            t_ns,
            schemas.LogLevel.INFO,
            f"jump at t = {t_s:.3f} s: h {diag.h_before:+d} -> {diag.h:+d}"
            f" (gap {diag.jump_gap:.3f} >= delta)",
            name="tracker",
        )
    return next_view_us
