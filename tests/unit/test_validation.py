"""Unit tests of :mod:`base.validation`: each helper accepts good input and refuses bad
input with a :class:`ConfigError` naming the parameter and stating what is allowed."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from base.errors import ConfigError
from base.validation import (
    check_keys,
    finite_number,
    interval,
    matrix3,
    require_nonzero,
    require_range,
    require_spd,
    vector3,
)

P = "table.key"
I3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def refused(call: Any, *args: Any, **kw: Any) -> str:
    """Call, expect a ConfigError naming :data:`P`, return its message."""
    with pytest.raises(ConfigError) as excinfo:
        call(*args, **kw)
    assert excinfo.value.parameter == P
    message = str(excinfo.value)
    assert message.startswith(f"{P}: ")
    return message


# finite_number -------------------------------------------------------------------------------


@pytest.mark.parametrize("value", [0, 3, -2.5, 1e300, np.float64(0.25), np.int64(7)])
def test_finite_number_accepts_ints_and_floats_as_float(value: Any) -> None:
    x = finite_number(value, P)
    assert type(x) is float and x == float(value)


@pytest.mark.parametrize("value", [True, False, "1.0", None, [1.0], math.nan, math.inf, -math.inf])
def test_finite_number_refuses_bools_strings_nan_inf(value: Any) -> None:
    message = refused(finite_number, value, P, unit="kg")
    assert "must be a finite number kg" in message
    assert repr(value) in message


# vector3 -------------------------------------------------------------------------------------


@pytest.mark.parametrize("value", [[1, 2, 3], (1.0, 2.0, 3.0), np.array([1.0, 2.0, 3.0])])
def test_vector3_gives_a_tuple_of_floats(value: Any) -> None:
    v = vector3(value, P)
    assert v == (1.0, 2.0, 3.0) and isinstance(v, tuple)
    assert all(type(x) is float for x in v)


@pytest.mark.parametrize(
    "value",
    [[1.0, 2.0], [1.0, 2.0, 3.0, 4.0], "abc", 1.0, None, [1.0, True, 3.0], [0.0, math.nan, 0.0]],
)
def test_vector3_refuses_wrong_length_type_or_non_finite(value: Any) -> None:
    assert "must be 3 finite numbers (x, y, z) m/s" in refused(vector3, value, P, unit="m/s")


# matrix3 -------------------------------------------------------------------------------------


def test_matrix3_from_a_number_three_diagonal_values_or_rows() -> None:
    assert matrix3(2, P) == ((2.0, 0.0, 0.0), (0.0, 2.0, 0.0), (0.0, 0.0, 2.0))
    assert matrix3([1, 2, 3], P) == ((1.0, 0.0, 0.0), (0.0, 2.0, 0.0), (0.0, 0.0, 3.0))
    rows = [[1, 2, 3], [4, 5, 6], [7, 8, 9]]
    assert matrix3(rows, P) == ((1.0, 2.0, 3.0), (4.0, 5.0, 6.0), (7.0, 8.0, 9.0))
    assert matrix3(np.eye(3), P) == I3
    assert all(type(x) is float for row in matrix3(rows, P) for x in row)


@pytest.mark.parametrize(
    "value",
    [
        "1.0",
        True,
        math.nan,
        [1.0, 2.0],
        [1.0, math.inf, 1.0],
        [[1.0, 0.0], [0.0, 1.0]],
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0]],
        [[1.0, 0.0, 0.0], [0.0, math.nan, 0.0], [0.0, 0.0, 1.0]],
        [[1.0, 0.0, 0.0], 1.0, [0.0, 0.0, 1.0]],
    ],
)
def test_matrix3_refuses_other_shapes_and_non_finite(value: Any) -> None:
    message = refused(matrix3, value, P)
    assert "a number (times I), 3 numbers (the diagonal) or a 3x3 matrix" in message
    assert "finite" in message


# interval and require_range ------------------------------------------------------------------


def test_interval_prints_the_range() -> None:
    assert interval(0.0, math.inf) == "(0, inf)"
    assert interval(0.0, 8.0) == "(0, 8)"
    assert interval(0.0, 1e6, high_open=False) == "(0, 1000000]"
    assert interval(0.0, 9.81, low_open=False) == "[0, 9.81)"
    assert interval(0.0, math.inf, high_open=False) == "(0, inf)"  # an infinite end is open


def test_require_range_accepts_inside_and_returns_a_float() -> None:
    assert require_range(1, P, 0.0) == 1.0 and type(require_range(1, P, 0.0)) is float
    assert require_range(7.9, P, 0.0, 8.0) == 7.9
    assert require_range(0.0, P, 0.0, low_open=False) == 0.0
    assert require_range(8.0, P, 0.0, 8.0, high_open=False) == 8.0


@pytest.mark.parametrize(
    ("value", "low", "high", "kw", "range_text"),
    [
        (0.0, 0.0, math.inf, {}, "(0, inf)"),
        (-1.0, 0.0, math.inf, {}, "(0, inf)"),
        (math.inf, 0.0, math.inf, {}, "(0, inf)"),
        (math.nan, 0.0, math.inf, {}, "(0, inf)"),
        ("2", 0.0, math.inf, {}, "(0, inf)"),
        (True, 0.0, math.inf, {}, "(0, inf)"),
        (8.0, 0.0, 8.0, {}, "(0, 8)"),
        (-1e-9, 0.0, 8.0, {"low_open": False}, "[0, 8)"),
        (1e6 + 1.0, 0.0, 1e6, {"high_open": False}, "(0, 1000000]"),
    ],
)
def test_require_range_refuses_outside_naming_the_range(
    value: Any, low: float, high: float, kw: dict[str, bool], range_text: str
) -> None:
    message = refused(require_range, value, P, low, high, **kw)
    assert f"must be a finite number in {range_text}" in message
    assert f"got {value!r}" in message


def test_require_range_message_carries_unit_and_reason() -> None:
    message = refused(require_range, 9.0, P, 0.0, 8.0, unit="m/s^2", reason="0 < delta < 4k")
    assert "in (0, 8) m/s^2 (0 < delta < 4k), got 9.0" in message


# require_nonzero -----------------------------------------------------------------------------


def test_require_nonzero() -> None:
    assert require_nonzero(-0.5, P) == -0.5 and type(require_nonzero(2, P)) is float
    for value in (0, 0.0, -0.0, math.nan, math.inf, False, "1"):
        message = refused(require_nonzero, value, P, unit="rad/s", reason="sign is direction")
        assert "must be a finite nonzero number rad/s (sign is direction)" in message


# require_spd ---------------------------------------------------------------------------------


def test_require_spd_accepts_spd_in_any_matrix3_form() -> None:
    assert require_spd(1.0, P) == I3
    assert require_spd([1, 2, 3], P) == ((1.0, 0.0, 0.0), (0.0, 2.0, 0.0), (0.0, 0.0, 3.0))
    J = ((0.03, 0.002, -0.001), (0.002, 0.028, 0.0015), (-0.001, 0.0015, 0.055))
    assert require_spd(J, P) == J
    tiny = 1e-13 * 0.055  # inside the default 1e-12 relative symmetry tolerance
    assert require_spd(((0.03, 0.002 + tiny, 0.0), (0.002, 0.03, 0.0), (0.0, 0.0, 0.055)), P)


@pytest.mark.parametrize(
    ("value", "text"),
    [
        (((1.0, 0.1, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), "symmetric"),
        (((1.0, 1e-11, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), "symmetric"),
        ([1.0, -1.0, 1.0], "positive definite"),
        (((1.0, 1.0, 0.0), (1.0, 1.0, 0.0), (0.0, 0.0, 1.0)), "positive definite"),
        (0.0, "positive definite"),
        (-2.0, "positive definite"),
        ([[1.0, 0.0], [0.0, 1.0]], "3x3"),
        ([math.nan, 1.0, 1.0], "finite"),
    ],
)
def test_require_spd_refuses_asymmetric_indefinite_or_malformed(value: Any, text: str) -> None:
    message = refused(require_spd, value, P, unit="kg m^2")
    assert text in message
    if text == "positive definite":
        assert "all eigenvalues in (0, inf) kg m^2" in message


def test_require_spd_symmetry_tolerance_is_relative_and_adjustable() -> None:
    M = ((1.0, 1e-6, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    assert "to 1e-12 relative" in refused(require_spd, M, P)
    assert require_spd(M, P, rtol=1e-5) == M


# check_keys ----------------------------------------------------------------------------------


def test_check_keys_accepts_known_keys() -> None:
    check_keys({}, {"a", "b"}, "table")
    check_keys({"a": 1, "b": 2}, ["a", "b"], "table")


def test_check_keys_names_one_unknown_key_and_lists_the_allowed() -> None:
    message = refused(check_keys, {"key": 1, "mass_kg": 2}, ["mass_kg", "b_m"], "table")
    assert "unknown key(s) key; allowed keys: mass_kg, b_m" in message  # the given order


def test_check_keys_sorts_a_set_and_adds_context() -> None:
    message = refused(check_keys, {"key": 1}, {"z", "a"}, "table", context="for kind 'x'")
    assert "unknown key(s) key for kind 'x'; allowed keys: a, z" in message


def test_check_keys_names_the_table_for_several_unknown_keys() -> None:
    with pytest.raises(ConfigError) as excinfo:
        check_keys({"b": 1, "a": 2, "ok": 3}, {"ok"}, "vehicle")
    assert excinfo.value.parameter == "vehicle"
    assert "unknown key(s) a, b; allowed keys: ok" in str(excinfo.value)
