"""The batch's threads: however the flights are shared out, each flight's numbers are its own."""

from __future__ import annotations

import numpy as np

from hytrack.batch import _ranges, fly_batch
from hytrack.sweep.spec import SweepSpec
from hytrack.sweep.starts import starts


def test_the_ranges_cover_every_flight_once_in_order() -> None:
    for n, workers in ((1, 2), (7, 2), (16, 2), (1000, 2), (37, 3), (5, 8)):
        flights = [i for a, b in _ranges(n, workers) for i in range(a, b)]
        assert flights == list(range(n))


def test_the_flights_are_the_same_on_one_thread_or_several() -> None:
    spec = SweepSpec(trials=37, overrides={"duration_s": 0.4})
    config = spec.run_config("hybrid", 0.0)
    x0s, h0s, _ = starts(spec.seed, 0, 37, config, spec.starts)
    one = fly_batch(config, x0s, h0s, quantize_wire=True, workers=1)
    three = fly_batch(config, x0s, h0s, quantize_wire=True, workers=3)
    for a, b in zip(
        (one.final_state, one.position_error_m, one.jumps, one.rotation_travelled_rad),
        (three.final_state, three.position_error_m, three.jumps, three.rotation_travelled_rad),
        strict=True,
    ):
        assert np.array_equal(a.view(np.int64), b.view(np.int64))
