"""Shared helpers that parse and check configuration values (TOML tables) with named errors.

Every helper takes ``parameter``, the name as written in TOML (``vehicle.mass_kg``), and raises
:class:`~base.errors.ConfigError` ``(parameter, message)`` whose message states the allowed
range or shape and the value given. Ranges are printed as intervals: ``(0, inf)``, ``(0, 8)``,
``[0, 1]``, ``(0, 1000000]``.

* :func:`finite_number`: a finite ``float`` (refuses booleans, strings, NaN and infinities).
* :func:`vector3`: 3 finite numbers.
* :func:`matrix3`: a 3x3 matrix from a number (times ``I``), 3 diagonal values or 3 rows of 3.
* :func:`require_range`: a finite number inside an interval.
* :func:`require_nonzero`: a finite number other than zero.
* :func:`require_spd`: a symmetric positive definite 3x3 matrix.
* :func:`check_keys`: refuse the keys of a table that are not allowed, naming them.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Collection, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from base.errors import ConfigError
from base.vec3 import Mat3, Vec3

SYMMETRY_RTOL = 1e-12
"""Default tolerance of :func:`require_spd`: ``|M - M^T| <= SYMMETRY_RTOL max|M|`` entrywise."""


def _real(value: object) -> float | None:
    """``value`` as a finite float, or ``None`` for a non-number, a boolean, NaN or +-inf."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return None
    x = float(value)
    return x if math.isfinite(x) else None


def _plain(value: object) -> object:
    """A numpy array as nested lists (so that it parses like the TOML lists it stands for)."""
    return value.tolist() if isinstance(value, np.ndarray) else value


def _fmt(x: float) -> str:
    return f"{x:.12g}"


def _suffix(unit: str, reason: str) -> str:
    return (f" {unit}" if unit else "") + (f" ({reason})" if reason else "")


def interval(low: float, high: float, *, low_open: bool = True, high_open: bool = True) -> str:
    """The interval as printed in messages: ``(0, inf)``, ``[0, 1)``, ``(0, 1000000]``."""
    left = "(" if low_open or math.isinf(low) else "["
    right = ")" if high_open or math.isinf(high) else "]"
    return f"{left}{_fmt(low)}, {_fmt(high)}{right}"


def finite_number(value: object, parameter: str, *, unit: str = "") -> float:
    """``value`` as a finite ``float``.

    Refuses booleans (Python counts them as integers), strings and other non-numbers, NaN and
    infinities.
    """
    x = _real(value)
    if x is None:
        raise ConfigError(parameter, f"must be a finite number{_suffix(unit, '')}, got {value!r}")
    return x


def vector3(value: object, parameter: str, *, unit: str = "") -> Vec3:
    """``value`` (a list or tuple of 3 finite numbers) as a tuple of 3 floats."""
    message = f"must be 3 finite numbers (x, y, z){_suffix(unit, '')}, got {value!r}"
    value = _plain(value)
    if isinstance(value, str | bytes) or not isinstance(value, Sequence) or len(value) != 3:
        raise ConfigError(parameter, message)
    x, y, z = (_real(v) for v in value)
    if x is None or y is None or z is None:
        raise ConfigError(parameter, message)
    return (x, y, z)


def matrix3(value: object, parameter: str, *, unit: str = "") -> Mat3:
    """A 3x3 matrix of finite floats, as 3 row tuples, from one of three forms.

    * a number ``s``: ``s I``;
    * 3 numbers ``[a, b, c]``: the diagonal matrix ``diag(a, b, c)``;
    * 3 rows of 3 numbers: the matrix itself.
    """
    message = (
        f"must be a number (times I), 3 numbers (the diagonal) or a 3x3 matrix given as 3 rows,"
        f" all finite{_suffix(unit, '')}, got {value!r}"
    )
    value = _plain(value)
    s = _real(value)
    if s is not None:
        return ((s, 0.0, 0.0), (0.0, s, 0.0), (0.0, 0.0, s))
    if isinstance(value, str | bytes) or not isinstance(value, Sequence) or len(value) != 3:
        raise ConfigError(parameter, message)
    if all(isinstance(v, numbers.Real) for v in value):
        a, b, c = (_real(v) for v in value)
        if a is None or b is None or c is None:
            raise ConfigError(parameter, message)
        return ((a, 0.0, 0.0), (0.0, b, 0.0), (0.0, 0.0, c))
    try:
        r0, r1, r2 = (vector3(row, parameter) for row in value)
    except ConfigError:
        raise ConfigError(parameter, message) from None
    return (r0, r1, r2)


