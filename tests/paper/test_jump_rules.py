"""The promise of each jump rule (:mod:`tracking.hybrid`), checked at every jump."""

from __future__ import annotations

import pytest

from runtime.config import build, load
from runtime.sim import simulate
from tracking.core import Diagnostics

STARTS = [
    {"q": "-q0"},
    {"q": [0.0, 1.0, 0.0, 0.0], "omega": [3.0, -4.0, 2.0]},
    {"q": [0.2, 0.1, -0.9, 0.3741657386773941], "h": -1, "p_offset": [3.0, -2.0, -1.0]},
    {"q": [0.0, 0.0, 0.0, 1.0], "omega": [0.0, 0.0, 6.0], "v": [2.0, 0.0, -2.0]},
]


def jumps_of(rule: str, initial: dict, K: float = 5.0) -> list[Diagnostics]:
    config = build({"tracker": {"jump_rule": rule, "K": K}, "initial": initial}, duration_s=6.0)
    seen: list[Diagnostics] = []
    simulate(config, on_step=lambda k, t, d: seen.append(d) if d.jumped else None)
    return seen


@pytest.mark.parametrize("initial", STARTS)
def test_paper_rule_flips_the_sign_of_h_eta1_across_the_hysteresis(initial: dict) -> None:
    config = load(None)
    threshold = config.tracker.delta / (4 * config.tracker.k)
    jumps = jumps_of("paper", initial)
    for d in jumps:
        eta1 = d.q1[0]
        assert d.h_before * eta1 <= -threshold
        assert d.h * eta1 >= threshold
        assert d.jump_gap == pytest.approx(-4 * config.tracker.k * d.h_before * eta1)
        assert (
            d.V0 + 2 * config.tracker.k * (1 - d.h_before * eta1)
        ) - config.tracker.delta >= d.V1


@pytest.mark.parametrize("initial", STARTS)
@pytest.mark.parametrize("K", [1.0, 5.0])
def test_measured_rule_lowers_V2_by_delta_at_every_jump(initial: dict, K: float) -> None:
    delta = load(None).tracker.delta
    jumps = jumps_of("measured", initial, K)
    for d in jumps:
        assert d.V2_before - delta * (1 - 1e-12) >= d.V2
        assert d.jump_gap >= delta


def test_no_jump_at_a_start_inside_the_flow_set() -> None:
    """At ``q = +q0`` with ``h = 1`` the start is in C (13c): the first step does not jump."""
    for rule in ("paper", "measured"):
        config = build(
            {"tracker": {"jump_rule": rule}, "initial": {"q": "q0", "h": 1}}, duration_s=0.004
        )
        first: list[Diagnostics] = []
        simulate(config, on_step=lambda k, t, d, seen=first: seen.append(d) if k == 0 else None)
        assert not first[0].jumped and first[0].jump_gap < config.tracker.delta


def test_jump_counts_stay_small() -> None:
    counts = [len(jumps_of(rule, s)) for rule in ("paper", "measured") for s in STARTS]
    assert max(counts) <= 20
    assert sum(counts) >= len(STARTS)  # the set exercises the jump logic
