"""An external wrench on the vehicle (plant.disturbance): refused by name when out of range,
a seeded gust of the stated deviation, added to eq. (2) exactly, nothing changed when off, the
same in the simulation's two paths and the batch; and what it does to the tracker: a steady
offset under a constant force (no integral action), a bounded flight in gusts."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from base.errors import ConfigError
from hytrack.batch import fly_batch, initial_state
from plant.actuators import ActuatorModel, actuate, hover_rotors
from plant.disturbance import (
    NO_DISTURBANCE,
    DisturbanceParams,
    parse_disturbance,
    propagate_disturbed,
    wrench,
)
from plant.dynamics import derivative, derivative_wrench, pack
from plant.integrate import propagate, rk4_step, rk4_step_wrench
from plant.params import VehicleParams
from runtime.config import build
from runtime.sim import simulate

GUSTY = {
    "force_w_n": [0.2, -0.1, 0.05], "torque_b_nm": [0.0, 0.002, -0.001], "gust_force_n": 0.3,
    "gust_torque_nm": 0.004, "gust_period_s": 1.5, "seed": 11,
}  # fmt: skip
DT_S = 1e-3


def _random_state(rng: random.Random) -> tuple[float, ...]:
    q = [rng.gauss(0.0, 1.0) for _ in range(4)]
    n = math.sqrt(sum(c * c for c in q))
    return pack(
        tuple(rng.uniform(-3, 3) for _ in range(3)),  # type: ignore[arg-type]
        tuple(rng.uniform(-2, 2) for _ in range(3)),  # type: ignore[arg-type]
        tuple(c / n for c in q),  # type: ignore[arg-type]
        tuple(rng.uniform(-4, 4) for _ in range(3)),  # type: ignore[arg-type]
    )


BAD = [
    ({"force_w_n": [1.0, 2.0]}, "disturbance.force_w_n", r"3 finite numbers"),
    ({"force_w_n": [0.0, 2000.0, 0.0]}, "disturbance.force_w_n", r"\[-1000, 1000\] N"),
    ({"torque_b_nm": [0.0, 0.0, float("nan")]}, "disturbance.torque_b_nm", r"finite"),
    ({"torque_b_nm": [-101.0, 0.0, 0.0]}, "disturbance.torque_b_nm", r"\[-100, 100\] N m"),
    ({"gust_force_n": -0.1}, "disturbance.gust_force_n", r"\[0, 1000\] N"),
    ({"gust_torque_nm": "0.1"}, "disturbance.gust_torque_nm", r"\[0, 100\] N m"),
    ({"gust_period_s": 0.0}, "disturbance.gust_period_s", r"\(0, 3600\] s"),
    ({"seed": 1.5}, "disturbance.seed", "integer"),
    ({"seed": -1}, "disturbance.seed", r"\[0, 2\^53\)"),
    ({"gust": 1.0}, "disturbance.gust", "allowed keys"),
]


@pytest.mark.parametrize(("table", "parameter", "message"), BAD, ids=[b[1] for b in BAD])
def test_a_bad_disturbance_is_refused_by_name(table: dict, parameter: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message) as info:
        build({"disturbance": table})
    assert info.value.parameter == parameter


def test_the_command_line_spec_parses_vectors_and_refuses_what_it_cannot_read() -> None:
    spec = "force=0,0.5,0,torque=0,0,0.01,gust_force=0.3,gust_torque=0.005,period=2,seed=3"
    assert parse_disturbance(spec) == {
        "force_w_n": [0.0, 0.5, 0.0], "torque_b_nm": [0.0, 0.0, 0.01], "gust_force_n": 0.3,
        "gust_torque_nm": 0.005, "gust_period_s": 2.0, "seed": 3,
    }  # fmt: skip
    assert parse_disturbance("gust_force_n=1") == {"gust_force_n": 1.0}
    for bad in ("force=1,2", "0.3", "wind=1", "seed=x", "period=1,2", "seed=1,seed=2"):
        with pytest.raises(ConfigError, match="--disturbance"):
            parse_disturbance(bad)
    config = build({}, disturbance=parse_disturbance(spec))
    assert config.disturbance.force_w_n == (0.0, 0.5, 0.0) and config.disturbance.seed == 3


def test_off_by_default_and_written_to_the_resolved_config_only_when_on() -> None:
    assert build({}).disturbance.is_off and "disturbance" not in build({}).to_dict()
    assert DisturbanceParams().vector()[:8] == NO_DISTURBANCE[:8]
    on = build({"disturbance": GUSTY})
    assert not on.disturbance.is_off
    table = on.to_dict()["disturbance"]
    assert DisturbanceParams.from_dict(table) == on.disturbance
    assert build({"disturbance": table}).disturbance == on.disturbance  # it reloads the same


def test_the_gust_is_repeatable_zero_mean_and_of_the_stated_deviation() -> None:
    d = DisturbanceParams(gust_force_n=0.3, gust_torque_nm=0.004, gust_period_s=1.5, seed=11)
    v = d.vector()
    steps = range(0, 2_000_000, 7)  # 2000 s: over 1300 periods
    samples = np.array([[*f, *t] for f, t in (wrench(i, DT_S, v) for i in steps)])
    sigma = np.array([0.3, 0.3, 0.3, 0.004, 0.004, 0.004])
    assert np.all(np.abs(samples.mean(axis=0)) < 0.05 * sigma)
    assert np.allclose(samples.std(axis=0), sigma, rtol=0.05)
    corr = np.corrcoef(samples.T)
    assert np.all(np.abs(corr - np.eye(6)) < 0.5)  # the axes are not one signal
    assert wrench(12345, DT_S, v) == wrench(12345, DT_S, v)
    other = DisturbanceParams(gust_force_n=0.3, gust_period_s=1.5, seed=12).vector()
    assert wrench(12345, DT_S, v)[0] != wrench(12345, DT_S, other)[0]
    # a constant part adds to the gust, exactly
    shifted = DisturbanceParams(
        force_w_n=(1.0, 0.0, 0.0), gust_force_n=0.3, gust_torque_nm=0.004, gust_period_s=1.5,
        seed=11,
    ).vector()  # fmt: skip
    assert wrench(999, DT_S, shifted)[0][0] == 1.0 + wrench(999, DT_S, v)[0][0]


def test_the_gust_is_smooth_on_the_scale_of_its_period() -> None:
    v = DisturbanceParams(gust_force_n=1.0, gust_period_s=2.0, seed=4).vector()
    f = np.array([wrench(i, DT_S, v)[0][0] for i in range(20_000)])
    # |g'| <= sqrt(2/N) sum_j 2 pi nu_j < sqrt(2/4) 2 pi (0.75 + 1 + 1.25 + 1.5) / 2 = 10 / s
    assert np.max(np.abs(np.diff(f))) / DT_S < 10.0


def test_the_wrench_adds_exactly_f_over_m_and_j_inverse_tau_to_eq_2() -> None:
    rng = random.Random(20261214)
    model = VehicleParams(inertia_kg_m2=((0.03, 0.002, 0.0), (0.002, 0.028, 0.0),
                                         (0.0, 0.0, 0.055))).model()  # fmt: skip
    for _ in range(200):
        x = _random_state(rng)
        thrust = rng.uniform(0.0, 30.0)
        torque = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1))
        f = (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-5, 5))
        zero = (0.0, 0.0, 0.0)
        base = derivative(x, thrust, torque, model)
        pushed = derivative_wrench(x, thrust, torque, f, zero, model)
        assert pushed[0:3] == base[0:3] and pushed[6:13] == base[6:13]
        assert pushed[3:6] == tuple(base[3 + i] + f[i] / model.mass_kg for i in range(3))
        tau = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1))
        twisted = derivative_wrench(x, thrust, torque, zero, tau, model)
        alpha = tuple(sum(model.J_inv[i][j] * tau[j] for j in range(3)) for i in range(3))
        assert twisted[0:10] == base[0:10]
        assert twisted[10:13] == tuple(base[10 + i] + alpha[i] for i in range(3))
        # a zero wrench through the disturbed step is the undisturbed step
        assert rk4_step_wrench(x, thrust, torque, zero, zero, model, DT_S) == rk4_step(
            x, thrust, torque, model, DT_S
        )


def test_off_the_physics_is_the_undisturbed_one_bit_for_bit() -> None:
    rng = random.Random(5)
    for preset in (None, "iris"):
        params = VehicleParams.from_dict({} if preset is None else {"preset": preset})
        model, act = params.model(), ActuatorModel.from_params(params)
        for _ in range(20):
            x = _random_state(rng)
            T, M = rng.uniform(5, 25), (rng.uniform(-0.2, 0.2), 0.1, rng.uniform(-0.1, 0.1))
            args = (x, hover_rotors(params), T, M, model, act, DT_S, 4)
            assert actuate(*args, 40, NO_DISTURBANCE) == actuate(*args)
            assert propagate_disturbed(x, T, M, model, DT_S, 4, 40, NO_DISTURBANCE) == propagate(
                x, T, M, model, DT_S, 4
            )


def test_the_wrench_is_a_function_of_the_physics_step_index() -> None:
    """Four steps in one call or one at a time from their index: the same state, bit for bit
    (so a real-time vehicle, stepping one physics step a call, flies the lockstep one)."""
    params = VehicleParams.from_dict({"preset": "iris"})
    model, act = params.model(), ActuatorModel.from_params(params)
    d = DisturbanceParams.from_dict(GUSTY).vector()
    x0, rotors0 = _random_state(random.Random(3)), hover_rotors(params)
    whole = actuate(x0, rotors0, 15.0, (0.01, 0.0, 0.0), model, act, DT_S, 4, 100, d)
    x, rotors = x0, rotors0
    for i in range(4):
        x, rotors, _, _, _ = actuate(x, rotors, 15.0, (0.01, 0.0, 0.0), model, act, DT_S, 1,
                                     100 + i, d)  # fmt: skip
    assert (x, rotors) == whole[:2]
    assert actuate(x0, rotors0, 15.0, (0.01, 0.0, 0.0), model, act, DT_S, 4, 0, d)[0] != x


@pytest.mark.parametrize("preset", [None, "iris"])
def test_the_batch_and_both_simulation_paths_fly_the_disturbance_bit_for_bit(preset) -> None:
    table = {"disturbance": GUSTY, "noise": {"rate_rad_s": 0.01, "seed": 2}}
    if preset is not None:
        table |= {"vehicle": {"preset": preset}, "tracker": {"tuning": "envelope"}}
    config = build(table, duration_s=2)
    undisturbed = simulate(build({k: v for k, v in table.items() if k != "disturbance"},
                                 duration_s=2)).final_state  # fmt: skip
    for quantize in (False, True):
        fast = simulate(config, quantize_wire=quantize)
        slow = simulate(config, quantize_wire=quantize, on_step=lambda *_: None)
        assert fast.final_state == slow.final_state
        assert fast.final_state != undisturbed
        x0 = initial_state(config)[None, :]
        batch = fly_batch(config, x0, np.array([float(config.initial.h)]), quantize_wire=quantize)
        s = fast.final_state
        assert s is not None
        assert tuple(batch.final_state[0]) == (*s.p_w, *s.v_w, *s.q_wb, *s.omega_b)


def test_the_simulation_logs_the_wrench_it_applies(tmp_path) -> None:
    """``/sitl/disturbance`` at each sample: the wrench of the physics step that begins there,
    the same from both paths (and no message without a disturbance)."""
    from logs.reader import read_log
    from logs.writer import TelemetryWriter

    config = build({"disturbance": GUSTY}, duration_s=0.2)
    d, dt = config.disturbance.vector(), config.vehicle.physics_dt_s
    seen: list[dict] = []

    class Tap:
        def write(self, topic: str, t_ns: int, msg: dict) -> None:
            if topic == "/sitl/disturbance":
                seen.append(msg)

        def write_log(self, *args: object, **kwargs: object) -> None:
            pass

    simulate(config, writer=Tap(), on_step=lambda *_: None)  # type: ignore[arg-type]
    assert len(seen) == config.n_steps + 1 == 51
    for k, msg in enumerate(seen):
        f_w, tau_b = wrench(k * config.substeps, dt, d)
        assert msg == {"t_s": k / 250.0, "force_w_n": list(f_w), "torque_b_nm": list(tau_b)}
    for table, count in (({"disturbance": GUSTY}, 51), ({}, 0)):
        path = tmp_path / f"{count}.mcap"
        with TelemetryWriter(path, metadata={}, config_toml=None, validate=True) as w:
            simulate(build(table, duration_s=0.2), writer=w)
        topic = read_log(path).topics.get("/sitl/disturbance")
        assert (0 if topic is None else len(topic.messages)) == count
        if count:
            assert topic is not None and topic.messages == seen


AT_REST = {"scenario": "hover", "initial": {"p_offset": [0.0, 0.0, 0.0], "q": [1.0, 0.0, 0.0, 0.0],
                                            "omega": [0.0, 0.0, 0.0]}}  # fmt: skip


def _offset(force_w_n: tuple[float, float, float], duration_s: float = 20.0) -> np.ndarray:
    """``p - pd`` at the end of a hover from rest on the reference under a constant force,
    flown by the paper's law (no estimate of the force: ``tracker.estimator = "none"``)."""
    config = build({**AT_REST, "disturbance": {"force_w_n": list(force_w_n)}},
                   duration_s=duration_s, estimator="none")  # fmt: skip
    result = simulate(config)
    assert result.final_state is not None
    assert np.linalg.norm(result.final_state.v_w) < 1e-5  # settled: at rest
    return np.subtract(result.final_state.p_w, config.reference.at(duration_s)[0])