def require_range(
    value: object,
    parameter: str,
    low: float,
    high: float = math.inf,
    *,
    low_open: bool = True,
    high_open: bool = True,
    unit: str = "",
    reason: str = "",
) -> float:
    """``value`` as a finite float inside the interval from ``low`` to ``high``.

    The ends are excluded unless ``low_open`` / ``high_open`` is false; an infinite end is
    always open. The message prints the interval, then ``unit`` and ``(reason)`` if given:
    ``must be a finite number in (0, 8) (0 < delta < 4k), got 9.0``.
    """
    x = _real(value)
    ok = x is not None and (x > low if low_open else x >= low)
    ok = ok and x is not None and (x < high if high_open else x <= high)
    if not ok:
        rng = interval(low, high, low_open=low_open, high_open=high_open)
        raise ConfigError(
            parameter, f"must be a finite number in {rng}{_suffix(unit, reason)}, got {value!r}"
        )
    return x  # type: ignore[return-value]


def require_nonzero(value: object, parameter: str, *, unit: str = "", reason: str = "") -> float:
    """``value`` as a finite nonzero float."""
    x = _real(value)
    if x is None or x == 0.0:
        raise ConfigError(
            parameter, f"must be a finite nonzero number{_suffix(unit, reason)}, got {value!r}"
        )
    return x


def require_spd(
    value: object, parameter: str, *, unit: str = "", rtol: float = SYMMETRY_RTOL
) -> Mat3:
    """``value`` (any form :func:`matrix3` takes) as a symmetric positive definite matrix.

    Symmetric: ``|M - M^T| <= rtol max|M|`` entrywise. Positive definite: every eigenvalue of
    ``M`` > 0. Returns the matrix as 3 row tuples of floats.
    """
    rows = matrix3(value, parameter, unit=unit)
    M = np.array(rows, dtype=float)
    scale = float(np.max(np.abs(M)))
    if float(np.max(np.abs(M - M.T))) > rtol * scale:
        raise ConfigError(
            parameter,
            f"must be symmetric (M = M^T to {rtol:g} relative to the largest entry), got {rows!r}",
        )
    smallest = float(np.linalg.eigvalsh(M)[0])
    if not smallest > 0.0:
        raise ConfigError(
            parameter,
            f"must be positive definite (all eigenvalues in (0, inf){_suffix(unit, '')}),"
            f" smallest eigenvalue {smallest!r}, got {rows!r}",
        )
    return rows


def check_keys(
    table: Mapping[str, Any], allowed: Iterable[str], section: str, *, context: str = ""
) -> None:
    """Refuse the keys of the TOML table ``[section]`` that are not in ``allowed``.

    The error names the parameter ``section.key`` for one unknown key, ``section`` for several;
    the message lists every unknown key, then ``context`` if given (``for kind 'hover'``), then
    the allowed keys (in the given order; a set is sorted).
    """
    names = sorted(allowed) if isinstance(allowed, set | frozenset) else list(allowed)
    unknown = sorted(str(key) for key in table if key not in names)
    if unknown:
        parameter = f"{section}.{unknown[0]}" if len(unknown) == 1 else section
        where = f" {context}" if context else ""
        raise ConfigError(
            parameter,
            f"unknown key(s) {', '.join(unknown)}{where}; allowed keys: {', '.join(names)}",
        )


def parse_numbers(
    spec: str, option: str, names: Mapping[str, str], integers: Collection[str] = ()
) -> dict[str, float | int]:
    """``KEY=VALUE,KEY=VALUE`` of a command-line option as the config keys it names: each KEY
    a short name in ``names`` (mapped to its key) or a key itself; the keys in ``integers``
    take whole numbers, the others floats. A bad item is one :class:`ConfigError` naming
    ``option``."""
    table: dict[str, float | int] = {}
    for part in spec.split(","):
        key, sep, value = part.partition("=")
        key = names.get(key.strip(), key.strip())
        if not sep or key not in names.values():
            raise ConfigError(option, f"expected KEY=VALUE with KEY in {sorted(names)}: {part!r}")
        try:
            table[key] = int(value) if key in integers else float(value)
        except ValueError:
            raise ConfigError(option, f"{key} must be a number, got {value!r}") from None
    return table
