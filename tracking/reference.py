"""Reference trajectories ``pd(t)`` with their first four time derivatives (Assumption 1, eq. 3).

Frames and units: world frame of the paper (ENU, z up, see :mod:`base.frames`), SI units:
positions [m], velocities [m/s], accelerations [m/s^2], jerk [m/s^3], snap [m/s^4], time [s].

Two layers
----------
* The kernel :func:`evaluate` ``(kind, coeffs, t_s) -> (pd, pd', pd'', pd''', pd'''')`` dispatches
  on an integer ``kind`` and a fixed-length float tuple ``coeffs`` (:data:`N_COEFFS` floats), so
  compiled batch loops can call it with no Python in between. All derivatives are closed forms,
  exact to rounding; the tracker needs ``pd''`` for the thrust (eq. 6) and ``pd'''``, ``pd''''``
  for the exact derivatives ``F'``, ``F''`` behind ``omega0'`` and ``omega1*'``
  (docs/paper.md, "One controller step", step 10).
* One frozen dataclass per reference (the configuration, validated at construction), with
  ``kind``/``coeffs()`` for the kernel, ``at(t_s)`` for a single Python call, and
  ``max_abs_accel_z_m_s2()`` for Assumption 2. :data:`REFERENCES` maps the TOML names to the
  classes and :func:`reference_from_dict` builds one from a ``[reference]`` table.

References
----------
P. Casau, R. G. Sanfelice, R. Cunha, D. Cabecinhas, C. Silvestre, "Global trajectory tracking for
a class of underactuated vehicles", ACC 2013: Assumption 1 (eq. 3), Assumption 2 (eq. 5),
Section V (the ellipse).

Notes
-----
Assumption 1 asks for ``pd'' = f_d(pd')`` with ``f_d`` smooth (eq. 3). ``paper_ellipse``, ``hover``,
``line`` (``f_d = 0``) and ``circle`` (``f_d(v) = omega e3 × v``) satisfy it. ``figure_eight`` does
not: its acceleration is not a function of its velocity alone (the two axes run at ``w`` and
``2 w``). The tracker never evaluates ``f_d``; it uses ``pd''`` directly as ``xi`` in eq. (6), so
the figure eight is flown with the same law, but it lies outside the letter of the paper's proof.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import Any, ClassVar

from base._jit import kernel
from base.errors import ConfigError
from base.validation import check_keys, finite_number, require_nonzero, require_range, vector3
from base.vec3 import Vec3

Derivatives = tuple[Vec3, Vec3, Vec3, Vec3, Vec3]
"""``(pd, pd', pd'', pd''', pd'''')``, world frame (ENU), SI units."""
Scalars5 = tuple[float, float, float, float, float]

N_COEFFS = 12
"""Length of every ``coeffs`` tuple passed to :func:`evaluate` (unused entries are 0.0)."""

KIND_PAPER_ELLIPSE = 0
KIND_HOVER = 1
KIND_CIRCLE = 2
KIND_FIGURE_EIGHT = 3
KIND_LINE = 4

_SQRT2 = math.sqrt(2.0)
_ZERO: Vec3 = (0.0, 0.0, 0.0)

# ---------------------------------------------------------------------------------------------
# Kernels
# ---------------------------------------------------------------------------------------------


@kernel
def _harmonic(a: float, b: float, w: float, t: float) -> Scalars5:
    """``a cos(w t) + b sin(w t)`` and its first four time derivatives."""
    c = math.cos(w * t)
    s = math.sin(w * t)
    d0 = a * c + b * s
    d1 = w * (b * c - a * s)
    w2 = w * w
    return (d0, d1, -w2 * d0, -w2 * d1, w2 * w2 * d0)


@kernel
def f_d(v: Vec3, nu0_rad_s: float) -> Vec3:
    """The Section V vector field ``f_d(v) = [[0, -nu0, 0], [2 nu0, 0, 0], [0, 0, 0]] v``.

    ``v`` is a reference velocity [m/s] (world frame), the result an acceleration [m/s^2];
    ``pd'' = f_d(pd')`` is eq. (3). Being linear, it also gives ``pd''' = f_d(pd'')`` etc.
    """
    return (-nu0_rad_s * v[1], 2.0 * nu0_rad_s * v[0], 0.0)


@kernel
def paper_ellipse(nu0_rad_s: float, p0_m: Vec3, v0_m_s: Vec3, t_s: float) -> Derivatives:
    """Closed-form solution of ``pd'' = f_d(pd')`` (eq. 3, Section V) from ``pd(0)``, ``pd'(0)``.

    With ``w = sqrt(2) nu0`` and ``(a, b, c) = pd'(0)``: ``vx' = -nu0 vy``, ``vy' = 2 nu0 vx``, so
    ``vx = a cos(w t) - (nu0 b / w) sin(w t)``, ``vy = b cos(w t) + (2 nu0 a / w) sin(w t)``,
    ``vz = c``; the positions are their integrals. For ``p0 = (1, 0, 0)``, ``v0 = (0, 1.8, 0)``,
    ``nu0 = 0.9``: ``x = cos(w t)``, ``y = sqrt(2) sin(w t)``, ``z = 0``.
    """
    w = _SQRT2 * nu0_rad_s
    w2 = w * w
    # x - x(0) = Px (cos wt - 1) + Qx sin wt, and likewise for y.
    px = nu0_rad_s * v0_m_s[1] / w2
    qx = v0_m_s[0] / w
    py = -2.0 * nu0_rad_s * v0_m_s[0] / w2
    qy = v0_m_s[1] / w
    hx = _harmonic(px, qx, w, t_s)
    hy = _harmonic(py, qy, w, t_s)
    vz = v0_m_s[2]
    return (
        (p0_m[0] - px + hx[0], p0_m[1] - py + hy[0], p0_m[2] + vz * t_s),
        (hx[1], hy[1], vz),
        (hx[2], hy[2], 0.0),
        (hx[3], hy[3], 0.0),
        (hx[4], hy[4], 0.0),
    )


@kernel
def hover(p_m: Vec3) -> Derivatives:
    """A fixed point: ``pd = p``, all derivatives zero."""
    return (p_m, _ZERO, _ZERO, _ZERO, _ZERO)


@kernel
def circle(
    center_m: Vec3, radius_m: float, omega_rad_s: float, phase_rad: float, t_s: float
) -> Derivatives:
    """``pd = center + r (cos th, sin th, 0)``, ``th = omega t + phase`` (counter-clockwise seen
    from above for ``omega > 0``)."""
    th = omega_rad_s * t_s + phase_rad
    c = math.cos(th)
    s = math.sin(th)
    r1 = radius_m * omega_rad_s
    r2 = r1 * omega_rad_s
    r3 = r2 * omega_rad_s
    r4 = r3 * omega_rad_s
    return (
        (center_m[0] + radius_m * c, center_m[1] + radius_m * s, center_m[2]),
        (-r1 * s, r1 * c, 0.0),
        (-r2 * c, -r2 * s, 0.0),
        (r3 * s, -r3 * c, 0.0),
        (r4 * c, r4 * s, 0.0),
    )


@kernel
def figure_eight(
    center_m: Vec3, amplitude_x_m: float, amplitude_y_m: float, omega_rad_s: float, t_s: float
) -> Derivatives:
    """Lissajous 1:2 figure eight: ``x = cx + Ax sin(w t)``, ``y = cy + Ay sin(2 w t)``, ``z = cz``.

    ``Ax``, ``Ay`` [m] are the peak excursions from the center (the crossing point at ``t = 0``).
    """
    hx = _harmonic(0.0, amplitude_x_m, omega_rad_s, t_s)
    hy = _harmonic(0.0, amplitude_y_m, 2.0 * omega_rad_s, t_s)
    return (
        (center_m[0] + hx[0], center_m[1] + hy[0], center_m[2]),
        (hx[1], hy[1], 0.0),
        (hx[2], hy[2], 0.0),
        (hx[3], hy[3], 0.0),
        (hx[4], hy[4], 0.0),
    )


@kernel
def line(p0_m: Vec3, v_m_s: Vec3, t_s: float) -> Derivatives:
    """Constant velocity: ``pd = p0 + v t``."""
    return (
        (p0_m[0] + v_m_s[0] * t_s, p0_m[1] + v_m_s[1] * t_s, p0_m[2] + v_m_s[2] * t_s),
        v_m_s,
        _ZERO,
        _ZERO,
        _ZERO,
    )


@kernel
def evaluate(kind: int, coeffs: tuple[float, ...], t_s: float) -> Derivatives:
    """``(pd, pd', pd'', pd''', pd'''')`` at ``t_s`` [s], world frame (ENU), SI units.

    Parameters
    ----------
    kind
        One of the ``KIND_*`` constants (a reference's ``kind``).
    coeffs
        :data:`N_COEFFS` floats, the reference's ``coeffs()``; layout per kind:

        * ``KIND_PAPER_ELLIPSE``: ``nu0, p0[3], v0[3]``
        * ``KIND_HOVER``: ``p[3]``
        * ``KIND_CIRCLE``: ``center[3], radius, omega, phase``
        * ``KIND_FIGURE_EIGHT``: ``center[3], amplitude_x, amplitude_y, omega``
        * ``KIND_LINE``: ``p0[3], v[3]``
    t_s
        Reference time [s].

    Raises
    ------
    ValueError
        For an unknown ``kind``.
    """
    c = coeffs
    if kind == KIND_PAPER_ELLIPSE:
        return paper_ellipse(c[0], (c[1], c[2], c[3]), (c[4], c[5], c[6]), t_s)
    elif kind == KIND_HOVER:
        return hover((c[0], c[1], c[2]))
    elif kind == KIND_CIRCLE:
        return circle((c[0], c[1], c[2]), c[3], c[4], c[5], t_s)
    elif kind == KIND_FIGURE_EIGHT:
        return figure_eight((c[0], c[1], c[2]), c[3], c[4], c[5], t_s)
    elif kind == KIND_LINE:
        return line((c[0], c[1], c[2]), (c[3], c[4], c[5]), t_s)
    raise ValueError("unknown reference kind")


# ---------------------------------------------------------------------------------------------
# Configuration: one frozen dataclass per reference
# ---------------------------------------------------------------------------------------------

_SECTION = "reference"


def _param(name: str) -> str:
    return f"{_SECTION}.{name}"


_REVERSES = "negative reverses the direction"


def _store(ref: object, field: str, parse: Callable[..., object], *args: Any, **kw: Any) -> None:
    """Set ``ref.field`` (frozen) to ``parse(ref.field, "reference.<field>", *args, **kw)``."""
    object.__setattr__(ref, field, parse(getattr(ref, field), _param(field), *args, **kw))


def _pad(values: tuple[float, ...]) -> tuple[float, ...]:
    return values + (0.0,) * (N_COEFFS - len(values))


class Reference:
    """Common interface of the reference dataclasses below.

    ``name`` is the TOML ``kind`` string, ``kind`` the integer tag of :func:`evaluate`.
    """

    name: ClassVar[str]
    kind: ClassVar[int]

    def coeffs(self) -> tuple[float, ...]:
        """The :data:`N_COEFFS` floats :func:`evaluate` reads for this reference."""
        raise NotImplementedError

    def at(self, t_s: float) -> Derivatives:
        """``(pd, pd', pd'', pd''', pd'''')`` at ``t_s`` [s] (world frame ENU, SI units)."""
        return evaluate(self.kind, self.coeffs(), float(t_s))  # type: ignore[no-any-return]

    def max_abs_accel_z_m_s2(self) -> float:
        """The exact supremum over all ``t`` of ``|pd''_z|`` [m/s^2] (for Assumption 2, eq. 5)."""
        raise NotImplementedError


@dataclass(frozen=True)
class PaperEllipse(Reference):
    """The Section V reference: ``pd'' = f_d(pd')`` (eq. 3) with :func:`f_d`.

    With the defaults: ``x = cos(w t)``, ``y = sqrt(2) sin(w t)``, ``z = 0``, ``w = sqrt(2) nu0``
    (period ``2 pi / w`` = 4.94 s). Any ``p0_m``, ``v0_m_s`` give the exact solution of eq. (3)
    (:func:`paper_ellipse`); a nonzero ``v0_m_s[2]`` adds a constant climb.
    """

    name: ClassVar[str] = "paper_ellipse"
    kind: ClassVar[int] = KIND_PAPER_ELLIPSE

    nu0_rad_s: float = 0.9
    """``nu0`` of ``f_d`` [rad/s], > 0 (Section V: 0.9)."""
    p0_m: Vec3 = (1.0, 0.0, 0.0)
    """``pd(0)`` [m], world frame (Section V: ``[1, 0, 0]``)."""
    v0_m_s: Vec3 = (0.0, 1.8, 0.0)
    """``pd'(0)`` [m/s], world frame (Section V: ``[0, 1.8, 0]``)."""

    def __post_init__(self) -> None:
        _store(self, "nu0_rad_s", require_range, 0.0, unit="rad/s")
        _store(self, "p0_m", vector3, unit="m")
        _store(self, "v0_m_s", vector3, unit="m/s")

    @property
    def omega_rad_s(self) -> float:
        """Angular frequency ``w = sqrt(2) nu0`` of the ellipse [rad/s]."""
        return _SQRT2 * self.nu0_rad_s

    def f_d(self, v: Vec3) -> Vec3:
        """``f_d(v)`` [m/s^2] of eq. (3) for this ``nu0`` (:func:`f_d`)."""
        return f_d(v, self.nu0_rad_s)  # type: ignore[no-any-return]

    def coeffs(self) -> tuple[float, ...]:
        return _pad((self.nu0_rad_s, *self.p0_m, *self.v0_m_s))

    def max_abs_accel_z_m_s2(self) -> float:
        # The third row of f_d is zero: pd''_z = 0 for every initial condition.
        return 0.0


@dataclass(frozen=True)
class Hover(Reference):
    """A fixed point ``pd = p_m`` (``f_d = 0``)."""

    name: ClassVar[str] = "hover"
    kind: ClassVar[int] = KIND_HOVER

    p_m: Vec3 = (0.0, 0.0, 1.0)
    """Hover position [m], world frame (ENU, z up)."""

    def __post_init__(self) -> None:
        _store(self, "p_m", vector3, unit="m")

    def coeffs(self) -> tuple[float, ...]:
        return _pad(self.p_m)

    def max_abs_accel_z_m_s2(self) -> float:
        return 0.0


@dataclass(frozen=True)
class Circle(Reference):
    """A horizontal circle: ``pd = center + r (cos th, sin th, 0)``, ``th = omega t + phase``.

    ``f_d(v) = omega e3 × v`` (eq. 3). Speed ``|r omega|``, centripetal acceleration ``r omega^2``.
    """

    name: ClassVar[str] = "circle"
    kind: ClassVar[int] = KIND_CIRCLE

    center_m: Vec3 = (0.0, 0.0, 1.0)
    """Center [m], world frame; the circle lies in the plane ``z = center_m[2]``."""
    radius_m: float = 1.0
    """Radius [m], > 0."""
    omega_rad_s: float = 0.5
    """Angular rate [rad/s], nonzero; > 0 is counter-clockwise seen from above (east to north)."""
    phase_rad: float = 0.0
    """Angle of ``pd(0)`` from the +x (east) axis [rad]."""

    def __post_init__(self) -> None:
        _store(self, "center_m", vector3, unit="m")
        _store(self, "radius_m", require_range, 0.0, unit="m")
        _store(self, "omega_rad_s", require_nonzero, unit="rad/s", reason=_REVERSES)
        _store(self, "phase_rad", finite_number, unit="rad")

    def coeffs(self) -> tuple[float, ...]:
        return _pad((*self.center_m, self.radius_m, self.omega_rad_s, self.phase_rad))

    def max_abs_accel_z_m_s2(self) -> float:
        return 0.0


@dataclass(frozen=True)
class FigureEight(Reference):
    """A horizontal Lissajous (1:2) figure eight through ``center_m`` at ``t = 0``:

    ``x = cx + Ax sin(w t)``, ``y = cy + Ay sin(2 w t)``, ``z = cz``, period ``2 pi / w``.
    ``Ax``, ``Ay`` are the peak excursions from the center along x (east) and y (north). Not of
    the form of eq. (3) (module notes).
    """

    name: ClassVar[str] = "figure_eight"
    kind: ClassVar[int] = KIND_FIGURE_EIGHT

    center_m: Vec3 = (0.0, 0.0, 1.0)
    """Center (the crossing point) [m], world frame; the figure lies in ``z = center_m[2]``."""
    amplitude_x_m: float = 1.0
    """Half-width ``Ax`` along x (east) [m], > 0."""
    amplitude_y_m: float = 0.5
    """Half-width ``Ay`` along y (north) [m], > 0."""
    omega_rad_s: float = 0.5
    """Angular frequency ``w`` of the x motion [rad/s], nonzero (y runs at ``2 w``)."""

    def __post_init__(self) -> None:
        _store(self, "center_m", vector3, unit="m")
        _store(self, "amplitude_x_m", require_range, 0.0, unit="m")
        _store(self, "amplitude_y_m", require_range, 0.0, unit="m")
        _store(self, "omega_rad_s", require_nonzero, unit="rad/s", reason=_REVERSES)

    def coeffs(self) -> tuple[float, ...]:
        return _pad((*self.center_m, self.amplitude_x_m, self.amplitude_y_m, self.omega_rad_s))

    def max_abs_accel_z_m_s2(self) -> float:
        return 0.0


@dataclass(frozen=True)
class Line(Reference):
    """Constant velocity: ``pd = p0_m + v_m_s t`` (``f_d = 0``)."""

    name: ClassVar[str] = "line"
    kind: ClassVar[int] = KIND_LINE

    p0_m: Vec3 = (0.0, 0.0, 1.0)
    """``pd(0)`` [m], world frame."""
    v_m_s: Vec3 = (0.5, 0.0, 0.0)
    """Velocity [m/s], world frame."""

    def __post_init__(self) -> None:
        _store(self, "p0_m", vector3, unit="m")
        _store(self, "v_m_s", vector3, unit="m/s")

    def coeffs(self) -> tuple[float, ...]:
        return _pad((*self.p0_m, *self.v_m_s))

    def max_abs_accel_z_m_s2(self) -> float:
        return 0.0


REFERENCES: Mapping[str, type[Reference]] = MappingProxyType(
    {cls.name: cls for cls in (PaperEllipse, Hover, Circle, FigureEight, Line)}
)
"""The references by their TOML ``kind`` name."""


def reference_from_dict(d: Mapping[str, Any]) -> Reference:
    """Build a reference from a ``[reference]`` TOML table.

    ``d["kind"]`` is a name in :data:`REFERENCES`; the other keys are that dataclass's fields
    (missing ones take their defaults).

    Raises
    ------
    ConfigError
        For a missing or unknown ``kind``, an unknown key, or a value of the wrong type or out of
        range; the parameter is named as in TOML (``reference.<key>``).
    """
    allowed_kinds = ", ".join(REFERENCES)
    if "kind" not in d:
        raise ConfigError(_param("kind"), f"missing; one of: {allowed_kinds}")
    kind = d["kind"]
    if not isinstance(kind, str) or kind not in REFERENCES:
        raise ConfigError(_param("kind"), f"unknown reference {kind!r}; one of: {allowed_kinds}")
    cls = REFERENCES[kind]
    names = ["kind", *(f.name for f in fields(cls))]  # type: ignore[arg-type]
    check_keys(d, names, _SECTION, context=f"for kind {kind!r}")
    kwargs = {key: value for key, value in d.items() if key != "kind"}
    return cls(**kwargs)
