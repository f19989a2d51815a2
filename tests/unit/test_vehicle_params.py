"""Unit tests of :mod:`plant.params`: defaults, validation messages, the TOML table."""

from __future__ import annotations

import math
import tomllib
from typing import Any

import numpy as np
import pytest

from base.errors import ConfigError
from plant.params import IRIS_INERTIA_KG_M2, VehicleModel, VehicleParams


def test_defaults_are_an_iris_class_quadrotor() -> None:
    params = VehicleParams()
    assert params.mass_kg == 1.5
    assert params.inertia_kg_m2 == (
        (0.029125, 0.0, 0.0),
        (0.0, 0.029125, 0.0),
        (0.0, 0.0, 0.055225),
    )
    assert params.gravity_m_s2 == 9.81
    assert params.physics_rate_hz == 1000.0
    assert params.physics_dt_s == 1e-3
    assert params.max_thrust_n is None and params.max_torque_nm is None


def test_model_holds_floats_and_the_inverse_inertia() -> None:
    J = ((0.03, 0.002, -0.001), (0.002, 0.028, 0.0015), (-0.001, 0.0015, 0.055))
    model = VehicleParams(mass_kg=2, inertia_kg_m2=J).model()
    assert isinstance(model, VehicleModel)
    assert type(model.mass_kg) is float and model.mass_kg == 2.0
    assert model.J == J and model.gravity_m_s2 == 9.81
    assert all(type(v) is float for row in model.J_inv for v in row)
    np.testing.assert_allclose(np.array(model.J_inv) @ np.array(J), np.eye(3), atol=1e-13)


BAD_J_NOT_SYMMETRIC = ((0.03, 0.001, 0.0), (0.0, 0.03, 0.0), (0.0, 0.0, 0.05))
BAD_J_INDEFINITE = ((0.03, 0.0, 0.0), (0.0, -0.01, 0.0), (0.0, 0.0, 0.05))
BAD_J_SINGULAR = ((0.03, 0.03, 0.0), (0.03, 0.03, 0.0), (0.0, 0.0, 0.05))
BAD_J_NAN = ((math.nan, 0.0, 0.0), (0.0, 0.03, 0.0), (0.0, 0.0, 0.05))
BAD_J_SHAPE = ((0.03, 0.0), (0.0, 0.03))
BAD_J_ZERO = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


@pytest.mark.parametrize(
    ("field", "value", "range_text"),
    [
        ("mass_kg", 0.0, "(0, inf)"),
        ("mass_kg", -1.5, "(0, inf)"),
        ("mass_kg", math.nan, "(0, inf)"),
        ("mass_kg", math.inf, "(0, inf)"),
        ("mass_kg", "1.5", "number"),
        ("mass_kg", True, "number"),
        ("inertia_kg_m2", BAD_J_NOT_SYMMETRIC, "symmetric"),
        ("inertia_kg_m2", BAD_J_INDEFINITE, "positive definite"),
        ("inertia_kg_m2", BAD_J_SINGULAR, "positive definite"),
        ("inertia_kg_m2", BAD_J_ZERO, "positive definite"),
        ("inertia_kg_m2", BAD_J_NAN, "finite"),
        ("inertia_kg_m2", BAD_J_SHAPE, "3x3"),
        ("gravity_m_s2", 0.0, "(0, inf)"),
        ("gravity_m_s2", -9.81, "(0, inf)"),
        ("gravity_m_s2", math.nan, "(0, inf)"),
        ("physics_rate_hz", 0.0, "(0, 1000000] Hz"),
        ("physics_rate_hz", -100.0, "(0, 1000000] Hz"),
        ("physics_rate_hz", 2e6, "(0, 1000000] Hz"),
        ("physics_rate_hz", math.inf, "(0, 1000000] Hz"),
        ("physics_rate_hz", math.nan, "(0, 1000000] Hz"),
        ("max_thrust_n", 0.0, "(0, inf)"),
        ("max_thrust_n", -5.0, "(0, inf)"),
        ("max_thrust_n", math.inf, "(0, inf)"),
        ("max_torque_nm", (0.0, 1.0, 1.0), "(0, inf)"),
        ("max_torque_nm", (1.0, -1.0, 1.0), "(0, inf)"),
        ("max_torque_nm", (1.0, 1.0, math.nan), "3 finite numbers"),
        ("max_torque_nm", (1.0, 1.0), "3 finite numbers"),
    ],
)
def test_invalid_value_is_refused_naming_the_parameter(
    field: str, value: Any, range_text: str
) -> None:
    with pytest.raises(ConfigError) as excinfo:
        VehicleParams(**{field: value})
    assert excinfo.value.parameter == f"vehicle.{field}"
    message = str(excinfo.value)
    assert message.startswith(f"vehicle.{field}: ")
    assert range_text in message


