"""``hytrack ctl``: the controller process.

Why one file of over 600 lines: :class:`Controller` is one process's state machine. Its
vehicle link, its ground-station link, its failsafes and the step read and change the same
state at every turn (armed, the last state and step record, the link watches, the commands in
flight); what it shares with the vehicle lives in :mod:`runtime` and :mod:`link`.

Runs :func:`tracking.step` on each vehicle state it receives (ODOMETRY), answers with
HIL_ACTUATOR_CONTROLS carrying the same ``time_usec``, serves ground stations on a separate UDP
socket (heartbeat, status, attitude, position, reference, tracker internals, parameters,
commands), and logs everything to MCAP.

* Lockstep: the tracker runs once per new state; a resent state (same ``time_usec``) gets the
  same command again without stepping the tracker twice; an older state is stale (counted).
  The usual turn (armed, a lone valid new state, Assumption 2 holding) is one compiled call
  from the datagram to the command's bytes (:mod:`runtime.controller_turn`), the log and the
  counters after the command has left; anything else takes the Python path below, which
  makes the same bytes.
* Real time: the tracker runs at its own rate on the latest state (a tick with no new state
  resends the last command); loop jitter is logged. The latency from a state's sample to its
  command acting on the vehicle is estimated from TIMESYNC exchanges on the vehicle link
  (:mod:`link.latency`, unless ``tracker.latency_s`` fixes it) and handed to the
  tracker's sampled-data compensation with the commands still in flight
  (:mod:`tracking.sampled`); it is logged with each step (``/tracker.latency_s``).

A disarmed controller commands zero thrust and does not run the tracker. Arming starts the
tracker afresh: ``q0`` is set from the first state, ``h`` from the configuration.

Failsafes (``[failsafe]``, :mod:`runtime.failsafe`):

* Vehicle link: no state for ``hold_s`` (real time) or ``failsafe_s`` (lockstep) of wall time
  is a lost link: ``/link`` event, STATUSTEXT (CRITICAL), heartbeat ``MAV_STATE_CRITICAL``,
  SYS_STATUS without the state sensors' health, counted in the report. In real time an armed
  controller then commands :func:`runtime.failsafe.open_loop_hover` (the last command is
  held until then). In lockstep the vehicle waits and simulated time stands still.
* Assumption 2 (:mod:`tracking.assumption2`): ``|F|`` of (6) below
  ``min_thrust_accel_m_s2`` is a fault: the tracker does not run and
  :func:`runtime.failsafe.brake_hover` is commanded on the fresh state until ``|F|`` is back
  above the margin.

When states come back, or ``|F|`` does, the tracker resumes with its memory: ``q0`` is carried
to the new thrust direction by parallel transport, which does not depend on the time elapsed
(:mod:`tracking.attitude`), and ``h`` is tested by the jump rule (13) at every step
anyway, so the memory is as valid after a gap as after one period. Resetting it would set the
free yaw of ``q0`` back to zero and start a yaw transient for nothing. Only a new process (a
restart) or arming starts afresh: ``q0`` from the first state, ``h`` by the jump rule.
* A vehicle that says its flight ended (POWEROFF heartbeat) is not reported lost.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from base.frames import enu_to_ned, flu_to_frd
from base.loop import Command, ReferenceSample, VehicleState
from base.quat import IDENTITY
from link import actuator_controls, ids, messages, odometry, signing
from link.codec import Codec
from link.gcs import DEFAULT_RATES_HZ, GroundStationServer
from link.impair import Impairment
from link.latency import REQUEST_INTERVAL_S, LatencyEstimator, on_grid
from link.pair import (
    CONTROLLER_COMPID,
    CONTROLLER_SYSID,
    VEHICLE_COMPID,
    VEHICLE_SYSID,
    GeodeticOrigin,
    PairPorts,
)
from link.rejections import RejectionCounter, summary
from link.udp import AdaptiveSpin, Address, LinkError, ReadyWatch, UdpEndpoint, wait_readable
from logs import schemas
from logs.logsink import OffloadedWriter, step_objects
from runtime.config import RunConfig
from runtime.controller_turn import TAKEN, ControllerTurn
from runtime.failsafe import LinkChange, LinkWatch, brake_hover, open_loop_hover
from runtime.process import (
    StopFlag,
    cyclic_gc_paused,
    lockstep_spin_s,
    shares_a_cpu_under_fifo,
)
from runtime.saturation import MixerWatch
from runtime.shell import process_log, serve
from tracking import flat
from tracking.assumption2 import holds
from tracking.core import (
    NO_COMMANDS_IN_FLIGHT,
    Diagnostics,
    SentCommand,
    TrackerMemory,
    hover_wrench,
    in_flight_table,
    initial_memory,
)
from tracking.estimator import estimate_array
from tracking.flat import controller_step_into
from tracking.gains import gains_vector
from tracking.mavlink_params import TRACKER_PARAMETERS
from tracking.params import LATENCY_ESTIMATED, TrackerParams

log = logging.getLogger(__name__)

ZERO_COMMAND = Command(0.0, (0.0, 0.0, 0.0))
LOCKSTEP_SPIN_S = 0.0003
"""In lockstep, poll this long for the next state before sleeping (udp.wait_readable), unless
pinned to one CPU (process.lockstep_spin_s)."""
REJECTIONS_LOG_S = 1.0
"""Changed rejection counters go to the log (``/link`` events) at most this often [s]."""
REJECTIONS_STATUSTEXT_S = 10.0
"""... and to ground stations as a STATUSTEXT at most this often [s]."""
IN_FLIGHT_KEPT = 16
"""Real time: the commands sent that the prediction may still see acting (the latency spans a
few periods; at 1 kHz and 10 ms, ten)."""
TIMESYNC_PENDING_KEPT = 32
"""Unanswered TIMESYNC requests remembered (an answer to no request of ours is refused)."""
JUMP_TEXTS_KEPT = 32
"""The last jump STATUSTEXTs, sent again to each ground station when it is first heard: a
station started after a jump learns when it happened."""


@dataclass(frozen=True)
class ControllerOptions:
    ports: PairPorts = field(default_factory=PairPorts)
    lockstep: bool = True
    log_path: Path | None = None
    log_spool_only: bool = False
    """Keep the log's spool for another process to write from (``hytrack fly``'s run.mcap)."""
    log_space_bytes: int | None = None
    """Fault injection for tests: the room the log's spool has [bytes], as on a disk that
    fills (``--spool-space-bytes``); None: the disk's own."""
    arm_on_start: bool = False
    origin: GeodeticOrigin = field(default_factory=GeodeticOrigin)
    """Geodetic origin of the paper frame, for GLOBAL_POSITION_INT and HOME_POSITION."""
    impairment: Impairment | None = None
    """Seeded loss, delay, ... of what this process sends to the vehicle (``--impair``; the
    ground-station socket stays clean)."""
    signing_key: bytes | None = None
    """MAVLink 2 signing of the ground-station link (``--signing-key``, 32 bytes): telemetry
    goes out signed, commands and parameter sets must come in signed (link.signing)."""


