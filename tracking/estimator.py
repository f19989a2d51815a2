"""What the model misses: an estimate of the unmodelled accelerations, fed to the law.

The problem
-----------
The law of Section IV inverts eq. (2) with the tracker's ``m`` and ``J``: ``T0 = m |F|``
(6a) is the thrust that gives the specific force ``F``, and the torque of the input
transformation is the one that gives ``omega1' = u2``, both exact only when the model is.
The paper leaves external forces and torques out of eq. (2) as disturbances (Section III).
On a real vehicle the mass is known to 20-30 % (payload, battery), the inertia from a CAD
model, and the wind pushes. Written against the tracker's model, the vehicle flies

    v' = R(q) e3 T / m_hat - g e3 + a_u         a_u: unmodelled acceleration, world [m/s^2]
    w' = J_hat^-1 (M - w × J_hat w) + alpha_u   alpha_u: unmodelled angular accel., body

with ``a_u = f / m + (1/m - 1/m_hat) T R(q) e3`` (an external force ``f`` and the thrust
scale of a wrong mass) and ``alpha_u = J^-1 (M + tau - w × J w) - J_hat^-1 (M - w × J_hat w)``
(an external torque ``tau`` and a wrong inertia). Without an estimate the law meets ``a_u``
as a position offset of ``a_u / kp`` (the paper's ``u0`` has no integral action) and a wrong
``J`` as a gain error on the rate loop that carries ``omega1*'`` (the high-gain path of
:mod:`~tracking.backstepping`); both were measured to end in offsets of metres or in
limit cycles of tens of rad/s (``benchmarks/bench_robust.py``).

The estimate
------------
An extended-state observer (a disturbance observer in the sense of ADRC) per axis of each
equation: it carries its own ``v_hat`` and ``w_hat`` and treats ``a_u`` and ``alpha_u`` as
states that are constant between samples. It runs at each sample ``t_k``, before the law,
from the measurement and the wrench the motors made over the hold just ended:

    v_pred = v_hat + dt (T_bar / m_hat (b3_prev + b3) / 2 - g e3 + a_hat)
    e_v    = v - v_pred
    v_hat  = v_pred + l1 e_v,      a_hat = clip(a_hat + l2 e_v / dt, a_max)

    w_bar  = (w_prev + w) / 2
    w_pred = w_hat + dt (J_hat^-1 (M_bar - w_bar × J_hat w_bar) + alpha_hat)
    e_w    = w - w_pred
    w_hat  = w_pred + l1' e_w,     alpha_hat = clip(alpha_hat + l2' e_w / dt, alpha_max)

``dt = t_k - t_{k-1}``; ``b3 = R(q) e3`` measured at both ends of the hold (the trapezoid
rule: the thrust axis turns during a hold); ``(T_bar, M_bar)`` is the mean of the wrench
the motors make over the hold *as the tracker models them* (:mod:`~tracking.sampled`:
the command itself with ideal actuators; on a vehicle with a mixer, motor lag and limits,
what the mixer can make of it, :func:`~tracking.sampled.achievable`, after the lag;
a saturated command is not mistaken for a missing torque). ``m_hat`` and ``J_hat`` are the
estimated mass and inertia (below), the model's until they move. For a constant ``a_u`` and
an exact model of everything else, the errors ``(v - v_hat, dt (a_u - a_hat))`` obey

    x_k = [[1 - l1, 1 - l1], [-l2, 1 - l2]] x_{k-1},
    characteristic polynomial  z^2 - (2 - l1 - l2) z + (1 - l1),

whatever the flight does: a linear system, independent of the controller. Both roots are put
at ``lambda = exp(-omega_o dt)``, ``omega_o`` the bandwidth the user sets: ``l1 = 1 -
lambda^2``, ``l2 = (1 - lambda)^2``. The estimate converges to a constant unmodelled
acceleration as ``(1 + omega_o t) exp(-omega_o t)`` (tested with values, not only a flight).
Carrying ``v_hat`` instead of differencing measured velocities is what keeps measurement
noise small in the estimate: the noise reaches ``a_hat`` through a band-pass of corner
``omega_o``, not through ``1 / dt``.

The mass and the inertia
------------------------
An additive ``a_hat`` is exact for a push, not for a wrong mass: the thrust's share of
``a_u``, ``(1/m - 1/m_hat) T b3``, changes with the thrust and turns with the vehicle, and
an additive estimate of it lags every manoeuvre (measured: a 30 % light model left
centimetres). So the residual of each sample is split:

* along the thrust axis, a share ``MASS_SHARE`` of the correction goes to ``1/m_hat`` (the
  model's acceleration along the axis is ``T_bar |b3_mid| / m_hat``: a normalized gradient
  step on the scale of the thrust), the rest to ``a_hat``;
* what ``a_hat`` holds vertically while the vehicle is upright is moved into the mass at
  ``TRANSFER_RATE_PER_S``: a constant upward push and a lighter vehicle cannot be told apart
  in hover, and the mass is the one that keeps holding when the thrust changes. A vertical
  wind is therefore flown as a lighter (or heavier) vehicle, exactly so at constant thrust;
  its cost is measured (``docs/robustness.md``: millimetres on the ideal vehicle, 2 cm on the
  iris, whose limits it moves);
* each body axis's inertia factor ``s_i`` (``J_est = S^1/2 J_hat S^1/2``) follows the ratio of
  the measured angular acceleration of the hold to the model's, ``phi``, by a normalized
  least-mean-squares step (``INERTIA_GAIN``). Its instrument is the model's acceleration of
  the hold *before* (an instrumental variable): the measured rate difference carries the
  measurement's noise once with a positive and once with a negative sign, and the previous
  hold's ``phi`` is not correlated with the present one's noise, so noise does not bias the
  estimate toward zero. Below ``ALPHA_SPLIT_RAD_S2`` of commanded angular acceleration the
  residual stays mostly additive (a torque is told from a wrong inertia by how it scales
  with ``phi``).

Both adapt only while the hold's mean rate is below ``ADAPT_BELOW_RAD_S`` (faster, the
observer's own trapezoid error is of the size of what it would learn), above a tenth of
hover thrust, and within ``MODEL_FACTOR_BOUND`` of the model. The adapted mass and inertia
replace the model's everywhere the law uses it (:func:`adapted`): ``T0 = m_hat |F|``, the
torque's ``J``, and the prediction.

The state filter
----------------
With ``tracker.state_filter = "kalman"`` (docs/noise.md) the law is fed this module's
state instead of the measured one. The translational observer then measures the position
too: per axis the state ``(p_hat, v_hat, a_hat)`` is predicted over the hold as above,

    p_pred = p_hat + dt v_hat + dt^2 / 2 (T_bar / m_hat b3_mid - g e3 + a_hat)
    v_pred = v_hat + dt (T_bar / m_hat b3_mid - g e3 + a_hat)

and corrected by the innovations ``e_p = p - p_pred``, ``e_v = v - v_pred`` with the
Kalman gain ``K`` (3 x 2) of that model for the noise the user expects
(:func:`kalman_step`, whose covariance starts at the measurement's and converges to the
steady state of :meth:`~tracking.params.TrackerParams.filter_gain`):
``p_hat = p_pred + c_p``, ``v_hat = v_pred + c_v``, where ``(c_p, c_v)`` is ``(K_p e, K_v e)``
through a first-order low-pass of corner ``tracker.filter_smoothing_rad_s``, ``c <- c + beta
(K e - c)``, ``beta = 1 - exp(-w_s dt)`` (its sum over the samples is the correction itself:
the filter's bandwidth, about 1 rad/s, is left as it was, while the per-sample steps of the
estimate, white, are kept out of the closed loop's lightly damped 4.8 Hz tilt mode, which they
rang: docs/noise.md), and the correction of the acceleration, ``K_a e``, is the residual
that the mass and ``a_hat`` share as above. The
rotation has the same filter per body axis, of ``(theta, omega, alpha_u)``: the rate is
predicted as the observer predicts it, ``w_pred = w_hat + dt (phi + alpha_hat)``, the
attitude by the mean predicted rate, ``q_pred = q_hat (x) exp(dt (w_hat + dt/2 (phi +
alpha_hat)))``, and both are corrected by the innovations ``e_q`` (the small rotation from
``q_pred`` to the measured attitude) and ``e_w = w - w_pred`` with the gain of
:meth:`~tracking.params.TrackerParams.filter_rotation_gain`'s model; ``alpha_hat``
takes the third row. The attitude stays on the measured quaternion's sign, which the hybrid
logic reads; its thrust axis is the one the translation's prediction uses. With the rate
filtered through the model between samples the law does not cycle with a wrong inertia under
noise, as it did on the observer's ``w_hat`` (docs/noise.md). The inertia is not adapted
under the filter: with noisy rates its residuals are mostly noise (measured: the yaw factor
drifted to its bound), and the additive ``alpha_hat`` still takes what a wrong inertia
leaves.

The translation's jerk ``s_j`` is chosen for noise: small, so that the unmodelled
acceleration is estimated slowly (about 2 rad/s) and little of the noise reaches the law
through ``a_hat``. A push that changes faster (a gust) is then followed late, and a push
followed with 60 degrees of lag or more is no longer rejected (measured: a 0.3 N gust of 5 s
period left 0.21 m under the filter, 0.14 m without any estimate). The filter therefore
watches its own velocity innovation: under noise alone it is white with the measurement's
standard deviation ``s_v``, and its exponential moving average over ``PUSH_WINDOW_S``,
``m <- m + gamma (e_v - m)``, ``gamma = 1 - exp(-dt / PUSH_WINDOW_S)``, has the standard
deviation ``s_v sqrt(gamma / (2 - gamma))``. When the largest axis of ``m`` exceeds
``PUSH_THRESHOLD`` of those, the prediction misses something the noise does not explain,
and the sample's jerk is raised by the ratio (at most ``PUSH_MAX_FACTOR``): the covariance
grows, the gain follows, and the estimate catches the push; when the average falls back the
covariance shrinks to the steady state again. (An innovation-based adaptation of the process
noise: R. Mehra, "On the identification of variances and adaptive Kalman filtering", IEEE
TAC, 1970.)

Under the filter the push and the mass are one estimate. The split above (``MASS_SHARE``,
and the vertical push moved into the mass while upright) learned a wrong mass well, but it
flew every upward push as a lighter vehicle, and a mass so learned is wrong along the
centripetal acceleration of the flight: a residual turning with the reference that the
filter's slow unmodelled acceleration follows late (measured under noise, the worst
seed: the wind (0.8, -0.5, 0.3) N, 15 mm; 1 N up, 28 mm). Under the filter ``theta =
(a_hat, 1/m_est)`` has a covariance ``P`` (4 x 4), and each correction ``c`` of the
acceleration (the filter's ``K_a e``) is split as

    d = P H^T (H P H^T)^-1 c,     H = [I | T_bar b3_mid],

the smallest change in the metric of ``P`` that makes the whole correction (``H d = c``):
along the thrust axis, where a push and the mass cannot be told apart, by their
uncertainties; across it, all to the push. ``P`` grows by the push's process noise (the
filter's jerk) and the inverse mass's drift ``INVERSE_MASS_DRIFT``, and learns from each
correction as from a measurement of ``H theta`` with ``CORRECTION_WEIGHT`` times the
filter's posterior variance of the acceleration. When the thrust axis tilts (a turn, the
reference's centripetal acceleration), ``H`` changes and a wrong mass leaves a residual that
a push does not: the covariance, correlated by the earlier splits, moves the vertical
estimate between them. ``INVERSE_MASS_PRIOR`` is small so that the mass is learned at the
pace of the drift (with a prior of 30 % the first corrections of a start went into the mass,
and the law, which scales its thrust by it, ended a model 30 % heavy 1.4 m off at 19 rad/s).
Measured (``benchmarks/bench_noise.py``, median of four seeds): that wind and 1 N up 5.1 mm,
a mass 30 % off 5.1 mm, as without a push.

Sources: the Kalman filter (B. Anderson and J. Moore, "Optimal filtering", 1979,
ch. 4); the error-state form on the rotation, a small rotation between the prediction and
the measurement (as in R. Mahony, T. Hamel, J.-M. Pflimlin, "Nonlinear complementary
filters on the special orthogonal group", IEEE TAC, 2008).

Where the law uses it
---------------------
Everywhere the model enters (the tracker stays a pure function; the estimate is a
controller state like ``q0`` and ``h``, carried by :class:`Estimate`):

* ``F = u0 + g e3 + pd'' - a_hat`` in eq. (6), so ``T0 = m_hat |F|`` and ``r3 = F/|F|``
  ask for the acceleration ``u0 + pd''`` of the vehicle as it is (:mod:`~.thrust`). It is
  exactly the paper's law for the reference acceleration ``pd'' - a_hat``.
* ``v0' = |F| b3 - (g e3 - a_hat) - pd''`` in the exact derivatives of ``F``, ``r3``,
  ``omega0`` and ``omega1*`` (the path that cycled with a wrong mass), ``a_hat'`` taken as 0
  (the estimate is constant between samples, as the observer assumes).
* ``M = w × J_hat w + J_hat (omega0' - omega0 × (w - omega0) + R0^T (-omega1*' + u2) -
  alpha_hat)``: the torque of Section IV for the vehicle as it is (:mod:`~.backstepping`).
* The sampled-data prediction flies eq. (2) with ``m_hat a_hat`` and ``J_hat alpha_hat`` as an
  external wrench (:mod:`~.sampled`).
* The geometric baseline takes the same estimate into its force and torque
  (:mod:`~.geometric`), so that a comparison is of like with like.

With ``tracker.estimator = "none"`` the estimate is zero and never updated, and every value
the law computes is the one it computed before the estimator existed, bit for bit (tested).

Assumption 2 with the estimate
------------------------------
``F_z = u0_z + g + pd''_z - a_hat_z >= g - K - max |pd''_z| - a_max``: each component of
``a_hat`` is bounded by ``tracker.estimator_max_accel_m_s2`` and the configuration is refused
unless ``K + a_max + max |pd''_z|`` leaves the Assumption 2 watch's margin below ``g``
(:meth:`~tracking.params.TrackerParams.check_reference`). ``alpha_hat`` is bounded
by ``tracker.estimator_max_alpha_rad_s2``, 5000 rad/s^2 by default: a wrong inertia's share
of the gyroscopic term, ``J^-1 (w × dJ w)``, grows with the square of the rate, and the paper's
tuning spins hard starts past 300 rad/s for a moment; with the bound at 50 one start in 240
measured diverged there at 250 Hz (inertia 30 % off in opposite directions on different axes),
with 5000 none of 440. The envelope tuning keeps 50: its vehicle's torque is limited, and
what the mixer cannot make is in the wrench the observer predicts with.

What is proved and what is measured
-----------------------------------
Proved: the observer's error for a constant unmodelled acceleration decays as above, for any
flight; with ``a_hat = a_u`` and ``alpha_hat = alpha_u`` (a constant external wrench on the
exact inertia, or a wrong mass at constant thrust) the closed loop is the paper's for the
reference acceleration ``pd'' - a_u``, so Theorem 1 applies to it as long as the bound keeps
Assumption 2. Not proved: the transient of the interconnection (the estimate converges while
the tracker flies), the adaptation of the mass and the inertia, and everything where ``a_u``
is not constant. What holds there is measured (``benchmarks/bench_robust.py``,
``tests/paper/test_robustness.py``, ``docs/robustness.md``), with a known limit: under
measurement noise the inertia factors drift toward their bound (the noise's share of the
angular-acceleration residual is large at the rate loop's bandwidth), so the state filter,
which runs under noise, does not adapt the inertia. The
hybrid logic (13) is unchanged: it runs on the measured state, with the ``V2`` of the
errors the law sees.

Sources: the extended-state observer of active disturbance rejection control (J. Han, "From
PID to active disturbance rejection control", IEEE Trans. Ind. Electron., 2009); the
disturbance-estimating geometric controllers it is compared with (F. Goodarzi, D. Lee,
T. Lee, "Geometric adaptive tracking control of a quadrotor UAV on SE(3)", 2015; the
incremental inversion of E. Tal and S. Karaman, "Accurate tracking of aggressive quadrotor
trajectories using incremental nonlinear dynamic inversion", IEEE TCST, 2021, which is the
limit ``omega_o -> infinity`` of the rotational observer).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from base import quat
from base._jit import kernel
from base.quat import Quat
from base.records import FLOAT, QUAT, VEC3, RecordLayout, floats
from base.vec3 import E3, Mat3, Vec3, add, axpy, cross, dot, matTvec, matvec, norm, scale, sub
from tracking.gains import ESTIMATOR_NONE, FILTER_NONE, Gains

Cov3 = tuple[float, float, float, float, float, float]
"""A symmetric 3 x 3 covariance by its upper triangle: ``(xx, xv, xa, vv, va, aa)``."""
Vec6 = tuple[float, float, float, float, float, float]
Cov4 = tuple[float, float, float, float, float, float, float, float, float, float]
"""A symmetric 4 x 4 covariance by its upper triangle, row by row (10 floats)."""
Wrench = tuple[float, float, float, float]
"""``(T, M_x, M_y, M_z)``: thrust [N] and body torque [N m]."""

RESTART_PERIODS = 4.0
"""A sample more than this many control periods after the last (or not after it) restarts
the observer's own states from the measurement; the estimates are kept."""

