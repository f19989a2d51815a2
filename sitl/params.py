"""Vehicle parameters of the simulated quadrotor: the ``m``, ``J``, ``g`` of eq. (2), in SI units.

The paper gives no mass or inertia (NOTES.md): with exact torque feedback the closed loop does not
depend on them. The defaults describe a small quadrotor of the 3DR Iris class (the vehicle of the
PX4 and ArduPilot Gazebo simulations): 1.5 kg, principal moments 0.029125, 0.029125, 0.055225
kg m². They are read from the ``[vehicle]`` table of a TOML file by :meth:`VehicleParams.from_dict`;
every key is a field name of :class:`VehicleParams` and carries its unit in the name.

:class:`VehicleParams` is the validated configuration (Python side). :meth:`VehicleParams.model`
turns it into :class:`VehicleModel`, the plain tuple of floats the compiled kernels of
:mod:`sitl.dynamics` and :mod:`sitl.integrate` take as an argument.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any, NamedTuple

import numpy as np

from flightctl.errors import ConfigError
from flightctl.vec3 import Mat3, Vec3

TABLE = "vehicle"
"""Name of the TOML table that holds these parameters; error messages use ``vehicle.<field>``."""

MAX_PHYSICS_RATE_HZ = 1e6
"""Upper bound of ``physics_rate_hz`` (a 1 µs step; anything faster is a typo)."""

SYMMETRY_RTOL = 1e-12
"""``J`` must equal ``J^T`` to this tolerance, relative to its largest entry."""

IRIS_INERTIA_KG_M2: Mat3 = (
    (0.029125, 0.0, 0.0),
    (0.0, 0.029125, 0.0),
    (0.0, 0.0, 0.055225),
)
"""Inertia tensor of an Iris-class quadrotor about its centre of mass, body axes (kg m²)."""


class VehicleModel(NamedTuple):
    """The constants of eq. (2) as the compiled kernels take them (floats and row tuples only).

    Attributes
    ----------
    mass_kg
        ``m`` (kg).
    J
        Inertia tensor ``J`` about the centre of mass in body axes, rows (kg m²).
    J_inv
        ``J^-1``, rows (1/(kg m²)); precomputed so that eq. (2d) is two matrix-vector products.
    gravity_m_s2
        ``g`` (m/s²); gravity is ``-g e3`` in the z-up world frame.
    """

    mass_kg: float
    J: Mat3
    J_inv: Mat3
    gravity_m_s2: float


@dataclass(frozen=True)
class VehicleParams:
    """Validated physical parameters of the simulated vehicle (SI units, paper frames).

    Construction validates (``__post_init__`` calls :meth:`validate`) and stores every number as
    a ``float`` and the inertia as a tuple of row tuples; an invalid value raises
    :class:`~flightctl.errors.ConfigError` naming the parameter as written in TOML
    (``vehicle.mass_kg``) and its allowed range.

    Attributes
    ----------
    mass_kg
        Vehicle mass ``m`` of eq. (2b), kg; > 0.
    inertia_kg_m2
        Inertia tensor ``J`` of eq. (2d) about the centre of mass in body axes (paper body frame:
        thrust along ``+z``), kg m², as three row tuples; symmetric positive definite.
    gravity_m_s2
        Gravitational acceleration ``g`` of eq. (2b), m/s²; > 0. Gravity is ``-g e3`` (z-up).
    physics_rate_hz
        Rate of the RK4 physics steps, Hz; in (0, 1e6]. The step is ``1 / physics_rate_hz``.
    max_thrust_n
        Largest collective thrust the rotors produce, N; > 0, or ``None`` for unlimited.
    max_torque_nm
        Largest magnitude of the body torque about each body axis (x, y, z), N m; each > 0, or
        ``None`` for unlimited.
    """

    mass_kg: float = 1.5
    inertia_kg_m2: Mat3 = IRIS_INERTIA_KG_M2
    gravity_m_s2: float = 9.81
    physics_rate_hz: float = 1000.0
    max_thrust_n: float | None = None
    max_torque_nm: Vec3 | None = None

    def __post_init__(self) -> None:
        self._coerce()
        self.validate()

    def _coerce(self) -> None:
        """Check types and store plain floats and row tuples (the frozen fields are set once)."""
        set_ = object.__setattr__
        set_(self, "mass_kg", _number(self.mass_kg, "mass_kg"))
        set_(self, "inertia_kg_m2", _matrix3(self.inertia_kg_m2, "inertia_kg_m2"))
        set_(self, "gravity_m_s2", _number(self.gravity_m_s2, "gravity_m_s2"))
        set_(self, "physics_rate_hz", _number(self.physics_rate_hz, "physics_rate_hz"))
        if self.max_thrust_n is not None:
            set_(self, "max_thrust_n", _number(self.max_thrust_n, "max_thrust_n"))
        if self.max_torque_nm is not None:
            set_(self, "max_torque_nm", _vector3(self.max_torque_nm, "max_torque_nm"))

    def validate(self) -> None:
        """Refuse values outside their allowed range with a :class:`ConfigError`."""
        _require_positive(self.mass_kg, "mass_kg", "kg")
        _require_inertia(self.inertia_kg_m2)
        _require_positive(self.gravity_m_s2, "gravity_m_s2", "m/s²")
        rate = self.physics_rate_hz
        if not (math.isfinite(rate) and 0.0 < rate <= MAX_PHYSICS_RATE_HZ):
            raise ConfigError(
                _name("physics_rate_hz"),
                f"must be in (0, {MAX_PHYSICS_RATE_HZ:.0f}] Hz, got {rate!r}",
            )
        if self.max_thrust_n is not None:
            _require_positive(self.max_thrust_n, "max_thrust_n", "N (omit for unlimited)")
        if self.max_torque_nm is not None:
            for value in self.max_torque_nm:
                _require_positive(value, "max_torque_nm", "N m on each axis (omit for unlimited)")

    @property
    def physics_dt_s(self) -> float:
        """The physics step ``1 / physics_rate_hz``, s."""
        return 1.0 / self.physics_rate_hz

    @classmethod
    def from_dict(cls, table: Mapping[str, Any]) -> VehicleParams:
        """Build from the ``[vehicle]`` TOML table; missing keys take the defaults.

        Keys are the field names. ``inertia_kg_m2`` is either a 3x3 list of rows or 3 numbers
        meaning the diagonal (principal moments). Unknown keys are refused with a
        :class:`ConfigError` naming them (a misspelt key must not silently fall back to a
        default).
        """
        allowed = [f.name for f in fields(cls)]
        unknown = sorted(str(key) for key in table if key not in allowed)
        if unknown:
            parameter = _name(unknown[0]) if len(unknown) == 1 else TABLE
            raise ConfigError(
                parameter,
                f"unknown key(s) {', '.join(unknown)}; allowed keys: {', '.join(allowed)}",
            )
        values = dict(table)
        if "inertia_kg_m2" in values:
            values["inertia_kg_m2"] = _inertia_from_toml(values["inertia_kg_m2"])
        return cls(**values)

    def model(self) -> VehicleModel:
        """The constants of eq. (2) for the kernels, with ``J^-1`` precomputed."""
        J_inv = np.linalg.inv(np.array(self.inertia_kg_m2, dtype=float))
        return VehicleModel(
            mass_kg=self.mass_kg,
            J=self.inertia_kg_m2,
            J_inv=_rows(J_inv),
            gravity_m_s2=self.gravity_m_s2,
        )


def _name(field: str) -> str:
    return f"{TABLE}.{field}"


def _number(value: object, field: str) -> float:
    """``value`` as a float; refuses non-numbers (and booleans, which Python counts as ints)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(_name(field), f"must be a number, got {value!r}")
    return float(value)