@dataclass
class ControllerReport:
    steps: int = 0
    compiled_turns: int = 0
    """Lockstep: steps made by the compiled turn (:mod:`runtime.controller_turn`); the rest
    took the Python path (an impaired link, a refused or resent state, a fault)."""
    jumps: int = 0
    stale_states: int = 0
    duplicate_states: int = 0
    rejected_states: int = 0
    rejections: dict[str, int] = field(default_factory=dict)
    """What the vehicle link refused, by reason (``link.rejections.REJECT_REASONS``)."""
    gcs_rejections: dict[str, int] = field(default_factory=dict)
    """What the ground-station link refused, by reason (with signing: ``unsigned``,
    ``bad_signature``, ``replay`` too)."""
    gcs_signing: dict[str, int] | None = None
    """With signing: ``link.signing.SignatureGate.counters``."""
    nonfinite_commands: int = 0
    ticks_without_state: int = 0
    states_missed: int = 0
    """Control periods skipped by the ``time_usec`` of the states received (lost states)."""
    vehicle_losses: int = 0
    """Times the vehicle link was lost (no state for ``hold_s`` / ``failsafe_s``)."""
    failsafe_commands: int = 0
    """Failsafe commands sent (real time, armed, no fresh state)."""
    failsafe_wall_s: float = 0.0
    assumption2_faults: int = 0
    """Times ``|F|`` fell below ``failsafe.min_thrust_accel_m_s2`` (Assumption 2 watch)."""
    assumption2_steps: int = 0
    """States answered with the safe command instead of the tracker's."""
    jitter_s: list[float] = field(default_factory=list)
    time_tracker_s: float = 0.0
    time_wire_s: float = 0.0
    time_logging_s: float = 0.0
    time_gcs_s: float = 0.0
    flight_cpu_s: float = 0.0
    """CPU time (user + system) of this process from its first tracker step to the vehicle's
    end of flight (or its own end) [s]: in lockstep, divided by the steps, what one control
    step costs the controller whatever the scheduler did (the vehicle reports its own)."""
    link_impairment: dict[str, int] | None = None
    """What ``--impair`` did to the datagrams sent (``link.impair.ImpairmentCounters``)."""
    timesync_answers: int = 0
    """Real time: TIMESYNC answers of the vehicle taken for the latency estimate."""
    timesync_refused: int = 0
    """... and refused (no request of ours, a round trip beyond a second)."""
    round_trip_s: float | None = None
    """The vehicle link's median round trip at the end (TIMESYNC) [s]."""
    log_error: str | None = None
    """Why the log ended early (its process went away), None when it was written whole."""


