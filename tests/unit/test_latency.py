"""The real-time latency estimate from TIMESYNC (link.latency)."""

from __future__ import annotations

import random

import pytest

from link.latency import MAX_ROUND_TRIP_S, LatencyEstimator, on_grid

THETA = 123.456
"""The vehicle's clock minus ours in these tests [s]."""


def exchange(est: LatencyEstimator, at: float, up: float, down: float) -> None:
    """A request sent at ``at`` (ours) reaching the vehicle after ``up``, answered at once,
    back after ``down``."""
    est.on_answer(at, at + up + THETA, at + up + down)


def test_latency_is_the_round_trip_whatever_the_asymmetry() -> None:
    """State path ``u`` in, command path ``w`` out: the estimate is ``u + w`` (module notes),
    though the offset alone is biased by ``(w - u) / 2``."""
    for up, down in ((0.005, 0.005), (0.001, 0.009), (0.008, 0.0005)):
        est = LatencyEstimator()
        for i in range(10):
            exchange(est, 10.0 + 0.1 * i, up, down)
        t_state = 50.0  # the vehicle's clock
        now = t_state - THETA + down  # the state reached us after ``down`` (vehicle -> us)
        assert est.latency_s(t_state, now) == pytest.approx(up + down, abs=1e-9)
        assert est.offset_s == pytest.approx(THETA + (up - down) / 2, abs=1e-9)


def test_the_fastest_exchange_sets_the_offset_and_the_median_the_way_back() -> None:
    rng = random.Random(1)
    est = LatencyEstimator()
    for i in range(20):
        exchange(est, float(i), 0.005 + rng.uniform(0, 0.002), 0.005 + rng.uniform(0, 0.002))
    exchange(est, 30.0, 0.005, 0.005)  # the quickest: both ways at their floor
    assert est.offset_s == pytest.approx(THETA, abs=1e-9)
    assert 0.010 < est.round_trip_s < 0.014


def test_an_old_state_is_older_by_what_it_waited() -> None:
    est = LatencyEstimator()
    exchange(est, 1.0, 0.002, 0.002)
    fresh = est.latency_s(10.0, 10.0 - THETA + 0.002)
    assert est.latency_s(10.0, 10.0 - THETA + 0.006) == pytest.approx(fresh + 0.004)


def test_no_estimate_before_an_answer_and_never_below_zero() -> None:
    est = LatencyEstimator()
    assert not est.ready and est.latency_s(5.0, 1.0) == 0.0
    exchange(est, 1.0, 0.001, 0.001)
    assert est.latency_s(200.0, 0.0) == 0.0  # a state from the future: clamped


@pytest.mark.parametrize(
    ("sent", "vehicle", "received"),
    [(1.0, 5.0, 0.9), (1.0, 5.0, 1.0 + MAX_ROUND_TRIP_S + 0.1), (1.0, float("nan"), 1.01)],
)
def test_answers_that_measure_nothing_are_refused(
    sent: float, vehicle: float, received: float
) -> None:
    est = LatencyEstimator()
    assert not est.on_answer(sent, vehicle, received)
    assert est.refused == 1 and not est.ready


def test_on_grid_rounds_down_to_the_vehicles_physics_step() -> None:
    """A command arriving within a physics step acts from that step's start."""
    assert on_grid(2.0, 0.0004, 0.001) == 0.0
    assert on_grid(2.0, 0.0109, 0.001) == pytest.approx(0.010)
    assert on_grid(2.0, 0.011, 0.001) == pytest.approx(0.011)  # on a boundary: that step
    assert on_grid(2.0, 0.0, 0.001) == 0.0
