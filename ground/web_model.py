"""What the web view shows, as plain data: the history of a flight and the state of the link.

Pure, like :mod:`ground.telemetry`: no sockets, no clock. :class:`History` samples a
:class:`ground.telemetry.GroundState` (the same model, hence the same numbers, as the terminal
view) whenever the controller's simulated time has advanced, and :func:`status` turns the state
into a JSON-ready dictionary. :mod:`ground.web` owns the clock and the WebSocket.

A sample is one tracker step as the controller told it (:class:`ground.telemetry.Instant`):
``t_s`` the step's simulated time, ``|p - pd|`` [m] and ``|omega - omega0|`` [rad/s] at the
step and their largest values since the previous batch (``*_max``: what the plots draw, so a
peak between two batches is not lost), ``h``, ``V2``, thrust (fraction of full scale), ``p``
and ``pd`` in the paper's world frame (ENU, z up) [m], all of that one step, and ``armed``.
The controller sends a batch ten times a second of wall time while its tracker runs, so
sampling at :data:`ground.web.SAMPLE_HZ` takes each step once.

While the tracker is idle (disarmed, :meth:`GroundState.tracker_stale`) and the vehicle's
simulated time goes on (real time: it falls), samples carry the time, the position and
``armed`` (from the heartbeat) with every tracker figure ``None``: the plots show a gap
there, not a line across it. A sample from a tracker step is armed (the tracker runs only
when armed), whatever the last heartbeat said.

Jumps of ``h`` (eq. 13) are taken from the STATUSTEXTs ``jump at t=...s`` that arrived since
the last sample (the texts the terminal view lists). A simulated time going back by more than
:data:`RESTART_BACK_S`, in the ``t`` value or in a jump's text, means a new flight on the same
ports: the history starts over (:attr:`History.flight` counts the flights).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ground.telemetry import (
    _JUMP_TEXT,
    Belief,
    GroundState,
    Instant,
    LinkState,
    StatusText,
    StepFigures,
    mav_state_name,
    severity_name,
)

__all__ = [
    "MAX_SAMPLES",
    "RESTART_BACK_S",
    "SERIES",
    "History",
    "Sample",
    "status",
]

MAX_SAMPLES = 36_000
"""Samples kept (an hour at 10 Hz); older ones are dropped."""
RESTART_BACK_S = 0.5
"""Simulated time going back by more than this [s] starts a new flight."""
GAP_MIN_S = 0.01
"""A gap sample needs the vehicle's time this far [s] past the last sample."""

SERIES = (
    "t_s",
    "pos_err_m",
    "w_err_rad_s",
    "pos_err_max_m",
    "w_err_max_rad_s",
    "h",
    "V2",
    "thrust",
    "p_enu_m",
    "pd_enu_m",
    "armed",
)
"""Column names of the history on the WebSocket: the fields of :class:`Sample`."""


@dataclass(frozen=True)
class Sample(StepFigures):
    """The state at one simulated time, with the tracker's figures of the step there (none at a
    gap); ``None``: not received yet."""

    t_s: float
    pos_err_m: float | None
    p_enu_m: tuple[float, float, float] | None
    pd_enu_m: tuple[float, float, float] | None
    armed: bool | None = None


class History:
    """Samples of one flight in simulated-time order, each with a running number.

    Numbers (``first + i`` for the ``i``-th kept sample) never repeat within a process, so a
    client that has seen up to ``n`` can ask for what came after with :meth:`since`.
    """

    def __init__(self, max_samples: int = MAX_SAMPLES) -> None:
        self.samples: deque[Sample] = deque(maxlen=max_samples)
        self.jumps_t_s: list[float] = []
        self.flight = 0
        """Flights seen: 0 before the first sample, then 1, 2, ... at each restart."""
        self.next_number = 0
        """The number the next sample will get."""
        self._last_text: StatusText | None = None
        self._old_t_s: float | None = None

    @property
    def first(self) -> int:
        """Number of the oldest kept sample (``next_number`` when there is none)."""
        return self.next_number - len(self.samples)

    def observe(self, state: GroundState, now_s: float) -> Sample | None:
        """Sample ``state`` at ``now_s`` (the monitor's clock [s]) if a new tracker step
        arrived, or a gap if the tracker is idle while time goes on; the new sample or None."""
        new_jumps = self._new_jumps(state)
        if state.t_s is None:  # a jump's text may come before the first time value
            self.jumps_t_s.extend(new_jumps)
            return None
        last = self.samples[-1] if self.samples else None
        earliest = min([state.t_s, *new_jumps])
        if last is not None and earliest < last.t_s - RESTART_BACK_S:
            self.samples.clear()
            self.jumps_t_s.clear()
            self.flight += 1
            self._old_t_s = last.t_s  # the old flight's time, until the new one's arrives
            last = None
        elif self.flight == 0:
            self.flight = 1
        self.jumps_t_s.extend(new_jumps)
        new = self._samples(state, now_s, last)
        if not new:
            return None
        for sample in new:
            self.samples.append(sample)
            self.next_number += 1
        return new[-1]

    def _samples(self, state: GroundState, now_s: float, last: Sample | None) -> list[Sample]:
        """The tracker steps that arrived since ``last``, or a gap sample, or nothing."""
        after = -math.inf if last is None else last.t_s
        steps = [i for i in state.instants if i.t_s > after and i.t_s != self._old_t_s]
        if steps:
            return [self._of_step(i) for i in steps]
        t = state.t_s
        if t is None or not state.tracker_stale(now_s) or t == self._old_t_s:
            return []
        if state.link(now_s) != LinkState.UP:
            return []  # nothing new to show a gap for
        if last is not None and t <= last.t_s + GAP_MIN_S:
            return []  # the same time (``t`` is a float32 on the wire)
        return [Sample(t, None, state.p_enu, None, state.armed)]

    @staticmethod
    def _of_step(i: Instant) -> Sample:
        return Sample(
            t_s=i.t_s,
            pos_err_m=i.pos_err_m,
            w_err_rad_s=i.w_err_rad_s,
            pos_err_max_m=i.pos_err_max_m,
            w_err_max_rad_s=i.w_err_max_rad_s,
            h=i.h,
            V2=i.V2,
            thrust=i.thrust,
            p_enu_m=i.p_enu,
            pd_enu_m=i.pd_enu,
            armed=True,  # the tracker ran at that step
        )

    def _new_jumps(self, state: GroundState) -> list[float]:
        """Times [s] of the jump texts that arrived since the last call."""
        new = state.texts_since(self._last_text)
        if new:
            self._last_text = new[-1]
        out = []
        for text in new:
            match = _JUMP_TEXT.search(text.text)
            if match is not None:
                out.append(float(match.group(1)))
        return out

    def since(self, number: int) -> tuple[int, list[Sample]]:
        """``(first number, samples)`` of the kept samples numbered ``number`` and later."""
        start = max(number, self.first)
        skip = start - self.first
        return start, [s for i, s in enumerate(self.samples) if i >= skip]