def test_symmetry_is_checked_to_1e_12_relative() -> None:
    tiny = 1e-13 * 0.05  # well inside the tolerance: accepted
    J = ((0.03, 0.001 + tiny, 0.0), (0.001, 0.03, 0.0), (0.0, 0.0, 0.05))
    assert VehicleParams(inertia_kg_m2=J).inertia_kg_m2 == J
    off = 1e-11 * 0.05  # outside: refused
    J_bad = ((0.03, 0.001 + off, 0.0), (0.001, 0.03, 0.0), (0.0, 0.0, 0.05))
    with pytest.raises(ConfigError, match="symmetric"):
        VehicleParams(inertia_kg_m2=J_bad)


def _rotated(moments: tuple[float, float, float], angle_rad: float) -> tuple:
    """``R diag(moments) R^T`` for a rotation about x, symmetrised exactly."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    R = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    A = R @ np.diag(moments) @ R.T
    A = (A + A.T) / 2.0
    return tuple(tuple(float(x) for x in row) for row in A)


def test_principal_moments_must_satisfy_the_triangle_inequality() -> None:
    # A flat plate has J3 = J1 + J2 exactly: allowed, also when rounding blurs it (rotated).
    assert VehicleParams(inertia_kg_m2=(0.01, 0.02, 0.03)).inertia_kg_m2[2][2] == 0.03
    VehicleParams(inertia_kg_m2=_rotated((0.01, 0.02, 0.03), 0.7))
    VehicleParams(inertia_kg_m2=(0.01, 0.02, 0.03 * (1.0 + 1e-10)))  # within 1e-9 relative
    for J in (
        (0.01, 0.01, 0.05),  # a diagonal that no rigid body has
        (0.01, 0.02, 0.03 * (1.0 + 1e-8)),  # just outside the 1e-9 tolerance
        (0.05, 0.01, 0.01),  # whichever axis carries the largest moment
        # Diagonal entries 0.01, 0.03, 0.03 pass, the eigenvalues 0.01, 0.01, 0.05 do not.
        _rotated((0.01, 0.01, 0.05), math.pi / 4.0),
    ):
        with pytest.raises(ConfigError) as excinfo:
            VehicleParams(inertia_kg_m2=J)
        assert excinfo.value.parameter == "vehicle.inertia_kg_m2"
        assert "triangle inequality" in str(excinfo.value)
        assert "sum of the other two" in str(excinfo.value)


def test_from_toml_table_with_diagonal_shorthand() -> None:
    doc = tomllib.loads(
        """
        [vehicle]
        mass_kg = 2
        inertia_kg_m2 = [0.03, 0.03, 0.06]
        gravity_m_s2 = 9.80665
        physics_rate_hz = 2000
        max_thrust_n = 40.0
        max_torque_nm = [1.0, 1.0, 0.3]
        """
    )
    params = VehicleParams.from_dict(doc["vehicle"])
    assert params == VehicleParams(
        mass_kg=2.0,
        inertia_kg_m2=((0.03, 0.0, 0.0), (0.0, 0.03, 0.0), (0.0, 0.0, 0.06)),
        gravity_m_s2=9.80665,
        physics_rate_hz=2000.0,
        max_thrust_n=40.0,
        max_torque_nm=(1.0, 1.0, 0.3),
    )
    assert type(params.mass_kg) is float and type(params.physics_rate_hz) is float


def test_from_toml_table_with_full_matrix() -> None:
    doc = tomllib.loads(
        """
        [vehicle]
        inertia_kg_m2 = [[0.03, 0.002, 0.0], [0.002, 0.028, 0.0], [0.0, 0.0, 0.055]]
        """
    )
    params = VehicleParams.from_dict(doc["vehicle"])
    assert params.inertia_kg_m2 == ((0.03, 0.002, 0.0), (0.002, 0.028, 0.0), (0.0, 0.0, 0.055))
    assert params.mass_kg == 1.5  # missing keys keep their defaults


def test_empty_table_gives_the_defaults() -> None:
    assert VehicleParams.from_dict({}) == VehicleParams()
    assert VehicleParams().inertia_kg_m2 == IRIS_INERTIA_KG_M2


def test_invalid_diagonal_is_refused() -> None:
    with pytest.raises(ConfigError) as excinfo:
        VehicleParams.from_dict({"inertia_kg_m2": [0.03, -0.03, 0.05]})
    assert excinfo.value.parameter == "vehicle.inertia_kg_m2"


def test_unknown_key_is_refused_by_name() -> None:
    with pytest.raises(ConfigError) as excinfo:
        VehicleParams.from_dict({"mass_kg": 1.5, "mass": 2.0})
    assert excinfo.value.parameter == "vehicle.mass"
    assert "unknown key(s) mass" in str(excinfo.value)
    assert "mass_kg" in str(excinfo.value)  # the allowed keys are listed


def test_several_unknown_keys_are_all_named() -> None:
    with pytest.raises(ConfigError) as excinfo:
        VehicleParams.from_dict({"inertia": [1, 1, 1], "thrust_max_n": 3.0})
    assert excinfo.value.parameter == "vehicle"
    assert "inertia, thrust_max_n" in str(excinfo.value)


def test_params_are_frozen() -> None:
    params = VehicleParams()
    with pytest.raises(AttributeError):
        params.mass_kg = 2.0  # type: ignore[misc]
