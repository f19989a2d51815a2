"""The state filter (tracker.state_filter, tracking/estimator.py): what it removes
of the measurement's noise, what it costs a noiseless flight, and the truth beside the
measurement in the log and the review."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from base.errors import ConfigError
from hytrack.batch import fly_batch, initial_state
from logs import schemas
from logs.reader import read_log
from logs.summary import summarize
from logs.writer import TelemetryWriter
from runtime.config import build
from runtime.sim import simulate
from tracking import estimator
from tracking.estimator import NO_ESTIMATE
from tracking.params import steady_kalman
from tracking.reference import evaluate as reference_at

NOISE = {"position_m": 0.01, "velocity_m_s": 0.02, "attitude_rad": 0.005, "rate_rad_s": 0.01}
"""The measurement noise the tests fly: a centimetre, 2 cm/s, 5 mrad, 0.01 rad/s."""


def test_the_configuration_fills_in_the_filter_from_the_noise() -> None:
    quiet = build({}).tracker
    noisy = build({"noise": NOISE}).tracker
    assert quiet.state_filter == "none" and quiet.gains.filter_noise == (0.0,) * 5
    assert noisy.state_filter == "kalman"
    assert (noisy.filter_position_m, noisy.filter_velocity_m_s) == (0.01, 0.02)
    assert (noisy.filter_attitude_rad, noisy.filter_rate_rad_s) == (0.005, 0.01)
    assert (
        build({"noise": NOISE, "tracker": {"state_filter": "none"}}).tracker.state_filter == "none"
    )
    iris = build({"noise": NOISE, "vehicle": {"preset": "iris"}}).tracker
    assert iris.state_filter == "none"  # the envelope tuning flies without it (docs/noise.md)
    with pytest.raises(ConfigError, match=r"tracker\.state_filter"):
        build({"tracker": {"state_filter": "kalman", "estimator": "none"}})
    with pytest.raises(ConfigError, match=r"tracker\.filter_position_m"):
        build({"tracker": {"state_filter": "kalman", "filter_position_m": -1.0}})


def _hover_filtered(filter_on: bool, steps: int = 4000) -> tuple[np.ndarray, np.ndarray]:
    """A vehicle at rest in hover, measured with :data:`NOISE`'s position and velocity noise:
    the estimator's position and velocity errors against the truth (0), per sample."""
    table = {"noise": NOISE} if filter_on else {}
    gains = build(table).tracker.gains
    dt, g = gains.period_s, gains.g
    hover = (gains.mass_kg * g, 0.0, 0.0, 0.0)
    rng = np.random.default_rng(5)
    est = estimator.with_wrench(NO_ESTIMATE, hover, hover)
    dp, dv = [], []
    for k in range(steps):
        p = tuple(rng.normal(0.0, NOISE["position_m"], 3))
        v = tuple(rng.normal(0.0, NOISE["velocity_m_s"], 3))
        est = estimator.update(est, k * dt, p, v, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), gains)
        est = estimator.with_wrench(est, hover, hover)
        dp.append(est.p_w)
        dv.append(est.v_w)
    return np.array(dp[steps // 2 :]), np.array(dv[steps // 2 :])


def test_the_filter_removes_most_of_the_position_and_velocity_noise() -> None:
    """Steady state over 8 s of hover: the filter's errors against the truth, a number each,
    near the Riccati equation's own figure (the smoothing of the corrections costs about a
    fifth: measured 1.03 mm and 2.3 mm/s against 0.87 and 1.9)."""
    dp, dv = _hover_filtered(True)
    assert dp.std() < 0.15 * NOISE["position_m"]
    assert dv.std() < 0.15 * NOISE["velocity_m_s"]
    tracker = build({"noise": NOISE}).tracker
    _, P = steady_kalman(
        tracker.gains.period_s, tracker.filter_process_accel_m_s2,
        tracker.filter_process_jerk_m_s3, NOISE["position_m"], NOISE["velocity_m_s"],
    )  # fmt: skip
    assert dp.std() < 1.35 * math.sqrt(P[0][0])
    assert dv.std() < 1.35 * math.sqrt(P[1][1])
    _, dv_observer = _hover_filtered(False)  # the observer alone filters the velocity less
    assert dv_observer.std() > 1.5 * dv.std()


@pytest.mark.parametrize("channel", ["translation", "rotation"])
def test_the_filters_gain_converges_to_the_steady_state_kalman_gain(channel: str) -> None:
    """The covariance the filter propagates from the measurement's (estimator.kalman_step)
    ends at the discrete algebraic Riccati equation's gain (params.steady_kalman)."""
    tracker = build({"noise": NOISE}).tracker
    gains = tracker.gains
    noise = gains.filter_noise if channel == "translation" else gains.filter_rotation_noise
    steady = tracker.filter_gain() if channel == "translation" else tracker.filter_rotation_gain()
    cov = estimator._measured_cov(noise)
    first, _ = estimator.kalman_step(cov, gains.period_s, noise)
    for _ in range(5000):
        gain, cov = estimator.kalman_step(cov, gains.period_s, noise)
    assert gain == pytest.approx(steady, rel=1e-9)
    assert first[0] > 20.0 * steady[0]  # it starts by believing the measurement


def _hover_one_channel(noise: dict, steps: int = 2500) -> tuple[np.ndarray, np.ndarray]:
    """A vehicle at rest in hover measured with ``noise`` alone (the filter's gains from it):
    the filtered position [m] and attitude (vector part of q_hat) per sample, the last
    half."""
    gains = build({"noise": noise}).tracker.gains
    dt, g = gains.period_s, gains.g
    hover = (gains.mass_kg * g, 0.0, 0.0, 0.0)
    rng = np.random.default_rng(9)
    s_p, s_q = noise.get("position_m", 0.0), noise.get("attitude_rad", 0.0)
    est = estimator.with_wrench(NO_ESTIMATE, hover, hover)
    ps, qs = [], []
    for k in range(steps):
        p = tuple(rng.normal(0.0, s_p, 3)) if s_p else (0.0, 0.0, 0.0)
        d = rng.normal(0.0, s_q, 3) if s_q else np.zeros(3)
        q = tuple(np.r_[1.0, 0.5 * d] / np.linalg.norm(np.r_[1.0, 0.5 * d]))
        est = estimator.update(est, k * dt, p, (0.0, 0.0, 0.0), q, (0.0, 0.0, 0.0), gains)
        est = estimator.with_wrench(est, hover, hover)
        ps.append(est.p_w)
        qs.append(est.q_wb[1:])
    return np.array(ps[steps // 2 :]), np.array(qs[steps // 2 :])


def test_a_channel_measured_exactly_does_not_keep_the_first_samples_error() -> None:
    """Position noise alone (velocity exact) or attitude noise alone (rate exact): a filter
    with fixed steady-state gains would all but ignore the noisy channel and keep the
    error of its first sample (measured: 9.5 mm, 4.7 mrad for 100 s); the covariance
    started at the measurement's averages every sample instead."""
    ps, _ = _hover_one_channel({"position_m": 0.01})
    assert np.abs(ps).max() < 0.1 * 0.01
    _, qs = _hover_one_channel({"attitude_rad": 0.005})
    assert 2.0 * np.abs(qs).max() < 0.1 * 0.005


def test_a_wrong_inertia_under_noise_does_not_cycle() -> None:
    """Section V, 40 s, :data:`NOISE`, the model's inertia 30 % light: with the rate fed to
    the law from the observer at the bandwidth of the noiseless case, the law cycled at
    6.8 rad/s and 5 N m, 35 cm off (measured); the Kalman filter's rate follows the model
    between samples and keeps it home."""
    config = build({"noise": NOISE}, duration_s=40.0, model_error={"inertia": (0.7, 0.7, 0.7)})
    seeds = np.arange(1.0, 3.0)
    x0 = np.repeat(initial_state(config)[None], len(seeds), axis=0)
    h0 = np.full(len(seeds), float(config.initial.h))
    r = fly_batch(config, x0, h0, quantize_wire=True, late_window_s=10.0, noise_seeds=seeds)
    assert r.late_max_position_error_m.max() < 0.03
    assert np.all(r.late_torque_rms_nm < 0.2)
    assert np.all(r.late_rate_rms_rad_s < 0.4)


def test_a_gust_under_noise_is_caught_and_does_not_shake_the_vehicle() -> None:
    """Section V, 40 s, :data:`NOISE`, a 0.3 N gust of 5 s period on each world axis: the
    filter's jerk, chosen for the noise, followed the gust about 60 degrees late and left
    0.21 m, shaking at 0.79 rad/s and 0.64 N m (measured on the filter without the
    innovation watch, more than the 0.14 m of the law without any estimate); raised while the
    averaged innovation says the prediction misses a push, it leaves 0.08 m and 0.32 rad/s
    (tracking.estimator, module notes). The same filter without the gust keeps its figures
    (test_under_noise_the_filter_keeps_the_vehicle_from_shaking)."""
    gusty = {"noise": NOISE, "disturbance": {"gust_force_n": 0.3, "gust_period_s": 5.0}}
    config = build(gusty, duration_s=40.0)
    seeds = np.arange(1.0, 3.0)
    x0 = np.repeat(initial_state(config)[None], len(seeds), axis=0)
    h0 = np.full(len(seeds), float(config.initial.h))
    r = fly_batch(config, x0, h0, quantize_wire=True, late_window_s=10.0, noise_seeds=seeds)
    assert r.late_max_position_error_m.max() < 0.1  # measured 0.079
    assert np.all(r.late_rate_rms_rad_s < 0.4)  # measured 0.32; noiseless without gust 0.25
    assert np.all(r.late_torque_rms_nm < 0.25)  # measured 0.17


def test_the_push_and_the_mass_share_a_correction_as_their_covariance_says() -> None:
    """``split_push_and_mass`` against the same algebra in numpy: the split ``d = P H^T (H P
    H^T)^-1 c`` makes the whole correction (``H d = c``), and the covariance after it is the
    Kalman update ``P - P H^T (H P H^T + r I)^-1 H P``; with ``h = 0`` the whole correction is
    the push's."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(4, 4))
    P0 = A @ A.T + 0.1 * np.eye(4)
    cov = tuple(float(P0[i, j]) for i in range(4) for j in range(i, 4))
    c, h = rng.normal(size=3), np.array([0.3, -0.2, 14.0])
    q_push, q_iota, r = 1e-3, 2e-4, 0.05
    push, iota, post = estimator.split_push_and_mass(cov, tuple(c), tuple(h), q_push, q_iota, r)
    P = P0 + np.diag([q_push, q_push, q_push, q_iota])
    H = np.hstack([np.eye(3), h[:, None]])
    d = P @ H.T @ np.linalg.solve(H @ P @ H.T, c)
    np.testing.assert_allclose([*push, iota], d, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(H @ d, c, rtol=1e-10, atol=1e-12)
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + r * np.eye(3))
    expected = P - K @ H @ P
    np.testing.assert_allclose(
        post, [expected[i, j] for i in range(4) for j in range(i, 4)], rtol=1e-9, atol=1e-12
    )
    push, iota, _ = estimator.split_push_and_mass(cov, tuple(c), (0.0, 0.0, 0.0), 0.0, 0.0, r)
    np.testing.assert_allclose(push, c, rtol=1e-12, atol=1e-12)


def _noisy_section_v(table: dict, seeds: int = 2, **build_options: object) -> object:
    """Section V, 40 s, :data:`NOISE` and ``table``: the batch's true late figures, one noise
    seed per flight."""
    config = build({"noise": NOISE, **table}, duration_s=40.0, **build_options)
    x0 = np.repeat(initial_state(config)[None], seeds, axis=0)
    h0 = np.full(seeds, float(config.initial.h))
    return fly_batch(
        config, x0, h0, quantize_wire=True, late_window_s=10.0,
        noise_seeds=np.arange(1.0, 1.0 + seeds),
    )  # fmt: skip


def test_a_vertical_push_under_noise_is_flown_as_a_push_not_as_a_lighter_vehicle() -> None:
    """1 N up on Section V under :data:`NOISE`: moved into the mass, as the observer does in
    hover, it was a wrong mass along the reference's centripetal acceleration, 28 mm late
    (measured before the push and the mass shared one covariance); split by what each can
    explain, the flight is the calm one's (tracking.estimator, module notes)."""
    calm = _noisy_section_v({})
    pushed = _noisy_section_v({"disturbance": {"force_w_n": [0.0, 0.0, 1.0]}})
    assert pushed.late_max_position_error_m.max() < 0.008  # measured 6.0 mm, calm 6.0
    assert pushed.late_max_position_error_m.max() < 1.2 * calm.late_max_position_error_m.max()
    assert np.all(pushed.late_torque_rms_nm < 0.05)


@pytest.mark.parametrize("factor", [0.7, 1.3])
def test_a_wrong_mass_under_noise_is_learned(factor: float) -> None:
    """The model's mass 30 % off under :data:`NOISE`: the estimated mass reaches the vehicle's
    (1.5 kg) and the flight is the calm one's."""
    config = build({"noise": NOISE}, duration_s=30.0, model_error={"mass": factor})
    result = simulate(config)
    assert result.final_memory is not None and result.final_memory.estimate is not None
    assert abs(result.final_memory.estimate.mass_kg - 1.5) < 0.01  # measured 1.4997, 1.4998
    flown = _noisy_section_v({}, model_error={"mass": factor})
    assert flown.late_max_position_error_m.max() < 0.008  # measured 6.1 mm


def test_the_smoothing_keeps_the_corrections_out_of_the_laws_tilt_mode(tmp_path: Path) -> None:
    """Section V, 40 s, :data:`NOISE`: the law's closed loop rings at 4.8 Hz on roll and
    pitch; without the low-pass on the filter's corrections that band holds most of the
    torque's power (from the logged command, 20-40 s), with it the torque is under half."""
    from scipy.signal import welch

    def late_torque(smoothing: float) -> np.ndarray:
        table = {"noise": NOISE, "tracker": {"filter_smoothing_rad_s": smoothing}}
        config = build(table, duration_s=40.0)
        path = tmp_path / f"smoothing-{smoothing:g}.mcap"
        with TelemetryWriter(path, metadata={}, config_toml=None) as writer:
            simulate(config, writer=writer)
        command = read_log(path).topics[schemas.COMMAND]
        torque = np.array([m["torque_b_nm"] for m in command.messages])
        return torque[np.asarray(command.log_time_ns) >= 20e9]

    plain, smooth = late_torque(0.0), late_torque(5.0)
    f, power = welch(plain - plain.mean(0), fs=250.0, nperseg=1024, axis=0)
    band = np.abs(f - 4.8) < 1.5
    assert power[band, :2].sum() > 0.8 * power[:, :2].sum()

    def rms(torque: np.ndarray) -> float:
        return math.sqrt(float(np.mean(np.sum(torque**2, axis=1))))

    assert rms(smooth) < 0.45 * rms(plain)


def _section_v(table: dict, seconds: float = 20.0) -> dict:
    config = build(table, duration_s=seconds)
    r = fly_batch(config, initial_state(config)[None], np.array([float(config.initial.h)]),
                  quantize_wire=True, late_window_s=5.0)  # fmt: skip
    return {
        "late_p": r.late_max_position_error_m[0],
        "t_0_1": r.t_below_0_1_m_s[0],
        "t_0_01": r.t_below_0_01_m_s[0],
        "torque_rms": r.late_torque_rms_nm[0],
        "rate_rms": r.late_rate_rms_rad_s[0],
    }


def test_a_noiseless_flight_with_the_filter_is_within_10_percent_of_the_flight_without() -> None:
    plain = _section_v({})
    filtered = _section_v(
        {"tracker": {"state_filter": "kalman", "filter_position_m": 0.01,
                     "filter_velocity_m_s": 0.02, "filter_attitude_rad": 0.005}}
    )  # fmt: skip
    for key in ("t_0_1", "t_0_01", "rate_rms"):
        assert filtered[key] == pytest.approx(plain[key], rel=0.1), key
    assert filtered["late_p"] < 1e-3 and filtered["torque_rms"] < 1.1 * plain["torque_rms"]


def test_attitude_noise_alone_is_filtered_without_smoothing_the_exact_channels() -> None:
    """The sweep's noise (attitude only): position and velocity are measured exactly, the
    filter follows them at once (the low-pass would only lag them: measured 0.012 N m of
    torque against 0.0092 without it), and once the attitude's gain has settled (it falls as
    the samples add up: 0.035 N m over 15-20 s, 0.18 in the previous release) the flight
    costs what the noiseless one does."""
    tracker = build({"noise": {"attitude_rad": 0.01}}).tracker
    assert tracker.state_filter == "kalman" and tracker.gains.filter_smoothing_rad_s == 0.0
    assert build({"noise": NOISE}).tracker.gains.filter_smoothing_rad_s == 5.0
    plain = _section_v({}, 40.0)
    noisy = _section_v({"noise": {"attitude_rad": 0.01}}, 40.0)
    assert noisy["torque_rms"] < 1.1 * plain["torque_rms"]
    assert noisy["late_p"] < 1e-3


def test_under_noise_the_filter_keeps_the_vehicle_from_shaking() -> None:
    """Section V, 40 s, the default settings with :data:`NOISE`, judged on the truth over the
    last 10 s: the measured figures of docs/noise.md, with room for other seeds."""
    noiseless = _section_v({}, 40.0)
    noisy = build({"noise": NOISE}, duration_s=40.0)
    seeds = np.arange(1.0, 5.0)
    x0 = np.repeat(initial_state(noisy)[None], len(seeds), axis=0)
    h0 = np.full(len(seeds), float(noisy.initial.h))
    r = fly_batch(noisy, x0, h0, quantize_wire=True, late_window_s=10.0, noise_seeds=seeds)
    assert r.late_max_position_error_m.max() < 0.0065  # measured 6.0 mm
    assert np.all(r.late_rate_rms_rad_s < 1.2 * noiseless["rate_rms"])  # measured 1.01 x
    assert np.all(r.late_torque_rms_nm < 0.05)  # measured 0.044
    unfiltered = build({"noise": NOISE, "tracker": {"state_filter": "none"}}, duration_s=40.0)
    raw = fly_batch(unfiltered, x0, h0, quantize_wire=True, late_window_s=10.0, noise_seeds=seeds)
    assert np.all(raw.late_torque_rms_nm > 10.0 * r.late_torque_rms_nm)


def test_the_review_gives_the_true_errors_of_the_ground_truth_topic(tmp_path: Path) -> None:
    config = build({"noise": NOISE}, duration_s=6.0)
    path = tmp_path / "run.mcap"
    with TelemetryWriter(path, metadata={}, config_toml=None) as writer:
        simulate(config, writer=writer)
    log = read_log(path)
    truth, ref = log.topics[schemas.GROUND_TRUTH], log.topics[schemas.REFERENCE]
    assert len(truth) == config.n_steps + 1  # the true state of every step
    assert truth.log_time_ns.tolist() == ref.log_time_ns.tolist()
    p = np.array([m["p_w_m"] for m in truth.messages])
    pd = np.array([m["p_w_m"] for m in ref.messages])
    by_hand = np.linalg.norm(p - pd, axis=1)
    t = np.asarray(truth.log_time_ns) * 1e-9
    summary = summarize(log)
    true = summary["truth"]["position_error_m"]
    assert true["max"] == pytest.approx(by_hand.max(), rel=1e-12)
    assert true["final"] == pytest.approx(by_hand[-1], rel=1e-12)
    late = t >= t[-1] - 5.0
    assert true["late_max"] == pytest.approx(by_hand[late].max(), rel=1e-12)
    measured = summary["position_error_m"]
    assert measured["final"] != true["final"]  # the noisy one is another number
    kind, coeffs = config.reference.kind, config.reference.coeffs()
    assert pd[-1].tolist() == pytest.approx(list(reference_at(kind, coeffs, t[-1])[0]))
    torque = np.array([m["torque_b_nm"] for m in log.topics[schemas.COMMAND].messages])
    rms = math.sqrt(float(np.mean(np.sum(torque[late] ** 2, axis=1))))
    assert summary["truth"]["torque_rms_nm"] == pytest.approx(rms, rel=1e-9)


def test_the_ab_table_compares_the_true_errors_and_what_the_noise_costs(tmp_path: Path) -> None:
    from logs.compare import compare

    summaries = []
    for name, table in (("quiet", {}), ("noisy", {"noise": NOISE})):
        path = tmp_path / f"{name}.mcap"
        with TelemetryWriter(path, metadata={}, config_toml=None) as writer:
            simulate(build(table, duration_s=2.0), writer=writer)
        summaries.append(summarize(read_log(path)))
    quiet, noisy = summaries
    rows = {r["name"]: r for r in compare(noisy, noisy, "a", "b")["quantities"]}
    truth = noisy["truth"]
    assert rows["true |p - pd| final"]["a"] == truth["position_error_m"]["final"]
    assert rows["torque rms, last 5 s"]["a"] == truth["torque_rms_nm"] > 0.0
    assert rows["true rate rms, last 5 s"]["diff"] == 0.0
    # a log without the ground truth (hytrack sim without noise) has no true rows, and the
    # torque it commanded is still compared
    plain = {r["name"] for r in compare(quiet, quiet, "a", "b")["quantities"]}
    assert "true |p - pd| final" not in plain and "torque rms, last 5 s" in plain
