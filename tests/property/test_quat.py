"""Quaternion algebra of the paper's Section II, checked on seeded random rotations."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from base import quat

RNG_SEED = 20261214
N = 200


def random_quats(n: int = N, seed: int = RNG_SEED) -> list[tuple[float, float, float, float]]:
    rng = np.random.default_rng(seed)
    raw = rng.normal(size=(n, 4))
    raw /= np.linalg.norm(raw, axis=1, keepdims=True)
    return [tuple(float(x) for x in r) for r in raw]  # type: ignore[misc]


def random_vecs(n: int = N, seed: int = RNG_SEED + 1) -> list[tuple[float, float, float]]:
    rng = np.random.default_rng(seed)
    return [tuple(float(x) for x in r) for r in rng.normal(size=(n, 3))]  # type: ignore[misc]


def skew_np(x: np.ndarray) -> np.ndarray:
    return np.array([[0, -x[2], x[1]], [x[2], 0, -x[0]], [-x[1], x[0], 0]])


def rodrigues_np(q: tuple[float, ...]) -> np.ndarray:
    """``R(q) = I + 2 eta S(eps) + 2 S(eps)^2``, written independently with numpy."""
    eta, eps = q[0], np.array(q[1:])
    S = skew_np(eps)
    return np.eye(3) + 2 * eta * S + 2 * S @ S


def product_np(q1: tuple[float, ...], q2: tuple[float, ...]) -> np.ndarray:
    """The paper's product, written independently from Section II."""
    e1, v1 = q1[0], np.array(q1[1:])
    e2, v2 = q2[0], np.array(q2[1:])
    return np.concatenate([[e1 * e2 - v1 @ v2], e1 * v2 + e2 * v1 + np.cross(v1, v2)])


def test_product_matches_section_ii() -> None:
    qs = random_quats()
    for q1, q2 in itertools.pairwise(qs):
        np.testing.assert_allclose(quat.multiply(q1, q2), product_np(q1, q2), atol=1e-15)


def test_product_is_associative_and_not_commutative() -> None:
    qs = random_quats()
    for a, b, c in zip(qs, qs[1:], qs[2:], strict=False):
        left = quat.multiply(quat.multiply(a, b), c)
        right = quat.multiply(a, quat.multiply(b, c))
        np.testing.assert_allclose(left, right, atol=1e-14)
    a, b = qs[0], qs[1]
    assert not np.allclose(quat.multiply(a, b), quat.multiply(b, a))


def test_inverse() -> None:
    for q in random_quats():
        np.testing.assert_allclose(quat.multiply(q, quat.inverse(q)), quat.IDENTITY, atol=1e-15)
        np.testing.assert_allclose(quat.multiply(quat.inverse(q), q), quat.IDENTITY, atol=1e-15)


def test_rotation_three_ways_agree() -> None:
    """``R(q) v`` by Rodrigues, by ``q ⊗ ν(v) ⊗ q^-1`` and by the matrix."""
    for q, v in zip(random_quats(), random_vecs(), strict=True):
        by_product = quat.multiply(quat.multiply(q, quat.pure(v)), quat.inverse(q))
        assert abs(by_product[0]) < 1e-14
        np.testing.assert_allclose(quat.rotate(q, v), by_product[1:], atol=1e-14)
        np.testing.assert_allclose(quat.rotate(q, v), rodrigues_np(q) @ np.array(v), atol=1e-14)
        np.testing.assert_allclose(np.array(quat.rotation_matrix(q)), rodrigues_np(q), atol=1e-15)
        np.testing.assert_allclose(
            quat.rotate_inverse(q, v), rodrigues_np(q).T @ np.array(v), atol=1e-14
        )


def test_rotation_of_product_composes() -> None:
    """``R(q1 ⊗ q2) = R(q1) R(q2)``: the error quaternion ``q1 = q ⊗ q0^-1`` gives ``R R0^T``."""
    qs = random_quats()
    for a, b in itertools.pairwise(qs):
        np.testing.assert_allclose(
            rodrigues_np(quat.multiply(a, b)), rodrigues_np(a) @ rodrigues_np(b), atol=1e-14
        )


def test_left_matrix_first_row_is_minus_eps() -> None:
    """``q ⊗ ν(ω) = [q]⊗ ω`` holds with first row ``-eps^T`` (the paper prints ``+eps^T``)."""
    for q, w in zip(random_quats(), random_vecs(), strict=True):
        L = np.array(quat.left_matrix(q))
        np.testing.assert_allclose(L @ np.array(w), quat.multiply(q, quat.pure(w)), atol=1e-14)
        np.testing.assert_allclose(L[0], -np.array(q[1:]), atol=0)
        np.testing.assert_allclose(
            quat.derivative(q, w), 0.5 * np.array(quat.multiply(q, quat.pure(w))), atol=1e-15
        )


def test_skew() -> None:
    for a, b in zip(random_vecs(), random_vecs(seed=7), strict=True):
        np.testing.assert_allclose(np.array(quat.skew(a)) @ np.array(b), np.cross(a, b), atol=1e-14)


def test_q_and_minus_q_same_rotation_different_points() -> None:
    for q, v in zip(random_quats(), random_vecs(), strict=True):
        mq = quat.negate(q)
        np.testing.assert_allclose(quat.rotate(mq, v), quat.rotate(q, v), atol=1e-14)
        assert quat.multiply(mq, quat.inverse(q))[0] == pytest.approx(-1.0, abs=1e-14)
        # Normalization keeps the sign.
        scaled = tuple(3.0 * x for x in mq)
        np.testing.assert_allclose(quat.normalize(scaled), mq, atol=1e-15)


def test_between_is_minimal_and_exact() -> None:
    vs = random_vecs()
    for a_raw, b_raw in itertools.pairwise(vs):
        a = tuple(np.array(a_raw) / np.linalg.norm(a_raw))
        b = tuple(np.array(b_raw) / np.linalg.norm(b_raw))
        q = quat.between(a, b)
        np.testing.assert_allclose(quat.rotate(q, a), b, atol=1e-14)
        assert q[0] >= 0.0
        # Axis perpendicular to both: a minimal rotation.
        assert abs(np.dot(q[1:], a)) < 1e-14
        assert abs(np.dot(q[1:], b)) < 1e-14
    e3 = (0.0, 0.0, 1.0)
    q = quat.between(e3, (0.0, 0.0, -1.0))
    np.testing.assert_allclose(quat.rotate(q, e3), (0.0, 0.0, -1.0), atol=1e-14)


def test_derivative_matches_finite_difference_of_exponential() -> None:
    """``q(t) = q ⊗ exp(ω t / 2)`` solves ``q' = 1/2 q ⊗ ν(ω)`` for constant ``ω``."""
    for q, w in zip(random_quats(20), random_vecs(20), strict=True):
        wn = np.linalg.norm(w)
        axis = tuple(np.array(w) / wn)
        h = 1e-6
        qp = quat.multiply(q, quat.from_axis_angle(axis, wn * h))
        qm = quat.multiply(q, quat.from_axis_angle(axis, -wn * h))
        fd = (np.array(qp) - np.array(qm)) / (2 * h)
        np.testing.assert_allclose(quat.derivative(q, w), fd, atol=1e-8)
