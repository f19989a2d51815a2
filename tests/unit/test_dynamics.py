"""Unit tests of the vehicle model: eq. (2) of Casau et al., its RK4 integration and the actuators.

The reference model below is written independently of ``sitl``, with numpy matrices: it
integrates the rotation matrix ``R' = R S(ω)`` beside the quaternion, uses the right-product
matrix form of ``q ⊗ ν(ω)`` and solves ``J ω' = M - ω × J ω`` instead of using ``J^-1``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from plant.actuators import ActuatorLimits, AppliedCommand, apply_limits
from plant.dynamics import OMEGA_B, P_W, Q_WB, STATE_SIZE, V_W, derivative, pack, unpack
from plant.integrate import propagate, rk4_step
from plant.params import VehicleModel, VehicleParams

Array = NDArray[np.float64]

DT_S = 1e-3  # 1 kHz physics
E3 = np.array([0.0, 0.0, 1.0])

# A non-diagonal, physically plausible inertia (kg m²): principal moments of an Iris-class frame
# rotated off the body axes.
J_TUMBLE = (
    (0.030, 0.002, -0.001),
    (0.002, 0.028, 0.0015),
    (-0.001, 0.0015, 0.055),
)


def tumble_model() -> VehicleModel:
    return VehicleParams(mass_kg=1.5, inertia_kg_m2=J_TUMBLE).model()


def unit(v: tuple[float, ...]) -> tuple[float, ...]:
    n = math.sqrt(sum(c * c for c in v))
    return tuple(c / n for c in v)


# --- independent numpy reference of eq. (2) --------------------------------------------------


def skew_np(w: Array) -> Array:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rotation_np(q: Array) -> Array:
    """``R(q) = I + 2 eta S(eps) + 2 S(eps)^2`` (Section II), written again with numpy."""
    S = skew_np(q[1:])
    return np.eye(3) + 2.0 * q[0] * S + 2.0 * S @ S


def omega_right_np(w: Array) -> Array:
    """``Ω(ω)`` with ``q ⊗ ν(ω) = Ω(ω) q``: ``[[0, -ω^T], [ω, -S(ω)]]``."""
    W = np.zeros((4, 4))
    W[0, 1:] = -w
    W[1:, 0] = w
    W[1:, 1:] = -skew_np(w)
    return W


def reference_rhs(
    t_s: float, y: Array, thrust_n: float, torque_nm: Array, m: float, J: Array, g: float
) -> Array:
    """Eq. (2) over ``y = (p, v, R (9, row-major), q, ω)``; ``v'`` uses the integrated ``R``."""
    v, R, q, w = y[3:6], y[6:15].reshape(3, 3), y[15:19], y[19:22]
    dv = R @ E3 * thrust_n / m - g * E3
    dR = R @ skew_np(w)
    dq = 0.5 * omega_right_np(w) @ q
    dw = np.linalg.solve(J, torque_nm - np.cross(w, J @ w))
    return np.concatenate([v, dv, dR.ravel(), dq, dw])


def reference_solution(
    x0: tuple[float, ...], thrust_n: float, torque_nm: tuple[float, float, float], t_s: Array
) -> Array:
    """DOP853 at rtol = atol = 1e-12 of :func:`reference_rhs`; rows are times."""
    x = np.array(x0)
    y0 = np.concatenate([x[0:6], rotation_np(x[6:10]).ravel(), x[6:10], x[10:13]])
    J = np.array(J_TUMBLE)
    sol = solve_ivp(
        reference_rhs,
        (0.0, float(t_s[-1])),
        y0,
        method="DOP853",
        t_eval=t_s,
        rtol=1e-12,
        atol=1e-12,
        args=(thrust_n, np.array(torque_nm), 1.5, J, 9.81),
    )
    assert sol.success
    return sol.y.T


TUMBLE_X0 = pack(
    (0.3, -0.2, 1.0),
    (0.5, 0.1, -0.4),
    unit((0.3, -0.5, 0.7, 0.4)),
    (3.0, -2.0, 4.0),
)
TUMBLE_THRUST_N = 18.0
TUMBLE_TORQUE_NM = (0.01, -0.02, 0.005)