MODEL_FACTOR_BOUND = 2.0
"""The estimated mass and each axis's inertia stay within this factor of the tracker's
model (``m_hat / 2 .. 2 m_hat``): beyond it the model, not the vehicle, is wrong."""

THRUST_FLOOR = 0.1
"""Below this share of the model's hover thrust the thrust tells nothing about the mass:
the whole residual goes to the additive estimate."""

ADAPT_BELOW_RAD_S = 10.0
"""The mass and inertia adapt only while the mean body rate of the hold is below this
[rad/s]: faster, the trapezoid rule of the observer's prediction is no longer accurate
enough to tell a wrong model from its own error (the additive estimates still run)."""

TRANSFER_RATE_PER_S = 0.3
"""The rate [1/s] at which the vertical part of ``a_hat`` moves into the mass while the
vehicle is upright (module notes)."""

MASS_SHARE = 0.3

PUSH_WINDOW_S = 1.0
"""The state filter's velocity innovation is averaged over this time [s] (an exponential
moving average) to tell a push that changes from the measurement's noise (module notes)."""

PUSH_THRESHOLD = 3.0
"""An averaged velocity innovation beyond this many of its standard deviations under noise
alone raises the filter's jerk, by the ratio to it (module notes)."""

PUSH_MAX_FACTOR = 20.0

