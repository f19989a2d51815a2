"""Tracker parameters: Section V defaults, TOML loading, validation with named ranges.

TOML table ``[tracker]`` (all SI):

=============  =========  ==================================================================
key            default    meaning and allowed range
=============  =========  ==================================================================
kp             1.0        position gain [1/s^2], > 0 (Section V); ``c = kp`` (Appendix A)
kv             2.0        velocity gain [1/s], > 0 (Section V); ``kv = a c / b``
b              1.0        ``P = [[a, -b], [-b, c]]`` (16); ``0 < b < kv`` so that P > 0
K              5.0        saturation [m/s^2], ``0 < K < g - max |pd''_z|`` (Assumption 2)
k              2.0        attitude gain, > 0 (Section V)
Gamma          20.0       rate gain [1/s]: a number (times I), 3 diagonal values or a 3x3
                          symmetric positive definite matrix (Section V: 20 I)
delta          1.0        hysteresis of (13), ``0 < delta < 4k``
jump_rule      "paper"    "paper" (rule A) or "measured" (rule B), see tracker.hybrid
rate_hz        250.0      controller rate [Hz], in (0, 100000]
compensation   "predictive"  sampled-data compensation (tracker.sampled): "predictive", the
                          law at the state predicted to the middle of its hold interval; or
                          "none", the law at the measured state (the paper's law, sampled)
latency_s      "estimated"  real time: the latency the prediction covers [s], in [0, 1], or
                          "estimated" (from TIMESYNC with the vehicle, link.latency);
                          lockstep: always 0 (each command acts from its state's time)
prediction_iterations 2   corrections of the predicted command per horizon, in [2, 8]
prediction_contraction 0.5  trust a prediction whose last correction is at most this share of
                          the one before, in (0, 1)
prediction_halvings 3     halvings of the horizon before the base point is used, in [0, 10]
prediction_step_s 0.001   largest RK4 step of the prediction [s], in (0, 0.1]
coupling       1.0        ``beta``, the weight of ``V0`` in ``V1`` (10a), in (0, 1]: the paper's
                          is 1; smaller asks less rotation of the attitude loop for a position
                          error (tracker.backstepping: the proof holds for any beta > 0)
thrust_cut     false      no thrust while the thrust axis points away from the desired one
                          (b3 . r3 <= 0); not covered by the proof (tracker.backstepping)
tuning         "paper"    named defaults for the keys not given: "paper" (Section V) or
                          "envelope" (K = 7, coupling = 0.01, thrust_cut, yaw_reanchor_rad =
                          0.05: a vehicle with torque limits, :data:`TUNINGS`)
kind           "hybrid"   the controller: "hybrid" (the paper's), or a baseline on the same
                          backstepping: "continuous" (h fixed, no jumps: unwinds) or
                          "discontinuous" (h = sign(eta1) each step: chatters); tracker.hybrid;
                          or "geometric", Lee, Leok and McClamroch's SE(3) tracker
geometric_kx   24.0       its gains, > 0: k_x [N/m], k_v 8.4 [N s/m], k_R 3.13 [N m],
                          k_W 0.90 [N m s] (Lee et al.'s, scaled to this vehicle;
                          tracker.geometric)
model_motors   true       the prediction models the motors' lag of a quad-X vehicle
                          (tracker.sampled; vehicle.motor_time_constant_s); false: it
                          assumes each command acts at once, as ideal actuators do
motor_lead     0.0        share of the motors' lag the command inverts, in [0, 1)
                          (tracker.sampled: 0.3 takes the iris's Section V error from 0.95
                          to 0.27 mm)
yaw_reanchor_rad 0.0      give up the heading of q0 when the error's twist about the thrust
                          axis exceeds this [rad], in [0, pi]; 0: never, the paper's law
                          (tracker.attitude; not covered by the proof)
estimator      "observer"  what the model misses (tracker.estimator): "observer" estimates the
                          unmodelled translational and angular accelerations (a wrong mass or
                          inertia, wind) and the law uses the estimate; "none": the law with
                          its model as it is, bit for bit the law without an estimator
estimator_bandwidth_rad_s 10.0  bandwidth of the translational observer [rad/s], in (0, 200]
estimator_rate_bandwidth_rad_s 40.0  bandwidth of the rotational observer [rad/s], in (0, 500]
estimator_max_accel_m_s2 5.0  bound of each component of the translational estimate
                          [m/s^2], > 0
estimator_max_lift_m_s2 3.5  bound of its upward component [m/s^2], > 0: ``K + this +
                          max|pd''_z|`` must leave the Assumption 2 watch's margin below ``g``
                          (checked against the reference)
estimator_max_alpha_rad_s2 5000.0  bound of each component of the angular estimate
                          [rad/s^2], > 0: large, since a wrong inertia's share of the
                          gyroscopic term grows with the square of the rate the paper's tuning
                          asks for (hundreds of rad/s from hard starts); 50 with the envelope
                          tuning, whose vehicle's torque is limited
state_filter   "none"     what the law is fed (tracker.estimator, the state filter): "none",
                          the state as measured; "kalman", the observer's position, velocity
                          and body rate, filtered with the gains of the noise below (needs
                          estimator "observer"). A run's configuration fills it in from
                          [noise] when it does not say (runtime.config)
filter_position_m 0.0     the measurement's standard deviations the filter expects: position
                          [m], velocity 0.0 [m/s] (filter_velocity_m_s), each in [0, 10];
                          0 is taken as 0.1 mm, 0.1 mm/s (a near-exact channel)
filter_process_accel_m_s2 0.005  the filter's process noise: the standard deviation of
                          the acceleration its model misses per sample [m/s^2], > 0, and of
                          the change of the unmodelled acceleration, filter_process_jerk_m_s3
                          0.07 [m/s^3], > 0 (chosen on the Section V flight under the noise
                          of docs/noise.md: lower lags more)
filter_smoothing_rad_s 5.0  the corner of the low-pass the filter's corrections of position
                          and velocity pass through [rad/s], in [0, 1000] (0: none); it
                          keeps the per-sample corrections out of the law's 4.8 Hz mode;
                          only when both position and velocity are expected noisy (a
                          channel measured exactly is followed at once)
filter_attitude_rad 0.0   the attitude's and the body rate's standard deviations the filter
                          expects: attitude [rad] per axis, rate 0.0 [rad/s]
                          (filter_rate_rad_s), in [0, 1] and [0, 10] (0: 0.1 mrad, 0.1 mrad/s)
filter_process_alpha_rad_s2 0.01 the rotation's process noise: the angular acceleration its
                          model misses per sample [rad/s^2], > 0, and the change of the
                          unmodelled one, filter_process_alpha_jerk_rad_s3 0.1 [rad/s^3], > 0
model_mass_kg  vehicle's  the mass the controller believes [kg], > 0; absent: the vehicle's
                          (``vehicle.mass_kg``): the model apart from the truth
model_inertia_kg_m2 vehicle's  the inertia it believes [kg m^2]: 3 diagonal values or a
                          3x3 symmetric positive definite matrix; absent: the vehicle's
=============  =========  ==================================================================

``a = kv b / kp`` follows from ``kv = a c / b`` and ``c = kp``.

``K`` and ``delta`` are not given in the paper. ``K = 5`` (half of ``g``, so
``|F| >= g - K = 4.8 m/s^2`` keeps Assumption 2 with margin): with Section V's gains the loop
from velocity error to tilt rate through ``omega1*`` (9) has a lightly damped mode near
30 rad/s (``(2/k) |F| d(dV0/dv0)/dv0`` is about 90 rad/s per m/s). Sampled and held at
250 Hz by the plain law (``compensation = "none"``) that mode shows as coning bursts of
``omega - omega0`` late in the run (``K = 5``: about 0.2 rad/s after 20 s in float64, 0.8
through the wire's float32; ``K <= 4`` over 1 rad/s; ``K = 1`` has a burst in continuous time
too); the sampled-data compensation (:mod:`tracking.sampled`) removes the lag that
drives it. Under the paper jump rule ``K = 5`` jumps once at
the Section V start. ``delta = 1`` is an eighth of the allowed ``(0, 4k)``: rule A jumps when
``h eta1 <= -1/8``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any, NamedTuple

import numpy as np

from base.errors import ConfigError
from base.validation import check_keys, finite_number, matrix3, require_range, require_spd
from base.vec3 import Mat3, Vec3
from tracking.gains import (
    COMPENSATION_NONE,
    COMPENSATION_PREDICTIVE,
    CONTROLLER_CONTINUOUS,
    CONTROLLER_DISCONTINUOUS,
    CONTROLLER_GEOMETRIC,
    CONTROLLER_HYBRID,
    ESTIMATOR_NONE,
    ESTIMATOR_OBSERVER,
    FILTER_KALMAN,
    FILTER_NONE,
    JUMP_RULE_MEASURED,
    JUMP_RULE_PAPER,
    Gains,
)

JUMP_RULES = {"paper": JUMP_RULE_PAPER, "measured": JUMP_RULE_MEASURED}
CONTROLLERS = {
    "hybrid": CONTROLLER_HYBRID,
    "continuous": CONTROLLER_CONTINUOUS,
    "discontinuous": CONTROLLER_DISCONTINUOUS,
    "geometric": CONTROLLER_GEOMETRIC,
}
COMPENSATIONS = {"none": COMPENSATION_NONE, "predictive": COMPENSATION_PREDICTIVE}
ESTIMATORS = {"none": ESTIMATOR_NONE, "observer": ESTIMATOR_OBSERVER}
STATE_FILTERS = {"none": FILTER_NONE, "kalman": FILTER_KALMAN}
FILTER_FLOOR_M = 1e-4
"""A filter channel expected exact (standard deviation 0) is taken as this one [m, m/s]."""


def steady_kalman(
    dt_s: float, s_a: float, s_j: float, s_x: float, s_v: float
) -> tuple[tuple[float, float, float, float, float, float], list[list[float]]]:
    """The steady state of the state filter's Kalman filter for one axis: a triple
    integrator sampled every ``dt_s``, the state ``(x, v, a)`` moving by ``F = [[1, dt,
    dt^2/2], [0, 1, dt], [0, 0, 1]]`` under the process noise ``Q = diag((s_a dt^2/2)^2,
    (s_a dt)^2, (s_j dt)^2)`` (``s_a`` the acceleration the model misses in a sample,
    ``s_j`` the change per second of the one it estimates), measured as ``(x, v)`` with
    ``R = diag(s_x^2, s_v^2)``. From the a priori covariance ``P`` of the discrete
    algebraic Riccati equation (B. Anderson, J. Moore, "Optimal filtering", 1979, ch. 4):
    the gain ``K = P H^T (H P H^T + R)^-1`` row by row, ``(k_xx, k_xv, k_vx, k_vv, k_ax,
    k_av)``, and the a posteriori covariance ``(I - K H) P``. The filter itself propagates
    its covariance from the measurement's (:func:`tracking.estimator.kalman_step`)
    and converges to this."""
    from scipy.linalg import solve_discrete_are

    dt = dt_s
    F = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    H = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    Q = np.diag([(s_a * 0.5 * dt * dt) ** 2, (s_a * dt) ** 2, (s_j * dt) ** 2])
    R = np.diag([s_x**2, s_v**2])
    P = solve_discrete_are(F.T, H.T, Q, R)
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    k = [float(x) for x in K.ravel()]
    posterior = ((np.eye(3) - K @ H) @ P).tolist()
    return (k[0], k[1], k[2], k[3], k[4], k[5]), posterior


LATENCY_ESTIMATED = "estimated"
"""``tracker.latency_s`` when the controller estimates it (real time)."""


class Envelope(NamedTuple):
    """The vehicle's actuators as the estimator models them (:mod:`.estimator`)."""

    quadx: bool
    """A quad-X mixer (``rotors``) rather than ideal actuators within the limits."""
    max_thrust_n: float
    """Ideal actuators: the largest collective thrust [N]; ``inf``: none."""
    max_torque_nm: Vec3
    """Ideal actuators: the largest torque about each body axis [N m]; ``inf``: none."""
    rotors: Vec3
    """Quad-X: arm [m], one rotor's largest thrust [N], yaw torque per newton [m]."""


