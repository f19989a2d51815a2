"""Vehicle parameters of the simulated quadrotor: the ``m``, ``J``, ``g`` of eq. (2), in SI units.

The paper gives no mass or inertia (docs/paper.md, "Mass and inertia"): with exact torque
feedback the closed loop does not depend on them. The defaults describe a small quadrotor of
the 3DR Iris class (the vehicle of the PX4 and ArduPilot Gazebo simulations): 1.5 kg,
principal moments 0.029125, 0.029125, 0.055225 kg m². They are read from the ``[vehicle]``
table of a TOML file by :meth:`VehicleParams.from_dict`; every key is a field name of
:class:`VehicleParams` and carries its unit in the name.

:class:`VehicleParams` is the validated configuration (Python side). :meth:`VehicleParams.model`
turns it into :class:`VehicleModel`, the plain tuple of floats the compiled kernels of
:mod:`plant.dynamics` and :mod:`plant.integrate` take as an argument.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, NamedTuple

import numpy as np

from base.errors import ConfigError
from base.validation import (
    SYMMETRY_RTOL,
    check_keys,
    require_range,
    require_spd,
    vector3,
)
from base.vec3 import Mat3, Vec3
from plant.rotors import QuadX

ACTUATORS = ("ideal", "quadx")
"""``vehicle.actuators``: applied as commanded, or a quad-X rotor set (:mod:`plant.rotors`)."""

PRESETS: dict[str, dict[str, Any]] = {
    "iris": {
        "actuators": "quadx",
        "mass_kg": 1.5,
        "arm_length_m": 0.25,
        "rotor_max_thrust_n": 7.5,
        "rotor_yaw_coeff_m": 0.016,
        "motor_time_constant_s": 0.03,
    },
}
"""``vehicle.preset``: named vehicles; keys given beside the preset override it. ``iris``: an
Iris-class quad-X, 1.5 kg, the default inertia, 0.25 m arms, 7.5 N a rotor (30 N, a thrust to
weight ratio of 2), 0.016 N m of yaw per newton, 30 ms motors: at hover it makes 2.6 N m of
roll or pitch and 0.24 N m of yaw."""

TABLE = "vehicle"
"""Name of the TOML table that holds these parameters; error messages use ``vehicle.<field>``."""

MAX_PHYSICS_RATE_HZ = 1e6
"""Upper bound of ``physics_rate_hz`` (a 1 µs step; anything faster is a typo)."""

TRIANGLE_RTOL = 1e-9
"""Relative tolerance of the triangle inequality of the principal moments (a flat plate has
``J3 = J1 + J2`` exactly, which rounding may overshoot by a few ulps)."""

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
    :class:`~base.errors.ConfigError` naming the parameter as written in TOML
    (``vehicle.mass_kg``) and its allowed range.

    Attributes
    ----------
    mass_kg
        Vehicle mass ``m`` of eq. (2b), kg; > 0.
    inertia_kg_m2
        Inertia tensor ``J`` of eq. (2d) about the centre of mass in body axes (paper body frame:
        thrust along ``+z``), kg m², as three row tuples (a number, times ``I``, or 3 diagonal
        values are accepted); symmetric positive definite, each principal moment at most the sum
        of the other two.
    gravity_m_s2
        Gravitational acceleration ``g`` of eq. (2b), m/s²; > 0. Gravity is ``-g e3`` (z-up).
    physics_rate_hz
        Rate of the RK4 physics steps, Hz; in (0, 1e6]. The step is ``1 / physics_rate_hz``.
    max_thrust_n
        Largest collective thrust the rotors produce, N; > 0, or ``None`` for unlimited.
    max_torque_nm
        Largest magnitude of the body torque about each body axis (x, y, z), N m; each > 0, or
        ``None`` for unlimited.
    actuators
        ``"ideal"``: the thrust and torque commanded are applied (within the limits above);
        ``"quadx"``: four rotors on an X frame with a mixer and first-order motors
        (:mod:`plant.rotors`), whose limits are their own (the two above must be absent).
    arm_length_m
        Quad-X: centre of mass to each rotor, m; > 0.
    rotor_max_thrust_n
        Quad-X: largest thrust of one rotor, N; > 0.
    rotor_yaw_coeff_m
        Quad-X: a rotor's reaction torque per newton of its thrust, N m / N; > 0.
    motor_time_constant_s
        Quad-X: first-order lag of each motor, s; in [0, 1] (0: ideal motors).
    """

    mass_kg: float = 1.5
    inertia_kg_m2: Mat3 = IRIS_INERTIA_KG_M2
    gravity_m_s2: float = 9.81
    physics_rate_hz: float = 1000.0
    max_thrust_n: float | None = None
    max_torque_nm: Vec3 | None = None
    actuators: str = "ideal"
    arm_length_m: float = 0.25
    rotor_max_thrust_n: float = 7.5
    rotor_yaw_coeff_m: float = 0.016
    motor_time_constant_s: float = 0.03

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Parse and check every field, storing plain floats and row tuples.

        Refuses a value of the wrong type or outside its allowed range with a
        :class:`ConfigError`. The frozen fields are set here, once, at construction.
        """
        set_ = object.__setattr__
        set_(self, "mass_kg", require_range(self.mass_kg, _name("mass_kg"), 0.0, unit="kg"))
        set_(self, "inertia_kg_m2", _require_inertia(self.inertia_kg_m2))
        g = require_range(self.gravity_m_s2, _name("gravity_m_s2"), 0.0, unit="m/s²")
        set_(self, "gravity_m_s2", g)
        rate = require_range(
            self.physics_rate_hz,
            _name("physics_rate_hz"),
            0.0,
            MAX_PHYSICS_RATE_HZ,
            high_open=False,
            unit="Hz",
        )
        set_(self, "physics_rate_hz", rate)
        unlimited = "omit for unlimited"
        if self.max_thrust_n is not None:
            thrust = require_range(
                self.max_thrust_n, _name("max_thrust_n"), 0.0, unit="N", reason=unlimited
            )
            set_(self, "max_thrust_n", thrust)
        if self.max_torque_nm is not None:
            name = _name("max_torque_nm")
            torque = vector3(self.max_torque_nm, name, unit="N m")
            for value in torque:
                require_range(value, name, 0.0, unit="N m on each axis", reason=unlimited)
            set_(self, "max_torque_nm", torque)
        if self.actuators not in ACTUATORS:
            raise ConfigError(
                _name("actuators"), f"must be one of {ACTUATORS}, got {self.actuators!r}"
            )
        if self.actuators == "quadx":
            for key in ("max_thrust_n", "max_torque_nm"):
                if getattr(self, key) is not None:
                    raise ConfigError(
                        _name(key), 'must be absent with actuators = "quadx": the rotors set it'
                    )
        for key, unit in (("arm_length_m", "m"), ("rotor_max_thrust_n", "N"),
                          ("rotor_yaw_coeff_m", "N m / N")):  # fmt: skip
            set_(self, key, require_range(getattr(self, key), _name(key), 0.0, unit=unit))
        tau = require_range(
            self.motor_time_constant_s, _name("motor_time_constant_s"), 0.0, 1.0,
            low_open=False, high_open=False, unit="s",
        )  # fmt: skip
        set_(self, "motor_time_constant_s", tau)

    @property
    def physics_dt_s(self) -> float:
        """The physics step ``1 / physics_rate_hz``, s."""
        return 1.0 / self.physics_rate_hz

    @classmethod
    def from_dict(cls, table: Mapping[str, Any]) -> VehicleParams:
        """Build from the ``[vehicle]`` TOML table; missing keys take the defaults.

        Keys are the field names. ``inertia_kg_m2`` is a 3x3 list of rows, 3 numbers meaning
        the diagonal (principal moments) or one number (times ``I``). Unknown keys are refused
        with a :class:`ConfigError` naming them (a misspelt key must not silently fall back to a
        default).
        """
        check_keys(table, [f.name for f in fields(cls)] + ["preset"], TABLE)
        table = dict(table)
        preset = table.pop("preset", None)
        if preset is not None:
            if preset not in PRESETS:
                raise ConfigError(
                    _name("preset"), f"must be one of {sorted(PRESETS)}, got {preset!r}"
                )
            table = {**PRESETS[preset], **table}
        return cls(**table)

    @property
    def quadx(self) -> QuadX:
        """The rotor set's constants for :mod:`plant.rotors` (also for ideal actuators,
        unused)."""
        return QuadX(
            self.arm_length_m,
            self.rotor_max_thrust_n,
            self.rotor_yaw_coeff_m,
            self.motor_time_constant_s,
        )

    def envelope(self) -> tuple[float, Vec3]:
        """The largest collective thrust [N] and, at hover thrust, the largest torque about each
        body axis [N m] the actuators make (``inf`` where unlimited)."""
        if self.actuators == "ideal":
            thrust = math.inf if self.max_thrust_n is None else self.max_thrust_n
            torque = (math.inf,) * 3 if self.max_torque_nm is None else self.max_torque_nm
            return thrust, torque  # type: ignore[return-value]
        top, hover = self.rotor_max_thrust_n, 0.25 * self.mass_kg * self.gravity_m_s2
        spread = 4.0 * min(hover, top - hover)  # two rotors up, two down, the sum kept
        d = self.arm_length_m / math.sqrt(2.0)
        return 4.0 * top, (d * spread, d * spread, self.rotor_yaw_coeff_m * spread)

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


def _require_inertia(value: object) -> Mat3:
    """``value`` (any form of :func:`~base.validation.matrix3`) as the rows of ``J``.

    ``J`` must be symmetric positive definite (to :data:`SYMMETRY_RTOL`), and its principal
    moments (eigenvalues) ``J1, J2, J3`` must be those of a rigid body: each at most the sum of
    the other two (in principal axes ``Jx + Jy - Jz = 2 sum m z² >= 0``), checked on the
    largest to :data:`TRIANGLE_RTOL` relative.
    """
    parameter = _name("inertia_kg_m2")
    J = require_spd(value, parameter, unit="kg m²", rtol=SYMMETRY_RTOL)
    moments = np.linalg.eigvalsh(np.array(J, dtype=float))
    largest, others = float(moments[2]), float(moments[0] + moments[1])
    if largest > others * (1.0 + TRIANGLE_RTOL):
        raise ConfigError(
            parameter,
            f"principal moments (eigenvalues, kg m²) must each be <= the sum of the other two"
            f" (triangle inequality, to {TRIANGLE_RTOL:g} relative), got"
            f" {tuple(float(m) for m in moments)!r} for {J!r}",
        )
    return J


def _rows(A: np.ndarray) -> Mat3:
    """A 3x3 array as a tuple of row tuples of Python floats."""
    r0, r1, r2 = ((float(A[i, 0]), float(A[i, 1]), float(A[i, 2])) for i in range(3))
    return (r0, r1, r2)
