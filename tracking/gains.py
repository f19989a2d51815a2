"""The numbers one tracker step needs, as a compiled-kernel argument.

:class:`tracking.params.TrackerParams` validates a configuration and builds a
:class:`Gains`; kernels read it by field name.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from base._jit import kernel
from base.records import FLOAT, INT, MAT3, VEC3, RecordLayout, floats
from base.vec3 import Mat3, Vec3

JUMP_RULE_PAPER = 0
"""Jump rule (A): the paper's abstract form, ``omega1`` held across the jump (docs/paper.md)."""
JUMP_RULE_MEASURED = 1
"""Jump rule (B): ``V2`` of the measured state for both ``h`` (docs/paper.md)."""

CONTROLLER_HYBRID = 0
"""``tracker.kind = "hybrid"``: the paper's hybrid law, (13) with hysteresis ``delta``."""
CONTROLLER_CONTINUOUS = 1
"""``"continuous"``: the same backstepping with ``h`` fixed at its initial value: no jumps."""
CONTROLLER_DISCONTINUOUS = 2
"""``"discontinuous"``: ``h = sign(eta1)`` at every step (``+1`` at ``eta1 = 0``): the
hysteresis-free switch."""
CONTROLLER_GEOMETRIC = 3
"""``"geometric"``: Lee, Leok and McClamroch's SE(3) tracking controller (:mod:`.geometric`)."""

ESTIMATOR_NONE = 0
"""``tracker.estimator = "none"``: the law with the model as it is (:mod:`.estimator`)."""
ESTIMATOR_OBSERVER = 1
"""``"observer"``: the unmodelled accelerations estimated and fed to the law (:mod:`.estimator`)."""

FILTER_NONE = 0
"""``tracker.state_filter = "none"``: the law is fed the state as measured."""
FILTER_KALMAN = 1
"""``"kalman"``: the law is fed the estimator's filtered position, velocity and body rate."""

COMPENSATION_NONE = 0
"""The law as printed, sampled and held: evaluated at the measured state (:mod:`.sampled`)."""
COMPENSATION_PREDICTIVE = 1
"""The law evaluated at the state predicted to the middle of its hold interval (:mod:`.sampled`)."""