INVERSE_MASS_DRIFT = 0.03
"""Under the state filter: how fast the inverse mass may change, the standard deviation of its
random walk [1/kg per square root of a second] (module notes: the push and the mass)."""

INVERSE_MASS_PRIOR = 0.05
"""Under the state filter: the inverse mass's standard deviation at the first sample, as a
share of the model's. Small on purpose: the mass is then learned from the flight at the pace
``INVERSE_MASS_DRIFT`` sets, not from the first corrections of a start (module notes)."""

CORRECTION_WEIGHT = 300.0
"""Under the state filter: each correction of the acceleration teaches the covariance of
the push and the mass as a measurement of this many times the filter's posterior variance
of the acceleration would: consecutive corrections are steps of one slowly moving estimate,
far from independent measurements (module notes)."""
"""The largest factor the jerk is raised by (module notes)."""
"""The share of each sample's residual along the thrust axis that goes to ``1/m_hat``."""

INERTIA_GAIN = 0.05
"""The normalized step of each axis's inertia factor per sample (module notes)."""

ALPHA_SPLIT_RAD_S2 = 5.0
"""``phi_0``: a commanded angular acceleration of this size [rad/s^2] splits a rotational
residual equally between the inertia and the additive estimate (module notes)."""


class Estimate(NamedTuple):
    """The estimator's state at a sample (module notes): a controller state like ``q0``."""

    started: float
    """1 once the observer has a previous sample; 0 before the first."""
    t_s: float
    """Time of the sample [s]."""
    v_w: Vec3
    """``v_hat`` [m/s], world."""
    accel_w: Vec3
    """``a_hat``: the unmodelled translational acceleration [m/s^2], world."""
    mass_kg: float
    """``m_est``: the mass the law now uses [kg] (0 before the first sample: the model's)."""
    omega_b: Vec3
    """``w_hat`` [rad/s], body."""
    alpha_b: Vec3
    """``alpha_hat``: the unmodelled angular acceleration [rad/s^2], body."""
    inertia_factor_b: Vec3
    """``s``: each body axis's inertia as a factor of the model's (``J_est = S^1/2 J_hat
    S^1/2``, ``S = diag(s)``; 1 before the first sample)."""
    b3_w: Vec3
    """The measured thrust axis ``R(q) e3`` at the sample."""
    omega_meas_b: Vec3
    """The measured body rate at the sample [rad/s]."""
    phi_b: Vec3
    """The model's angular acceleration over the hold before the sample [rad/s^2], body:
    the instrument of the inertia's estimate (module notes)."""
    wrench: Wrench
    """The mean wrench the motors make over the hold after the sample (the tracker's model
    of the actuators: their lag and what the mixer can make)."""
    made: Wrench
    """The wrench the motors make at the sample, in that model."""
    p_w: Vec3
    """``p_hat`` [m], world: the state filter's position (the measured one without it)."""
    q_wb: Quat
    """``q_hat``: the state filter's attitude (the measured one without it)."""
    cov_p: Cov3
    """The state filter's covariance of one world axis's ``(p, v, a_u)`` after the sample
    (:func:`kalman_step`; zeros without the filter)."""
    cov_q: Cov3
    """The same for one body axis's ``(theta, omega, alpha_u)``."""
    corr_p: Vec6
    """The state filter's last correction of ``(p_hat, v_hat)`` [m, m/s], after the
    low-pass of ``tracker.filter_smoothing_rad_s`` (module notes)."""
    innovation_v: Vec3
    """The state filter's velocity innovation averaged over ``PUSH_WINDOW_S`` [m/s], world."""
    cov_push: Cov4
    """The state filter's covariance of ``(a_hat, 1/m_est)``, the push and the inverse mass
    that share each correction of the acceleration (:func:`split_push_and_mass`), by its
    upper triangle."""