def test_a_constant_force_leaves_a_steady_offset_along_it() -> None:
    """The paper's law has no integral action: a constant horizontal force leaves a steady position
    error, horizontally along the force and proportional to it when small (measured: 0.0236 m
    for 0.36 N on the 1.5 kg vehicle, a tenth of ``|f| / (m kp)``; the tilt that holds it
    off also drops the vehicle by 3 mm)."""
    f = np.array([0.3, -0.2, 0.0])
    p0 = _offset(tuple(f))
    horizontal = p0[:2]
    assert 0.02 < np.linalg.norm(horizontal) < 0.03
    assert np.dot(horizontal, f[:2]) / (np.linalg.norm(horizontal) * np.linalg.norm(f)) > 0.9999
    assert np.linalg.norm(_offset(tuple(f), 30.0) - p0) < 1e-6  # steady, not a drift
    half = _offset(tuple(0.5 * f))
    assert np.linalg.norm(half[:2]) == pytest.approx(0.5 * np.linalg.norm(horizontal), rel=0.02)
    assert np.linalg.norm(_offset((0.0, 0.0, 0.0))) < 1e-9  # no force: on the reference


def test_a_gusty_flight_stays_bounded_near_the_reference() -> None:
    """Section V in gusts of 0.3 N and 0.005 N m (2 s): it converges as without them, then
    stays within centimetres (measured: 0.060 m over the last 5 s, against 1.2e-4 m calm)."""
    config = build({"disturbance": {"gust_force_n": 0.3, "gust_torque_nm": 0.005, "seed": 7}},
                   duration_s=30)  # fmt: skip
    calm = build({}, duration_s=30)
    x0, h0 = initial_state(config)[None, :], np.array([float(config.initial.h)])
    gusty, still = fly_batch(config, x0, h0), fly_batch(calm, x0, h0)
    assert not gusty.escaped[0] and gusty.finite[0]
    assert gusty.late_max_position_error_m[0] < 0.2
    assert gusty.late_max_position_error_m[0] > 10 * still.late_max_position_error_m[0]
