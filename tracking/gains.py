"""The numbers one tracker step needs, as a compiled-kernel argument.

:class:`tracking.params.TrackerParams` validates a configuration and builds a
:class:`Gains`; kernels read it by field name.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from base._jit import kernel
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


GAINS_VECTOR_WIDTH = 80
"""Floats in :func:`gains_vector`: the fields of :class:`Gains` in order, matrices row by row."""


def gains_vector(gains: Gains) -> np.ndarray:
    """:class:`Gains` as one float64 array (``jump_rule`` exact as a float).

    Handing a kernel a named tuple of matrices costs a few microseconds per call to unbox;
    an array costs a fraction of one. :func:`gains_from_vector` rebuilds the same tuple inside
    the kernel (round trip tested).
    """
    g = gains
    values = [g.K, g.kp, g.kv, g.a, g.b, g.c, g.k, *(x for row in g.Gamma for x in row)]
    values += [g.delta, float(g.jump_rule), g.mass_kg, *(x for row in g.J for x in row), g.g]
    values += [*(x for row in g.J_inv for x in row), g.period_s, float(g.compensation)]
    values += [float(g.prediction_iterations), g.prediction_contraction]
    values += [float(g.prediction_halvings), g.prediction_step_s, g.coupling, float(g.thrust_cut)]
    values += [g.yaw_reanchor_rad, g.motor_time_constant_s, g.motor_lead, float(g.kind)]
    values += [g.geometric_kx, g.geometric_kv, g.geometric_kR, g.geometric_kW]
    values += [float(g.estimator), g.estimator_bandwidth_rad_s, g.estimator_rate_bandwidth_rad_s]
    values += [g.estimator_max_accel_m_s2, g.estimator_max_lift_m_s2, g.estimator_max_alpha_rad_s2]
    values += [float(g.envelope_quadx), g.envelope_max_thrust_n, *g.envelope_max_torque_nm]
    values += [*g.envelope_rotors, float(g.state_filter), *g.filter_noise]
    values += [*g.filter_rotation_noise, g.filter_smoothing_rad_s]
    out = np.array(values, dtype=np.float64)
    assert out.shape == (GAINS_VECTOR_WIDTH,)
    return out


@kernel
def gains_from_vector(a: np.ndarray) -> Gains:
    """The :class:`Gains` that :func:`gains_vector` flattened."""
    gamma = ((a[7], a[8], a[9]), (a[10], a[11], a[12]), (a[13], a[14], a[15]))
    inertia = ((a[19], a[20], a[21]), (a[22], a[23], a[24]), (a[25], a[26], a[27]))
    inertia_inv = ((a[29], a[30], a[31]), (a[32], a[33], a[34]), (a[35], a[36], a[37]))
    return Gains(
        a[0], a[1], a[2], a[3], a[4], a[5], a[6], gamma, a[16], int(a[17]), a[18], inertia, a[28],
        inertia_inv, a[38], int(a[39]), int(a[40]), a[41], int(a[42]), a[43], a[44], int(a[45]),
        a[46], a[47], a[48], int(a[49]), a[50], a[51], a[52], a[53], int(a[54]), a[55], a[56],
        a[57], a[58], a[59], int(a[60]), a[61], (a[62], a[63], a[64]), (a[65], a[66], a[67]),
        int(a[68]), (a[69], a[70], a[71], a[72], a[73]),
        (a[74], a[75], a[76], a[77], a[78]), a[79],
    )  # fmt: skip