ZERO3 = (0.0, 0.0, 0.0)
ONE3 = (1.0, 1.0, 1.0)
ZERO4 = (0.0, 0.0, 0.0, 0.0)
ZERO6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
NO_ESTIMATE = Estimate(
    0.0,
    0.0,
    ZERO3,
    ZERO3,
    0.0,
    ZERO3,
    ZERO3,
    ONE3,
    ZERO3,
    ZERO3,
    ZERO3,
    ZERO4,
    ZERO4,
    ZERO3,
    (1.0, 0.0, 0.0, 0.0),
    ZERO6,
    ZERO6,
    ZERO6,
    ZERO3,
    (0.0,) * 10,
)
"""The estimator before its first sample: nothing estimated, the model as it is."""

assert Gains._fields[10:14] == ("mass_kg", "J", "g", "J_inv")  # sliced out by adapted()


@kernel
def observer_gains(bandwidth_rad_s: float, dt_s: float) -> tuple[float, float]:
    """``(l1, l2)`` that put both roots of the error dynamics at ``exp(-bandwidth dt)``."""
    lam = math.exp(-bandwidth_rad_s * dt_s)
    return 1.0 - lam * lam, (1.0 - lam) * (1.0 - lam)


@kernel
def clip3(a: Vec3, bound: float, lift: float) -> Vec3:
    """Each component of ``a`` clipped to ``[-bound, bound]``, the third (up) to ``lift``."""
    return (
        min(max(a[0], -bound), bound),
        min(max(a[1], -bound), bound),
        min(max(a[2], -bound), bound, lift),
    )


@kernel
def _clip(x: float, low: float, high: float) -> float:
    return min(max(x, low), high)


@kernel
def inertia_of(J: Mat3, s: Vec3) -> tuple[Mat3, Mat3]:
    """``S^1/2 J S^1/2`` for ``S = diag(s)`` (element ``i, j`` of ``J`` scaled by
    ``sqrt(s_i s_j)``), and the factors ``1 / sqrt(s_i s_j)`` that scale ``J^-1`` to its
    inverse."""
    r = (math.sqrt(s[0]), math.sqrt(s[1]), math.sqrt(s[2]))
    return (
        (J[0][0] * r[0] * r[0], J[0][1] * r[0] * r[1], J[0][2] * r[0] * r[2]),
        (J[1][0] * r[1] * r[0], J[1][1] * r[1] * r[1], J[1][2] * r[1] * r[2]),
        (J[2][0] * r[2] * r[0], J[2][1] * r[2] * r[1], J[2][2] * r[2] * r[2]),
    ), (
        (1.0 / (r[0] * r[0]), 1.0 / (r[0] * r[1]), 1.0 / (r[0] * r[2])),
        (1.0 / (r[1] * r[0]), 1.0 / (r[1] * r[1]), 1.0 / (r[1] * r[2])),
        (1.0 / (r[2] * r[0]), 1.0 / (r[2] * r[1]), 1.0 / (r[2] * r[2])),
    )


@kernel
def _scaled_inverse(J_inv: Mat3, f: Mat3) -> Mat3:
    """``J_inv`` scaled element by element by ``f``."""
    return (
        (J_inv[0][0] * f[0][0], J_inv[0][1] * f[0][1], J_inv[0][2] * f[0][2]),
        (J_inv[1][0] * f[1][0], J_inv[1][1] * f[1][1], J_inv[1][2] * f[1][2]),
        (J_inv[2][0] * f[2][0], J_inv[2][1] * f[2][1], J_inv[2][2] * f[2][2]),
    )


@kernel
def adapted(gains: Gains, est: Estimate) -> Gains:
    """``gains`` with the estimated mass and inertia in place of the model's (the model
    itself before the first sample, and always without an estimator)."""
    if gains.estimator == ESTIMATOR_NONE or not est.started > 0.0:
        return gains
    J, inverse_factor = inertia_of(gains.J, est.inertia_factor_b)
    J_inv = _scaled_inverse(gains.J_inv, inverse_factor)
    model = (est.mass_kg, J, gains.g, J_inv)
    return Gains(*(gains[:10] + model + gains[14:]))


