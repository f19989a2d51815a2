"""Measurement noise on the state the vehicle sends (plant.noise): repeatable, of the
stated deviations, the same in the simulation, the batch and the pair; and what it does to
the hysteresis-free switch at ``eta1 = 0``, the paper's argument for hysteresis."""

from __future__ import annotations

import math

import numpy as np
import pytest

from base import quat
from base.errors import ConfigError
from hytrack.batch import fly_batch, initial_state
from plant.noise import gaussian, measured, parse_noise
from runtime.config import build
from runtime.sim import simulate
from tracking import law
from tracking.reference import evaluate

ZERO = (0.0, 0.0, 0.0)

NO_EST = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
"""No estimate of what the model misses: the paper's law (tracking.estimator)."""


def test_the_numbers_are_standard_normal_and_a_function_of_seed_step_channel() -> None:
    g = np.array([gaussian(7.0, k, c) for k in range(4000) for c in range(5)])
    assert abs(g.mean()) < 0.03 and abs(g.std() - 1.0) < 0.03
    assert gaussian(7.0, 12, 3) == gaussian(7.0, 12, 3)
    assert len({gaussian(s, 12, 3) for s in (1.0, 2.0, 3.0)}) == 3


def test_measuring_keeps_the_state_when_off_and_the_sign_of_q_when_on() -> None:
    q = quat.normalize((-0.3, 0.5, 0.1, 0.8))
    state = ((1.0, 2.0, 3.0), (0.1, 0.2, 0.3), q, (0.5, -0.5, 0.0))
    assert measured(*state, 5, (0.0, 0.0, 0.0, 0.0, 1.0)) == state
    angles, offsets = [], []
    for k in range(2000):
        p, _, qm, _ = measured(*state, k, (0.01, 0.0, 0.02, 0.0, 3.0))
        assert qm[0] < 0.0 and abs(quat.norm(qm) - 1.0) < 1e-12  # the sign of q is kept
        dq = quat.multiply(quat.inverse(q), qm)
        angles.append(2.0 * math.atan2(math.sqrt(dq[1] ** 2 + dq[2] ** 2 + dq[3] ** 2), dq[0]))
        offsets.append(p[0] - 1.0)
    # |delta| of a 3-D Gaussian with sigma 0.02: mean sigma sqrt(8/pi)
    assert np.mean(angles) == pytest.approx(0.02 * math.sqrt(8.0 / math.pi), rel=0.05)
    assert np.std(offsets) == pytest.approx(0.01, rel=0.05)


def test_a_bad_noise_is_refused_by_name() -> None:
    with pytest.raises(ConfigError, match=r"noise\.attitude_rad"):
        build({"noise": {"attitude_rad": -0.1}})
    with pytest.raises(ConfigError, match="--noise"):
        parse_noise("attitude")
    assert parse_noise("attitude=0.01,seed=4") == {"attitude_rad": 0.01, "seed": 4}


def test_the_batch_flies_the_noisy_simulation_bit_for_bit() -> None:
    config = build({"noise": {"attitude_rad": 0.01, "rate_rad_s": 0.02, "seed": 9}}, duration_s=2)
    for quantize in (False, True):
        result = simulate(config, quantize_wire=quantize)
        x0 = initial_state(config)[None, :]
        batch = fly_batch(config, x0, np.array([float(config.initial.h)]), quantize_wire=quantize)
        s = result.final_state
        assert s is not None
        assert tuple(batch.final_state[0]) == (*s.p_w, *s.v_w, *s.q_wb, *s.omega_b)


def _switches_at_eta1_zero(kind: str, sigma_rad: float, steps: int = 2000) -> int:
    """The law stepped on noisy measurements of one state upside down from ``q0`` (``eta1 =
    0``, hovering on the reference): how often ``h`` changes."""
    config = build({"scenario": "hover", "tracker": {"kind": kind}}, duration_s=1.0)
    gains = config.tracker.gains
    ref = evaluate(config.reference.kind, config.reference.coeffs(), 0.0)
    p, v, w = ref[0], ZERO, ZERO
    q0 = law.step(p, v, quat.IDENTITY, w, *ref, quat.IDENTITY, False, 1.0, gains, *NO_EST).terms.q0
    upside_down = quat.multiply((0.0, 1.0, 0.0, 0.0), q0)  # q1 = (0, e1): eta1 = 0
    h, switches = 1.0, 0
    for k in range(steps):
        pm, vm, qm, wm = measured(p, v, upside_down, w, k, (0.0, 0.0, sigma_rad, 0.0, 5.0))
        out = law.step(pm, vm, qm, wm, *ref, q0, True, h, gains, *NO_EST)
        switches += out.jumped
        h, q0 = out.law.h, out.terms.q0
    return switches


def test_noise_at_eta1_zero_makes_the_switch_chatter_and_not_the_hybrid_law() -> None:
    """Section I of the paper: a discontinuous switch is not robust to measurement noise. At
    ``eta1 = 0`` with 0.01 rad of attitude noise the sign rule flips ``h`` at about half the
    samples; the hysteresis (``h eta1 <= -delta / 4k = -1/8`` to jump) holds it."""
    chatter = _switches_at_eta1_zero("discontinuous", 0.01)
    hybrid = _switches_at_eta1_zero("hybrid", 0.01)
    assert chatter > 500 and hybrid <= 1
    assert chatter > 10 * max(hybrid, 1)