class _StepValue:
    """A value of the controller's last step (``attr`` of :class:`Controller`, kept in
    ``_attr_v``): the compiled turn's last step is taken back (:meth:`Controller._from_turn`)
    before it is read or set."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.slot = f"_{name.lstrip('_')}_v"

    def __get__(self, controller: Any, owner: type | None = None) -> Any:
        controller._from_turn()
        return getattr(controller, self.slot)

    def __set__(self, controller: Any, value: Any) -> None:
        controller._from_turn()
        setattr(controller, self.slot, value)


class Controller:
    """The tracker behind its MAVLink links."""

    def __init__(self, config: RunConfig, options: ControllerOptions) -> None:
        self.config = config
        self.options = options
        self.params: TrackerParams = config.tracker
        self.scale = actuator_controls.ActuatorScale.from_vehicle(config.vehicle)
        self.mixer_watch = MixerWatch.of(config.vehicle)
        """Quad-X: what the vehicle's mixer makes of the commands (:mod:`runtime.saturation`),
        counted after each is sent (:meth:`send_command`), off the latency path."""
        self._pending_mix: Command | None = None
        self.codec = Codec(
            CONTROLLER_SYSID, CONTROLLER_COMPID, accept_from=(VEHICLE_SYSID, VEHICLE_COMPID)
        )
        self.gcs_codec = Codec(CONTROLLER_SYSID, CONTROLLER_COMPID)
        self.rejections = RejectionCounter(self.codec, interval_s=REJECTIONS_LOG_S)
        self.gate: signing.SignatureGate | None = None
        if options.signing_key is not None:
            self.gate = signing.SignatureGate(options.signing_key)
            self.gcs_codec.sign_outgoing(
                options.signing_key, link_id=0, timestamp=signing.timestamp_now(time.time())
            )
        self.gcs_rejections = RejectionCounter(
            self.gcs_codec,
            extra_reasons=signing.REASONS if self.gate is not None else (),
            interval_s=REJECTIONS_LOG_S,
        )
        ports = options.ports
        self.link = UdpEndpoint(ports.host, ports.controller, impairment=options.impairment)
        try:
            self.gcs = UdpEndpoint(ports.host, ports.gcs)
        except LinkError:
            self.link.close()
            raise
        self.vehicle_addr: Address = (ports.host, ports.vehicle)
        self.gcs_peers: dict[Address, float] = {(ports.host, ports.gcs_out): math.inf}
        self.report = ControllerReport()
        self.writer: OffloadedWriter | None = None
        self.armed = False
        self._turn: ControllerTurn | None = None
        """The compiled lockstep turn (:meth:`_run_lockstep`), None in real time."""
        self._in_turn = False
        """The last step was the compiled turn's: its record, state, command and memory are
        in the turn's arrays until someone asks (:meth:`_from_turn`)."""
        self._memory_synced = False
        """The turn's memory array holds :attr:`memory` (false once the Python path set it)."""
        self._memory: TrackerMemory | None = None
        self._last_record_v: tuple[float, ...] | None = None
        self._last_state_v: VehicleState | None = None
        self._last_command_v = ZERO_COMMAND
        # the estimator's state and the buffer its next one is written to (swapped each step)
        self._estimate, self._estimate_next = estimate_array(), estimate_array()
        self.last_t_us: int | None = None
        self.last_packet: bytes | None = None
        self.latest: tuple[int, VehicleState] | None = None
        self.latest_stepped: int | None = None
        self.failsafe = config.failsafe
        self.vehicle_watch = LinkWatch(
            config.failsafe.failsafe_s if options.lockstep else config.failsafe.hold_s
        )
        self._last_state_s: float | None = None
        """Wall time (monotonic) of the last state received (see ``_caught_up_watch``)."""
        self.failsafe_since: float | None = None
        """Wall time (monotonic) the real-time failsafe began; None when not in failsafe."""
        self.assumption2_fault = False
        self._vehicle_said_goodbye = False
        self._vehicle_diverged = False
        self._newest_t_us: int | None = None
        self._states_new = 0
        self._record_t_us: int | None = None
        """... and its simulated time [us]."""
        self._state_t_us: int | None = None
        """Simulated time of the last state answered, armed or not [us]."""
        self._peaks = [0.0, 0.0]
        """``|p - pd|`` [m] and ``|omega - omega0|`` [rad/s]: their largest values over the
        tracker steps since the last NAMED_VALUE_FLOAT batch (``pos_peak``, ``w_peak``:
        peaks a 10 Hz sample of the step's value would miss)."""
        self._jump_texts: deque[str] = deque(maxlen=JUMP_TEXTS_KEPT)
        self._heard_gcs: set[Address] = set()
        self._objects: tuple[Any, ...] = ()
        self._objects_of: tuple[float, ...] | None = None
        """``step_objects`` of that record, and the record they were built from."""
        self._pending_log: tuple[int, tuple[float, ...]] | None = None
        self._reference = (config.reference.kind, config.reference.coeffs())
        self._flight_cpu_start: float | None = None
        self._gains_vector = gains_vector(self.params.gains)
        self._hover = hover_wrench(self.params)
        """The motors' wrench the prediction assumes before the first command (hover)."""
        self.latency = LatencyEstimator()
        """Real time: the state-to-command latency, from TIMESYNC with the vehicle."""
        self._timesync_sent: dict[int, None] = {}
        """``ts1`` [ns] of the requests not yet answered, oldest first."""
        self._next_timesync = 0.0
        self._in_flight: deque[SentCommand] = deque(maxlen=IN_FLIGHT_KEPT)
        """Real time: the commands sent, with when each starts to act (the vehicle's clock)."""
        self.boot = time.monotonic()
        self.server = GroundStationServer(
            self.params,
            TRACKER_PARAMETERS,
            on_arm=self._on_arm,
            on_params=self._on_params,
            rates_hz={**DEFAULT_RATES_HZ, ids.HOME_POSITION_ID: 0.2},
        )
        if options.arm_on_start:
            self.armed = True

    # -- the step's values, wherever the last step was made --------------------------------
    def _from_turn(self) -> None:
        """The compiled turn's last step as the Python path keeps it: built when first asked
        (ground-station telemetry, the Python path's next step), not at every turn."""
        turn = self._turn
        if not self._in_turn or turn is None:
            return
        self._in_turn = False
        record = tuple(turn.record.tolist())
        state, _, command, _, _ = step_objects(record)
        self._last_record_v, self._last_state_v, self._last_command_v = record, state, command
        q0, h, applied = turn.memory_values()
        self._memory = TrackerMemory(q0_wb=q0, h=h, applied=applied)

    @property
    def memory(self) -> TrackerMemory | None:
        """The tracker's memory after the last step (None: fresh at the next state)."""
        self._from_turn()
        return self._memory

    @memory.setter
    def memory(self, memory: TrackerMemory | None) -> None:
        self._from_turn()
        self._memory, self._memory_synced = memory, False

    _last_record = _StepValue()
    """The step record of the last tracker step (:mod:`tracking.flat`)."""
    last_state = _StepValue()
    """The last state answered, armed or not."""
    last_command = _StepValue()
    """The last command sent."""

    # -- ground-station callbacks ----------------------------------------------------------
    def _on_arm(self, armed: bool) -> tuple[bool, str]:
        if armed and not self.vehicle_connected:
            return False, "no vehicle state yet"
        if armed and not self.armed:
            self.memory = None  # fresh q0 and h at the next state
            self._estimate = estimate_array()  # and the estimator from its first sample
            self._in_flight.clear()  # what acted before (zero thrust) is not known by then
            self.latest_stepped = None  # answer the current state again, armed this time
            self.last_packet = None
        self.armed = armed
        self.server.send_soon(ids.HEARTBEAT_ID)  # stations see the change now, not within 1 s
        self._event("armed" if armed else "disarmed", "")
        return True, ""

    def _on_params(self, params: TrackerParams) -> None:
        self.params = params
        self._gains_vector = gains_vector(params.gains)
        self._hover = hover_wrench(params)
        self._event("params", str(params.to_dict()))

    @property
    def vehicle_connected(self) -> bool:
        return self._caught_up_watch().silent_s(time.monotonic()) <= self.vehicle_watch.timeout_s

    def _caught_up_watch(self) -> LinkWatch:
        """The vehicle link watch brought up to the last state received.

        Once per control step only the time of the states is kept (``_last_state_s``): the
        watch is rebuilt from it when it is asked, not at every state.
        """
        self.vehicle_watch = self.vehicle_watch.caught_up(self._last_state_s)
        return self.vehicle_watch

    # -- failsafes ------------------------------------------------------------------------
    def _watch_vehicle(self, now: float) -> None:
        """Each loop turn: a vehicle silent for the timeout is lost.

        Not while datagrams wait to be read: after this process itself was kept off the CPU,
        the states are in the socket, not missing.
        """
        last = self._last_state_s
        if last is not None and now - last <= self.vehicle_watch.timeout_s:
            return  # not due (LinkWatch.due), without building the caught-up watch
        watch = self._caught_up_watch()
        if not watch.due(now) or wait_readable([self.link], 0.0):
            return
        self.vehicle_watch, change = watch.tick(now)
        if change is not None:
            self._link_change(change)

    def _link_change(self, change: LinkChange) -> None:
        now = time.monotonic()
        if change.kind == "recovered":
            self._event("vehicle_recovered", f"states again after {change.silent_s:.3f} s")
            self._statustext(f"vehicle link back after {change.silent_s:.2f}s", 5)
            if self.failsafe_since is not None:
                self.report.failsafe_wall_s += now - self.failsafe_since
                self.failsafe_since = None
                self._event("failsafe_off", "the tracker resumes with its memory")
            return
        self.report.vehicle_losses += 1
        self._event("vehicle_lost", f"no state for {change.silent_s:.3f} s (wall)")
        if self.armed and not self.options.lockstep:
            self.failsafe_since = now
            self._event("failsafe_on", "hover thrust m g, zero torque")
            self._statustext("vehicle link lost: failsafe hover", 2)
        else:
            self._statustext("vehicle link lost", 2)

    def _failsafe_packet(self, t_us: int) -> bytes:
        """The real-time failsafe without states, answering the last state seen (``t_us``);
        zero thrust once a ground station disarmed."""
        p = self.params
        command = open_loop_hover(p.mass_kg, p.gravity_m_s2) if self.armed else ZERO_COMMAND
        self._sent(t_us / 1e6 + self._latency_for(t_us / 1e6), command)
        self.last_command = command
        self.report.failsafe_commands += 1
        return self.codec.pack_actuator_controls(
            t_us, command, self.armed, self.options.lockstep, self.scale
        )

    def _assumption2_command(self, t_s: float, state: VehicleState, f_norm: float) -> Command:
        """The safe command while ``|F|`` is below the margin (no division by ``|F|``)."""
        self.report.assumption2_steps += 1
        if not self.assumption2_fault:
            self.assumption2_fault = True
            self.report.assumption2_faults += 1
            margin = self.failsafe.min_thrust_accel_m_s2
            self._event(
                "assumption2_fault",
                f"t = {t_s:.6f} s: |F| = {f_norm:.4g} m/s^2 < {margin:g}; brake and hover",
            )
            self._statustext(f"fault: |F|={f_norm:.2f} m/s2 at t={t_s:.3f}s, hover", 2)
        p = self.params
        return brake_hover(
            state.v_w, state.q_wb, state.omega_b, p.mass_kg, p.gravity_m_s2, p.inertia_kg_m2
        )

    def _count_states(self, states: Sequence[tuple[int, object]]) -> None:
        """States lost on the way: gaps in ``time_usec`` (one state per control period)."""
        period_us = self.config.control_period_us
        if len(states) > 1:
            states = sorted(states, key=lambda s: s[0])
        for t_us, _ in states:
            newest = self._newest_t_us
            if newest is not None and t_us <= newest:
                continue
            if newest is not None:
                self.report.states_missed += max(0, round((t_us - newest) / period_us) - 1)
            self._newest_t_us = t_us
            self._states_new += 1

    @property
    def errors_comm(self) -> int:
        """SYS_STATUS ``errors_comm``: states missed on the vehicle link, plus everything
        either link refused (bad frames, wrong sources, refused values, signing; see
        :meth:`rejected_total`)."""
        return self.report.states_missed + self.rejected_total()

    @property
    def drop_rate_comm_cpct(self) -> int:
        """SYS_STATUS ``drop_rate_comm`` [0.01 %]: states missed or refused per state expected."""
        lost = self.report.states_missed + self.report.rejected_states
        expected = lost + self._states_new
        return round(10000 * lost / expected) if expected else 0

    # -- the control step -----------------------------------------------------------------
    @property
    def last_diag(self) -> Diagnostics | None:
        """Diagnostics of the last tracker step (built from its record when first asked)."""
        objects = self._last_objects()
        return None if objects is None else objects[4]

    @property
    def last_ref(self) -> ReferenceSample | None:
        """The reference of the last tracker step."""
        objects = self._last_objects()
        return None if objects is None else objects[1]

    def _last_objects(self) -> tuple[Any, ...] | None:
        record = self._last_record
        if record is None:
            return None
        if self._objects_of is not record:
            self._objects, self._objects_of = step_objects(record), record
        return self._objects

    def control(self, t_us: int, state: VehicleState) -> bytes:
        """The packet answering the state at ``t_us`` (steps the tracker when armed).

        One compiled call (:func:`tracking.flat.controller_step_into`) evaluates the
        reference, the Assumption 2 watch's ``|F|`` and the tracker step (eqs. (6)-(14)) and
        returns the step record the log takes as it is.
        """
        if not self.armed:
            return self._pack(t_us, state, ZERO_COMMAND)
        start = time.perf_counter()
        t_s = t_us / 1e6
        memory = self.memory or initial_memory(self.config.initial.h)
        has_q0 = memory.q0_wb is not None
        margin = self.failsafe.min_thrust_accel_m_s2
        kind, coeffs = self._reference
        if self.options.lockstep:
            latency, in_flight = 0.0, NO_COMMANDS_IN_FLIGHT  # each command acts from its t_s
        else:
            latency, in_flight = self._latency_for(t_s), in_flight_table(self._in_flight)
        motors = memory.applied if memory.applied is not None else self._hover
        f_norm, record, motors_next = controller_step_into(
            state.p_w, state.v_w, state.q_wb, state.omega_b, kind, coeffs, t_s,
            memory.q0_wb if has_q0 else IDENTITY, has_q0, float(memory.h),
            self._gains_vector, margin, latency, in_flight, motors, self._estimate,
            self._estimate_next,
        )  # fmt: skip
        if self._flight_cpu_start is None:
            self._flight_cpu_start = time.process_time()
        if not holds(f_norm, margin):
            safe = self._assumption2_command(t_s, state, f_norm)
            self._sent(t_s + latency, safe)
            return self._pack(t_us, state, safe)
        if self.assumption2_fault:
            self.assumption2_fault = False
            self._event("assumption2_cleared", f"t = {t_s:.6f} s: |F| = {f_norm:.4g} m/s^2")
            self._statustext(f"|F| back above margin at t={t_s:.3f}s", 5)
        command = flat.command_of(record)
        self.report.time_tracker_s += time.perf_counter() - start
        if math.isfinite(command.thrust_n) and all(map(math.isfinite, command.torque_b_nm)):
            self.memory = flat.memory_of(record, motors_next)
            self._estimate, self._estimate_next = self._estimate_next, self._estimate
        else:
            self.report.nonfinite_commands += 1
            self._event("nonfinite_command", f"t = {t_s:.6f} s: {command}")
            self._statustext(f"fault: non-finite command at t={t_s:.3f}s, zero thrust", 3)
            command = ZERO_COMMAND
            record = flat.with_zero_command(record)
            self.memory = memory
        self._sent(t_s + latency, command)
        self._pending_mix = command if self.mixer_watch is not None else None
        self.report.steps += 1
        self.report.jumps += record[flat.JUMPED_AT] != 0.0
        self._last_record, self._record_t_us = record, t_us
        peaks = self._peaks
        peaks[0] = max(peaks[0], record[flat.POSITION_ERROR_AT])
        peaks[1] = max(peaks[1], record[flat.OMEGA_ERROR_AT])
        self._pending_log = (t_us, record)
        return self._pack(t_us, state, command)

    # -- latency (real time) ---------------------------------------------------------------
    def _latency_for(self, t_s: float) -> float:
        """``d`` for the state of time ``t_s`` answered now: ``tracker.latency_s`` if the
        configuration fixes it, else the TIMESYNC estimate (0 until the first answer), on the
        vehicle's physics grid (:mod:`link.latency`)."""
        fixed = self.params.latency_s
        if fixed == LATENCY_ESTIMATED:
            estimate = self.latency.latency_s(t_s, time.perf_counter())
        else:
            estimate = float(fixed)
        return on_grid(t_s, estimate, self.config.vehicle.physics_dt_s)

    def _sent(self, apply_at_s: float, command: Command) -> None:
        """Remember a command for the prediction (real time; lockstep needs none)."""
        if not self.options.lockstep:
            self._in_flight.append(SentCommand(apply_at_s, command))

    def _request_timesync(self, now: float) -> None:
        """Ask the vehicle its time every ``REQUEST_INTERVAL_S`` (real time)."""
        if now < self._next_timesync:
            return
        self._next_timesync = now + REQUEST_INTERVAL_S
        ts1 = time.perf_counter_ns()
        self._timesync_sent[ts1] = None
        while len(self._timesync_sent) > TIMESYNC_PENDING_KEPT:
            del self._timesync_sent[next(iter(self._timesync_sent))]
        self.link.send(self.codec.pack(messages.timesync_request(ts1)), self.vehicle_addr)

    def _timesync_answer(self, msg: Any, received_s: float) -> None:
        """The vehicle's answer: its simulated time ``tc1`` against our ``ts1``."""
        if msg.ts1 not in self._timesync_sent:
            self.report.timesync_refused += 1
            return
        del self._timesync_sent[msg.ts1]
        if self.latency.on_answer(msg.ts1 / 1e9, msg.tc1 / 1e9, received_s):
            self.report.timesync_answers += 1
        else:
            self.report.timesync_refused += 1

    def _pack(self, t_us: int, state: VehicleState, command: Command) -> bytes:
        self.last_state, self._state_t_us = state, t_us
        self.last_command = command
        start = time.perf_counter()
        packet = self.codec.pack_actuator_controls(
            t_us, command, self.armed, self.options.lockstep, self.scale
        )
        self.report.time_wire_s += time.perf_counter() - start
        return packet

    def send_command(self, packet: bytes) -> None:
        """Send a command to the vehicle, then count it for the mixer watch and log the step
        that made it (off the latency path)."""
        self.link.send(packet, self.vehicle_addr)
        if self._pending_mix is not None and self.mixer_watch is not None:
            command, self._pending_mix = self._pending_mix, None
            self.mixer_watch.add(actuator_controls.command_roundtrip(command, self.scale))
        if self._pending_log is not None:
            pending, self._pending_log = self._pending_log, None
            self._log_step(*pending)

    def _log_step(self, t_us: int, record: tuple[float, ...] | np.ndarray) -> None:
        if self.writer is None:
            return
        start = time.perf_counter()
        if isinstance(record, np.ndarray):
            self.writer.log_record_floats(t_us, self.params.jump_rule, record)
        else:
            self.writer.log_record(t_us, self.params.jump_rule, record)
        if record[flat.JUMPED_AT] != 0.0:
            h, h_before = int(record[flat.H_AT]), int(record[flat.H_BEFORE_AT])
            text = f"jump at t={t_us / 1e6:.3f}s: h {h_before:+d} -> {h:+d}"
            self._jump_texts.append(text)
            self._statustext(text)
        self.report.time_logging_s += time.perf_counter() - start

    # -- vehicle link ----------------------------------------------------------------------
    def _vehicle_states(self) -> list[tuple[int, VehicleState]]:
        """The states waiting now, decoded, and the link bookkeeping done for them."""
        states = self._decode_vehicle_states()
        self._heard_states(states)
        return states

    def _decode_vehicle_states(
        self, datagrams: list[bytes] | None = None
    ) -> list[tuple[int, VehicleState]]:
        """The states waiting now, or in ``datagrams`` already read (refusals counted)."""
        start = time.perf_counter()
        states = []
        if datagrams is None:
            datagrams = [data for data, _sender in self.link.receive()]
        for data in datagrams:
            hot = self.codec.parse_hot_frames(data)  # the usual datagrams: no message objects
            if hot is not None:
                for msg_id, fields in hot:  # the standard views ATTITUDE_QUATERNION, ...: not used
                    if msg_id == ids.ODOMETRY_ID:
                        self._take_state(states, odometry.state_from_odometry_fields, fields)
                continue
            for msg in self.codec.parse(data):
                if msg.get_msgId() == ids.HEARTBEAT_ID:
                    self._vehicle_heartbeat(msg)
                if msg.get_msgId() == ids.TIMESYNC_ID and msg.tc1 != 0:
                    self._timesync_answer(msg, time.perf_counter())
                if msg.get_msgId() == ids.ODOMETRY_ID:
                    self._take_state(states, odometry.state_from_odometry, msg)
        self.report.time_wire_s += time.perf_counter() - start
        return states

    def _heard_states(self, states: Sequence[tuple[int, object]]) -> None:
        """The link watch, the missed-state count and the vehicle's goodbye, after the
        states of one turn (in lockstep after they were answered: off the critical path)."""
        if states:
            now = time.monotonic()
            watch = self.vehicle_watch
            if watch.last_rx_s is None or watch.lost or watch.finished:
                self.vehicle_watch, change = watch.received(now)  # a change to tell now
                if change is not None:
                    self._link_change(change)
            self._last_state_s = now
            self._count_states(states)
        if self._vehicle_said_goodbye:  # after the states that came with it
            self._vehicle_said_goodbye = False
            if not self.vehicle_watch.finished:
                self.vehicle_watch = replace(self._caught_up_watch(), finished=True)
                self._event("vehicle_finished", "the vehicle ended its flight")
                t_s = (self._state_t_us or 0) / 1e6
                if self._vehicle_diverged:
                    self._statustext(f"flight ended at t={t_s:.3f}s: simulation diverged", 2)
                else:
                    self._statustext(f"flight finished at t={t_s:.3f}s")
                self._end_flight_cpu()

    def _take_state(
        self,
        states: list[tuple[int, VehicleState]],
        decode: Callable[[Any], tuple[int, VehicleState]],
        source: Any,
    ) -> None:
        """Append the decoded state, or count its refusal (reported rate-limited)."""
        found = self.rejections.decoded(decode, source)
        if found is None:
            self.report.rejected_states += 1
        else:
            states.append(found)

    def _end_flight_cpu(self) -> None:
        if self._flight_cpu_start is not None and not self.report.flight_cpu_s:
            self.report.flight_cpu_s = time.process_time() - self._flight_cpu_start

    def _vehicle_heartbeat(self, msg: Any) -> None:
        """A vehicle whose flight ended says so (POWEROFF): its silence is then no loss."""
        if msg.system_status == ids.MAV_STATE_POWEROFF:
            self._vehicle_said_goodbye = True
        elif msg.system_status == ids.MAV_STATE_FLIGHT_TERMINATION:
            self._vehicle_diverged = True  # the goodbye that follows says why

    def _lockstep_turn(self) -> ControllerTurn | None:
        """The compiled turn, where it makes the Python path's bytes: a plain vehicle link
        (no impairment, no signing)."""
        if self.link.impaired is not None or not self.codec.unsigned:
            return None
        return ControllerTurn(
            self._reference, self.failsafe.min_thrust_accel_m_s2, self.scale.thrust_scale_n,
            self.scale.torque_scale_nm,
        )  # fmt: skip

    def _take_turn(self, turn: ControllerTurn, n: int) -> bool:
        """:meth:`_on_state_lockstep` of the datagram ``turn.received[:n]`` in one compiled
        call (:mod:`runtime.controller_turn`) when it is a new state the tracker answers, with
        the bookkeeping after the command has left; False when the turn did not take it
        (nothing done: the Python path's)."""
        start = time.perf_counter()
        if not self._memory_synced:
            memory = self.memory or initial_memory(self.config.initial.h)
            applied = memory.applied if memory.applied is not None else self._hover
            turn.set_memory(memory.q0_wb, memory.h, applied)
            self._memory_synced = True
        seq = self.codec.mav.seq
        last = self.last_t_us
        status, t_us, length = turn.run(
            n, seq, -1 if last is None else last, self._gains_vector, self._estimate,
            self._estimate_next,
        )  # fmt: skip
        if status != TAKEN:
            return False
        stepped = time.perf_counter()
        packet = turn.out[:length].tobytes()
        self.link.send(packet, self.vehicle_addr)
        self.codec.mav.seq = (seq + 1) % 256
        self.report.time_wire_s += time.perf_counter() - stepped
        # what control(), _pack and send_command keep of a step, after it left
        self._in_turn = True  # the record, state, command and memory: the turn's from now
        self._estimate, self._estimate_next = self._estimate_next, self._estimate
        self.last_t_us, self.last_packet = t_us, packet
        self._state_t_us = self._record_t_us = t_us
        if self._flight_cpu_start is None:
            self._flight_cpu_start = time.process_time()
        record = turn.record
        report = self.report
        report.steps += 1
        report.compiled_turns += 1
        report.jumps += float(record[flat.JUMPED_AT]) != 0.0
        report.time_tracker_s += stepped - start
        peaks = self._peaks
        peaks[0] = max(peaks[0], float(record[flat.POSITION_ERROR_AT]))
        peaks[1] = max(peaks[1], float(record[flat.OMEGA_ERROR_AT]))
        if self.mixer_watch is not None:
            command = flat.command_of(record)  # numpy's float64 is a float
            self.mixer_watch.add(actuator_controls.command_roundtrip(command, self.scale))
        self._log_step(t_us, record)
        self._heard_states(((t_us, None),))
        return True

    def _on_state_lockstep(self, t_us: int, state: VehicleState) -> None:
        if self.last_t_us is not None and t_us == self.last_t_us and self.last_packet is not None:
            self.report.duplicate_states += 1
            if self.armed or self.last_diag is None:
                self.link.send(self.last_packet, self.vehicle_addr)
                return
        if self.last_t_us is not None and t_us < self.last_t_us:
            self.report.stale_states += 1
            return
        packet = self.control(t_us, state)
        if self.armed:
            self.last_t_us, self.last_packet = t_us, packet
        self.send_command(packet)

    # -- ground stations -------------------------------------------------------------------
    def _gcs_send(self, msg: Any) -> None:
        data = self.gcs_codec.pack(msg)
        for peer in list(self.gcs_peers):
            self.gcs.send(data, peer)

    def _statustext(self, text: str, severity: int = 6) -> None:
        for msg in messages.statustext(severity, text):
            self._gcs_send(msg)

    def _event(self, event: str, detail: str) -> None:
        log.info("%s %s", event, detail)
        if self.writer is not None:
            t_us = self.last_t_us or 0
            self.writer.write(
                schemas.LINK_EVENT,
                t_us * 1000,
                {"t_s": t_us / 1e6, "source": "controller", "event": event, "detail": detail},
            )

    def _serve_gcs(self, now: float) -> None:
        start = time.perf_counter()
        for data, sender in self.gcs.receive():
            msgs = self.gcs_codec.parse(data)
            if msgs:
                self.gcs_peers[sender] = now  # only a sender of valid MAVLink gets telemetry
                if sender not in self._heard_gcs:
                    self._heard_gcs.add(sender)
                    for text in self._jump_texts:  # what it missed before it was here
                        for m in messages.statustext(6, text + messages.REPLAYED):
                            self.gcs.send(self.gcs_codec.pack(m), sender)
            for msg in msgs:
                if self.gate is not None and not self._signed_ok(msg):
                    continue
                for reply in self.server.handle(msg, now_s=now - self.boot):
                    self.gcs.send(self.gcs_codec.pack(reply), sender)
        self._report_rejections(now)
        for msg_id in self.server.due(now - self.boot):
            msg = self._telemetry(msg_id, now)
            if msg is not None:
                for m in msg if isinstance(msg, list) else [msg]:
                    self._gcs_send(m)
        self.report.time_gcs_s += time.perf_counter() - start

    def _signed_ok(self, msg: Any) -> bool:
        """The signing check of a ground-station message; a refusal is counted, not answered."""
        assert self.gate is not None
        refused = self.gate.check(msg, time.time())
        if refused is None:
            return True
        source = f"{msg.get_srcSystem()}/{msg.get_srcComponent()}"
        self.gcs_rejections.count(refused, f"{msg.get_type()} from {source}: {refused}")
        return False

    def _report_rejections(self, now: float, final: bool = False) -> None:
        """Changed rejection counters: a ``/link`` event per link at most every
        ``REJECTIONS_LOG_S``, a STATUSTEXT at most every ``REJECTIONS_STATUSTEXT_S``."""
        when = math.inf if final else now
        for name, link, counter in (
            ("rejections", "vehicle link", self.rejections),
            ("gcs_rejections", "gcs link", self.gcs_rejections),
        ):
            counts = counter.due(when)
            if counts is not None:
                self._event(name, json.dumps({**counts, "last": counter.last_detail}))
            counts = counter.due(when, "statustext", REJECTIONS_STATUSTEXT_S)
            if counts is not None:
                self._statustext(f"{link} {summary(counts)}", 4)  # MAV_SEVERITY_WARNING

    def rejected_total(self) -> int:
        """Everything both links refused (SYS_STATUS ``errors_comm``)."""
        return self.rejections.total() + self.gcs_rejections.total()

    def system_status(self) -> int:
        if self.vehicle_watch.finished:
            return ids.MAV_STATE_POWEROFF  # the flight is over (ground stations: FLIGHT ENDED)
        if not self.vehicle_connected:
            return ids.MAV_STATE_BOOT if self.last_state is None else ids.MAV_STATE_CRITICAL
        if self.assumption2_fault or self.failsafe_since is not None:
            return ids.MAV_STATE_CRITICAL
        return ids.MAV_STATE_ACTIVE if self.armed else ids.MAV_STATE_STANDBY

    def _telemetry(self, msg_id: int, now: float) -> Any:
        """One telemetry message (or a list), None when there is nothing to say yet.

        With the named values goes the last tracker step in one message
        (:func:`link.messages.step_array`: its simulated time, position, reference, errors and
        their peaks since the previous one, ``h``, ``V2``, thrust), so a ground station shows
        the figures of one instant together. The named value ``t`` is the last state's time,
        which goes on while the tracker is idle (disarmed); ``pos_peak`` and ``w_peak`` are
        the largest values over the steps since the previous batch.
        """
        ms = int((now - self.boot) * 1000)
        if msg_id == ids.HEARTBEAT_ID:
            return messages.heartbeat(self.armed, self.system_status(), 0)
        if msg_id == ids.SYS_STATUS_ID:
            return messages.sys_status(
                healthy=self.vehicle_connected,
                drop_rate_comm_cpct=self.drop_rate_comm_cpct,
                errors_comm=self.errors_comm,
            )
        origin = self.options.origin
        if msg_id == ids.HOME_POSITION_ID:
            return messages.home_position(origin.lat_deg, origin.lon_deg, origin.alt_m)
        state, diag, ref = self.last_state, self.last_diag, self.last_ref
        if state is None:
            return None
        if msg_id == ids.GLOBAL_POSITION_INT_ID:
            return messages.global_position_int(
                ms, state, origin.lat_deg, origin.lon_deg, origin.alt_m
            )
        if msg_id == ids.ATTITUDE_ID:
            return messages.attitude(ms, state)
        if msg_id == ids.ATTITUDE_QUATERNION_ID:
            return messages.attitude_quaternion(ms, state)
        if msg_id == ids.LOCAL_POSITION_NED_ID:
            return messages.local_position_ned(ms, state)
        if diag is None or ref is None:
            return None
        if msg_id == ids.POSITION_TARGET_LOCAL_NED_ID:
            return messages.position_target_local_ned(ms, ref)
        if msg_id == ids.ATTITUDE_TARGET_ID:
            return messages.attitude_target(
                ms, diag.q0_wb, diag.omega0_b, diag.T0_n / self.scale.thrust_scale_n
            )
        if msg_id == ids.NAMED_VALUE_FLOAT_ID:
            pos_peak, w_peak = self._peaks
            self._peaks = [diag.position_error_m, diag.omega_error_rad_s]
            pos_peak = max(pos_peak, diag.position_error_m)
            w_peak = max(w_peak, diag.omega_error_rad_s)
            return [
                self._step_array(diag, ref, pos_peak, w_peak),
                messages.named_value_float(ms, "t", (self._state_t_us or 0) / 1e6),
                messages.named_value_float(ms, "h", float(diag.h)),
                messages.named_value_float(ms, "V2", diag.V2),
                messages.named_value_float(ms, "jumps", float(self.report.jumps)),
                messages.named_value_float(ms, "pos_err", diag.position_error_m),
                messages.named_value_float(ms, "w_err", diag.omega_error_rad_s),
                messages.named_value_float(ms, "pos_peak", pos_peak),
                messages.named_value_float(ms, "w_peak", w_peak),
                messages.named_value_float(ms, "latency", diag.latency_s),
                messages.named_value_float(ms, "horizon", diag.horizon_s),
                *(
                    messages.named_value_float(ms, name, share)
                    for name, share in (
                        self.mixer_watch.shares() if self.mixer_watch else {}
                    ).items()
                ),
            ]
        return None

    # -- loops ------------------------------------------------------------------------------
    def run(self, stop: StopFlag) -> ControllerReport:
        if self.options.log_path is not None:
            self.writer = process_log(
                self.options.log_path,
                self.config,
                command="ctl",
                name="controller",
                spool_only=self.options.log_spool_only,
                space_bytes=self.options.log_space_bytes,
            )
        try:
            with cyclic_gc_paused():
                if self.options.lockstep:
                    self._run_lockstep(stop)
                else:
                    self._run_realtime(stop)
        finally:
            self._end_flight_cpu()
            if self.failsafe_since is not None:
                self.report.failsafe_wall_s += time.monotonic() - self.failsafe_since
            self._report_rejections(time.monotonic(), final=True)
            if self.latency.ready:
                self.report.round_trip_s = self.latency.round_trip_s
            self.report.rejections = self.rejections.counts()
            self.report.gcs_rejections = self.gcs_rejections.counts()
            if self.gate is not None:
                self.report.gcs_signing = dict(self.gate.counters)
            if self.writer is not None:
                self.writer.close()
                self.report.log_error = self.writer.error
            self._goodbye()
            counters = self.link.impairment_counters
            if counters is not None:
                self.report.link_impairment = asdict(counters)
            self.link.close()
            self.gcs.close()
        return self.report

    def _step_array(
        self, diag: Diagnostics, ref: ReferenceSample, pos_peak: float, w_peak: float
    ) -> Any:
        """DEBUG_FLOAT_ARRAY ``ht_step``: the last tracker step as one message."""
        objects = self._last_objects()
        assert objects is not None
        p_ned, pd_ned = enu_to_ned(objects[0].p_w), enu_to_ned(ref.p_w)  # the step's own state
        values = {
            "p_n_m": p_ned[0], "p_e_m": p_ned[1], "p_d_m": p_ned[2],
            "pd_n_m": pd_ned[0], "pd_e_m": pd_ned[1], "pd_d_m": pd_ned[2],
            "pos_err_m": diag.position_error_m, "w_err_rad_s": diag.omega_error_rad_s,
            "pos_peak_m": pos_peak, "w_peak_rad_s": w_peak,
            "h": float(diag.h), "V2": diag.V2, "thrust": diag.T0_n / self.scale.thrust_scale_n,
            **_estimate_values(diag, self.params),
        }  # fmt: skip
        return messages.step_array(self._record_t_us or 0, values)

    def _goodbye(self) -> None:
        """The last HEARTBEAT, POWEROFF and disarmed: ground stations show the flight ended,
        not a lost link beside "armed"."""
        with contextlib.suppress(OSError, LinkError):
            self._gcs_send(messages.heartbeat(False, ids.MAV_STATE_POWEROFF, 0))

    def _run_lockstep(self, stop: StopFlag) -> None:
        next_gcs = 0.0
        spin_s = AdaptiveSpin(lockstep_spin_s(LOCKSTEP_SPIN_S))  # polls while polling pays
        watch = ReadyWatch([self.link, self.gcs])  # one epoll for both: cheaper than select
        self._turn = turn = self._lockstep_turn()
        try:
            while not stop.requested:
                if turn is not None and self.armed and not self.assumption2_fault:
                    # first the state (the vehicle waits for its answer), read as it is found
                    n, ready = watch.receive_first(self.link, turn.received, 0.01, spin_s)
                    if n is not None and not self._take_turn(turn, n):
                        self._states_lockstep([turn.received[:n].tobytes()])
                else:
                    ready = watch.wait(0.01, spin_s)
                    if self.link in ready:
                        self._states_lockstep()
                now = time.monotonic()
                self._watch_vehicle(now)
                # Ground stations are served on wall time: every 2 ms is enough for 50 Hz
                # streams and keeps the fast lockstep turn-around free of it.
                if self.gcs in ready or now >= next_gcs:
                    self._serve_gcs(now)
                    next_gcs = now + 0.002
        finally:
            watch.close()

    def _states_lockstep(self, datagrams: list[bytes] | None = None) -> None:
        """The Python path of a lockstep turn: the states waiting (or in ``datagrams``)
        decoded and answered, then the link's bookkeeping."""
        states = self._decode_vehicle_states(datagrams)
        for t_us, state in states:
            self._on_state_lockstep(t_us, state)
        self._heard_states(states)

    def _run_realtime(self, stop: StopFlag) -> None:
        """Step on each new state as it arrives, at most about ``rate_hz``.

        Like a flight stack's control module woken by its estimator, the step follows the
        arrival of a new state (latency is then the wire and the step, not a timer's phase);
        a state arriving sooner than 3/4 of a period after the last step waits for it, and a
        period and a half without any new state resends the last command (counted).
        """
        period = 1.0 / self.params.rate_hz
        yield_after_send = shares_a_cpu_under_fifo()
        last_step: float | None = None
        last_was_state = False
        while not stop.requested:
            now = time.perf_counter()
            fallback = (last_step + 1.5 * period) if last_step is not None else now + period
            earliest = (last_step + 0.75 * period) if last_step is not None else now
            has_new = self.latest is not None and self.latest[0] != self.latest_stepped
            wake = earliest if has_new else fallback
            ready = wait_readable([self.link, self.gcs], max(0.0, wake - now))
            if self.link in ready:
                states = self._vehicle_states()
                if states:
                    newest = max(states, key=lambda s: s[0])
                    if self.latest is None or newest[0] > self.latest[0]:
                        self.latest = newest
                    self.report.stale_states += len(states) - 1
            if self.gcs in ready:
                self._serve_gcs(time.monotonic())
            self._watch_vehicle(time.monotonic())
            self._request_timesync(time.monotonic())
            now = time.perf_counter()
            has_new = self.latest is not None and self.latest[0] != self.latest_stepped
            if has_new and now >= earliest:
                assert self.latest is not None
                t_us, state = self.latest
                self.last_packet = self.control(t_us, state)
                self.latest_stepped = t_us
                if self.armed:
                    self.last_t_us = t_us  # simulated time for telemetry and events
                if last_was_state and last_step is not None:
                    self._log_jitter(now - last_step - period)
                last_was_state = True
            elif self.latest is not None and now >= fallback:
                self.report.ticks_without_state += 1
                if self.failsafe_since is not None:
                    self.last_packet = self._failsafe_packet(self.latest[0])
                elif self.last_packet is None:
                    self.last_packet = self.control(*self.latest)
                last_was_state = False
            else:
                continue
            self.send_command(self.last_packet)
            if yield_after_send:
                os.sched_yield()  # the vehicle (same CPU, same priority) applies it now
            last_step = now
            self._serve_gcs(time.monotonic())

    def _log_jitter(self, jitter_s: float) -> None:
        self.report.jitter_s.append(jitter_s)
        if self.writer is not None and self.armed:
            t_us = self.latest[0] if self.latest else 0
            self.writer.write(
                schemas.CONTROLLER_TIMING,
                t_us * 1000,
                {"t_s": t_us / 1e6, "jitter_s": jitter_s, "wall_time_s": time.time()},
            )


