"""Flying inside a torque envelope: the heading re-anchoring of ``q0`` and the census.

The re-anchoring (``tracker.yaw_reanchor_rad``, :mod:`tracking.attitude`) is a reset
of the controller's ``q0`` that the paper's proof does not cover; these tests check what it
must keep (the thrust axis, ``e3^T omega0 = 0``, the swing of the error), that off it is the
paper's law bit for bit, and the envelope census of ``benchmarks/bench_envelope.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from base import quat
from hytrack.batch import fly_batch, initial_state, random_hard_starts
from hytrack.cli import TUNING_CHOICES, VEHICLE_CHOICES
from plant.params import PRESETS
from runtime.config import build
from tracking import law
from tracking.attitude import heading_twist, reanchor_heading
from tracking.params import TUNINGS
from tracking.reference import evaluate as reference_at

E3 = (0.0, 0.0, 1.0)

NO_EST = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
"""No estimate of what the model misses: the paper's law (tracking.estimator)."""


def _axis_angle(axis: tuple[float, float, float], angle: float) -> tuple[float, ...]:
    n = math.sqrt(sum(a * a for a in axis))
    s = math.sin(angle / 2.0) / n
    return (math.cos(angle / 2.0), axis[0] * s, axis[1] * s, axis[2] * s)


def _along(q: tuple[float, ...], axis: tuple[float, float, float]) -> float:
    return q[1] * axis[0] + q[2] * axis[1] + q[3] * axis[2]


def test_a_pure_heading_error_is_its_own_twist() -> None:
    q1 = _axis_angle(E3, 1.2)
    angle, twist = heading_twist(q1, E3)
    assert angle == pytest.approx(1.2, abs=1e-12)
    assert twist == pytest.approx(q1, abs=1e-12)
    # the other point of the double cover: the same rotation, the same twist with eta >= 0
    angle, twist = heading_twist(tuple(-x for x in q1), E3)
    assert angle == pytest.approx(1.2, abs=1e-12) and twist == pytest.approx(q1, abs=1e-12)


def test_a_pure_tilt_has_no_twist() -> None:
    angle, twist = heading_twist(_axis_angle((1.0, 0.0, 0.0), 0.7), E3)
    assert angle == 0.0 and twist == pytest.approx((1.0, 0.0, 0.0, 0.0), abs=1e-15)


def test_reanchoring_keeps_the_thrust_axis_and_leaves_the_swing() -> None:
    """Over random q0 and q: R(q0) e3 unchanged, no twist left in q1 about r3, |eta| grows."""
    rng = np.random.default_rng(5)
    for _ in range(500):
        q0 = quat.normalize(tuple(rng.normal(size=4)))
        q = quat.normalize(tuple(rng.normal(size=4)))
        r3 = quat.rotate(q0, E3)
        q1 = quat.multiply(q, quat.inverse(q0))
        _, twist = heading_twist(q1, r3)
        q0_new = reanchor_heading(q0, twist)
        assert quat.rotate(q0_new, E3) == pytest.approx(r3, abs=1e-12)
        q1_new = quat.multiply(q, quat.inverse(q0_new))
        assert _along(q1_new, r3) == pytest.approx(0.0, abs=1e-12)
        assert abs(q1_new[0]) >= abs(q1[0]) - 1e-12
        assert math.copysign(1.0, q1_new[0]) == math.copysign(1.0, q1[0]) or abs(q1[0]) < 1e-9


def _one_step(config, q0: tuple[float, ...], state: tuple[float, ...]) -> law.StepOutput:
    t = config.tracker
    ref = reference_at(config.reference.kind, config.reference.coeffs(), 0.0)
    p, v, q, w = state[0:3], state[3:6], state[6:10], state[10:13]
    return law.step(p, v, q, w, *ref, q0, True, 1.0, t.gains, *NO_EST)


