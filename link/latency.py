"""The latency a real-time controller lives with, estimated from TIMESYNC with the vehicle.

The sampled-data compensation (:mod:`tracking.sampled`) predicts a state over the
time from its sample ``t_k`` to the moment its command starts to act on the vehicle. In
lockstep that is zero by construction. In real time it is the path

    state sampled at t_k -> link -> controller computes -> link -> vehicle applies,

and the controller estimates it from two things:

* **Its clock against the vehicle's.** The controller sends TIMESYNC (#111) requests on the
  vehicle link (``tc1 = 0``, ``ts1`` = its monotonic clock [ns]); the vehicle answers with
  ``tc1`` = its simulated time [ns] (which runs with the wall clock in real time) and ``ts1``
  echoed. A request sent at ``a`` and answered at ``b`` gives the round trip ``b - a`` and
  the offset ``theta = tc1 - (a + b) / 2`` (vehicle clock minus ours). The offset of the
  exchange with the shortest round trip among the last :data:`WINDOW` is kept: queueing only
  adds delay, so the fastest exchange is the most symmetric one.
* **Each state's age.** A state of time ``t_k`` being answered at our time ``now`` is
  ``now + theta - t_k`` old; the command still has the way back, estimated as half the median
  round trip. So

      latency_k = (now + theta - t_k) + rtt_median / 2.

  The offset's own error cancels: with one-way delays ``u`` (vehicle -> us) and ``w`` (us ->
  vehicle), ``theta`` carries ``(w - u) / 2`` and the age ``u + (w - u)/2``, so the sum is
  ``u + w``, the round trip, whatever the asymmetry. Jitter of this state's way in is measured
  (its age); jitter of the way back is not (its median is used).

The vehicle applies a command from the start of the physics step during which it arrives
(:mod:`sitl.app`: each physics step is integrated at its end with the command it has by then),
so the latency is rounded down to the physics grid (:func:`on_grid`).

Pure: the shell passes every time stamp in; nothing here reads a clock or a socket.
"""

from __future__ import annotations

import math
import statistics
from collections import deque
from dataclasses import dataclass

WINDOW = 20
"""TIMESYNC exchanges kept (at :data:`REQUEST_INTERVAL_S`: the last two seconds)."""
REQUEST_INTERVAL_S = 0.1
"""How often the controller asks the vehicle's time (real time only) [s]."""
MAX_ROUND_TRIP_S = 1.0
"""An answer later than this is no measurement of the link (a stall, a stale echo)."""


@dataclass(frozen=True, slots=True)
class Exchange:
    """One TIMESYNC request and its answer."""

    round_trip_s: float
    offset_s: float
    """Vehicle clock minus ours at the exchange's middle [s]."""


class LatencyEstimator:
    """State-to-command latency from TIMESYNC exchanges (module notes)."""

    def __init__(self, window: int = WINDOW) -> None:
        self._exchanges: deque[Exchange] = deque(maxlen=window)
        self.answers = 0
        """Answers taken."""
        self.refused = 0
        """Answers refused (negative or too long round trip, non-finite times)."""

    def on_answer(self, sent_s: float, vehicle_s: float, received_s: float) -> bool:
        """Take the answer to a request sent at ``sent_s`` (ours), stamped ``vehicle_s`` by the
        vehicle, received at ``received_s`` (ours); False if it is no measurement."""
        rtt = received_s - sent_s
        if not (math.isfinite(rtt) and math.isfinite(vehicle_s) and 0.0 <= rtt <= MAX_ROUND_TRIP_S):
            self.refused += 1
            return False
        self._exchanges.append(Exchange(rtt, vehicle_s - 0.5 * (sent_s + received_s)))
        self.answers += 1
        return True

    @property
    def ready(self) -> bool:
        """At least one exchange: the estimate exists."""
        return bool(self._exchanges)

    @property
    def offset_s(self) -> float:
        """``theta``: the offset of the fastest exchange kept [s]."""
        return min(self._exchanges, key=lambda e: e.round_trip_s).offset_s

    @property
    def round_trip_s(self) -> float:
        """The median round trip of the exchanges kept [s]."""
        return statistics.median(e.round_trip_s for e in self._exchanges)

    def latency_s(self, state_t_s: float, now_s: float) -> float:
        """The latency of the command answering the state of time ``state_t_s`` (vehicle
        clock) computed at ``now_s`` (ours) [s], at least 0; 0 before any exchange."""
        if not self._exchanges:
            return 0.0
        age = now_s + self.offset_s - state_t_s
        return max(0.0, age + 0.5 * self.round_trip_s)


def on_grid(state_t_s: float, latency_s: float, physics_dt_s: float) -> float:
    """The latency as the vehicle applies it: from ``state_t_s`` to the start of the physics
    step during which the command arrives (a multiple of ``physics_dt_s`` on the vehicle's
    clock), at least 0 [s]."""
    arrival = state_t_s + latency_s
    start = math.floor(arrival / physics_dt_s + 1e-9) * physics_dt_s
    return max(0.0, start - state_t_s)
