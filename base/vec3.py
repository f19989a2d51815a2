"""3-vector and 3x3 matrix algebra over float tuples, for the compiled kernels.

A vector is ``tuple[float, float, float]``; a matrix is a tuple of three row tuples.
``S(x)`` is the paper's skew map (Section II): ``S(x) y = x × y``.
"""

from __future__ import annotations

import math

from base._jit import kernel

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]

E3: Vec3 = (0.0, 0.0, 1.0)


@kernel
def add(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@kernel
def sub(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@kernel
def scale(s: float, a: Vec3) -> Vec3:
    return (s * a[0], s * a[1], s * a[2])


@kernel
def axpy(s: float, a: Vec3, b: Vec3) -> Vec3:
    """``s a + b``."""
    return (s * a[0] + b[0], s * a[1] + b[1], s * a[2] + b[2])


@kernel
def neg(a: Vec3) -> Vec3:
    return (-a[0], -a[1], -a[2])


@kernel
def hadamard(a: Vec3, b: Vec3) -> Vec3:
    """Element-wise product ``a ∘ b``."""
    return (a[0] * b[0], a[1] * b[1], a[2] * b[2])


@kernel
def dot(a: Vec3, b: Vec3) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@kernel
def cross(a: Vec3, b: Vec3) -> Vec3:
    """``a × b = S(a) b``."""
    return (
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )


@kernel
def norm(a: Vec3) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@kernel
def matvec(A: Mat3, x: Vec3) -> Vec3:
    return (dot(A[0], x), dot(A[1], x), dot(A[2], x))


@kernel
def matTvec(A: Mat3, x: Vec3) -> Vec3:
    """``A^T x``."""
    return (
        A[0][0] * x[0] + A[1][0] * x[1] + A[2][0] * x[2],
        A[0][1] * x[0] + A[1][1] * x[1] + A[2][1] * x[2],
        A[0][2] * x[0] + A[1][2] * x[1] + A[2][2] * x[2],
    )


@kernel
def is_finite(a: Vec3) -> bool:
    return math.isfinite(a[0]) and math.isfinite(a[1]) and math.isfinite(a[2])