def _estimate_values(diag: Diagnostics, params: TrackerParams) -> dict[str, float]:
    """The estimate of a step as the ground stations get it (:data:`link.messages.
    STEP_ARRAY_FIELDS`): the mass, the unmodelled force (NED) and torque (FRD) it stands for
    on the estimated model, and the inertia factors."""
    m = diag.mass_estimate_kg
    a = diag.accel_estimate_w
    force = enu_to_ned((m * a[0], m * a[1], m * a[2]))
    J, s, alpha = params.inertia_kg_m2, diag.inertia_factor_b, diag.alpha_estimate_b
    tau = [sum(J[i][j] * math.sqrt(s[i] * s[j]) * alpha[j] for j in range(3)) for i in range(3)]
    tau_frd = flu_to_frd((tau[0], tau[1], tau[2]))
    return {
        "m_model_kg": params.mass_kg, "m_est_kg": m,
        "push_n_n": force[0], "push_e_n": force[1], "push_d_n": force[2],
        "torque_x_nm": tau_frd[0], "torque_y_nm": tau_frd[1], "torque_z_nm": tau_frd[2],
        "j_fx": s[0], "j_fy": s[1], "j_fz": s[2],
    }  # fmt: skip


def run(config: RunConfig, options: ControllerOptions) -> int:
    """Run the controller until the vehicle's flight ends or a signal; returns the exit code."""
    loop = partial(Controller, config, options)
    serve("controller", config, loop, lockstep=options.lockstep, omit=("jitter_s",))
    return 0