def rk4_trajectory(
    x0: tuple[float, ...],
    thrust_n: float,
    torque_nm: tuple[float, float, float],
    model: VehicleModel,
    n_steps: int,
    stride: int,
    dt_s: float = DT_S,
) -> Array:
    """States every ``stride`` steps (the first row is ``x0``), via :func:`propagate`."""
    rows = [x0]
    x = x0
    for _ in range(n_steps // stride):
        x = propagate(x, thrust_n, torque_nm, model, dt_s, stride)
        rows.append(x)
    return np.array(rows)


# --- eq. (2) itself -----------------------------------------------------------------------


def test_pack_unpack_round_trip_and_layout() -> None:
    p, v, q, w = (1.0, 2.0, 3.0), (4.0, 5.0, 6.0), (7.0, 8.0, 9.0, 10.0), (11.0, 12.0, 13.0)
    x = pack(p, v, q, w)
    assert len(x) == STATE_SIZE
    assert x[P_W] == p and x[V_W] == v and x[Q_WB] == q and x[OMEGA_B] == w
    assert unpack(x) == (p, v, q, w)


def test_derivative_matches_numpy_reference_at_random_states() -> None:
    rng = np.random.default_rng(20240501)
    model = tumble_model()
    J = np.array(J_TUMBLE)
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        p, v, w, M = (rng.normal(size=3) for _ in range(4))
        thrust = float(rng.uniform(0.0, 30.0))
        x = pack(tuple(p), tuple(v), tuple(q), tuple(w))
        got = np.array(derivative(x, thrust, tuple(M), model))
        y = np.concatenate([p, v, rotation_np(q).ravel(), q, w])
        ref = reference_rhs(0.0, y, thrust, M, 1.5, J, 9.81)
        expected = np.concatenate([ref[0:6], ref[15:22]])
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


# --- RK4 against a tight reference solution -------------------------------------------------


def test_rk4_matches_dop853_on_tumbling_vehicle_with_thrust_and_torque() -> None:
    n_steps, stride = 2000, 50  # 2 s at 1 kHz
    traj = rk4_trajectory(
        TUMBLE_X0, TUMBLE_THRUST_N, TUMBLE_TORQUE_NM, tumble_model(), n_steps, stride
    )
    ref = reference_solution(
        TUMBLE_X0, TUMBLE_THRUST_N, TUMBLE_TORQUE_NM, np.arange(len(traj)) * stride * DT_S
    )
    # The run is a real tumble: the body turns several times and moves metres.
    assert np.linalg.norm(traj[-1, 0:3] - traj[0, 0:3]) > 1.0
    np.testing.assert_array_less(np.abs(traj[:, 0:3] - ref[:, 0:3]), 1e-8)  # position
    np.testing.assert_array_less(np.abs(traj[:, 3:6] - ref[:, 3:6]), 1e-8)  # velocity
    np.testing.assert_array_less(np.abs(traj[:, 6:10] - ref[:, 15:19]), 1e-8)  # q, same sign
    np.testing.assert_array_less(np.abs(traj[:, 10:13] - ref[:, 19:22]), 1e-8)  # ω
    for row, ref_row in zip(traj, ref, strict=True):
        R_rk4 = rotation_np(row[6:10])
        np.testing.assert_array_less(np.abs(R_rk4 - ref_row[6:15].reshape(3, 3)), 1e-8)


def test_rk4_is_fourth_order() -> None:
    """Halving the step divides the error after 1 s by ~16 (steps coarse enough that RK4 error
    dominates the reference error)."""
    model = tumble_model()
    ref = reference_solution(TUMBLE_X0, TUMBLE_THRUST_N, TUMBLE_TORQUE_NM, np.array([0.0, 1.0]))
    errors = []
    for n in (50, 100, 200):
        x = propagate(TUMBLE_X0, TUMBLE_THRUST_N, TUMBLE_TORQUE_NM, model, 1.0 / n, n)
        xa = np.array(x)
        errors.append(
            max(np.max(np.abs(xa[0:6] - ref[-1, 0:6])), np.max(np.abs(xa[6:] - ref[-1, 15:])))
        )
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert all(3.7 < order < 4.3 for order in orders), (errors, orders)


def test_propagate_equals_repeated_rk4_step_bit_for_bit() -> None:
    model = tumble_model()
    x = TUMBLE_X0
    for _ in range(250):
        x = rk4_step(x, TUMBLE_THRUST_N, TUMBLE_TORQUE_NM, model, DT_S)
    assert propagate(TUMBLE_X0, TUMBLE_THRUST_N, TUMBLE_TORQUE_NM, model, DT_S, 250) == x
    assert propagate(TUMBLE_X0, TUMBLE_THRUST_N, TUMBLE_TORQUE_NM, model, DT_S, 0) == TUMBLE_X0


# --- invariants -----------------------------------------------------------------------------


def test_torque_free_motion_conserves_energy_and_world_angular_momentum() -> None:
    """With M = 0, 1/2 ω·Jω and R(q) J ω are constant (Euler's equations, eq. 2d)."""
    model = tumble_model()
    J = np.array(J_TUMBLE)
    x0 = pack((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), unit((0.9, 0.1, -0.3, 0.2)), (2.0, -3.0, 5.0))
    traj = rk4_trajectory(x0, 0.0, (0.0, 0.0, 0.0), model, 10_000, 100)  # 10 s at 1 kHz
    energy = np.array([0.5 * row[10:13] @ J @ row[10:13] for row in traj])
    momentum = np.array([rotation_np(row[6:10]) @ J @ row[10:13] for row in traj])
    # The rate vector wanders in the body (a real tumble, not a spin about a principal axis).
    assert np.ptp(traj[:, 10:13], axis=0).max() > 1.0
    assert np.max(np.abs(energy - energy[0])) < 1e-9 * energy[0]
    assert np.max(np.linalg.norm(momentum - momentum[0], axis=1)) < 1e-9 * np.linalg.norm(
        momentum[0]
    )


def test_quaternion_stays_unit_and_never_flips_sign_while_spinning() -> None:
    model = tumble_model()
    q0 = unit((0.2, 0.7, -0.1, 0.6))
    w0 = (4.0, 6.0, -3.0)  # several rad/s: eta crosses zero many times in 20 s
    x0 = pack((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), q0, w0)
    x0_neg = pack((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), tuple(-c for c in q0), w0)
    traj = rk4_trajectory(x0, 0.0, (0.0, 0.0, 0.0), model, 20_000, 1)
    traj_neg = rk4_trajectory(x0_neg, 0.0, (0.0, 0.0, 0.0), model, 20_000, 1)
    q = traj[:, 6:10]
    assert np.max(np.abs(np.linalg.norm(q, axis=1) - 1.0)) < 1e-12
    assert np.min(np.sum(q[1:] * q[:-1], axis=1)) > 0.0  # continuous: no jump to -q
    assert q[:, 0].min() < -0.5 and q[:, 0].max() > 0.5  # eta really took both signs
    np.testing.assert_array_equal(traj_neg[:, 6:10], -q)  # exactly the other sheet
    np.testing.assert_array_equal(traj_neg[:, 10:13], traj[:, 10:13])


def test_rk4_step_renormalizes_by_dividing_by_the_norm() -> None:
    """An off-norm quaternion comes out divided by its norm, sign kept (no eta >= 0 rule)."""
    q_long = (-0.6 * 1.001, 0.0, 0.8 * 1.001, 0.0)  # |q| = 1.001, eta < 0
    x0 = pack((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), q_long, (0.0, 0.0, 0.0))
    x = rk4_step(x0, 0.0, (0.0, 0.0, 0.0), VehicleParams().model(), DT_S)
    n = math.sqrt(sum(c * c for c in q_long))
    assert x[Q_WB] == tuple(c / n for c in q_long)
    assert x[Q_WB][0] < 0.0


def test_full_turn_about_a_principal_axis_ends_on_minus_q() -> None:
    """A 2π turn returns R but takes q to -q; 4π returns q (the double cover, eq. 2c)."""
    model = VehicleParams().model()
    w = 2.0 * math.pi  # rad/s about body z: one turn per second
    x0 = pack((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, w))
    half = propagate(x0, 0.0, (0.0, 0.0, 0.0), model, DT_S, 250)
    one = propagate(x0, 0.0, (0.0, 0.0, 0.0), model, DT_S, 1000)
    two = propagate(x0, 0.0, (0.0, 0.0, 0.0), model, DT_S, 2000)
    s = math.sqrt(0.5)
    # RK4 phase error of this spin is ~2.5e-12 per turn at 1 kHz.
    np.testing.assert_allclose(half[Q_WB], (s, 0.0, 0.0, s), atol=1e-11)  # 90° about z
    np.testing.assert_allclose(one[Q_WB], (-1.0, 0.0, 0.0, 0.0), atol=1e-11)
    np.testing.assert_allclose(two[Q_WB], (1.0, 0.0, 0.0, 0.0), atol=1e-11)


# --- simple closed forms --------------------------------------------------------------------


@pytest.mark.parametrize("mass_kg", [1.5, 0.7, 2.3, 1.234567])
@pytest.mark.parametrize("yaw_rad", [0.0, 0.8, -2.5])
def test_hover_thrust_keeps_a_level_vehicle_exactly_at_rest(mass_kg: float, yaw_rad: float) -> None:
    params = VehicleParams(mass_kg=mass_kg)
    q_level = (math.cos(0.5 * yaw_rad), 0.0, 0.0, math.sin(0.5 * yaw_rad))
    x0 = pack((1.0, -2.0, 3.0), (0.0, 0.0, 0.0), q_level, (0.0, 0.0, 0.0))
    hover_n = params.mass_kg * params.gravity_m_s2
    assert propagate(x0, hover_n, (0.0, 0.0, 0.0), params.model(), DT_S, 5000) == x0


def test_free_fall_follows_minus_half_g_t_squared() -> None:
    model = VehicleParams().model()
    x0 = pack((0.5, -1.0, 0.0), (0.0, 0.0, 0.0), unit((0.6, 0.2, -0.5, 0.3)), (0.0, 0.0, 0.0))
    t_s = 3.0
    x = propagate(x0, 0.0, (0.0, 0.0, 0.0), model, DT_S, 3000)
    g = 9.81
    np.testing.assert_allclose(x[P_W], (0.5, -1.0, -0.5 * g * t_s**2), rtol=0.0, atol=1e-11)
    np.testing.assert_allclose(x[V_W], (0.0, 0.0, -g * t_s), rtol=0.0, atol=1e-11)
    assert x[Q_WB] == x0[Q_WB]


# --- actuators ------------------------------------------------------------------------------


LIMITS = ActuatorLimits(max_thrust_n=25.0, max_torque_nm=(0.5, 0.4, 0.1))
UNLIMITED = ActuatorLimits.from_params(VehicleParams())


@pytest.mark.parametrize(
    ("thrust_n", "torque_nm", "expected_thrust_n", "expected_torque_nm"),
    [
        (10.0, (0.1, -0.2, 0.05), 10.0, (0.1, -0.2, 0.05)),  # inside: unchanged
        (30.0, (0.0, 0.0, 0.0), 25.0, (0.0, 0.0, 0.0)),  # thrust above max
        (-3.0, (0.0, 0.0, 0.0), 0.0, (0.0, 0.0, 0.0)),  # rotors only push
        (5.0, (2.0, -2.0, 0.3), 5.0, (0.5, -0.4, 0.1)),  # each axis clamped on its own
        (5.0, (-0.7, 0.45, -0.11), 5.0, (-0.5, 0.4, -0.1)),
    ],
)
def test_limits_clamp_thrust_and_each_torque_axis(
    thrust_n: float,
    torque_nm: tuple[float, float, float],
    expected_thrust_n: float,
    expected_torque_nm: tuple[float, float, float],
) -> None:
    applied = AppliedCommand(*apply_limits(thrust_n, torque_nm, *LIMITS))
    assert applied == AppliedCommand(expected_thrust_n, expected_torque_nm, False)


def test_no_limits_pass_through_except_negative_thrust() -> None:
    assert ActuatorLimits(math.inf, (math.inf, math.inf, math.inf)) == UNLIMITED
    applied = AppliedCommand(*apply_limits(1e6, (1e5, -1e5, 3.0), *UNLIMITED))
    assert applied == AppliedCommand(1e6, (1e5, -1e5, 3.0), False)
    assert apply_limits(-1.0, (0.0, 0.0, 0.0), *UNLIMITED)[0] == 0.0


def test_limits_from_params() -> None:
    params = VehicleParams(max_thrust_n=30.0, max_torque_nm=(1.0, 1.0, 0.2))
    assert ActuatorLimits.from_params(params) == ActuatorLimits(30.0, (1.0, 1.0, 0.2))


@pytest.mark.parametrize(
    ("thrust_n", "torque_nm"),
    [
        (math.nan, (0.0, 0.0, 0.0)),
        (math.inf, (0.0, 0.0, 0.0)),
        (-math.inf, (0.1, 0.1, 0.1)),
        (10.0, (math.nan, 0.0, 0.0)),
        (10.0, (0.0, math.inf, 0.0)),
        (10.0, (0.0, 0.0, -math.inf)),
    ],
)
@pytest.mark.parametrize("limits", [LIMITS, UNLIMITED], ids=["limited", "unlimited"])
def test_nonfinite_command_becomes_zero_and_is_reported(
    thrust_n: float, torque_nm: tuple[float, float, float], limits: ActuatorLimits
) -> None:
    applied = AppliedCommand(*apply_limits(thrust_n, torque_nm, *limits))
    assert applied == AppliedCommand(0.0, (0.0, 0.0, 0.0), True)
