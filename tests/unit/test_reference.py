"""Unit tests of :mod:`tracking.reference` (Assumption 1 / eq. 3, Section V)."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from base.errors import ConfigError
from tracking.reference import (
    N_COEFFS,
    REFERENCES,
    Circle,
    FigureEight,
    Hover,
    Line,
    PaperEllipse,
    Reference,
    evaluate,
    f_d,
    reference_from_dict,
)

RNG_SEED = 20130617

EXAMPLES: list[Reference] = [
    PaperEllipse(),
    PaperEllipse(nu0_rad_s=1.7, p0_m=(-0.3, 2.0, 5.0), v0_m_s=(0.8, -1.1, 0.25)),
    Hover(),
    Hover(p_m=(3.0, -2.0, 10.0)),
    Circle(),
    Circle(center_m=(1.0, 2.0, 3.0), radius_m=2.5, omega_rad_s=-1.3, phase_rad=0.7),
    FigureEight(),
    FigureEight(center_m=(-1.0, 0.5, 2.0), amplitude_x_m=2.0, amplitude_y_m=0.75, omega_rad_s=0.9),
    Line(),
    Line(p0_m=(1.0, -1.0, 2.0), v_m_s=(-0.4, 0.3, 0.2)),
]
TIMES_S = [0.0, 0.37, 1.9, 7.25, 61.3]


def _ids(ref: Reference) -> str:
    return repr(ref)


def _ellipse_ivp(ref: PaperEllipse, t_eval: np.ndarray) -> np.ndarray:
    """``pd'' = f_d(pd')`` (eq. 3) integrated numerically; rows p (3), v (3)."""

    def rhs(_t: float, x: np.ndarray) -> list[float]:
        a = ref.f_d((float(x[3]), float(x[4]), float(x[5])))
        return [x[3], x[4], x[5], a[0], a[1], a[2]]

    sol = solve_ivp(
        rhs,
        (0.0, float(t_eval[-1])),
        [*ref.p0_m, *ref.v0_m_s],
        method="DOP853",
        rtol=1e-12,
        atol=1e-13,
        t_eval=t_eval,
    )
    assert sol.success
    return sol.y


@pytest.mark.parametrize(
    "ref",
    [
        PaperEllipse(),
        PaperEllipse(
            nu0_rad_s=float(np.random.default_rng(RNG_SEED).uniform(0.3, 2.0)),
            p0_m=tuple(np.random.default_rng(RNG_SEED + 1).uniform(-2.0, 2.0, 3).tolist()),
            v0_m_s=tuple(np.random.default_rng(RNG_SEED + 2).uniform(-2.0, 2.0, 3).tolist()),
        ),
    ],
    ids=["section_v_defaults", "random_initial_condition"],
)
def test_ellipse_closed_form_matches_numerical_integration(ref: PaperEllipse) -> None:
    t_eval = np.linspace(0.0, 20.0, 201)
    y = _ellipse_ivp(ref, t_eval)
    for i, t in enumerate(t_eval):
        pd, pd_d, *_ = ref.at(float(t))
        assert np.max(np.abs(np.array(pd) - y[0:3, i])) < 1e-9
        assert np.max(np.abs(np.array(pd_d) - y[3:6, i])) < 1e-9


def test_ellipse_defaults_are_the_section_v_ellipse() -> None:
    """Section V: ``x = cos(w t)``, ``y = sqrt(2) sin(w t)``, ``z = 0``, ``w = sqrt(2) nu0``."""
    ref = PaperEllipse()
    assert ref.nu0_rad_s == 0.9
    assert ref.p0_m == (1.0, 0.0, 0.0)
    assert ref.v0_m_s == (0.0, 1.8, 0.0)
    w = math.sqrt(2.0) * 0.9
    assert ref.omega_rad_s == pytest.approx(w, rel=1e-15)
    for t in np.linspace(0.0, 30.0, 301):
        pd, pd_d, pd_dd, _, _ = ref.at(float(t))
        assert pd[0] == pytest.approx(math.cos(w * t), abs=1e-14)
        assert pd[1] == pytest.approx(math.sqrt(2.0) * math.sin(w * t), abs=1e-14)
        assert pd[2] == 0.0
        assert pd_d[0] == pytest.approx(-w * math.sin(w * t), abs=1e-14)
        assert pd_d[1] == pytest.approx(math.sqrt(2.0) * w * math.cos(w * t), abs=1e-14)
        assert pd_dd[2] == 0.0


@pytest.mark.parametrize("ref", [r for r in EXAMPLES if isinstance(r, PaperEllipse)], ids=_ids)
@pytest.mark.parametrize("t_s", TIMES_S)
def test_ellipse_satisfies_f_d_at_every_order(ref: PaperEllipse, t_s: float) -> None:
    """``pd'' = f_d(pd')`` (eq. 3) and, f_d being linear, ``pd''' = f_d(pd'')``, ...."""
    d = ref.at(t_s)
    for k in range(1, 4):
        expected = ref.f_d(d[k])
        scale = max(1.0, float(np.linalg.norm(d[k + 1])))
        assert np.max(np.abs(np.array(d[k + 1]) - np.array(expected))) < 1e-13 * scale


def test_f_d_is_the_section_v_matrix() -> None:
    nu0 = 0.9
    A = np.array([[0.0, -nu0, 0.0], [2.0 * nu0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    v = (0.3, -1.2, 0.7)
    assert np.array_equal(np.array(f_d(v, nu0)), A @ np.array(v))
    assert f_d.py_func(v, nu0) == f_d(v, nu0)


def _central_difference(fn, t: float, h: float) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Five-point central difference, truncation error O(h^4)."""
    return (-fn(t + 2 * h) + 8 * fn(t + h) - 8 * fn(t - h) + fn(t - 2 * h)) / (12 * h)


@pytest.mark.parametrize("ref", EXAMPLES, ids=_ids)
@pytest.mark.parametrize("t_s", TIMES_S)
@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_each_derivative_is_the_derivative_of_the_one_below(
    ref: Reference, t_s: float, order: int
) -> None:
    h = 1e-3
    below = lambda t: np.array(ref.at(t)[order - 1])  # noqa: E731
    numeric = _central_difference(below, t_s, h)
    exact = np.array(ref.at(t_s)[order])
    # Rounding floor: eps |f| / h of the differenced quantity.
    floor = 1e-12 * (1.0 + float(np.linalg.norm(below(t_s)))) / h
    err = float(np.linalg.norm(numeric - exact))
    assert err <= 1e-9 * float(np.linalg.norm(exact)) + floor


@pytest.mark.parametrize("ref", EXAMPLES, ids=_ids)
def test_max_abs_accel_z_is_the_supremum(ref: Reference) -> None:
    bound = ref.max_abs_accel_z_m_s2()
    samples = [abs(ref.at(float(t))[2][2]) for t in np.linspace(0.0, 50.0, 5001)]
    assert max(samples) <= bound
    assert bound - max(samples) <= 1e-6 * (1.0 + bound)


@pytest.mark.parametrize("ref", EXAMPLES, ids=_ids)
def test_coeffs_have_fixed_length_and_python_matches_compiled(ref: Reference) -> None:
    c = ref.coeffs()
    assert len(c) == N_COEFFS
    assert all(type(x) is float for x in c)
    for t in TIMES_S:
        assert evaluate.py_func(ref.kind, c, t) == evaluate(ref.kind, c, t)


def test_starting_points() -> None:
    assert PaperEllipse().at(0.0)[0] == (1.0, 0.0, 0.0)
    assert PaperEllipse().at(0.0)[1] == (0.0, 1.8, 0.0)
    assert Hover(p_m=(1.0, 2.0, 3.0)).at(12.0)[0] == (1.0, 2.0, 3.0)
    pd, pd_d, *_ = Circle(center_m=(1.0, 1.0, 2.0), radius_m=2.0, omega_rad_s=0.5).at(0.0)
    assert pd == (3.0, 1.0, 2.0)
    assert pd_d == pytest.approx((0.0, 1.0, 0.0), abs=1e-15)  # counter-clockwise from above
    pd, pd_d, *_ = FigureEight(amplitude_x_m=1.0, amplitude_y_m=0.5, omega_rad_s=0.5).at(0.0)
    assert pd == (0.0, 0.0, 1.0)
    assert pd_d == pytest.approx((0.5, 0.5, 0.0), abs=1e-15)
    assert Line(p0_m=(0.0, 0.0, 1.0), v_m_s=(1.0, 2.0, 3.0)).at(2.0)[0] == (2.0, 4.0, 7.0)


def test_figure_eight_shape() -> None:
    """Peak excursions are the amplitudes; the path crosses itself at the center."""
    ref = FigureEight(center_m=(1.0, 2.0, 3.0), amplitude_x_m=2.0, amplitude_y_m=0.5)
    period = 2.0 * math.pi / ref.omega_rad_s
    pts = np.array([ref.at(float(t))[0] for t in np.linspace(0.0, period, 4001)])
    assert np.max(pts[:, 0]) - 1.0 == pytest.approx(2.0, rel=1e-6)
    assert np.max(pts[:, 1]) - 2.0 == pytest.approx(0.5, rel=1e-6)
    assert np.all(pts[:, 2] == 3.0)
    assert ref.at(period / 2.0)[0] == pytest.approx((1.0, 2.0, 3.0), abs=1e-12)


def test_evaluate_runs_inside_a_compiled_loop() -> None:
    @numba.njit
    def sum_x(kind: int, coeffs: tuple[float, ...], n: int) -> float:
        total = 0.0
        for i in range(n):
            total += evaluate(kind, coeffs, 0.01 * i)[0][0]
        return total

    ref = PaperEllipse()
    expected = sum(ref.at(0.01 * i)[0][0] for i in range(100))
    assert sum_x(ref.kind, ref.coeffs(), 100) == pytest.approx(expected, rel=1e-14)


def test_evaluate_refuses_unknown_kind() -> None:
    with pytest.raises(ValueError, match="unknown reference kind"):
        evaluate(99, (0.0,) * N_COEFFS, 0.0)


# --- configuration ----------------------------------------------------------------------------


def test_registry_names_and_kinds() -> None:
    assert set(REFERENCES) == {"paper_ellipse", "hover", "circle", "figure_eight", "line"}
    assert len({cls.kind for cls in REFERENCES.values()}) == len(REFERENCES)
    for name, cls in REFERENCES.items():
        assert cls.name == name


def test_from_dict_builds_each_reference_with_defaults() -> None:
    for name, cls in REFERENCES.items():
        assert reference_from_dict({"kind": name}) == cls()


def test_from_dict_takes_toml_arrays() -> None:
    ref = reference_from_dict(
        {"kind": "paper_ellipse", "nu0_rad_s": 1, "p0_m": [0, 1, 2], "v0_m_s": [0.5, 0.0, 0.0]}
    )
    assert ref == PaperEllipse(nu0_rad_s=1.0, p0_m=(0.0, 1.0, 2.0), v0_m_s=(0.5, 0.0, 0.0))
    assert isinstance(ref, PaperEllipse)
    assert type(ref.nu0_rad_s) is float
    assert ref.p0_m == (0.0, 1.0, 2.0)
    assert isinstance(ref.p0_m, tuple)


@pytest.mark.parametrize(
    ("d", "parameter", "fragment"),
    [
        ({}, "reference.kind", "paper_ellipse"),
        ({"kind": "spiral"}, "reference.kind", "one of"),
        ({"kind": 3}, "reference.kind", "one of"),
        ({"kind": "hover", "radius_m": 1.0}, "reference.radius_m", "allowed"),
        ({"kind": "paper_ellipse", "nu0": 0.9}, "reference.nu0", "nu0_rad_s"),
        ({"kind": "paper_ellipse", "nu0_rad_s": 0.0}, "reference.nu0_rad_s", "(0, inf)"),
        ({"kind": "paper_ellipse", "nu0_rad_s": -0.9}, "reference.nu0_rad_s", "(0, inf)"),
        ({"kind": "paper_ellipse", "nu0_rad_s": math.nan}, "reference.nu0_rad_s", "finite"),
        ({"kind": "paper_ellipse", "nu0_rad_s": "0.9"}, "reference.nu0_rad_s", "finite"),
        ({"kind": "paper_ellipse", "nu0_rad_s": True}, "reference.nu0_rad_s", "finite"),
        ({"kind": "paper_ellipse", "p0_m": [1.0, 0.0]}, "reference.p0_m", "3 finite"),
        ({"kind": "paper_ellipse", "v0_m_s": [0, math.inf, 0]}, "reference.v0_m_s", "3 finite"),
        ({"kind": "hover", "p_m": "0,0,1"}, "reference.p_m", "3 finite"),
        ({"kind": "circle", "radius_m": 0.0}, "reference.radius_m", "(0, inf)"),
        ({"kind": "circle", "omega_rad_s": 0.0}, "reference.omega_rad_s", "nonzero"),
        ({"kind": "circle", "phase_rad": math.inf}, "reference.phase_rad", "finite"),
        ({"kind": "figure_eight", "amplitude_x_m": -1.0}, "reference.amplitude_x_m", "(0, inf)"),
        ({"kind": "figure_eight", "amplitude_y_m": 0}, "reference.amplitude_y_m", "(0, inf)"),
        ({"kind": "figure_eight", "omega_rad_s": 0}, "reference.omega_rad_s", "nonzero"),
        ({"kind": "line", "v_m_s": [0, 0, None]}, "reference.v_m_s", "3 finite"),
    ],
)
def test_bad_configs_are_refused_with_the_parameter_named(
    d: dict[str, object], parameter: str, fragment: str
) -> None:
    with pytest.raises(ConfigError) as info:
        reference_from_dict(d)
    assert info.value.parameter == parameter
    assert str(info.value).startswith(parameter + ": ")
    assert fragment in str(info.value)


def test_dataclasses_are_frozen() -> None:
    ref = PaperEllipse()
    with pytest.raises(AttributeError):
        ref.nu0_rad_s = 1.0  # type: ignore[misc]
