"""Controller telemetry as plain messages for :mod:`logs` (topics of ``docs/telemetry.md``).

Pure functions: the tracker's dataclasses in, JSON-ready dicts out. Frames and units are the
paper's (world ENU z up, body FLU, SI), named in the field names.
"""

from __future__ import annotations

from typing import Any

from base.loop import Command, ReferenceSample, VehicleState
from tracking.core import Diagnostics


def vehicle_state_message(t_s: float, state: VehicleState) -> dict[str, Any]:
    return {
        "t_s": t_s,
        "p_w_m": state.p_w,
        "v_w_m_s": state.v_w,
        "q_wb": state.q_wb,
        "omega_b_rad_s": state.omega_b,
    }


def reference_message(t_s: float, ref: ReferenceSample) -> dict[str, Any]:
    return {
        "t_s": t_s,
        "p_w_m": ref.p_w,
        "v_w_m_s": ref.v_w,
        "a_w_m_s2": ref.a_w,
        "jerk_w_m_s3": ref.jerk_w,
        "snap_w_m_s4": ref.snap_w,
    }


def command_message(
    t_s: float,
    command: Command,
    thrust_applied_n: float,
    torque_applied_b_nm: tuple[float, float, float],
    saturated: bool,
) -> dict[str, Any]:
    return {
        "t_s": t_s,
        "thrust_n": command.thrust_n,
        "torque_b_nm": command.torque_b_nm,
        "thrust_applied_n": thrust_applied_n,
        "torque_applied_b_nm": torque_applied_b_nm,
        "saturated": saturated,
    }


def tracker_message(t_s: float, d: Diagnostics) -> dict[str, Any]:
    return {
        "t_s": t_s,
        "h": d.h,
        "jump": d.jumped,
        "V0": d.V0,
        "V1": d.V1,
        "V2": d.V2,
        "jump_gap": d.jump_gap,
        "p0_w_m": d.p0_w,
        "v0_w_m_s": d.v0_w,
        "position_error_m": d.position_error_m,
        "q0_wb": d.q0_wb,
        "q1": d.q1,
        "omega0_b_rad_s": d.omega0_b,
        "omega0_dot_b_rad_s2": d.omega0_dot_b,
        "omega1_star_rad_s": d.omega1_star_w,
        "omega1_rad_s": d.omega1_w,
        "omega_error_rad_s": d.omega_error_rad_s,
        "T0_n": d.T0_n,
        "thrust_dir_w": d.thrust_dir_w,
        "horizon_s": d.horizon_s,
        "latency_s": d.latency_s,
        "compensation_level": d.compensation_level,
        "correction_rad_s": d.correction_rad_s,
        "accel_estimate_w_m_s2": d.accel_estimate_w,
        "alpha_estimate_b_rad_s2": d.alpha_estimate_b,
        "mass_estimate_kg": d.mass_estimate_kg,
        "inertia_factor_b": d.inertia_factor_b,
    }


def jump_message(t_s: float, d: Diagnostics, rule: str) -> dict[str, Any]:
    return {
        "t_s": t_s,
        "h_before": d.h_before,
        "h_after": d.h,
        "V2_before": d.V2_before,
        "V2_after": d.V2,
        "eta1": d.q1[0],
        "rule": rule,
    }