class Gains(NamedTuple):
    """Tracker gains and the vehicle model the torque law inverts (all SI)."""

    K: float
    """Saturation level of ``sigma_K`` [m/s^2] (Definition 7)."""
    kp: float
    """Position gain [1/s^2] (Proposition 1; ``kp = c``)."""
    kv: float
    """Velocity gain [1/s] (Proposition 1; ``kv = a c / b``)."""
    a: float
    b: float
    c: float
    """``P = [[a, -b], [-b, c]]`` of eq. (16)."""
    k: float
    """Attitude gain ``k`` of eqs. (9), (10a), (14)."""
    Gamma: Mat3
    """Angular-rate gain ``Gamma`` of eq. (14) [1/s]."""
    delta: float
    """Hysteresis width ``delta`` of eq. (13), in ``(0, 4k)``."""
    jump_rule: int
    """:data:`JUMP_RULE_PAPER` or :data:`JUMP_RULE_MEASURED`."""
    mass_kg: float
    J: Mat3
    """Inertia tensor [kg m^2], body frame."""
    g: float
    """Gravity [m/s^2]."""
    J_inv: Mat3
    """``J^-1`` [1/(kg m^2)], for the prediction's eq. (2d)."""
    period_s: float
    """Control period ``T_s`` [s]: each command is held this long (:mod:`.sampled`)."""
    compensation: int
    """:data:`COMPENSATION_NONE` or :data:`COMPENSATION_PREDICTIVE`."""
    prediction_iterations: int
    """Corrections of the predicted command per horizon (:mod:`.sampled`), >= 2."""
    prediction_contraction: float
    """A prediction is trusted when its last correction is at most this share of the one
    before (:mod:`.sampled`), in (0, 1)."""
    prediction_halvings: int
    """Times the hold part of the horizon is halved before the base point is used."""
    prediction_step_s: float
    """Largest RK4 step of the prediction [s]."""
    coupling: float
    """``beta``: the weight of ``V0`` in ``V1`` (10a), 1 in the paper (:mod:`.backstepping`)."""
    thrust_cut: int
    """1: no thrust while ``b3`` points away from ``r3`` (:mod:`.backstepping`); 0: ``T = T0``."""
    yaw_reanchor_rad: float
    """Re-anchor the heading of ``q0`` when ``q1``'s twist about ``r3`` exceeds this [rad]
    (:mod:`.attitude`); 0: never (the paper's law)."""
    motor_time_constant_s: float
    """The motors' first-order lag the prediction models [s] (:mod:`.sampled`); 0: the
    actuators deliver each command at once (ideal actuators)."""
    motor_lead: float
    """Share of the motors' lag the command inverts, in [0, 1) (:mod:`.sampled`)."""
    kind: int
    """:data:`CONTROLLER_HYBRID`, :data:`CONTROLLER_CONTINUOUS`,
    :data:`CONTROLLER_DISCONTINUOUS` (:mod:`.hybrid`) or :data:`CONTROLLER_GEOMETRIC`."""
    geometric_kx: float
    """``k_x`` [N/m] of :mod:`.geometric`; then ``k_v`` [N s/m], ``k_R`` [N m], ``k_W`` [N m s]."""
    geometric_kv: float
    geometric_kR: float
    geometric_kW: float
    estimator: int
    """:data:`ESTIMATOR_NONE` or :data:`ESTIMATOR_OBSERVER` (:mod:`.estimator`)."""
    estimator_bandwidth_rad_s: float
    """Bandwidth of the translational observer [rad/s] (:mod:`.estimator`)."""
    estimator_rate_bandwidth_rad_s: float
    """Bandwidth of the rotational observer [rad/s]."""
    estimator_max_accel_m_s2: float
    """Bound of each component of the unmodelled acceleration's estimate [m/s^2]."""
    estimator_max_lift_m_s2: float
    """Bound of its upward component [m/s^2] (Assumption 2, :mod:`.estimator`)."""
    estimator_max_alpha_rad_s2: float
    """Bound of each component of the unmodelled angular acceleration's estimate [rad/s^2]."""
    envelope_quadx: int
    """What the vehicle's actuators can make, as the estimator models it (:mod:`.estimator`):
    1, a quad-X mixer (the rotors below); 0, ideal actuators within the limits below."""
    envelope_max_thrust_n: float
    """Ideal actuators: the largest collective thrust [N] (``inf``: none)."""
    envelope_max_torque_nm: Vec3
    """Ideal actuators: the largest torque about each body axis [N m] (``inf``: none)."""
    envelope_rotors: Vec3
    """Quad-X: arm [m], one rotor's largest thrust [N], yaw torque per newton [m]."""
    state_filter: int = 0
    """:data:`FILTER_NONE` or :data:`FILTER_KALMAN`: the law is fed the measured state, or
    the estimator's filtered one (:mod:`.estimator`, the state filter)."""
    filter_noise: tuple[float, float, float, float, float] = (0.0,) * 5
    """The state filter's translation model per world axis, ``(s_a, s_j, s_p, s_v,
    P_aa0)``: the process noise (the acceleration the model misses in a sample [m/s^2], the
    change per second of the unmodelled one [m/s^3]), the measurement's standard deviations
    (position [m], velocity [m/s]) and the variance the unmodelled acceleration starts with
    (its steady-state one) [(m/s^2)^2] (:mod:`.estimator`, the state filter)."""
    filter_rotation_noise: tuple[float, float, float, float, float] = (0.0,) * 5
    """The same for the rotation per body axis: angular acceleration [rad/s^2] and its
    change [rad/s^3], attitude [rad] and body rate [rad/s], the starting variance of the
    unmodelled angular acceleration [(rad/s^2)^2]."""
    filter_smoothing_rad_s: float = 0.0
    """The corner [rad/s] of the low-pass the state filter's corrections of position,
    velocity, attitude and rate pass through (0: applied at once)."""