@kernel
def mass_in_use(gains: Gains, est: Estimate) -> float:
    """The mass the law uses [kg]: :func:`adapted`'s."""
    if gains.estimator == ESTIMATOR_NONE or not est.started > 0.0:
        return gains.mass_kg
    return est.mass_kg


@kernel
def update(
    est: Estimate, t_s: float, p_w: Vec3, v_w: Vec3, q_wb: Quat, omega_b: Vec3, gains: Gains
) -> Estimate:
    """The estimator at the sample ``t_s`` with the measured ``p_w``, ``v_w``, ``q_wb``,
    ``omega_b`` (module notes); ``est`` is its state at the previous sample, with the mean
    wrench of the hold since. Off (``tracker.estimator = "none"``): ``est`` unchanged."""
    if gains.estimator == ESTIMATOR_NONE:
        return est
    b3 = quat.rotate(q_wb, E3)
    m_est, s_est = est.mass_kg, est.inertia_factor_b
    if not m_est > 0.0:
        m_est = gains.mass_kg  # the first sample: the model as it is
    dt = t_s - est.t_s
    if not (est.started > 0.0 and dt > 0.0 and dt <= RESTART_PERIODS * gains.period_s):
        return Estimate(
            1.0, t_s, v_w, est.accel_w, m_est, omega_b, est.alpha_b, s_est, b3, omega_b,
            ZERO3, est.wrench, est.made, p_w, q_wb, _measured_cov(gains.filter_noise),
            _measured_cov(gains.filter_rotation_noise), ZERO6, ZERO3,
            _push_cov(gains.filter_noise[4], gains.mass_kg),
        )  # fmt: skip
    T_bar = est.wrench[0]
    M_bar = (est.wrench[1], est.wrench[2], est.wrench[3])
    w_bar = scale(0.5, add(est.omega_meas_b, omega_b))
    # rotation: eq. (2d) under the estimated inertia at the mean rate of the hold
    J_est, inverse_factor = inertia_of(gains.J, s_est)
    J_est_inv = _scaled_inverse(gains.J_inv, inverse_factor)
    phi = matvec(J_est_inv, sub(M_bar, cross(w_bar, matvec(J_est, w_bar))))
    alpha_pred = add(phi, est.alpha_b)
    w_pred = axpy(dt, alpha_pred, est.omega_b)
    e_w = sub(omega_b, w_pred)
    q_hat = q_wb
    cov_p, cov_q, corr_p, cov_push = est.cov_p, est.cov_q, est.corr_p, est.cov_push
    noise = gains.filter_noise  # the translation's filter model, its jerk raised below
    innovation = est.innovation_v
    if gains.state_filter == FILTER_NONE:
        r1, r2 = observer_gains(gains.estimator_rate_bandwidth_rad_s, dt)
        w_hat = axpy(r1, e_w, w_pred)
        rho = scale(r2 / dt, e_w)  # the correction of the predicted angular acceleration
    else:  # the state filter: attitude and rate measured (module notes)
        kr, cov_q = kalman_step(cov_q, dt, gains.filter_rotation_noise)
        turned = scale(dt, axpy(0.5 * dt, alpha_pred, est.omega_b))
        q_pred = quat.multiply(est.q_wb, _turn(turned))
        e_q = _small_rotation(q_pred, q_wb)
        q_hat = _turned_on_sign(q_pred, axpy(kr[1], e_w, scale(kr[0], e_q)), q_wb)
        w_hat = axpy(kr[3], e_w, axpy(kr[2], e_q, w_pred))
        rho = axpy(kr[5], e_w, scale(kr[4], e_q))
        b3 = quat.rotate(q_hat, E3)  # the thrust axis the translation's prediction uses
    bound = gains.estimator_max_alpha_rad_s2
    alpha_hat = clip3(add(est.alpha_b, rho), bound, bound)

    # translation: eq. (2b) under the estimated model, the thrust axis by the trapezoid rule
    b3_mid = scale(0.5, add(est.b3_w, b3))
    a_model = sub(scale(T_bar / m_est, b3_mid), (0.0, 0.0, gains.g))
    a_pred = add(a_model, est.accel_w)
    v_pred = axpy(dt, a_pred, est.v_w)
    e_v = sub(v_w, v_pred)
    if gains.state_filter == FILTER_NONE:
        l1, l2 = observer_gains(gains.estimator_bandwidth_rad_s, dt)
        v_hat = axpy(l1, e_v, v_pred)
        p_hat = p_w
        residual = scale(l2 / dt, e_v)  # the correction of the predicted acceleration
    else:  # the state filter: position and velocity measured (module notes)
        # a push that changes: the averaged innovation beyond the noise's raises the jerk
        gamma = 1.0 - math.exp(-dt / PUSH_WINDOW_S)
        innovation = axpy(gamma, sub(e_v, innovation), innovation)
        spread = noise[3] * math.sqrt(gamma / (2.0 - gamma))
        z = max(abs(innovation[0]), abs(innovation[1]), abs(innovation[2])) / spread
        if z > PUSH_THRESHOLD:
            f = min(z / PUSH_THRESHOLD, PUSH_MAX_FACTOR)
            noise = (noise[0], noise[1] * f, noise[2], noise[3], noise[4])
        k, cov_p = kalman_step(cov_p, dt, noise)
        beta = 1.0  # the share of the new correction the low-pass lets through (module notes)
        if gains.filter_smoothing_rad_s > 0.0:
            beta = 1.0 - math.exp(-gains.filter_smoothing_rad_s * dt)
        p_pred = axpy(0.5 * dt * dt, a_pred, axpy(dt, est.v_w, est.p_w))
        e_p = sub(p_w, p_pred)
        corr_p = _smoothed(
            corr_p, axpy(k[1], e_v, scale(k[0], e_p)), axpy(k[3], e_v, scale(k[2], e_p)), beta
        )
        p_hat = add(p_pred, (corr_p[0], corr_p[1], corr_p[2]))
        v_hat = add(v_pred, (corr_p[3], corr_p[4], corr_p[5]))
        residual = add(scale(k[4], e_p), scale(k[5], e_v))
    n_mid = norm(b3_mid)
    adapt = norm(w_bar) < ADAPT_BELOW_RAD_S
    if gains.state_filter != FILTER_NONE:
        # the push and the mass share the correction by what each can explain (module notes)
        learn = adapt and T_bar > THRUST_FLOOR * gains.mass_kg * gains.g
        h = scale(T_bar if learn else 0.0, b3_mid)  # the acceleration per 1/m of the hold
        jerk = noise[1] * dt
        d_push, d_iota, cov_push = split_push_and_mass(
            cov_push, residual, h, jerk * jerk, (INVERSE_MASS_DRIFT * dt) ** 2,
            CORRECTION_WEIGHT * cov_p[5],
        )  # fmt: skip
        if learn:
            inverse_mass = _clip(
                1.0 / m_est + d_iota,
                1.0 / (MODEL_FACTOR_BOUND * gains.mass_kg),
                MODEL_FACTOR_BOUND / gains.mass_kg,
            )
            # what the bound did not let into the mass stays a push
            residual = axpy(d_iota - (inverse_mass - 1.0 / m_est), h, d_push)
            m_est = 1.0 / inverse_mass
    elif adapt and T_bar > THRUST_FLOOR * gains.mass_kg * gains.g and n_mid > 0.5:
        # along the thrust axis: the thrust's scale, 1/m; across it: a push
        axis = scale(1.0 / n_mid, b3_mid)
        # a share of this correction's part along the axis, and of the vertical part of what
        # the additive estimate holds, go to the mass (the prediction stays what it was)
        moved = MASS_SHARE * dot(residual, axis)
        if axis[2] > 0.5:
            moved += min(1.0, TRANSFER_RATE_PER_S * dt) * est.accel_w[2] / axis[2]
        gain = T_bar * n_mid  # the model's acceleration along the axis per 1/m
        inverse_mass = _clip(
            1.0 / m_est + moved / gain,
            1.0 / (MODEL_FACTOR_BOUND * gains.mass_kg),
            MODEL_FACTOR_BOUND / gains.mass_kg,
        )
        moved = (inverse_mass - 1.0 / m_est) * gain  # what the bound let through
        m_est = 1.0 / inverse_mass
        residual = axpy(-moved, axis, residual)
    a_hat = clip3(
        add(est.accel_w, residual), gains.estimator_max_accel_m_s2,
        gains.estimator_max_lift_m_s2,
    )  # fmt: skip

    # the inertia: the measured angular acceleration of the hold against the model's, with
    # the model's of the hold before as the instrument (module notes)
    raw = sub(scale(1.0 / dt, sub(omega_b, est.omega_meas_b)), add(phi, est.alpha_b))
    if adapt and gains.state_filter == FILTER_NONE:  # (module notes: not under noise)
        s_est = (
            _inertia_step(s_est[0], phi[0], est.phi_b[0], raw[0]),
            _inertia_step(s_est[1], phi[1], est.phi_b[1], raw[1]),
            _inertia_step(s_est[2], phi[2], est.phi_b[2], raw[2]),
        )
    return Estimate(
        1.0, t_s, v_hat, a_hat, m_est, w_hat, alpha_hat, s_est, b3, omega_b, phi, est.wrench,
        est.made, p_hat, q_hat, cov_p, cov_q, corr_p, innovation, cov_push,
    )  # fmt: skip


