"""The one place where the paper's frames meet MAVLink's frames.

Inside hytrack (the paper, Section III, eq. 2) the world frame is z up and thrust acts along body
``+e3``. We fix them as

* world **ENU**: x east, y north, z up (gravity ``-g e3``);
* body **FLU**: x forward, y left, z up (thrust ``T >= 0`` along ``+z``).

On the wire MAVLink uses world **NED** (x north, y east, z down) and body **FRD** (x forward,
y right, z down). Every conversion between them is a kernel here; nothing else in the code base
flips an axis.

Attitudes
---------
``q_enu_flu`` maps FLU vectors to ENU (:mod:`base.quat` convention), ``q_ned_frd`` maps FRD
vectors to NED (the MAVLink ``ATTITUDE_QUATERNION`` / ``HIL_STATE_QUATERNION`` convention). With

* ``A = (0, -1/sqrt2, -1/sqrt2, 0)``: pi about ``(e + n)/sqrt2``, ``R(A) v_enu = v_ned``;
* ``B = (0, 1, 0, 0)``: pi about body x, ``R(B) v_frd = v_flu``;

``v_ned = R(A) R(q_enu_flu) R(B) v_frd``, so ``q_ned_frd = A ⊗ q_enu_flu ⊗ B``. The map is linear
in ``q``, hence sign-preserving: ``-q`` maps to ``-q_ned_frd``, as the hybrid law needs (the two
points of the double cover stay distinct). It never goes through a matrix or Euler angles.
In closed form it is ``(e, x, y, z) -> (e + z, x + y, x - y, e - z) / sqrt2``; because
``A^2 = B^2 = -1`` the inverse ``A^-1 ⊗ q ⊗ B^-1`` is the same formula. The paper's identity
attitude (level, nose east) is ``(1, 0, 0, 1)/sqrt2`` in NED/FRD: yaw +90°.

Body vectors
------------
``B`` is a proper rotation, so angular rates, torques and forces all convert with
:func:`flu_to_frd` / :func:`frd_to_flu`; in particular ``q' = 1/2 q ⊗ ν(omega)`` (eq. 2c) holds in
both conventions with ``omega_frd = flu_to_frd(omega_flu)``.
"""

from __future__ import annotations

import math

from base._jit import kernel
from base.quat import Quat, inverse, multiply
from base.vec3 import Vec3

_H = 1.0 / math.sqrt(2.0)

Q_ENU_TO_NED: Quat = (0.0, -_H, -_H, 0.0)
"""``A``: ``R(A) v_enu = v_ned`` (pi about the north-east diagonal)."""
Q_FRD_TO_FLU: Quat = (0.0, 1.0, 0.0, 0.0)
"""``B``: ``R(B) v_frd = v_flu`` (pi about body x)."""


@kernel
def enu_to_ned(v_enu: Vec3) -> Vec3:
    """World vector ENU -> NED: ``(north, east, down) = (y, x, -z)``."""
    # v_ned = R(A) v_enu = (v_e_y, v_e_x, -v_e_z)
    return (v_enu[1], v_enu[0], -v_enu[2])


@kernel
def ned_to_enu(v_ned: Vec3) -> Vec3:
    """World vector NED -> ENU: ``(east, north, up) = (y, x, -z)``."""
    # v_enu = R(A)^T v_ned; R(A) is symmetric and involutive: the same swap.
    return (v_ned[1], v_ned[0], -v_ned[2])


@kernel
def flu_to_frd(w_flu: Vec3) -> Vec3:
    """Body vector (rate, torque, force) FLU -> FRD: ``(x, -y, -z)``."""
    # w_frd = R(B)^T w_flu = (x, -y, -z)
    return (w_flu[0], -w_flu[1], -w_flu[2])


@kernel
def frd_to_flu(w_frd: Vec3) -> Vec3:
    """Body vector (rate, torque, force) FRD -> FLU: ``(x, -y, -z)``."""
    # w_flu = R(B) w_frd = (x, -y, -z)
    return (w_frd[0], -w_frd[1], -w_frd[2])


@kernel
def attitude_enu_flu_to_ned_frd(q_enu_flu: Quat) -> Quat:
    """``q_ned_frd = A ⊗ q_enu_flu ⊗ B`` (module docstring); linear, so ``-q -> -q_ned_frd``."""
    # R(q_ned_frd) = R(A) R(q_enu_flu) R(B): FRD -> FLU -> ENU -> NED
    return multiply(multiply(Q_ENU_TO_NED, q_enu_flu), Q_FRD_TO_FLU)


@kernel
def attitude_ned_frd_to_enu_flu(q_ned_frd: Quat) -> Quat:
    """``q_enu_flu = A^-1 ⊗ q_ned_frd ⊗ B^-1``, the exact inverse; ``-q -> -q_enu_flu``."""
    # R(q_enu_flu) = R(A)^T R(q_ned_frd) R(B)^T: FLU -> FRD -> NED -> ENU
    return multiply(multiply(inverse(Q_ENU_TO_NED), q_ned_frd), inverse(Q_FRD_TO_FLU))


@kernel
def thrust_vector_flu(thrust_n: float) -> Vec3:
    """The paper's thrust force ``T e3`` [N] in the FLU body frame (eq. 2b), ``T >= 0``."""
    return (0.0, 0.0, thrust_n)


@kernel
def thrust_vector_frd(thrust_n: float) -> Vec3:
    """The thrust force [N] in the FRD body frame: ``T >= 0`` along body up is along ``-z``."""
    # flu_to_frd((0, 0, T)) = (0, 0, -T)
    return (0.0, 0.0, -thrust_n)


# --- geodetic position, for ground stations that need a map --------------------------------

WGS84_A_M = 6378137.0
"""WGS-84 semi-major axis [m]."""
WGS84_E2 = 6.69437999014e-3
"""WGS-84 first eccentricity squared."""


def ned_to_geodetic(
    p_ned_m: Vec3, lat0_deg: float, lon0_deg: float, alt0_m: float
) -> tuple[float, float, float]:
    """Latitude, longitude [deg] and altitude [m] of a local NED position around an origin.

    Local tangent plane at the origin with the WGS-84 radii of curvature there (meridian
    ``M`` and prime vertical ``N``): ``lat = lat0 + north / M``, ``lon = lon0 + east / (N cos
    lat0)``, ``alt = alt0 - down``. For the tens of metres a flight here covers the error is
    far below a millimetre; it only serves ground stations that place the vehicle on a map.
    """
    phi = math.radians(lat0_deg)
    s2 = math.sin(phi) ** 2
    w = math.sqrt(1.0 - WGS84_E2 * s2)
    n_radius = WGS84_A_M / w
    m_radius = WGS84_A_M * (1.0 - WGS84_E2) / (w * w * w)
    lat = lat0_deg + math.degrees(p_ned_m[0] / m_radius)
    lon = lon0_deg + math.degrees(p_ned_m[1] / (n_radius * math.cos(phi)))
    return lat, lon, alt0_m - p_ned_m[2]