GAINS_LAYOUT = RecordLayout(
    (
        ("K", FLOAT, "m/s^2"),
        ("kp", FLOAT, "1/s^2"),
        ("kv", FLOAT, "1/s"),
        ("a", FLOAT, "-"),
        ("b", FLOAT, "-"),
        ("c", FLOAT, "-"),
        ("k", FLOAT, "-"),
        ("Gamma", MAT3, "1/s"),
        ("delta", FLOAT, "-"),
        ("jump_rule", INT, "-"),
        ("mass_kg", FLOAT, "kg"),
        ("J", MAT3, "kg m^2"),
        ("g", FLOAT, "m/s^2"),
        ("J_inv", MAT3, "1/(kg m^2)"),
        ("period_s", FLOAT, "s"),
        ("compensation", INT, "-"),
        ("prediction_iterations", INT, "-"),
        ("prediction_contraction", FLOAT, "-"),
        ("prediction_halvings", INT, "-"),
        ("prediction_step_s", FLOAT, "s"),
        ("coupling", FLOAT, "-"),
        ("thrust_cut", INT, "-"),
        ("yaw_reanchor_rad", FLOAT, "rad"),
        ("motor_time_constant_s", FLOAT, "s"),
        ("motor_lead", FLOAT, "-"),
        ("kind", INT, "-"),
        ("geometric_kx", FLOAT, "N/m"),
        ("geometric_kv", FLOAT, "N s/m"),
        ("geometric_kR", FLOAT, "N m"),
        ("geometric_kW", FLOAT, "N m s"),
        ("estimator", INT, "-"),
        ("estimator_bandwidth_rad_s", FLOAT, "rad/s"),
        ("estimator_rate_bandwidth_rad_s", FLOAT, "rad/s"),
        ("estimator_max_accel_m_s2", FLOAT, "m/s^2"),
        ("estimator_max_lift_m_s2", FLOAT, "m/s^2"),
        ("estimator_max_alpha_rad_s2", FLOAT, "rad/s^2"),
        ("envelope_quadx", INT, "-"),
        ("envelope_max_thrust_n", FLOAT, "N"),
        ("envelope_max_torque_nm", VEC3, "N m"),
        ("envelope_rotors", VEC3, "m, N, m"),
        ("state_filter", INT, "-"),
        ("filter_noise", floats(5), "m/s^2, m/s^3, m, m/s, (m/s^2)^2"),
        ("filter_rotation_noise", floats(5), "rad/s^2, rad/s^3, rad, rad/s, (rad/s^2)^2"),
        ("filter_smoothing_rad_s", FLOAT, "rad/s"),
    )
)
"""The floats of :func:`gains_vector`, declared once: the fields of :class:`Gains` in order
(checked at import), matrices row by row, ints exact as floats; units as in its docstrings
(``envelope_rotors``: arm [m], thrust [N], yaw torque per newton [m])."""
GAINS_LAYOUT.check_fields_of(Gains)

GAINS_VECTOR_WIDTH = GAINS_LAYOUT.width
"""Floats in :func:`gains_vector`."""

_AT = GAINS_LAYOUT.offsets(Gains)
"""A :class:`Gains` of each field's first slot in the vector (:meth:`RecordLayout.offsets`)."""


def gains_vector(gains: Gains) -> np.ndarray:
    """:class:`Gains` as one float64 array (:data:`GAINS_LAYOUT`; ``jump_rule`` exact as a float).

    Handing a kernel a named tuple of matrices costs a few microseconds per call to unbox;
    an array costs a fraction of one. :func:`gains_from_vector` rebuilds the same tuple inside
    the kernel (round trip tested).
    """
    values = GAINS_LAYOUT.floats_of(gains._asdict())
    out = np.array(values, dtype=np.float64)
    assert out.shape == (GAINS_VECTOR_WIDTH,)
    return out


@kernel
def _vec3(a: np.ndarray, at: int) -> Vec3:
    return (a[at], a[at + 1], a[at + 2])


@kernel
def _mat3(a: np.ndarray, at: int) -> Mat3:
    return (_vec3(a, at), _vec3(a, at + 3), _vec3(a, at + 6))


@kernel
def gains_from_vector(a: np.ndarray) -> Gains:
    """The :class:`Gains` that :func:`gains_vector` flattened, each field from its slots in
    :data:`GAINS_LAYOUT`."""
    o = _AT
    f, r = o.filter_noise, o.filter_rotation_noise
    return Gains(
        a[o.K], a[o.kp], a[o.kv], a[o.a], a[o.b], a[o.c], a[o.k], _mat3(a, o.Gamma), a[o.delta],
        int(a[o.jump_rule]), a[o.mass_kg], _mat3(a, o.J), a[o.g], _mat3(a, o.J_inv),
        a[o.period_s], int(a[o.compensation]), int(a[o.prediction_iterations]),
        a[o.prediction_contraction], int(a[o.prediction_halvings]), a[o.prediction_step_s],
        a[o.coupling], int(a[o.thrust_cut]), a[o.yaw_reanchor_rad], a[o.motor_time_constant_s],
        a[o.motor_lead], int(a[o.kind]), a[o.geometric_kx], a[o.geometric_kv],
        a[o.geometric_kR], a[o.geometric_kW], int(a[o.estimator]),
        a[o.estimator_bandwidth_rad_s], a[o.estimator_rate_bandwidth_rad_s],
        a[o.estimator_max_accel_m_s2], a[o.estimator_max_lift_m_s2],
        a[o.estimator_max_alpha_rad_s2], int(a[o.envelope_quadx]), a[o.envelope_max_thrust_n],
        _vec3(a, o.envelope_max_torque_nm), _vec3(a, o.envelope_rotors), int(a[o.state_filter]),
        (a[f], a[f + 1], a[f + 2], a[f + 3], a[f + 4]),
        (a[r], a[r + 1], a[r + 2], a[r + 3], a[r + 4]), a[o.filter_smoothing_rad_s],
    )  # fmt: skip