def _vector3(value: object, field: str) -> Vec3:
    if isinstance(value, str | bytes) or not isinstance(value, Sequence) or len(value) != 3:
        raise ConfigError(_name(field), f"must be 3 numbers (x, y, z), got {value!r}")
    x, y, z = (_number(v, field) for v in value)
    return (x, y, z)


def _matrix3(value: object, field: str) -> Mat3:
    shape_error = ConfigError(_name(field), f"must be a 3x3 matrix given as rows, got {value!r}")
    if isinstance(value, str | bytes) or not isinstance(value, Sequence) or len(value) != 3:
        raise shape_error
    for row in value:
        if isinstance(row, str | bytes) or not isinstance(row, Sequence) or len(row) != 3:
            raise shape_error
    r0, r1, r2 = (_vector3(row, field) for row in value)
    return (r0, r1, r2)


def _inertia_from_toml(value: object) -> object:
    """Expand the diagonal shorthand ``[Jxx, Jyy, Jzz]``; anything else is passed on as is."""
    is_list = isinstance(value, Sequence) and not isinstance(value, str | bytes)
    if is_list and len(value) == 3 and all(not isinstance(v, Sequence) for v in value):
        jx, jy, jz = value
        return ((jx, 0.0, 0.0), (0.0, jy, 0.0), (0.0, 0.0, jz))
    return value


def _require_positive(value: float, field: str, unit: str) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ConfigError(_name(field), f"must be finite and > 0 {unit}, got {value!r}")


def _require_inertia(J: Mat3) -> None:
    """``J`` finite, symmetric (to :data:`SYMMETRY_RTOL` relative) and positive definite."""
    field = "inertia_kg_m2"
    A = np.array(J, dtype=float)
    if not np.all(np.isfinite(A)):
        raise ConfigError(_name(field), f"must be finite, got {J!r}")
    scale = float(np.max(np.abs(A)))
    if float(np.max(np.abs(A - A.T))) > SYMMETRY_RTOL * scale:
        raise ConfigError(
            _name(field),
            f"must be symmetric (J = J^T to {SYMMETRY_RTOL:g} relative) kg m², got {J!r}",
        )
    smallest = float(np.linalg.eigvalsh(A)[0]) if scale > 0.0 else 0.0
    if not smallest > 0.0:
        raise ConfigError(
            _name(field),
            f"must be positive definite (all eigenvalues > 0 kg m²), smallest eigenvalue "
            f"{smallest!r}, got {J!r}",
        )


def _rows(A: np.ndarray) -> Mat3:
    """A 3x3 array as a tuple of row tuples of Python floats."""
    r0, r1, r2 = ((float(A[i, 0]), float(A[i, 1]), float(A[i, 2])) for i in range(3))
    return (r0, r1, r2)
