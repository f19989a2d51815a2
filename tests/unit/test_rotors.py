"""The quad-X mixer and motors (plant.rotors): inverse, saturation priorities, lag."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from plant.rotors import QuadX, allocate, lag, mix, wrench

IRIS = QuadX(arm_m=0.25, max_rotor_thrust_n=7.5, yaw_coeff_m=0.016, motor_time_constant_s=0.03)
D = 0.25 / math.sqrt(2.0)


def test_the_allocation_is_the_inverse_of_the_wrench() -> None:
    rng = random.Random(1)
    for _ in range(200):
        T = rng.uniform(0, 30)
        M = (rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-0.3, 0.3))
        T2, M2 = wrench(allocate(T, M, IRIS), IRIS)
        assert pytest.approx(T, abs=1e-12) == T2
        np.testing.assert_allclose(M2, M, rtol=0, atol=1e-12)


def test_hand_computed_allocation() -> None:
    """A pure roll torque: rotors 2, 3 (left) up, 1, 4 (right) down by M_x / (4 d)."""
    f = allocate(12.0, (0.4, 0.0, 0.0), IRIS)
    dx = 0.4 / (4 * D)
    np.testing.assert_allclose(f, (3 - dx, 3 + dx, 3 + dx, 3 - dx), rtol=0, atol=1e-15)
    f = allocate(12.0, (0.0, 0.0, 0.064), IRIS)  # yaw: pair 1, 2 up by M_z / (4 c) = 1 N
    np.testing.assert_allclose(f, (4.0, 4.0, 2.0, 2.0), rtol=0, atol=1e-12)


def test_inside_the_envelope_the_mixer_is_exact() -> None:
    f, flags = mix(15.0, (0.5, -0.3, 0.05), IRIS)
    T, M = wrench(f, IRIS)
    assert pytest.approx(15.0) == T and np.allclose(M, (0.5, -0.3, 0.05), atol=1e-12)
    assert flags == ((False,) * 4, False, False, False)


def test_yaw_gives_way_first_keeping_thrust_and_roll_pitch() -> None:
    """Hover thrust, a small roll, a yaw beyond reach: T and M_x exact, M_z what fits."""
    T0, Mx = 14.715, 0.3
    f, flags = mix(T0, (Mx, 0.0, 2.0), IRIS)
    T, M = wrench(f, IRIS)
    assert pytest.approx(T0, abs=1e-12) == T and M[0] == pytest.approx(Mx, abs=1e-12)
    assert M[1] == pytest.approx(0.0, abs=1e-12)
    # the most yaw that fits: the pair 1, 2 at full thrust or the pair 3, 4 at zero
    base = allocate(T0, (Mx, 0.0, 0.0), IRIS)
    mu = min((7.5 - base[0]), base[2], base[3], 7.5 - base[1]) * 4 * 0.016 / 2.0
    assert M[2] == pytest.approx(2.0 * mu, rel=1e-12)
    assert flags.yaw_reduced and not flags.thrust_moved and not flags.roll_pitch_reduced
    assert flags.rotor_saturated == (True, True, True, True)


def test_thrust_gives_way_to_roll_and_pitch() -> None:
    """A roll torque that needs 2 x 3 N of spread at 28 N: the thrust comes down to fit."""
    Mx = 6.0 * D  # rotors 2, 3 at +1.5 N, 1, 4 at -1.5 N from the mean
    f, flags = mix(28.0, (Mx, 0.0, 0.0), IRIS)
    T, M = wrench(f, IRIS)
    assert M[0] == pytest.approx(Mx, abs=1e-12)
    assert pytest.approx(4 * (7.5 - 1.5), abs=1e-12) == T
    assert flags.thrust_moved and not flags.roll_pitch_reduced and not flags.yaw_reduced


def test_roll_pitch_beyond_any_thrust_is_scaled_with_its_direction_kept() -> None:
    Mx, My = 3.0, 2.0
    f, flags = mix(10.0, (Mx, My, 0.0), IRIS)
    T, M = wrench(f, IRIS)
    assert M[0] / M[1] == pytest.approx(Mx / My, rel=1e-12)
    assert max(f) - min(f) == pytest.approx(7.5, abs=1e-12)  # the whole range used
    assert min(f) >= 0.0 and max(f) <= 7.5
    assert flags.roll_pitch_reduced and flags.thrust_moved
    assert pytest.approx(4 * 7.5 / 2, abs=1e-12) == T  # the only thrust that fits


def test_rotors_only_push_and_never_exceed_their_maximum() -> None:
    rng = random.Random(2)
    for _ in range(500):
        T = rng.uniform(-10, 50)
        M = tuple(rng.uniform(-10, 10) for _ in range(3))
        f, _ = mix(T, M, IRIS)  # type: ignore[arg-type]
        assert all(0.0 <= x <= 7.5 for x in f), (T, M, f)


def test_motor_lag_is_the_closed_form_step_response() -> None:
    """From rest to a step command: f(t) = f_cmd (1 - e^{-t/tau}), the mean as its integral."""
    f, cmd, tau, dt = (0.0,) * 4, (4.0, 2.0, 0.0, 7.5), 0.03, 0.001
    t = 0.0
    for _ in range(50):
        f_next, mean = lag(f, cmd, tau, dt)
        exact = [c * (1 - math.exp(-(t + dt) / tau)) for c in cmd]
        np.testing.assert_allclose(f_next, exact, rtol=1e-12, atol=1e-12)
        integral = [c * (dt - tau * (math.exp(-t / tau) - math.exp(-(t + dt) / tau))) for c in cmd]
        np.testing.assert_allclose(mean, [x / dt for x in integral], rtol=1e-9, atol=1e-12)
        f, t = f_next, t + dt
    assert lag(f, cmd, 0.0, dt) == (cmd, cmd)  # ideal motors


def test_a_quadx_flight_logs_its_rotors_and_review_counts_the_saturations(tmp_path) -> None:
    """/sitl/rotors each period; the paper's gains saturate the iris from the Section V start,
    the envelope tuning does not (benchmarks/bench_envelope.py)."""
    from logs.review import summarize_file
    from logs.writer import TelemetryWriter
    from runtime.config import build
    from runtime.sim import simulate

    shares = {}
    for name, tracker in (("paper", {"tuning": "paper"}), ("envelope", ENVELOPE)):
        config = build({"vehicle": {"preset": "iris"}, "tracker": tracker}, duration_s=2.0)
        path = tmp_path / f"{name}.mcap"
        with TelemetryWriter(path, metadata={}, config_toml=None) as writer:
            simulate(config, writer=writer)
        s = summarize_file(path)
        assert s["messages"]["/sitl/rotors"] == config.n_steps
        shares[name] = s["rotors"]
    assert min(shares["paper"]["saturated_share"]) > 0.3
    assert shares["paper"]["yaw_reduced_share"] > 0.3
    assert max(shares["envelope"]["saturated_share"]) == 0.0


ENVELOPE = {"tuning": "envelope"}