@kernel
def _turn(r: Vec3) -> Quat:
    """The unit quaternion of the rotation vector ``r`` [rad]."""
    angle = norm(r)
    if angle < 1e-12:
        return quat.normalize((1.0, 0.5 * r[0], 0.5 * r[1], 0.5 * r[2]))
    s = math.sin(0.5 * angle) / angle
    return (math.cos(0.5 * angle), s * r[0], s * r[1], s * r[2])


@kernel
def _measured_cov(noise: tuple[float, float, float, float, float]) -> Cov3:
    """The state filter's covariance of one axis at its first sample: the state is the
    measurement, with its variances, and the unmodelled acceleration's variance the
    steady-state one (``noise = (s_a, s_j, s_x, s_v, P_aa0)``, ``Gains.filter_noise``)."""
    return (noise[2] * noise[2], 0.0, 0.0, noise[3] * noise[3], 0.0, noise[4])


@kernel
def kalman_step(
    cov: Cov3, dt: float, noise: tuple[float, float, float, float, float]
) -> tuple[tuple[float, float, float, float, float, float], Cov3]:
    """One step of the state filter's Kalman filter for one axis (module notes): the
    covariance ``cov`` of ``(x, v, a)`` after the last sample propagated over ``dt`` by ``F =
    [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]]`` with ``Q = diag((s_a dt^2/2)^2, (s_a dt)^2,
    (s_j dt)^2)``, then measured as ``(x, v)`` with ``R = diag(s_x^2, s_v^2)``. Returns the
    gain ``K = P H^T S^-1`` row by row, ``(k_xx, k_xv, k_vx, k_vv, k_ax, k_av)``, and the
    covariance after the sample, ``P - K S K^T``. With a fixed ``dt`` it converges to
    :func:`tracking.params.steady_kalman`."""
    s_a, s_j, s_x, s_v = noise[0], noise[1], noise[2], noise[3]
    xx, xv, xa, vv, va, aa = cov
    h = 0.5 * dt * dt
    # F P F^T + Q, by the rows of F P: (xx + dt xv + h xa, ...)
    r0 = (xx + dt * xv + h * xa, xv + dt * vv + h * va, xa + dt * va + h * aa)
    r1 = (xv + dt * xa, vv + dt * va, va + dt * aa)
    pxx = r0[0] + dt * r0[1] + h * r0[2] + (s_a * h) ** 2
    pxv = r0[1] + dt * r0[2]
    pxa = r0[2]
    pvv = r1[1] + dt * r1[2] + (s_a * dt) ** 2
    pva = r1[2]
    paa = aa + (s_j * dt) ** 2
    # S = H P H^T + R and its inverse
    s00, s01, s11 = pxx + s_x * s_x, pxv, pvv + s_v * s_v
    det = s00 * s11 - s01 * s01
    i00, i01, i11 = s11 / det, -s01 / det, s00 / det
    # K = P H^T S^-1: row i of P's first two columns times S^-1
    kxx, kxv = pxx * i00 + pxv * i01, pxx * i01 + pxv * i11
    kvx, kvv = pxv * i00 + pvv * i01, pxv * i01 + pvv * i11
    kax, kav = pxa * i00 + pva * i01, pxa * i01 + pva * i11
    # P - K (H P): (H P) rows are P's first two rows
    post = (
        pxx - kxx * pxx - kxv * pxv,
        pxv - kxx * pxv - kxv * pvv,
        pxa - kxx * pxa - kxv * pva,
        pvv - kvx * pxv - kvv * pvv,
        pva - kvx * pxa - kvv * pva,
        paa - kax * pxa - kav * pva,
    )
    return (kxx, kxv, kvx, kvv, kax, kav), post