@pytest.mark.parametrize("threshold", [0.05, 0.2])
def test_the_law_reanchors_past_the_threshold_and_only_then(threshold: float) -> None:
    off = build({}, duration_s=1.0)
    on = build({"tracker": {"yaw_reanchor_rad": threshold}}, duration_s=1.0)
    x = initial_state(off)
    ref = reference_at(off.reference.kind, off.reference.coeffs(), 0.0)
    base = law.step(*(tuple(x[i:j]) for i, j in ((0, 3), (3, 6), (6, 10), (10, 13))), *ref,
                    quat.IDENTITY, False, 1.0, off.tracker.gains, *NO_EST)  # fmt: skip
    q0 = base.terms.q0
    r3 = base.terms.thrust.r3
    for heading_error in (0.1, 0.3):
        q = quat.multiply(_axis_angle(r3, heading_error), q0)  # the vehicle yawed from q0
        state = (*x[0:6], *q, *x[10:13])
        plain, shaped = _one_step(off, q0, state), _one_step(on, q0, state)
        if heading_error > threshold:
            assert quat.rotate(shaped.terms.q0, E3) == pytest.approx(r3, abs=1e-12)
            assert _along(shaped.terms.q1, shaped.terms.thrust.r3) == pytest.approx(0, abs=1e-9)
            assert shaped.terms.q1[0] > plain.terms.q1[0]
            assert shaped.terms.omega0[2] == pytest.approx(0.0, abs=1e-12)  # e3^T omega0 = 0
        else:
            assert shaped == plain  # below the threshold: the paper's step, bit for bit


def test_no_reanchoring_on_the_far_side_of_the_hysteresis() -> None:
    """``h eta1 <= 0``: the law is turning the vehicle through ``eta1 = 0``; a reset that
    raises ``|eta1|`` with its sign would push it back, so the step is the paper's."""
    off = build({}, duration_s=1.0)
    on = build({"tracker": {"yaw_reanchor_rad": 0.05}}, duration_s=1.0)
    x = initial_state(off)
    ref = reference_at(off.reference.kind, off.reference.coeffs(), 0.0)
    p, v, w = tuple(x[0:3]), tuple(x[3:6]), tuple(x[10:13])
    q0 = law.step(p, v, tuple(x[6:10]), w, *ref, quat.IDENTITY, False, 1.0,
                  off.tracker.gains, *NO_EST).terms.q0  # fmt: skip
    r3 = quat.rotate(q0, E3)
    q = quat.multiply(_axis_angle(r3, 0.5), q0)  # eta1 = cos(0.25) > 0
    for h in (1.0, -1.0):
        plain = law.step(p, v, q, w, *ref, q0, True, h, off.tracker.gains, *NO_EST)
        shaped = law.step(p, v, q, w, *ref, q0, True, h, on.tracker.gains, *NO_EST)
        assert (shaped == plain) == (h < 0.0)


def test_the_named_choices_of_the_command_line_are_the_configs() -> None:
    assert set(VEHICLE_CHOICES) == set(PRESETS)
    assert set(TUNING_CHOICES) == set(TUNINGS)
    assert build({}, tuning="paper").tracker == build({}).tracker
    env = build({"tracker": {"tuning": "envelope", "K": 6.5}}).tracker
    assert (env.K, env.coupling, env.thrust_cut, env.yaw_reanchor_rad) == (6.5, 0.01, True, 0.05)
    assert build({"tracker": env.to_dict()}).tracker == env  # the resolved table reloads


@pytest.mark.parametrize(
    "vehicle",
    [{"preset": "iris"}, {"max_thrust_n": 30.0, "max_torque_nm": [1.0, 1.0, 0.5]}],
    ids=["iris quad-X", "30 N, [1, 1, 0.5] N m"],
)
def test_the_envelope_tuning_brings_95_percent_of_200_hard_starts_home(vehicle: dict) -> None:
    """Issue bar: >= 95 % of 200 seeded hard starts (upside down, 6 rad/s, 5 m off) below 1 cm
    by 60 s, none leaving a 20 m ball; the Section V start too. Measured on this seed: 200/200
    for both vehicles; on two other seeds one iris start in 200 falls out of the ball
    (``benchmarks/bench_envelope.py --seed``)."""
    config = build({"vehicle": vehicle, "tracker": {"tuning": "envelope"}}, duration_s=60.0)
    x0s, h0s = random_hard_starts(config, 200)
    x0s = np.vstack([initial_state(config), x0s])
    h0s = np.concatenate([[1.0], h0s])
    r = fly_batch(config, x0s, h0s)
    assert r.position_error_m[0] < 0.01 and not r.escaped[0]  # the Section V start
    home = (r.position_error_m[1:] < 0.01) & (r.escaped[1:] == 0)
    assert home.sum() >= 190, (home.sum(), int(r.escaped[1:].sum()))
    assert not r.escaped.any()
