"""Appendix A: the saturation, ``V0`` (eq. 16), its gradient and ``W0``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracking import saturated as sat
from tracking.params import TrackerParams

P = TrackerParams()
K, KP, KV, A, B, C = P.K, P.kp, P.kv, P.a, P.b, P.c


def rand3(rng: np.random.Generator, scale: float) -> tuple[float, float, float]:
    return tuple(float(x) for x in rng.normal(scale=scale, size=3))  # type: ignore[return-value]


def test_section_v_gains_give_appendix_a_matrix() -> None:
    """``kp = 1, kv = 2`` with ``b = 1``: ``c = kp = 1``, ``a = kv b / c = 2``, P > 0."""
    assert (A, B, C) == (2.0, 1.0, 1.0)
    assert pytest.approx(A * C / B) == KV
    assert np.all(np.linalg.eigvalsh([[A, -B], [-B, C]]) > 0)


def test_sigma_is_a_k_saturation() -> None:
    """Definition 7: odd, ``s sigma(s) > 0``, limits ``±K``, strictly increasing."""
    s = np.linspace(-50, 50, 2001)
    vals = np.array([sat.sigma(float(x), K) for x in s])
    assert sat.sigma(0.0, K) == 0.0
    assert np.all(s[s != 0] * vals[s != 0] > 0)
    assert np.all(np.diff(vals) >= 0)
    assert sat.sigma(1e3, K) == pytest.approx(K) and sat.sigma(-1e3, K) == pytest.approx(-K)
    assert all(sat.sigma_d(float(x), K) > 0 for x in s[np.abs(s) < 10])


@pytest.mark.parametrize("s", [-7.3, -1.0, -0.2, 0.0, 0.4, 1.9, 6.0])
def test_sigma_derivatives_and_integral(s: float) -> None:
    h = 1e-5
    fd1 = (sat.sigma(s + h, K) - sat.sigma(s - h, K)) / (2 * h)
    fd2 = (sat.sigma_d(s + h, K) - sat.sigma_d(s - h, K)) / (2 * h)
    fdi = (sat.sigma_integral(s + h, K) - sat.sigma_integral(s - h, K)) / (2 * h)
    assert sat.sigma_d(s, K) == pytest.approx(fd1, abs=1e-9)
    assert sat.sigma_dd(s, K) == pytest.approx(fd2, abs=1e-9)
    assert sat.sigma(s, K) == pytest.approx(fdi, abs=1e-9)
    assert sat.sigma_integral(s, K) == pytest.approx(K * K * math.log(math.cosh(s / K)), abs=1e-12)


def test_sigma_integral_does_not_overflow() -> None:
    assert sat.sigma_integral(1e6, K) == pytest.approx(K * 1e6 - K * K * math.log(2.0))


def test_grad_V0_matches_finite_differences() -> None:
    rng = np.random.default_rng(11)
    h = 1e-6
    for _ in range(100):
        p0, v0 = rand3(rng, 2.0), rand3(rng, 2.0)
        gp, gv = sat.grad_V0(p0, v0, K, KP, KV, A, B, C)
        for i in range(3):
            dp = tuple(h if j == i else 0.0 for j in range(3))
            plus = tuple(a + b for a, b in zip(p0, dp, strict=True))
            minus = tuple(a - b for a, b in zip(p0, dp, strict=True))
            fd = (sat.V0(plus, v0, K, KP, KV, A, B, C) - sat.V0(minus, v0, K, KP, KV, A, B, C)) / (
                2 * h
            )
            assert gp[i] == pytest.approx(fd, rel=1e-6, abs=1e-8)
            plus = tuple(a + b for a, b in zip(v0, dp, strict=True))
            minus = tuple(a - b for a, b in zip(v0, dp, strict=True))
            fd = (sat.V0(p0, plus, K, KP, KV, A, B, C) - sat.V0(p0, minus, K, KP, KV, A, B, C)) / (
                2 * h
            )
            assert gv[i] == pytest.approx(fd, rel=1e-6, abs=1e-8)


def test_grad_V0_v_rate_matches_finite_differences_along_a_path() -> None:
    """``d/dt dV0/dv0`` along ``p0(t), v0(t)`` with known ``v0'``."""
    rng = np.random.default_rng(12)
    for _ in range(50):
        p_a, v_a, acc = (np.array(rand3(rng, 1.5)) for _ in range(3))

        def path(t: float, p_a=p_a, v_a=v_a, acc=acc) -> tuple[tuple, tuple, tuple, tuple]:
            p = p_a + v_a * t + 0.5 * acc * t * t
            v = v_a + acc * t
            return tuple(p), tuple(v), tuple(v), tuple(acc)

        p0, v0, p0_d, v0_d = path(0.0)
        r_d = tuple(KP * a + KV * b for a, b in zip(p0_d, v0_d, strict=True))
        exact = sat.grad_V0_v_rate(p0, v0, r_d, v0_d, K, KP, KV, A, B, C)
        h = 1e-6
        gp_plus = sat.grad_V0(*path(h)[:2], K, KP, KV, A, B, C)[1]
        gp_minus = sat.grad_V0(*path(-h)[:2], K, KP, KV, A, B, C)[1]
        fd = (np.array(gp_plus) - np.array(gp_minus)) / (2 * h)
        np.testing.assert_allclose(exact, fd, rtol=1e-6, atol=1e-8)


def test_W0_positive_away_from_origin() -> None:
    """Proposition 1: ``W0 > 0`` for ``(p0, v0) != 0`` with ``P, kp, kv`` of Section V."""
    rng = np.random.default_rng(13)
    for scale in (1e-3, 0.1, 1.0, 10.0, 1e3):
        for _ in range(400):
            p0, v0 = rand3(rng, scale), rand3(rng, scale)
            assert sat.W0(p0, v0, K, KP, KV, A, B, C) > 0.0
    # Also along the axes and on the line r = 0 (sigma = 0, only v0 terms remain).
    for x in (1e-2, 1.0, 30.0):
        assert sat.W0((x, 0.0, 0.0), (0.0, 0.0, 0.0), K, KP, KV, A, B, C) > 0.0
        assert sat.W0((-KV * x, 0.0, 0.0), (KP * x, 0.0, 0.0), K, KP, KV, A, B, C) > 0.0
    assert sat.W0((0.0,) * 3, (0.0,) * 3, K, KP, KV, A, B, C) == 0.0


def test_V0_is_positive_definite_with_the_bounds_of_eq_17() -> None:
    """(17a) with the factor 1/2 the paper drops (docs/paper.md, "Misprints and corrections"):
    ``V0 >= 1/2 lmin(P) |v0|^2`` and ``V0 >= sum_i int_0^{r_i} sigma``; both make ``V0``
    radially unbounded."""
    rng = np.random.default_rng(14)
    lmin = float(np.min(np.linalg.eigvalsh([[A, -B], [-B, C]])))
    assert sat.V0((0.0,) * 3, (0.0,) * 3, K, KP, KV, A, B, C) == 0.0
    for scale in (0.01, 1.0, 100.0):
        for _ in range(200):
            p0, v0 = rand3(rng, scale), rand3(rng, scale)
            v = sat.V0(p0, v0, K, KP, KV, A, B, C)
            r = sat.combined_error(p0, v0, KP, KV)
            assert v > 0.0
            assert v >= 0.5 * lmin * float(np.dot(v0, v0)) * (1 - 1e-12)
            assert v >= sum(sat.sigma_integral(ri, K) for ri in r) * (1 - 1e-12)