@kernel
def _push_cov(push_variance: float, mass_kg: float) -> Cov4:
    """The covariance of ``(a_hat, 1/m)`` at the first sample: the push's steady-state
    variance on each axis, the inverse mass known to ``INVERSE_MASS_PRIOR``, uncorrelated."""
    iota = INVERSE_MASS_PRIOR / mass_kg
    v = push_variance
    return (v, 0.0, 0.0, 0.0, v, 0.0, 0.0, v, 0.0, iota * iota)


@kernel
def split_push_and_mass(
    cov: Cov4, correction: Vec3, h: Vec3, q_push: float, q_iota: float, r: float
) -> tuple[Vec3, float, Cov4]:
    """The state filter's correction of the unmodelled acceleration, ``correction``, split
    between the push ``a_hat`` and the inverse mass: ``theta = (a_hat, 1/m)`` moves the
    vehicle's acceleration by ``H theta``, ``H = [I | h]``, ``h = T b3`` of the hold (module
    notes). ``cov`` after the last sample gains the process noise (``q_push`` on each axis of
    the push, ``q_iota`` on the inverse mass); the split is the one of least size in the
    metric of that covariance that makes the whole correction, ``d = P H^T (H P H^T)^-1
    correction`` (so ``H d = correction``: the filter's estimate of the total stands), and the
    covariance learns as from a measurement of ``H theta`` of variance ``r`` per axis.
    Returns the push's part, the inverse mass's, and the covariance."""
    c = cov
    P = (
        (c[0] + q_push, c[1], c[2], c[3]),
        (c[1], c[4] + q_push, c[5], c[6]),
        (c[2], c[5], c[7] + q_push, c[8]),
        (c[3], c[6], c[8], c[9] + q_iota),
    )
    # G = P H^T (4 x 3): row i is P[i][0:3] + P[i][3] h
    G = (_row_h(P[0], h), _row_h(P[1], h), _row_h(P[2], h), _row_h(P[3], h))
    # S = H P H^T (3 x 3): S[i][j] = G[i][j] + h_i G[3][j]
    S = (axpy(h[0], G[3], G[0]), axpy(h[1], G[3], G[1]), axpy(h[2], G[3], G[2]))
    w = matvec(_inverse3(S), correction)
    d = (dot(G[0], w), dot(G[1], w), dot(G[2], w), dot(G[3], w))
    Sr = ((S[0][0] + r, S[0][1], S[0][2]), (S[1][0], S[1][1] + r, S[1][2]),
          (S[2][0], S[2][1], S[2][2] + r))  # fmt: skip
    Si = _inverse3(Sr)
    # the gain K = G Sr^-1 (4 x 3), then P - K G^T
    K = (matTvec(Si, G[0]), matTvec(Si, G[1]), matTvec(Si, G[2]), matTvec(Si, G[3]))
    post = (
        P[0][0] - dot(K[0], G[0]), P[0][1] - dot(K[0], G[1]), P[0][2] - dot(K[0], G[2]),
        P[0][3] - dot(K[0], G[3]), P[1][1] - dot(K[1], G[1]), P[1][2] - dot(K[1], G[2]),
        P[1][3] - dot(K[1], G[3]), P[2][2] - dot(K[2], G[2]), P[2][3] - dot(K[2], G[3]),
        P[3][3] - dot(K[3], G[3]),
    )  # fmt: skip
    return (d[0], d[1], d[2]), d[3], post


@kernel
def _row_h(row: tuple[float, float, float, float], h: Vec3) -> Vec3:
    """A row of ``P H^T`` for ``H = [I | h]``: ``row[0:3] + row[3] h``."""
    return (row[0] + row[3] * h[0], row[1] + row[3] * h[1], row[2] + row[3] * h[2])


@kernel
def _inverse3(A: Mat3) -> Mat3:
    """The inverse of the 3 x 3 matrix ``A`` by its cofactors."""
    c00 = A[1][1] * A[2][2] - A[1][2] * A[2][1]
    c01 = A[0][2] * A[2][1] - A[0][1] * A[2][2]
    c02 = A[0][1] * A[1][2] - A[0][2] * A[1][1]
    c10 = A[1][2] * A[2][0] - A[1][0] * A[2][2]
    c11 = A[0][0] * A[2][2] - A[0][2] * A[2][0]
    c12 = A[0][2] * A[1][0] - A[0][0] * A[1][2]
    c20 = A[1][0] * A[2][1] - A[1][1] * A[2][0]
    c21 = A[0][1] * A[2][0] - A[0][0] * A[2][1]
    c22 = A[0][0] * A[1][1] - A[0][1] * A[1][0]
    k = 1.0 / (A[0][0] * c00 + A[0][1] * c10 + A[0][2] * c20)
    return (
        (c00 * k, c01 * k, c02 * k),
        (c10 * k, c11 * k, c12 * k),
        (c20 * k, c21 * k, c22 * k),
    )


@kernel
def _smoothed(last: Vec6, first: Vec3, second: Vec3, beta: float) -> Vec6:
    """The corrections ``(first, second)`` through a first-order low-pass whose last output
    was ``last``: ``last + beta ((first, second) - last)`` (``beta = 1``: as they are)."""
    if beta >= 1.0:
        return (first[0], first[1], first[2], second[0], second[1], second[2])
    return (
        last[0] + beta * (first[0] - last[0]),
        last[1] + beta * (first[1] - last[1]),
        last[2] + beta * (first[2] - last[2]),
        last[3] + beta * (second[0] - last[3]),
        last[4] + beta * (second[1] - last[4]),
        last[5] + beta * (second[2] - last[5]),
    )


@kernel
def _small_rotation(q_pred: Quat, q_meas: Quat) -> Vec3:
    """The rotation vector [rad] (body frame of ``q_pred``, small-angle) from ``q_pred`` to
    ``q_meas``, the shorter way round: twice the vector part of ``q_pred^-1 q_meas`` on the
    sign of its scalar part."""
    e = quat.multiply(quat.inverse(q_pred), q_meas)
    k = 2.0 if e[0] >= 0.0 else -2.0
    return (k * e[1], k * e[2], k * e[3])


@kernel
def _turned_on_sign(q: Quat, r: Vec3, q_meas: Quat) -> Quat:
    """``q`` turned by the rotation vector ``r`` (its body frame), on the sign of ``q_meas``
    (the hybrid law reads the sign of the quaternion it is given)."""
    q_hat = quat.normalize(quat.multiply(q, _turn(r)))
    if (
        q_hat[0] * q_meas[0] + q_hat[1] * q_meas[1] + q_hat[2] * q_meas[2] + q_hat[3] * q_meas[3]
        < 0
    ):
        return quat.negate(q_hat)
    return q_hat