UNLIMITED = Envelope(False, math.inf, (math.inf, math.inf, math.inf), (0.0, 0.0, 0.0))
"""Ideal actuators without limits: every wrench commanded is made."""

_INTEGER_KEYS = {"prediction_iterations": (2, 8), "prediction_halvings": (0, 10)}
TUNINGS: Mapping[str, Mapping[str, Any]] = {
    "paper": {},
    "envelope": {
        "K": 7.0,
        "coupling": 0.01,
        "thrust_cut": True,
        "yaw_reanchor_rad": 0.05,
        "estimator_max_lift_m_s2": 1.7,
        "estimator_max_alpha_rad_s2": 50.0,
    },
}
"""``tracker.tuning``: named defaults under the keys a table gives. ``envelope`` flies a vehicle
with torque limits (``benchmarks/bench_envelope.py``: the ``iris`` quad-X and 30 N with
``[1, 1, 0.5]`` N m from 200 hard starts); ``paper`` is Section V's."""


@dataclass(frozen=True, slots=True)
class TrackerParams:
    """Validated tracker parameters (see the module table for ranges and defaults).

    Gravity, mass and inertia come from the vehicle the torque law inverts (eq. 2); they are
    passed in by whoever builds the run (:meth:`from_dict`).
    """

    kp: float = 1.0
    kv: float = 2.0
    b: float = 1.0
    K: float = 5.0
    k: float = 2.0
    Gamma: Mat3 = ((20.0, 0.0, 0.0), (0.0, 20.0, 0.0), (0.0, 0.0, 20.0))
    delta: float = 1.0
    jump_rule: str = "paper"
    rate_hz: float = 250.0
    compensation: str = "predictive"
    latency_s: float | str = LATENCY_ESTIMATED
    prediction_iterations: int = 2
    prediction_contraction: float = 0.5
    prediction_halvings: int = 3
    prediction_step_s: float = 0.001
    coupling: float = 1.0
    thrust_cut: bool = False
    yaw_reanchor_rad: float = 0.0
    kind: str = "hybrid"
    geometric_kx: float = 24.0
    geometric_kv: float = 8.4
    geometric_kR: float = 3.13
    geometric_kW: float = 0.90
    model_motors: bool = True
    motor_lead: float = 0.0
    estimator: str = "observer"
    estimator_bandwidth_rad_s: float = 10.0
    estimator_rate_bandwidth_rad_s: float = 40.0
    estimator_max_accel_m_s2: float = 5.0
    estimator_max_lift_m_s2: float = 3.5
    estimator_max_alpha_rad_s2: float = 5000.0
    state_filter: str = "none"
    filter_position_m: float = 0.0
    filter_velocity_m_s: float = 0.0
    filter_process_accel_m_s2: float = 0.005
    filter_process_jerk_m_s3: float = 0.07
    filter_attitude_rad: float = 0.0
    filter_rate_rad_s: float = 0.0
    filter_process_alpha_rad_s2: float = 0.01
    filter_process_alpha_jerk_rad_s3: float = 0.1
    filter_smoothing_rad_s: float = 5.0
    model_mass_kg: float | None = None
    """The mass the controller was told to believe (``tracker.model_mass_kg``), kept for the
    record; None: the vehicle's. ``mass_kg`` is the one in use."""
    model_inertia_kg_m2: Mat3 | None = None
    """Likewise ``tracker.model_inertia_kg_m2``; ``inertia_kg_m2`` is the one in use."""
    tuning: str = "paper"
    """The named tuning the values came from (:data:`TUNINGS`), kept for the record."""
    mass_kg: float = 1.5
    inertia_kg_m2: Mat3 = ((0.029125, 0.0, 0.0), (0.0, 0.029125, 0.0), (0.0, 0.0, 0.055225))
    motor_time_constant_s: float = 0.0
    """The vehicle's motor lag [s] (0: ideal actuators); the prediction models it when
    ``model_motors``."""
    actuator_envelope: Envelope = field(default_factory=lambda: UNLIMITED)
    """What the vehicle's actuators can make (its mixer or limits): the estimator compares
    the vehicle with the wrench it could make, not with the one commanded."""
    gravity_m_s2: float = 9.81
    gains: Gains = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._validate()
        object.__setattr__(self, "gains", self._gains())

    @property
    def a(self) -> float:
        """``a = kv b / c`` with ``c = kp`` (Appendix A: ``kv = a c / b``)."""
        return self.kv * self.b / self.kp

    @property
    def c(self) -> float:
        return self.kp

    def _validate(self) -> None:
        require_range(self.kp, "tracker.kp", 0.0)
        require_range(self.kv, "tracker.kv", 0.0)
        require_range(
            self.b,
            "tracker.b",
            0.0,
            self.kv,
            reason=f"P = [[a, -b], [-b, c]] > 0 needs b < kv = {self.kv:g}",
        )
        require_range(self.k, "tracker.k", 0.0)
        require_range(self.gravity_m_s2, "vehicle.gravity_m_s2", 0.0, unit="m/s^2")
        require_range(
            self.K,
            "tracker.K",
            0.0,
            self.gravity_m_s2,
            unit="m/s^2",
            reason="Assumption 2 needs 0 < K < g",
        )
        require_range(self.delta, "tracker.delta", 0.0, 4.0 * self.k, reason="0 < delta < 4k")
        require_spd(self.Gamma, "tracker.Gamma")
        if self.jump_rule not in JUMP_RULES:
            raise ConfigError(
                "tracker.jump_rule", f"must be one of {sorted(JUMP_RULES)}, got {self.jump_rule!r}"
            )
        require_range(self.rate_hz, "tracker.rate_hz", 0.0, 100_000.0, high_open=False, unit="Hz")
        if self.compensation not in COMPENSATIONS:
            raise ConfigError(
                "tracker.compensation",
                f"must be one of {sorted(COMPENSATIONS)}, got {self.compensation!r}",
            )
        if self.latency_s != LATENCY_ESTIMATED:
            require_range(
                self.latency_s, "tracker.latency_s", 0.0, 1.0, low_open=False, high_open=False,
                unit="s", reason=f"or {LATENCY_ESTIMATED!r}",
            )  # fmt: skip
        for key, (low, high) in _INTEGER_KEYS.items():
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise ConfigError(
                    f"tracker.{key}", f"must be an integer in [{low}, {high}], got {value!r}"
                )
        require_range(self.prediction_contraction, "tracker.prediction_contraction", 0.0, 1.0)
        require_range(self.coupling, "tracker.coupling", 0.0, 1.0, high_open=False)
        require_range(
            self.motor_lead, "tracker.motor_lead", 0.0, 1.0, low_open=False,
            reason="a share of the lag; 1 would invert it all",
        )  # fmt: skip
        if not isinstance(self.model_motors, bool):
            raise ConfigError(
                "tracker.model_motors", f"must be true or false, got {self.model_motors!r}"
            )
        if not isinstance(self.thrust_cut, bool):
            raise ConfigError(
                "tracker.thrust_cut", f"must be true or false, got {self.thrust_cut!r}"
            )
        if not isinstance(self.kind, str) or self.kind not in CONTROLLERS:
            raise ConfigError(
                "tracker.kind", f"must be one of {sorted(CONTROLLERS)}, got {self.kind!r}"
            )
        for key in ("geometric_kx", "geometric_kv", "geometric_kR", "geometric_kW"):
            require_range(getattr(self, key), f"tracker.{key}", 0.0)
        if self.tuning not in TUNINGS:
            raise ConfigError(
                "tracker.tuning", f"must be one of {sorted(TUNINGS)}, got {self.tuning!r}"
            )
        require_range(
            self.yaw_reanchor_rad, "tracker.yaw_reanchor_rad", 0.0, math.pi,
            low_open=False, high_open=False, unit="rad", reason="0: never",
        )  # fmt: skip
        require_range(
            self.prediction_step_s, "tracker.prediction_step_s", 0.0, 0.1, high_open=False, unit="s"
        )
        if self.model_mass_kg is not None:
            require_range(self.model_mass_kg, "tracker.model_mass_kg", 0.0, unit="kg")
        if self.model_inertia_kg_m2 is not None:
            require_spd(self.model_inertia_kg_m2, "tracker.model_inertia_kg_m2", unit="kg m^2")
        require_range(self.mass_kg, "vehicle.mass_kg", 0.0, unit="kg")
        require_spd(self.inertia_kg_m2, "vehicle.inertia_kg_m2", unit="kg m^2")
        if not isinstance(self.estimator, str) or self.estimator not in ESTIMATORS:
            raise ConfigError(
                "tracker.estimator", f"must be one of {sorted(ESTIMATORS)}, got {self.estimator!r}"
            )
        require_range(
            self.estimator_bandwidth_rad_s, "tracker.estimator_bandwidth_rad_s", 0.0, 200.0,
            high_open=False, unit="rad/s",
        )  # fmt: skip
        require_range(
            self.estimator_rate_bandwidth_rad_s, "tracker.estimator_rate_bandwidth_rad_s", 0.0,
            500.0, high_open=False, unit="rad/s",
        )  # fmt: skip
        require_range(
            self.estimator_max_accel_m_s2, "tracker.estimator_max_accel_m_s2", 0.0, unit="m/s^2"
        )
        require_range(
            self.estimator_max_lift_m_s2, "tracker.estimator_max_lift_m_s2", 0.0, unit="m/s^2"
        )
        require_range(
            self.estimator_max_alpha_rad_s2, "tracker.estimator_max_alpha_rad_s2", 0.0,
            unit="rad/s^2",
        )  # fmt: skip
        if not isinstance(self.state_filter, str) or self.state_filter not in STATE_FILTERS:
            raise ConfigError(
                "tracker.state_filter",
                f"must be one of {sorted(STATE_FILTERS)}, got {self.state_filter!r}",
            )
        if self.state_filter != "none" and self.estimator == "none":
            raise ConfigError(
                "tracker.state_filter",
                'the state filter is the estimator\'s: it needs tracker.estimator = "observer"',
            )
        for name, unit in (("filter_position_m", "m"), ("filter_velocity_m_s", "m/s")):
            require_range(
                getattr(self, name), f"tracker.{name}", 0.0, 10.0, low_open=False,
                high_open=False, unit=unit,
            )  # fmt: skip
        require_range(
            self.filter_process_accel_m_s2, "tracker.filter_process_accel_m_s2", 0.0, 1000.0,
            unit="m/s^2",
        )  # fmt: skip
        require_range(
            self.filter_process_jerk_m_s3, "tracker.filter_process_jerk_m_s3", 0.0, 1e5,
            unit="m/s^3",
        )  # fmt: skip
        require_range(
            self.filter_attitude_rad, "tracker.filter_attitude_rad", 0.0, 1.0, low_open=False,
            high_open=False, unit="rad",
        )  # fmt: skip
        require_range(
            self.filter_smoothing_rad_s, "tracker.filter_smoothing_rad_s", 0.0, 1000.0,
            low_open=False, high_open=False, unit="rad/s",
        )  # fmt: skip
        require_range(
            self.filter_rate_rad_s, "tracker.filter_rate_rad_s", 0.0, 10.0, low_open=False,
            high_open=False, unit="rad/s",
        )  # fmt: skip
        require_range(
            self.filter_process_alpha_rad_s2, "tracker.filter_process_alpha_rad_s2", 0.0, 1e5,
            unit="rad/s^2",
        )  # fmt: skip
        require_range(
            self.filter_process_alpha_jerk_rad_s3, "tracker.filter_process_alpha_jerk_rad_s3",
            0.0, 1e7, unit="rad/s^3",
        )  # fmt: skip

    @property
    def lift_bound_m_s2(self) -> float:
        """The largest upward component of the translational estimate ``a_hat`` (0 without
        one): the only part of it that lowers ``F_z`` of eq. (6)."""
        if self.estimator == "none":
            return 0.0
        return min(self.estimator_max_accel_m_s2, self.estimator_max_lift_m_s2)

    def thrust_accel_floor(self, max_abs_accel_z_m_s2: float) -> float:
        """``g - K - a_up - max |pd''_z|`` [m/s^2]: the least ``F_z`` of eq. (6) with the
        estimate's upward component bounded by ``a_up`` (:mod:`tracking.estimator`)."""
        return self.gravity_m_s2 - self.K - self.lift_bound_m_s2 - max_abs_accel_z_m_s2

    def check_reference(self, max_abs_accel_z_m_s2: float) -> None:
        """Assumption 2 (eq. 5) for a reference: ``K + a_max < g - max |pd''_z|``.

        With ``u0_z in (-K, K)`` and each component of the estimate ``a_hat`` within
        ``a_max`` (0 without an estimator) the z part of ``F = u0 + g e3 + pd'' - a_hat`` is
        then bounded away from zero, so ``|F| > 0`` for every error: ``T0 > 0`` and ``R0 e3``
        is defined.
        """
        bound = self.gravity_m_s2 - max_abs_accel_z_m_s2
        if not bound > self.K:
            raise ConfigError(
                "tracker.K",
                f"must be < g - max|pd''_z| = {self.gravity_m_s2:g} - {max_abs_accel_z_m_s2:g}"
                f" = {bound:g} for this reference (Assumption 2), got {self.K:g}",
            )
        if not self.thrust_accel_floor(max_abs_accel_z_m_s2) > 0.0:
            raise ConfigError(
                "tracker.estimator_max_lift_m_s2",
                f"must be < g - K - max|pd''_z| = {bound - self.K:g} m/s^2 for this tracker and"
                f" reference (Assumption 2 with the estimate), got"
                f" {self.estimator_max_lift_m_s2:g}",
            )

    def _gains(self) -> Gains:
        return Gains(
            K=self.K,
            kp=self.kp,
            kv=self.kv,
            a=self.a,
            b=self.b,
            c=self.c,
            k=self.k,
            Gamma=self.Gamma,
            delta=self.delta,
            jump_rule=JUMP_RULES[self.jump_rule],
            mass_kg=self.mass_kg,
            J=self.inertia_kg_m2,
            g=self.gravity_m_s2,
            J_inv=_inverse3(self.inertia_kg_m2),
            period_s=1.0 / self.rate_hz,
            compensation=COMPENSATIONS[self.compensation],
            prediction_iterations=self.prediction_iterations,
            prediction_contraction=self.prediction_contraction,
            prediction_halvings=self.prediction_halvings,
            prediction_step_s=self.prediction_step_s,
            coupling=self.coupling,
            thrust_cut=int(self.thrust_cut),
            yaw_reanchor_rad=self.yaw_reanchor_rad,
            motor_time_constant_s=self.motor_time_constant_s if self.model_motors else 0.0,
            motor_lead=self.motor_lead,
            kind=CONTROLLERS[self.kind],
            geometric_kx=self.geometric_kx,
            geometric_kv=self.geometric_kv,
            geometric_kR=self.geometric_kR,
            geometric_kW=self.geometric_kW,
            estimator=ESTIMATORS[self.estimator],
            estimator_bandwidth_rad_s=self.estimator_bandwidth_rad_s,
            estimator_rate_bandwidth_rad_s=self.estimator_rate_bandwidth_rad_s,
            estimator_max_accel_m_s2=self.estimator_max_accel_m_s2,
            estimator_max_lift_m_s2=self.estimator_max_lift_m_s2,
            estimator_max_alpha_rad_s2=self.estimator_max_alpha_rad_s2,
            envelope_quadx=int(self.actuator_envelope.quadx),
            envelope_max_thrust_n=self.actuator_envelope.max_thrust_n,
            envelope_max_torque_nm=self.actuator_envelope.max_torque_nm,
            envelope_rotors=self.actuator_envelope.rotors,
            state_filter=STATE_FILTERS[self.state_filter],
            filter_noise=self._filter_noise(self._translation_channel()),
            filter_rotation_noise=self._filter_noise(self._rotation_channel()),
            filter_smoothing_rad_s=(
                self.filter_smoothing_rad_s
                if self.filter_position_m > 0.0 and self.filter_velocity_m_s > 0.0
                else 0.0
            ),
        )

    def _translation_channel(self) -> tuple[float, float, float, float]:
        """The translation's filter model per world axis ``(p, v, a_u)``: ``(s_a, s_j, s_x,
        s_v)``, the process noise then the measurement's standard deviations (a channel
        expected exact taken as :data:`FILTER_FLOOR_M`)."""
        return (
            self.filter_process_accel_m_s2, self.filter_process_jerk_m_s3,
            max(self.filter_position_m, FILTER_FLOOR_M),
            max(self.filter_velocity_m_s, FILTER_FLOOR_M),
        )  # fmt: skip

    def _rotation_channel(self) -> tuple[float, float, float, float]:
        """The same for the rotation per body axis ``(theta, omega, alpha_u)``."""
        return (
            self.filter_process_alpha_rad_s2, self.filter_process_alpha_jerk_rad_s3,
            max(self.filter_attitude_rad, FILTER_FLOOR_M),
            max(self.filter_rate_rad_s, FILTER_FLOOR_M),
        )  # fmt: skip

    def _filter_noise(
        self, channel: tuple[float, float, float, float]
    ) -> tuple[float, float, float, float, float]:
        """One channel of the state filter as the kernel takes it (``Gains.filter_noise``):
        ``channel``, then the steady-state variance of the unmodelled acceleration, which the
        filter starts from; zeros without the filter."""
        if self.state_filter == "none":
            return (0.0,) * 5
        _, covariance = steady_kalman(1.0 / self.rate_hz, *channel)
        return (*channel, covariance[2][2])

    def filter_gain(self) -> tuple[float, float, float, float, float, float]:
        """The state filter's steady-state Kalman gain for the translation
        (:mod:`tracking.estimator`; :func:`steady_kalman`: the gain the filter converges to),
        per world axis ``(p, v, a_u)`` measured as ``(p, v)`` with the standard deviations
        ``filter_position_m``, ``filter_velocity_m_s``, under the process noise
        ``filter_process_accel_m_s2``, ``filter_process_jerk_m_s3``."""
        return steady_kalman(1.0 / self.rate_hz, *self._translation_channel())[0]

    def filter_rotation_gain(self) -> tuple[float, float, float, float, float, float]:
        """The same gain for the rotation: per body axis ``(theta, omega, alpha_u)`` (the small
        rotation from the prediction, the body rate, the unmodelled angular acceleration),
        measured as ``(theta, omega)`` with ``filter_attitude_rad``, ``filter_rate_rad_s``,
        under ``filter_process_alpha_rad_s2``, ``filter_process_alpha_jerk_rad_s3``."""
        return steady_kalman(1.0 / self.rate_hz, *self._rotation_channel())[0]

    @classmethod
    def from_dict(
        cls,
        table: Mapping[str, Any],
        *,
        mass_kg: float,
        inertia_kg_m2: Mat3,
        gravity_m_s2: float,
        motor_time_constant_s: float = 0.0,
        actuator_envelope: Envelope | None = None,
    ) -> TrackerParams:
        """Build from a ``[tracker]`` TOML table; the vehicle model comes from ``[vehicle]``."""
        tunable = {f.name for f in fields(cls) if f.init} - {
            "mass_kg",
            "inertia_kg_m2",
            "gravity_m_s2",
            "motor_time_constant_s",
            "actuator_envelope",
        }
        # ``a`` and ``c`` are derived (c = kp, a = kv b / c); they may be written out, as in a
        # resolved configuration, and are then checked against the gains.
        check_keys(table, tunable | {"a", "c"}, "tracker")
        tuning = table.get("tuning", "paper")
        if not isinstance(tuning, str) or tuning not in TUNINGS:
            raise ConfigError("tracker.tuning", f"must be one of {sorted(TUNINGS)}, got {tuning!r}")
        kwargs: dict[str, Any] = {}
        for key, value in {**TUNINGS[tuning], **table}.items():
            name = f"tracker.{key}"
            if key in ("a", "c"):
                continue
            if key in ("Gamma", "model_inertia_kg_m2"):
                kwargs[key] = matrix3(value, name)
            elif key == "jump_rule":
                if not isinstance(value, str):
                    raise ConfigError(name, f"must be one of {sorted(JUMP_RULES)}")
                kwargs[key] = value
            elif key in ("tuning", "kind", "estimator", "state_filter"):
                kwargs[key] = value  # checked by the constructor (one of the names)
            elif key == "compensation":
                if not isinstance(value, str):
                    raise ConfigError(name, f"must be one of {sorted(COMPENSATIONS)}")
                kwargs[key] = value
            elif key == "latency_s" and value == LATENCY_ESTIMATED:
                kwargs[key] = value
            elif key in _INTEGER_KEYS or key in ("thrust_cut", "model_motors"):
                kwargs[key] = value  # checked by the constructor (an integer, a boolean)
            else:
                kwargs[key] = finite_number(value, name)
        params = cls(
            **kwargs,
            mass_kg=kwargs.get("model_mass_kg", mass_kg),
            inertia_kg_m2=kwargs.get("model_inertia_kg_m2", inertia_kg_m2),
            gravity_m_s2=gravity_m_s2,
            motor_time_constant_s=motor_time_constant_s,
            actuator_envelope=actuator_envelope if actuator_envelope is not None else UNLIMITED,
        )
        for key, derived, rule in (
            ("c", params.c, "c = kp (Appendix A)"),
            ("a", params.a, "a = kv b / c, from kv = a c / b (Appendix A)"),
        ):
            if key in table:
                given = finite_number(table[key], f"tracker.{key}")
                if not math.isclose(given, derived, rel_tol=1e-12, abs_tol=0.0):
                    raise ConfigError(
                        f"tracker.{key}", f"must equal {derived!r} ({rule}), got {given!r}"
                    )
        return params

    def to_dict(self) -> dict[str, Any]:
        """The values in use, as they would be written in TOML (plus derived ``a``, ``c``)."""
        return {
            "kp": self.kp,
            "kv": self.kv,
            "a": self.a,
            "b": self.b,
            "c": self.c,
            "K": self.K,
            "k": self.k,
            "Gamma": [list(r) for r in self.Gamma],
            "delta": self.delta,
            "jump_rule": self.jump_rule,
            "rate_hz": self.rate_hz,
            "compensation": self.compensation,
            "latency_s": self.latency_s,
            "prediction_iterations": self.prediction_iterations,
            "prediction_contraction": self.prediction_contraction,
            "prediction_halvings": self.prediction_halvings,
            "prediction_step_s": self.prediction_step_s,
            "coupling": self.coupling,
            "thrust_cut": self.thrust_cut,
            "yaw_reanchor_rad": self.yaw_reanchor_rad,
            "kind": self.kind,
            "geometric_kx": self.geometric_kx,
            "geometric_kv": self.geometric_kv,
            "geometric_kR": self.geometric_kR,
            "geometric_kW": self.geometric_kW,
            "model_motors": self.model_motors,
            "motor_lead": self.motor_lead,
            "estimator": self.estimator,
            "estimator_bandwidth_rad_s": self.estimator_bandwidth_rad_s,
            "estimator_rate_bandwidth_rad_s": self.estimator_rate_bandwidth_rad_s,
            "estimator_max_accel_m_s2": self.estimator_max_accel_m_s2,
            "estimator_max_lift_m_s2": self.estimator_max_lift_m_s2,
            "estimator_max_alpha_rad_s2": self.estimator_max_alpha_rad_s2,
            "state_filter": self.state_filter,
            "filter_position_m": self.filter_position_m,
            "filter_velocity_m_s": self.filter_velocity_m_s,
            "filter_process_accel_m_s2": self.filter_process_accel_m_s2,
            "filter_process_jerk_m_s3": self.filter_process_jerk_m_s3,
            "filter_attitude_rad": self.filter_attitude_rad,
            "filter_rate_rad_s": self.filter_rate_rad_s,
            "filter_process_alpha_rad_s2": self.filter_process_alpha_rad_s2,
            "filter_process_alpha_jerk_rad_s3": self.filter_process_alpha_jerk_rad_s3,
            "filter_smoothing_rad_s": self.filter_smoothing_rad_s,
            **({} if self.model_mass_kg is None else {"model_mass_kg": self.model_mass_kg}),
            **(
                {}
                if self.model_inertia_kg_m2 is None
                else {"model_inertia_kg_m2": [list(r) for r in self.model_inertia_kg_m2]}
            ),
            "tuning": self.tuning,
        }


def _inverse3(A: Mat3) -> Mat3:
    """``A^-1`` as rows, computed as :meth:`plant.params.VehicleParams.model` computes it (so
    that the tracker's model of eq. (2) and the vehicle's are the same numbers)."""
    inv = np.linalg.inv(np.array(A, dtype=float))
    return tuple(tuple(float(x) for x in row) for row in inv)  # type: ignore[return-value]
