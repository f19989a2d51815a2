"""Unit tests of :mod:`base.frames` (ENU/FLU inside, NED/FRD on the MAVLink wire)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from base import quat
from base.frames import (
    Q_ENU_TO_NED,
    Q_FRD_TO_FLU,
    attitude_enu_flu_to_ned_frd,
    attitude_ned_frd_to_enu_flu,
    enu_to_ned,
    flu_to_frd,
    frd_to_flu,
    ned_to_enu,
    thrust_vector_flu,
    thrust_vector_frd,
)
from base.quat import Quat
from base.vec3 import Vec3

RNG_SEED = 20130617
N_SAMPLES = 200
H = 1.0 / math.sqrt(2.0)


def _vectors(seed: int) -> list[Vec3]:
    rng = np.random.default_rng(seed)
    return [tuple(x) for x in rng.normal(scale=3.0, size=(N_SAMPLES, 3)).tolist()]  # type: ignore[misc]


def _quaternions(seed: int) -> list[Quat]:
    """Uniform random unit quaternions, both signs of eta."""
    rng = np.random.default_rng(seed)
    qs = rng.normal(size=(N_SAMPLES, 4))
    qs /= np.linalg.norm(qs, axis=1, keepdims=True)
    return [tuple(q) for q in qs.tolist()]  # type: ignore[misc]


def _max_abs_diff(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    return float(np.max(np.abs(np.array(a) - np.array(b))))


# --- round trips ------------------------------------------------------------------------------


def test_world_vector_round_trip() -> None:
    for v in _vectors(RNG_SEED):
        assert ned_to_enu(enu_to_ned(v)) == v
        assert enu_to_ned(ned_to_enu(v)) == v


def test_body_vector_round_trip() -> None:
    for w in _vectors(RNG_SEED + 1):
        assert frd_to_flu(flu_to_frd(w)) == w
        assert flu_to_frd(frd_to_flu(w)) == w


def test_attitude_round_trip() -> None:
    for q in _quaternions(RNG_SEED + 2):
        assert _max_abs_diff(attitude_ned_frd_to_enu_flu(attitude_enu_flu_to_ned_frd(q)), q) < 1e-15
        assert _max_abs_diff(attitude_enu_flu_to_ned_frd(attitude_ned_frd_to_enu_flu(q)), q) < 1e-15


def test_attitude_conversion_keeps_unit_norm() -> None:
    for q in _quaternions(RNG_SEED + 3):
        assert quat.norm(attitude_enu_flu_to_ned_frd(q)) == pytest.approx(1.0, abs=1e-15)
        assert quat.norm(attitude_ned_frd_to_enu_flu(q)) == pytest.approx(1.0, abs=1e-15)


# --- consistency of attitudes with vectors ----------------------------------------------------


def test_attitude_conversion_is_consistent_with_vector_conversions() -> None:
    """``R(q_ned_frd) flu_to_frd(v_b) == enu_to_ned(R(q_enu_flu) v_b)``."""
    for q, v_b in zip(_quaternions(RNG_SEED + 4), _vectors(RNG_SEED + 5), strict=True):
        q_ned_frd = attitude_enu_flu_to_ned_frd(q)
        lhs = quat.rotate(q_ned_frd, flu_to_frd(v_b))
        rhs = enu_to_ned(quat.rotate(q, v_b))
        assert _max_abs_diff(lhs, rhs) < 1e-13 * (1.0 + float(np.linalg.norm(v_b)))
        # And the other way, from a NED/FRD attitude.
        q_enu_flu = attitude_ned_frd_to_enu_flu(q)
        lhs = quat.rotate(q_enu_flu, frd_to_flu(v_b))
        rhs = ned_to_enu(quat.rotate(q, v_b))
        assert _max_abs_diff(lhs, rhs) < 1e-13 * (1.0 + float(np.linalg.norm(v_b)))


def test_constant_quaternions_are_the_vector_maps() -> None:
    for v in _vectors(RNG_SEED + 6):
        assert _max_abs_diff(quat.rotate(Q_ENU_TO_NED, v), enu_to_ned(v)) < 1e-14
        assert _max_abs_diff(quat.rotate(Q_FRD_TO_FLU, v), frd_to_flu(v)) < 1e-14


def test_kinematics_hold_in_both_conventions() -> None:
    """``q' = 1/2 q ⊗ ν(omega)`` (eq. 2c) maps to NED/FRD with ``omega_frd = flu_to_frd(omega)``."""
    for q, w in zip(_quaternions(RNG_SEED + 7), _vectors(RNG_SEED + 8), strict=True):
        lhs = attitude_enu_flu_to_ned_frd(quat.derivative(q, w))
        rhs = quat.derivative(attitude_enu_flu_to_ned_frd(q), flu_to_frd(w))
        assert _max_abs_diff(lhs, rhs) < 1e-13 * (1.0 + float(np.linalg.norm(w)))


# --- sign preservation (double cover) ---------------------------------------------------------


def test_attitude_conversion_preserves_the_sign() -> None:
    """Linear in ``q``: ``-q -> -result`` exactly, so ``q`` and ``-q`` stay distinct points."""
    for q in _quaternions(RNG_SEED + 9):
        assert attitude_enu_flu_to_ned_frd(quat.negate(q)) == quat.negate(
            attitude_enu_flu_to_ned_frd(q)
        )
        assert attitude_ned_frd_to_enu_flu(quat.negate(q)) == quat.negate(
            attitude_ned_frd_to_enu_flu(q)
        )