@kernel
def _inertia_step(s: float, phi: float, z: float, raw: float) -> float:
    """One axis's inertia factor after a hold whose model acceleration was ``phi`` and whose
    measured one exceeded the model's by ``raw``, ``z`` the instrument (the model's
    acceleration of the hold before): a normalized least-mean-squares step on the ratio of
    the true acceleration to the model's, ``phi -> (1 + d) phi``, ``s -> s / (1 + d)``."""
    zp = z * phi
    if not zp > 0.0:
        return s
    d = INERTIA_GAIN * raw * z / (zp + ALPHA_SPLIT_RAD_S2 * ALPHA_SPLIT_RAD_S2)
    d = _clip(d, -0.5, 0.5)
    return _clip(s / (1.0 + d), 1.0 / MODEL_FACTOR_BOUND, MODEL_FACTOR_BOUND)


@kernel
def with_wrench(est: Estimate, mean: Wrench, made: Wrench) -> Estimate:
    """``est`` with the mean wrench of the hold that follows its sample and the wrench made
    at the next."""
    return Estimate(
        est.started, est.t_s, est.v_w, est.accel_w, est.mass_kg, est.omega_b, est.alpha_b,
        est.inertia_factor_b, est.b3_w, est.omega_meas_b, est.phi_b, mean, made, est.p_w,
        est.q_wb, est.cov_p, est.cov_q, est.corr_p, est.innovation_v, est.cov_push,
    )  # fmt: skip


ESTIMATE_LAYOUT = RecordLayout(
    (
        ("started", FLOAT, "-"),
        ("t_s", FLOAT, "s"),
        ("v_w", VEC3, "m/s"),
        ("accel_w", VEC3, "m/s^2"),
        ("mass_kg", FLOAT, "kg"),
        ("omega_b", VEC3, "rad/s"),
        ("alpha_b", VEC3, "rad/s^2"),
        ("inertia_factor_b", VEC3, "-"),
        ("b3_w", VEC3, "-"),
        ("omega_meas_b", VEC3, "rad/s"),
        ("phi_b", VEC3, "rad/s^2"),
        ("wrench", floats(4), "N, N m"),
        ("made", floats(4), "N, N m"),
        ("p_w", VEC3, "m"),
        ("q_wb", QUAT, "-"),
        ("cov_p", floats(6), "m^2, m^2/s, m^2/s^2, m^2/s^2, m^2/s^3, m^2/s^4"),
        ("cov_q", floats(6), "rad^2, rad^2/s, rad^2/s^2, rad^2/s^2, rad^2/s^3, rad^2/s^4"),
        ("corr_p", floats(6), "m, m/s"),
        ("innovation_v", VEC3, "m/s"),
        ("cov_push", floats(10), "products of m/s^2 and 1/kg"),
    )
)
"""An :class:`Estimate` laid out flat, declared once (checked against its fields at import).
A process that steps the tracker from Python carries the estimate in such an array
(:func:`estimate_from`, :func:`write_estimate`): a named tuple of tuples costs about 4 us to
convert at each compiled call, an array a tenth of that."""
ESTIMATE_LAYOUT.check_fields_of(
    Estimate,
    aliases={"Wrench": floats(4), "Cov3": floats(6), "Vec6": floats(6), "Cov4": floats(10)},
)
ESTIMATE_FLOATS = ESTIMATE_LAYOUT.width
"""Floats in :data:`ESTIMATE_LAYOUT`."""
_AT = ESTIMATE_LAYOUT.offsets(Estimate)
"""An :class:`Estimate` of each field's first slot (the kernels' offsets)."""


@kernel
def _v3(a: np.ndarray, i: int) -> Vec3:
    return (a[i], a[i + 1], a[i + 2])


@kernel
def _w4(a: np.ndarray, i: int) -> Wrench:
    return (a[i], a[i + 1], a[i + 2], a[i + 3])


@kernel
def _c6(a: np.ndarray, i: int) -> Cov3:
    return (a[i], a[i + 1], a[i + 2], a[i + 3], a[i + 4], a[i + 5])


@kernel
def _c10(a: np.ndarray, i: int) -> Cov4:
    return (
        a[i], a[i + 1], a[i + 2], a[i + 3], a[i + 4], a[i + 5], a[i + 6], a[i + 7], a[i + 8],
        a[i + 9],
    )  # fmt: skip


@kernel
def estimate_from(a: np.ndarray) -> Estimate:
    """The :class:`Estimate` laid out in ``a`` (:data:`ESTIMATE_LAYOUT`)."""
    o = _AT
    return Estimate(
        a[o.started], a[o.t_s], _v3(a, o.v_w), _v3(a, o.accel_w), a[o.mass_kg],
        _v3(a, o.omega_b), _v3(a, o.alpha_b), _v3(a, o.inertia_factor_b), _v3(a, o.b3_w),
        _v3(a, o.omega_meas_b), _v3(a, o.phi_b), _w4(a, o.wrench), _w4(a, o.made),
        _v3(a, o.p_w), _w4(a, o.q_wb), _c6(a, o.cov_p), _c6(a, o.cov_q), _c6(a, o.corr_p),
        _v3(a, o.innovation_v), _c10(a, o.cov_push),
    )  # fmt: skip


@kernel
def write_estimate(est: Estimate, out: np.ndarray) -> None:
    """``est`` laid out into ``out`` (:data:`ESTIMATE_LAYOUT`), the inverse of
    :func:`estimate_from`."""
    o = _AT
    out[o.started], out[o.t_s], out[o.mass_kg] = est.started, est.t_s, est.mass_kg
    for i in range(3):
        out[o.v_w + i] = est.v_w[i]
        out[o.accel_w + i] = est.accel_w[i]
        out[o.omega_b + i] = est.omega_b[i]
        out[o.alpha_b + i] = est.alpha_b[i]
        out[o.inertia_factor_b + i] = est.inertia_factor_b[i]
        out[o.b3_w + i] = est.b3_w[i]
        out[o.omega_meas_b + i] = est.omega_meas_b[i]
        out[o.phi_b + i] = est.phi_b[i]
        out[o.p_w + i] = est.p_w[i]
        out[o.innovation_v + i] = est.innovation_v[i]
    for i in range(4):
        out[o.wrench + i] = est.wrench[i]
        out[o.made + i] = est.made[i]
        out[o.q_wb + i] = est.q_wb[i]
    for i in range(6):
        out[o.cov_p + i] = est.cov_p[i]
        out[o.cov_q + i] = est.cov_q[i]
        out[o.corr_p + i] = est.corr_p[i]
    for i in range(10):
        out[o.cov_push + i] = est.cov_push[i]


def estimate_array(est: Estimate = NO_ESTIMATE) -> np.ndarray:
    """A new array holding ``est`` (by default the estimator before its first sample)."""
    out = np.empty(ESTIMATE_FLOATS)
    write_estimate(est, out)
    return out
