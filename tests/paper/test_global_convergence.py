"""Global convergence (Theorem 1) from a seeded set of hard initial conditions.

Each flight is 60 s of the Section V reference at the default rates, with the state and the
command through the wire's float32 as in the pair, flown by the batch kernels (the same math
as :func:`runtime.sim.simulate`, checked bit for bit below). Theorem 1 promises
``omega -> omega0`` as well as ``p -> pd``; both are required at the end. 60 s, not 30: the
rotation about the thrust axis decays with a time constant of about ``2 Gamma / k = 20 s``
(docs/paper.md, "What to expect of a flight"), so a start with a large yaw error needs that
long to bring ``|omega - omega0|`` under 0.01 rad/s. Measured (compensation on): the largest
final ``|omega - omega0|`` of these 69 starts 0.0028 rad/s, ``|p - pd|`` 2.8e-5 m.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from base import quat
from hytrack.batch import fly_batch, initial_state
from plant.dynamics import pack
from runtime.config import RunConfig, build, load
from runtime.sim import simulate

DURATION_S = 60.0


def hard_starts(config: RunConfig, n_random: int = 60) -> tuple[np.ndarray, np.ndarray, list]:
    """Named hard cases plus seeded random ones: (x0s, h0s, labels)."""
    base = initial_state(config)
    pd0 = np.array(config.reference.at(0.0)[0])
    q0 = np.array(quat.negate(config.initial.q_wb))  # the scenario starts at -q0
    rows, hs, labels = [], [], []

    def add(label: str, p=None, v=None, q=None, w=None, h=1.0) -> None:
        x = base.copy()
        if p is not None:
            x[0:3] = pd0 + np.asarray(p)
        if v is not None:
            x[3:6] = v
        if q is not None:
            x[6:10] = np.asarray(q) / np.linalg.norm(q)
        if w is not None:
            x[10:13] = w
        rows.append(x)
        hs.append(h)
        labels.append(label)

    add("section V (q = -q0)")
    add("q = +q0, h = -1", q=q0, h=-1.0)
    add("upside down", q=(0.0, 1.0, 0.0, 0.0))
    add("upside down, h = -1", q=(0.0, 0.0, 1.0, 0.0), h=-1.0)
    add("spinning 5 rad/s", w=(5.0, -5.0, 5.0))
    add("spinning about thrust axis 8 rad/s", w=(0.0, 0.0, 8.0))
    add("5 m off", p=(5.0, -5.0, 5.0))
    add("5 m below, falling 3 m/s", p=(0.0, 0.0, -5.0), v=(0.0, 0.0, -3.0))
    add(
        "everything",
        p=(-4.0, 3.0, -2.0),
        v=(2.0, -2.0, 2.0),
        q=(0.1, 0.2, 0.9, -0.3),
        w=(-4.0, 6.0, -3.0),
        h=-1.0,
    )
    rng = np.random.default_rng(20261214)
    for i in range(n_random):
        q = rng.normal(size=4)
        add(
            f"random {i}",
            p=rng.uniform(-5, 5, 3),
            v=rng.uniform(-3, 3, 3),
            q=q,
            w=rng.uniform(-6, 6, 3),
            h=float(rng.choice([-1.0, 1.0])),
        )
    return np.array(rows), np.array(hs), labels


@pytest.mark.parametrize("rule", ["paper", "measured"])
def test_converges_from_every_start(rule: str) -> None:
    config = build({"tracker": {"jump_rule": rule}}, duration_s=DURATION_S)
    x0s, h0s, labels = hard_starts(config)
    result = fly_batch(config, x0s, h0s, quantize_wire=True)
    failures = [
        (label, float(e), float(w), float(j))
        for label, e, w, j in zip(
            labels, result.position_error_m, result.omega_error_rad_s, result.jumps, strict=True
        )
        if not (e < 0.01 and w < 0.01)
    ]
    assert not failures, failures
    assert result.finite.all()
    # Jumps are finite and few: most starts jump at most twice. A tumbling start can set off
    # a burst in the first half second (measured: 16 under the paper rule for one start; the
    # measured rule bursts more often, as docs/paper.md, "The choice at a jump", warns).
    assert result.jumps.max() <= 20
    assert np.mean(result.jumps <= 2) >= (0.9 if rule == "paper" else 0.7)
    assert np.all(result.t_below_0_01_m_s < DURATION_S - 1.0)


@pytest.mark.parametrize("quantize_wire", [False, True])
@pytest.mark.parametrize("compensation", ["none", "predictive"])
def test_batch_flight_equals_in_process_simulation_bit_for_bit(
    compensation: str, quantize_wire: bool
) -> None:
    config = load(None, duration_s=5.0, compensation=compensation)
    result = fly_batch(
        config, initial_state(config)[None, :], np.array([1.0]), quantize_wire=quantize_wire
    )
    sim = simulate(config, quantize_wire=quantize_wire)
    s = sim.final_state
    assert s is not None
    assert np.array_equal(result.final_state[0], pack(s.p_w, s.v_w, s.q_wb, s.omega_b))
    assert result.jumps[0] == len(sim.jumps)


@pytest.mark.parametrize("quantize_wire", [False, True])
def test_the_fused_simulation_is_the_readable_one_bit_for_bit(
    quantize_wire: bool, tmp_path: Path
) -> None:
    """simulate() without a per-step callback flies the controller's fused step and logs its
    record; with one, the dataclasses of core.control: the same flight, the same log."""
    from logs.reader import read_log
    from logs.writer import TelemetryWriter

    config = load(None, duration_s=3.0)
    logs, finals = [], []
    for name, on_step in (("flat", None), ("readable", lambda *_: None)):
        path = tmp_path / f"{name}.mcap"
        with TelemetryWriter(path, metadata={}, config_toml=None) as writer:
            result = simulate(config, writer=writer, on_step=on_step, quantize_wire=quantize_wire)
        finals.append((result.final_state, result.final_memory, result.jumps))
        logs.append(read_log(path))
    assert finals[0] == finals[1]
    for topic in ("/vehicle/state", "/command", "/tracker"):
        assert logs[0].messages(topic) == logs[1].messages(topic), topic