def columns(samples: Sequence[Sample]) -> dict[str, list[Any]]:
    """The samples as one list per :data:`SERIES` name (what the page plots)."""
    return {
        "t_s": [s.t_s for s in samples],
        "pos_err_m": [s.pos_err_m for s in samples],
        "w_err_rad_s": [s.w_err_rad_s for s in samples],
        "pos_err_max_m": [s.pos_err_max_m for s in samples],
        "w_err_max_rad_s": [s.w_err_max_rad_s for s in samples],
        "h": [s.h for s in samples],
        "V2": [s.V2 for s in samples],
        "thrust": [s.thrust for s in samples],
        "p_enu_m": [s.p_enu_m for s in samples],
        "pd_enu_m": [s.pd_enu_m for s in samples],
        "armed": [s.armed for s in samples],
    }


def status(
    state: GroundState,
    now_s: float,
    wall_now_s: float,
    *,
    listen: tuple[str, int],
    controller: tuple[str, int],
    bad_frames: int,
) -> dict[str, Any]:
    """Everything the page shows besides the plots, at ``now_s`` (the monitor's clock [s]).

    ``wall_now_s`` [s since the Unix epoch] puts the status texts' arrival on the wall clock.
    """
    link = state.link(now_s)
    command = state.last_command
    i = state.instant
    return {
        "link": link,
        "heartbeat_age_s": state.heartbeat_age_s(now_s),
        "link_losses": state.link_losses,
        "listen": f"udp {listen[0]}:{listen[1]}",
        "controller": f"udp {controller[0]}:{controller[1]}",
        "armed": state.armed,
        "system_status": None
        if state.system_status is None
        else mav_state_name(state.system_status),
        "sensors_healthy": state.sensors_healthy,
        "t_s": state.t_s,
        # the tracker's figures, all of the one step at tracker_t_s
        "tracker_t_s": None if i is None else i.t_s,
        "tracker_stale": state.tracker_stale(now_s),
        "pos_err_m": None if i is None else i.pos_err_m,
        "w_err_rad_s": None if i is None else i.w_err_rad_s,
        "pos_err_peak_m": state.pos_err_peak_m,
        "w_err_peak_rad_s": state.w_err_peak_rad_s,
        "latency_s": state.latency_s,
        "horizon_s": state.horizon_s,
        "saturation": dict(state.saturation),
        "h": None if i is None else i.h,
        "V2": None if i is None else i.V2,
        "jumps": state.jumps,
        "last_jump_t_s": state.last_jump_t_s,
        "thrust": None if i is None else i.thrust,
        "belief": None if i is None or i.estimate is None else _belief(i.estimate),
        "p_enu_m": None if i is None else i.p_enu,
        "pd_enu_m": None if i is None else i.pd_enu,
        "p_now_enu_m": state.p_enu,
        "q_enu_flu": state.q_enu_flu,
        "euler_deg": state.euler_deg,
        "rates_hz": dict(sorted(state.rates_hz(now_s).items())),
        "received": state.received,
        "lost": state.lost,
        "loss_fraction": state.loss_fraction,
        "bad_frames": bad_frames,
        "signing": state.signing_text(),
        "signing_problem": state.signing_problem,
        "params": dict(sorted(state.params.items())),
        "texts": [
            {
                "time": time.strftime(
                    "%H:%M:%S", time.localtime(wall_now_s - (now_s - t.received_s))
                ),
                "severity": severity_name(t.severity),
                "level": t.severity,
                "text": t.text,
            }
            for t in state.status_texts
        ],
        "command": None
        if command is None
        else {
            "label": command.label,
            "text": state.command_text(now_s),
            "accepted": command.result == 0,
            "answered": command.result is not None,
            "age_s": now_s - command.sent_s,
        },
    }


def _belief(b: Belief) -> dict[str, Any]:
    """The tracker's model and estimate at its step, for the page."""
    return {
        "model_mass_kg": b.model_mass_kg,
        "mass_kg": b.mass_kg,
        "push_ned_n": list(b.push_ned_n),
        "torque_frd_nm": list(b.torque_frd_nm),
        "inertia_factor": list(b.inertia_factor),
    }
