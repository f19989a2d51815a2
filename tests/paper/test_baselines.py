"""The paper's case for hysteresis, on our loop: the baselines of ``tracker.kind``.

Casau et al. argue (Section I, Section IV) that continuous quaternion feedback *unwinds* and
that a hysteresis-free switch is not robust to measurement noise. The baselines fly the same
backstepping (eqs. (6)-(12), (14)) and differ only in how ``h`` moves
(:func:`tracking.hybrid.next_h`). From the Section V start ``q(0) = -q0(0)`` (the same
attitude as the reference, the other point of the double cover) with ``h(0) = +1``:

* hybrid: jumps at ``t = 0`` and tracks ``q1 -> -1``: it ends 3.6 deg from where the error
  quaternion started;
* continuous: never jumps and drives ``q1`` to ``+1``: a full turn (358.8 deg) to reach the
  attitude it already had, losing 0.68 m of height instead of 0.12 m;
* discontinuous: switches to ``h = sign(eta1) = -1`` at once and then flies as the hybrid law
  does (without noise; the chatter it is known for needs measurement noise near ``eta1 = 0``).
"""

from __future__ import annotations

import math

import pytest

from base import quat
from base.loop import MeasuredState
from hytrack.cli import CONTROLLER_CHOICES
from runtime.config import build
from runtime.sim import simulate
from tracking.core import Diagnostics
from tracking.gains import (
    CONTROLLER_CONTINUOUS,
    CONTROLLER_DISCONTINUOUS,
    CONTROLLER_HYBRID,
)
from tracking.hybrid import next_h
from tracking.params import CONTROLLERS


class Turn:
    """The error quaternion's rotation from its start, ``2 acos(eta)`` of ``q1(t) ⊗ q1(0)^-1``
    in [0, 360] deg (360: the other point of the double cover), and the height lost."""

    def __init__(self) -> None:
        self.start: tuple[float, ...] | None = None
        self.final_deg = 0.0
        self.height_loss_m = 0.0
        self.h: list[int] = []
        self.eta1: list[float] = []
        self.jumps = 0

    def __call__(self, k: int, t_s: float, d: Diagnostics) -> None:
        if self.start is None:
            self.start = d.q1
        eta = quat.multiply(d.q1, quat.inverse(self.start))[0]
        self.final_deg = math.degrees(2.0 * math.acos(max(-1.0, min(1.0, eta))))
        self.height_loss_m = max(self.height_loss_m, -d.p0_w[2])
        self.h.append(d.h)
        self.eta1.append(d.q1[0])
        self.jumps += d.jumped


@pytest.fixture(scope="module")
def flights() -> dict[str, Turn]:
    out = {}
    for kind in CONTROLLERS:
        turn = Turn()
        simulate(build({"tracker": {"kind": kind}}, duration_s=20.0), on_step=turn)
        out[kind] = turn
    return out


def test_the_continuous_law_unwinds_where_the_hybrid_does_not(flights: dict[str, Turn]) -> None:
    assert flights["continuous"].final_deg > 300.0
    assert flights["hybrid"].final_deg < 10.0
    assert flights["continuous"].height_loss_m > 3.0 * flights["hybrid"].height_loss_m


def test_continuous_never_jumps_and_discontinuous_follows_the_sign(
    flights: dict[str, Turn],
) -> None:
    assert flights["continuous"].jumps == 0 and set(flights["continuous"].h) == {1}
    d = flights["discontinuous"]
    assert all(h == (1 if eta >= 0.0 else -1) for h, eta in zip(d.h, d.eta1, strict=True))
    assert flights["hybrid"].jumps == 1  # Section V: once, at t = 0


def test_one_step_of_each_rule_by_hand() -> None:
    # h = +1 with eta1 = -0.9: the hybrid jumps only when its logic says so
    assert next_h(CONTROLLER_HYBRID, 1.0, -0.9, True) == (-1.0, True)
    assert next_h(CONTROLLER_HYBRID, 1.0, -0.9, False) == (1.0, False)
    assert next_h(CONTROLLER_CONTINUOUS, 1.0, -0.9, True) == (1.0, False)
    assert next_h(CONTROLLER_DISCONTINUOUS, 1.0, -0.9, False) == (-1.0, True)
    assert next_h(CONTROLLER_DISCONTINUOUS, -1.0, 0.0, False) == (1.0, True)  # sign(0) = +1
    assert next_h(CONTROLLER_DISCONTINUOUS, 1.0, 0.3, True) == (1.0, False)


def test_the_command_line_names_the_configs_controllers() -> None:
    assert set(CONTROLLER_CHOICES) == set(CONTROLLERS)
    assert build({}, controller="continuous").tracker.kind == "continuous"
    assert build({}).tracker == build({}, controller="hybrid").tracker