def test_attitude_conversion_is_the_closed_form() -> None:
    """``(e, x, y, z) -> (e + z, x + y, x - y, e - z) / sqrt2`` (module docstring)."""
    for q in _quaternions(RNG_SEED + 10):
        e, x, y, z = q
        expected = (H * (e + z), H * (x + y), H * (x - y), H * (e - z))
        assert _max_abs_diff(attitude_enu_flu_to_ned_frd(q), expected) < 1e-15
        assert _max_abs_diff(attitude_ned_frd_to_enu_flu(q), expected) < 1e-15


# --- known values -----------------------------------------------------------------------------


def test_identity_paper_attitude_is_yaw_90_in_ned() -> None:
    """Level, nose east (the paper's identity) is yaw +90° in NED."""
    q_ned_frd = attitude_enu_flu_to_ned_frd(quat.IDENTITY)
    assert _max_abs_diff(q_ned_frd, (H, 0.0, 0.0, H)) < 1e-16
    roll, pitch, yaw = quat.euler_zyx_deg(q_ned_frd)
    assert (roll, pitch) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert yaw == pytest.approx(90.0, abs=1e-12)
    assert _max_abs_diff(attitude_ned_frd_to_enu_flu((H, 0.0, 0.0, H)), quat.IDENTITY) < 1e-15


def test_nose_north_in_enu_is_yaw_zero_in_ned() -> None:
    q_enu_flu = quat.from_axis_angle((0.0, 0.0, 1.0), math.pi / 2.0)  # yaw +90° about up
    q_ned_frd = attitude_enu_flu_to_ned_frd(q_enu_flu)
    assert quat.euler_zyx_deg(q_ned_frd) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


@pytest.mark.parametrize("pitch_deg", [5.0, 17.0, 45.0, 80.0])
def test_nose_up_in_enu_is_positive_pitch_in_ned(pitch_deg: float) -> None:
    # Nose up in FLU is a negative rotation about body y (left).
    q_enu_flu = quat.from_axis_angle((0.0, 1.0, 0.0), -math.radians(pitch_deg))
    nose_enu = quat.rotate(q_enu_flu, (1.0, 0.0, 0.0))
    assert nose_enu[2] > 0.0  # the nose points up
    roll, pitch, yaw = quat.euler_zyx_deg(attitude_enu_flu_to_ned_frd(q_enu_flu))
    assert pitch == pytest.approx(pitch_deg, abs=1e-9)
    assert roll == pytest.approx(0.0, abs=1e-9)
    assert yaw == pytest.approx(90.0, abs=1e-9)


def test_right_wing_down_is_positive_roll_in_ned() -> None:
    # Right wing down in FLU: the left wing (+y) rises, a positive rotation about body x.
    q_enu_flu = quat.from_axis_angle((1.0, 0.0, 0.0), math.radians(20.0))
    roll, pitch, _ = quat.euler_zyx_deg(attitude_enu_flu_to_ned_frd(q_enu_flu))
    assert roll == pytest.approx(20.0, abs=1e-9)
    assert pitch == pytest.approx(0.0, abs=1e-9)


def test_world_unit_vectors() -> None:
    assert enu_to_ned((1.0, 0.0, 0.0)) == (0.0, 1.0, 0.0)  # east
    assert enu_to_ned((0.0, 1.0, 0.0)) == (1.0, 0.0, 0.0)  # north
    assert enu_to_ned((0.0, 0.0, 1.0)) == (0.0, 0.0, -1.0)  # up
    assert ned_to_enu((0.0, 0.0, 1.0)) == (0.0, 0.0, -1.0)  # down


def test_body_unit_vectors() -> None:
    assert flu_to_frd((1.0, 0.0, 0.0)) == (1.0, 0.0, 0.0)  # forward
    assert flu_to_frd((0.0, 1.0, 0.0)) == (0.0, -1.0, 0.0)  # left
    assert flu_to_frd((0.0, 0.0, 1.0)) == (0.0, 0.0, -1.0)  # up


def test_thrust_vectors() -> None:
    assert thrust_vector_flu(7.5) == (0.0, 0.0, 7.5)
    assert thrust_vector_frd(7.5) == (0.0, 0.0, -7.5)
    assert thrust_vector_frd(7.5) == flu_to_frd(thrust_vector_flu(7.5))
    # Level hover: thrust points up in ENU and along -z (up) in NED.
    q_ned_frd = attitude_enu_flu_to_ned_frd(quat.IDENTITY)
    assert _max_abs_diff(quat.rotate(q_ned_frd, thrust_vector_frd(2.0)), (0.0, 0.0, -2.0)) < 1e-15


def test_python_source_matches_compiled() -> None:
    for q in _quaternions(RNG_SEED + 11)[:20]:
        assert attitude_enu_flu_to_ned_frd.py_func(q) == attitude_enu_flu_to_ned_frd(q)
        assert attitude_ned_frd_to_enu_flu.py_func(q) == attitude_ned_frd_to_enu_flu(q)


def test_ned_to_geodetic_uses_the_wgs84_radii_at_the_origin() -> None:
    from base.frames import ned_to_geodetic

    # Equator: one degree of longitude is a * pi / 180 = 111319.49 m.
    _, lon, _ = ned_to_geodetic((0.0, 1000.0, 0.0), 0.0, 0.0, 0.0)
    assert 1000.0 / lon == pytest.approx(111319.4908, rel=1e-9)
    # 45 deg: meridian radius 6367381.816 m, so 1 deg of latitude is 111131.78 m locally.
    lat, _, alt = ned_to_geodetic((1000.0, 0.0, -5.0), 45.0, 0.0, 10.0)
    assert 1000.0 / (lat - 45.0) == pytest.approx(111131.777, rel=1e-8)
    assert alt == 15.0  # down -5 m is 5 m up
    lat, lon, alt = ned_to_geodetic((0.0, 0.0, 0.0), 38.7, -9.1, 100.0)
    assert (lat, lon, alt) == (38.7, -9.1, 100.0)