def test_an_unknown_controller_is_refused_by_name() -> None:
    from base.errors import ConfigError

    with pytest.raises(ConfigError, match=r"tracker\.kind"):
        build({"tracker": {"kind": "pid"}})


def test_one_geometric_step_by_hand() -> None:
    """At hover on a constant reference: ``f = m g``, ``Rd = I``. Rolled by ``theta`` about
    ``e1`` (at rest, on the reference): ``f = m g cos(theta)``, ``Rd = I``, ``e_R = (sin theta,
    0, 0)``; the tilted thrust accelerates the vehicle, ``p'' = (0, -g c s, -g s^2)``, so
    ``A' = -k_v p''`` turns ``d3`` at ``(0, k_v c s / m, 0)`` and ``omega_d = (-a, 0, 0)``,
    ``a = k_v c s / m``: ``M = (-k_R s - k_W a, 0, 0)``."""
    from tracking import geometric

    gains = build({"scenario": "hover"}).tracker.gains
    pd, zero = (0.0, 0.0, 1.0), (0.0, 0.0, 0.0)
    ref = (pd, zero, zero, zero, zero)
    level = geometric.control(MeasuredState(pd, zero, quat.IDENTITY, zero), ref, gains, zero, zero)
    assert level.thrust_n == pytest.approx(gains.mass_kg * gains.g, rel=1e-15)
    assert level.torque_b_nm == (0.0, 0.0, 0.0) and level.q_d == pytest.approx(quat.IDENTITY)
    theta = 0.3
    rolled = quat.from_axis_angle((1.0, 0.0, 0.0), theta)
    out = geometric.control(MeasuredState(pd, zero, rolled, zero), ref, gains, zero, zero)
    assert out.thrust_n == pytest.approx(gains.mass_kg * gains.g * math.cos(theta), rel=1e-12)
    assert out.q_d == pytest.approx(quat.IDENTITY, abs=1e-12)  # Rd: the desired force is up
    c, s = math.cos(theta), math.sin(theta)
    a = gains.geometric_kv * c * s / gains.mass_kg
    expected = (-gains.geometric_kR * s - gains.geometric_kW * a, 0.0, 0.0)
    assert out.torque_b_nm == pytest.approx(expected, abs=1e-12)


def test_the_geometric_controller_tracks_the_ellipse_from_a_small_error() -> None:
    config = build(
        {"tracker": {"kind": "geometric"}, "initial": {"p_offset": [0.1, 0.0, 0.1], "q": "q0"}},
        duration_s=10.0,
    )
    late: list[float] = []
    simulate(config, on_step=lambda k, t, d: late.append(d.position_error_m) if t >= 5.0 else None)
    assert max(late) < 5e-3  # the ellipse tracked to millimetres (omega_d' not fed forward)


def test_the_geometric_controller_rights_itself_from_150_degrees_of_roll() -> None:
    """Past 90 deg of tilt Lee et al.'s ``f = A . r3`` is negative; ``omega_d`` computed with
    that thrust (which rotors cannot make) led the vehicle on to upside down and it fell.
    With the acceleration of the thrust the vehicle makes it rights itself and hovers."""
    late: list[float] = []
    for angle_deg in (150.0, 170.0):
        q = quat.from_axis_angle((1.0, 0.0, 0.0), math.radians(angle_deg))
        config = build(
            {
                "scenario": "hover",
                "tracker": {"kind": "geometric"},
                "initial": {
                    "q": list(q),
                    "p_offset": [0, 0, 0],
                    "v": [0, 0, 0],
                    "omega": [0, 0, 0],
                },
            },
            duration_s=5.0,
        )
        simulate(
            config, on_step=lambda k, t, d: late.append(d.position_error_m) if t >= 4.0 else None
        )
        assert max(late) < 0.05, angle_deg
        late.clear()


def test_with_torque_limits_noise_makes_the_switch_chatter_upside_down() -> None:
    """docs/baselines.md's A/B: from rest upside down (``eta1 = 0``) on a quad-X with Iris torque
    limits, 0.02 rad of attitude noise makes the sign rule switch many times while the vehicle
    turns over; the hysteresis holds ``h``; the chattering flight loses more height."""
    from pathlib import Path

    from runtime.config import load

    example = Path(__file__).resolve().parents[2] / "docs" / "examples" / "upside-down.toml"
    flights = {}
    for kind in ("hybrid", "discontinuous"):
        config = load(
            example,
            vehicle_preset="iris",
            tuning="envelope",
            controller=kind,
            noise={"attitude_rad": 0.02, "seed": 2},
            duration_s=4.0,
        )
        turn = Turn()
        simulate(config, on_step=turn)
        flights[kind] = turn
    assert flights["hybrid"].jumps == 0
    assert flights["discontinuous"].jumps > 10
    assert flights["discontinuous"].height_loss_m > flights["hybrid"].height_loss_m + 1.0
