"""``hytrack sitl``: the vehicle process.

Why one file of over 600 lines: :class:`Vehicle` is one process's state machine. Its link,
its failsafe and its two loops (lockstep, real time) read and change the same state at every
turn (the state, the time, the last answer, the link watch); what it shares with the
controller lives in :mod:`runtime` and :mod:`link`.

The eq. (2) model at its physics rate, talking MAVLink over UDP to the controller:

* sends ODOMETRY (#331, pose NED, twist body FRD, ``time_usec`` = simulated time) once per
  control period, ATTITUDE_QUATERNION and LOCAL_POSITION_NED at a lower rate for anyone
  listening, and a HEARTBEAT every wall second;
* applies HIL_ACTUATOR_CONTROLS (#93) it receives, after its actuator model.

Lockstep (default): the vehicle advances one control period only when the command answering
its last state (same ``time_usec``) has arrived. Nobody reads the wall clock for the dynamics,
so a run is deterministic. A lost state or command is recovered by resending the state after
``resend_timeout_s`` (counted); stale and duplicate commands are recognized by ``time_usec``
and dropped (counted). The usual turn (the armed answer to the state sent) is one compiled
call from the command's datagram to the next state's bytes (:mod:`runtime.vehicle_turn`),
the log after the state has left.

Real time: the physics advances with the wall clock; the latest command applies from its
arrival; latency (state sent -> command applied) is recorded.

Both modes hold the vehicle at ``t = 0`` until the first *armed* command arrives, so a run
starts when the controller is armed, not when the process starts. In lockstep the vehicle also
holds whenever the controller answers disarmed mid-flight: simulated time stands still until
it is armed again (at tens of times real time, a second's disarm from a ground station would
otherwise drop the vehicle for a minute of simulated time). In real time a disarmed vehicle
gets zero thrust and falls, as a real one would.

A state that leaves what the wire can carry (non-finite, or beyond ``bounds.MAX_POSITION_M``,
``MAX_SPEED_M_S``, ``MAX_RATE_RAD_S``: a simulation blown up) ends the run with a message and
exit code 4.

Failsafe (``[failsafe]``, :mod:`runtime.failsafe`): a controller that has not answered for
``failsafe_s`` of wall time is *lost*: reported (``/link`` event, STATUSTEXT and a CRITICAL
heartbeat on this link, the report). In real time the vehicle then flies its own failsafe
(:func:`runtime.failsafe.brake_hover` on its true state); in lockstep it keeps waiting and
resending. Either way, once lost, it takes only an *armed* command back (a restarted controller
answers disarmed until a ground station arms it): disarmed answers keep the failsafe (real
time) or keep it waiting (lockstep). After ``give_up_s`` without any answer it stops (exit
code 3). When its flight ends it sends a POWEROFF heartbeat, so the controller does not take
the silence that follows for a lost link.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path
from typing import Any, TypeVar

from base.loop import Command, VehicleState
from link import actuator_controls, ids, messages, odometry
from link.codec import Codec
from link.impair import Impairment
from link.pair import (
    CONTROLLER_COMPID,
    CONTROLLER_SYSID,
    VEHICLE_COMPID,
    VEHICLE_SYSID,
    PairPorts,
)
from link.rejections import RejectionCounter
from link.udp import AdaptiveSpin, Turnstile, UdpEndpoint, wait_readable_by
from logs import schemas
from logs.logsink import OffloadedWriter
from plant.actuators import ActuatorModel, actuate, hover_rotors, rotors_message
from plant.disturbance import disturbance_message
from plant.dynamics import pack, unpack
from plant.hotstep import advance, step_constants
from plant.noise import measured
from runtime.config import RunConfig
from runtime.failsafe import LinkChange, LinkWatch, brake_hover
from runtime.process import (
    StopFlag,
    cyclic_gc_paused,
    lockstep_spin_s,
)
from runtime.shell import process_log, serve
from runtime.vehicle_turn import TAKEN, VehicleTurn

log = logging.getLogger(__name__)

LOCKSTEP_SPIN_S = 0.0003
"""In lockstep, poll this long for the controller's answer before sleeping (udp.wait_readable),
unless pinned to one CPU (process.lockstep_spin_s)."""
REALTIME_SEND_POLL_S = 0.0004
"""Real time: before the physics step that ends a control period (and sends the state), poll
this long rather than sleep, so the state leaves on time (udp.wait_readable_by)."""
STANDARD_VIEW_EVERY = 25
"""ATTITUDE_QUATERNION and LOCAL_POSITION_NED go out every this many control periods (10 Hz)."""

Controls = tuple[float, float, float, float]
"""HIL_ACTUATOR_CONTROLS ``controls[0..3]`` as sent (thrust, torque FRD, over their scales)."""
A = TypeVar("A")
T = TypeVar("T")
Decoder = Callable[[A, actuator_controls.ActuatorScale], tuple[int, T, bool, bool]]
"""A command decoder of :mod:`link.actuator_controls`: ``(time_usec, command, armed, lockstep)``."""


@dataclass(frozen=True)
class VehicleOptions:
    ports: PairPorts = field(default_factory=PairPorts)
    lockstep: bool = True
    resend_timeout_s: float = 0.02
    log_path: Path | None = None
    log_spool_only: bool = False
    """Keep the log's spool for another process to write from (``hytrack fly``'s run.mcap)."""
    log_space_bytes: int | None = None
    """Fault injection for tests: the room the log's spool has [bytes], as on a disk that
    fills (``--spool-space-bytes``); None: the disk's own."""
    hold_until_armed: bool = True
    impairment: Impairment | None = None
    """Seeded loss, delay, ... of what this process sends to the controller (``--impair``)."""


@dataclass
class VehicleReport:
    steps: int = 0
    compiled_turns: int = 0
    """Lockstep: control periods flown by the compiled turn (:mod:`runtime.vehicle_turn`); the
    rest took the Python path (an impaired or signed link, a refused, stale or disarmed
    command, a state the wire cannot carry)."""
    resends: int = 0
    stale_commands: int = 0
    rejected_commands: int = 0
    bad_frames: int = 0
    rejections: dict[str, int] = field(default_factory=dict)
    """What the link refused, by reason (``link.rejections.REJECT_REASONS``)."""
    overruns: int = 0
    latencies_s: list[float] = field(default_factory=list)
    timesync_answers: int = 0
    """TIMESYNC requests of the controller answered (real time: its latency estimate)."""
    finished: bool = False
    gave_up: bool = False
    controller_losses: int = 0
    """Times the controller was silent for ``failsafe.failsafe_s`` (wall)."""
    failsafe_wall_s: float = 0.0
    """Wall time in failsafe (real time: brake and hover; lockstep: waiting for an armed
    command)."""
    longest_silence_s: float = 0.0
    """Longest wall time between two answers of the controller, after the first."""
    flight_wall_s: float = 0.0
    """Wall time from the first armed command to the end of the flight (the hold before arming
    and the writing of the log after it excluded)."""
    flight_cpu_s: float = 0.0
    """CPU time of this process over ``flight_wall_s`` (its log process not included): with
    both processes on one CPU (``--pin-cpu``), the two add up to the lockstep step time."""
    diverged: bool = False
    """The state left what the wire can carry (the run stopped, exit code 4)."""
    log_finish_s: float = 0.0
    """Wall time from the end of the flight until the log was written (0 without a log)."""
    time_physics_s: float = 0.0
    time_wire_s: float = 0.0
    time_logging_s: float = 0.0
    link_impairment: dict[str, int] | None = None
    """What ``--impair`` did to the datagrams sent (``link.impair.ImpairmentCounters``)."""
    log_error: str | None = None
    """Why the log ended early (its process went away), None when it was written whole."""


class Vehicle:
    """The simulated vehicle: state, actuator model, and its side of the link."""

    def __init__(self, config: RunConfig, options: VehicleOptions) -> None:
        self.config = config
        self.options = options
        ic = config.initial
        self.x = pack(ic.p_w, ic.v_w, ic.q_wb, ic.omega_b)
        self.model = config.vehicle.model()
        self.actuators = ActuatorModel.from_params(config.vehicle)
        self.rotors = hover_rotors(config.vehicle)
        self._applied: tuple[Command, int] = (Command(0.0, (0.0, 0.0, 0.0)), 0)
        """Real time: the last command applied and the actuator flags of the period so far."""
        """Thrust of each rotor [N] (quad-X, :mod:`plant.rotors`; unused with ideal
        actuators)."""
        self.scale = actuator_controls.ActuatorScale.from_vehicle(config.vehicle)
        self._noise = config.noise.vector()
        self._noise_on = not config.noise.is_off
        self.codec = Codec(
            VEHICLE_SYSID, VEHICLE_COMPID, accept_from=(CONTROLLER_SYSID, CONTROLLER_COMPID)
        )
        self.rejections = RejectionCounter(self.codec)
        self.endpoint = UdpEndpoint(
            options.ports.host, options.ports.vehicle, impairment=options.impairment
        )
        self.turnstile = Turnstile(self.endpoint)
        self.controller = (options.ports.host, options.ports.controller)
        self.period_us = config.control_period_us
        self.substeps = config.substeps
        self.dt_phys = config.vehicle.physics_dt_s
        self._disturbance = config.disturbance.vector()
        """``[disturbance]`` (:mod:`plant.disturbance`): the wrench on the vehicle."""
        self._disturbance_on = not config.disturbance.is_off
        self._step_constants = step_constants(
            self.model, self.scale, self.actuators, self.dt_phys, self._disturbance
        )
        self.k = 0  # control periods elapsed
        self.report = VehicleReport()
        self.writer: OffloadedWriter | None = None
        self._last_heartbeat = -math.inf
        self._last_command_wall = time.monotonic()
        self._last_answer_s: float | None = None
        """Wall time (monotonic) of the controller's last answer; None before the first. The
        link watch catches up with it only when it is asked (``_watch_controller``)."""
        self._armed_seen = False
        self._held = False
        """Lockstep: the last answer was disarmed, so the vehicle holds (resends are no loss)."""
        self._armed_at: float | None = None
        self._start_wall: float | None = None
        """Real time: ``perf_counter`` at simulated time 0 (the armed start)."""
        self._armed_cpu_s = 0.0
        """``time.process_time()`` at ``_armed_at``."""
        self.failsafe = config.failsafe
        self.controller_watch = LinkWatch(config.failsafe.failsafe_s)
        self.failsafe_since: float | None = None
        """Wall time (monotonic) the failsafe began; None when not in failsafe."""

    # -- wire ----------------------------------------------------------------------------
    @property
    def t_us(self) -> int:
        return self.k * self.period_us

    def state(self) -> VehicleState:
        p, v, q, w = unpack(self.x)
        return VehicleState(p, v, q, w)

    def measured_state(self) -> VehicleState:
        """The state as sent: measured with ``[noise]`` at step ``k`` (:mod:`plant.noise`;
        the true state when it is off)."""
        if not self._noise_on:
            return self.state()
        return VehicleState(*measured(*unpack(self.x), self.k, self._noise))

    def send_state(self) -> float:
        """Send the state at ``t_us`` (and the standard views when due); returns the wall
        time the state left."""
        start = time.perf_counter()
        self.endpoint.send(
            self.codec.pack_odometry(self.t_us, self.measured_state()), self.controller
        )
        now = time.perf_counter()
        self.send_standard_views()
        self.report.time_wire_s += time.perf_counter() - start
        return now

    def send_standard_views(self) -> None:
        """ATTITUDE_QUATERNION and LOCAL_POSITION_NED every ``STANDARD_VIEW_EVERY`` control
        periods, in a datagram of their own that follows the state's (so the state's datagram
        is one lone hot frame for the controller's fast decoder)."""
        if self.k % STANDARD_VIEW_EVERY == 0:
            ms = self.t_us // 1000
            state = self.state()
            data = self.codec.pack(messages.attitude_quaternion(ms, state))
            data += self.codec.pack(messages.local_position_ned(ms, state))
            self.endpoint.send(data, self.controller)

    def heartbeat(self, now: float) -> None:
        """A HEARTBEAT every wall second, and with it the rejection counters if they changed."""
        if now - self._last_heartbeat >= 1.0:
            lost = self.failsafe_since is not None or self.controller_watch.lost
            status = ids.MAV_STATE_CRITICAL if lost else ids.MAV_STATE_ACTIVE
            self.endpoint.send(self.codec.pack(messages.vehicle_heartbeat(status)), self.controller)
            self._last_heartbeat = now
            self.log_rejections(now)

    def log_rejections(self, now: float) -> None:
        """The counters as one ``/link`` event ``rejections``, if they changed (at most 1 Hz)."""
        counts = self.rejections.due(now)
        if counts is not None:
            self._event("rejections", json.dumps({**counts, "last": self.rejections.last_detail}))

    def statustext(self, severity: int, text: str) -> None:
        """STATUSTEXT on this process's link (to the controller's port)."""
        for msg in messages.statustext(severity, text):
            self.endpoint.send(self.codec.pack(msg), self.controller)

    # -- failsafe ----------------------------------------------------------------------------
    def _heard_controller(self, now: float) -> None:
        """An answer to one of our states arrived (armed or not) at ``now`` (monotonic): the
        controller is alive.

        Once per control step: while the link is up, only the time is kept, and the link
        watch takes it when it is next asked (:meth:`_watch_controller`).
        """
        last = self._last_answer_s
        if last is not None and now - last > self.report.longest_silence_s:
            self.report.longest_silence_s = now - last
        self._last_command_wall = self._last_answer_s = now
        if last is None or self.controller_watch.lost:
            self.controller_watch, change = self.controller_watch.received(now)
            if change is not None:
                self._link_change(change)

    def _watch_controller(self) -> None:
        """Each loop turn: a silent controller becomes lost (and, once flying, the failsafe).

        Not while datagrams wait to be read: after this process itself was kept off the CPU,
        the answers are in the socket, not missing.
        """
        now = time.monotonic()
        watch = self.controller_watch
        if now - self._last_command_wall <= watch.timeout_s:
            return  # not due (LinkWatch.due), without building the caught-up watch
        self.controller_watch = watch = watch.caught_up(self._last_answer_s)
        if not watch.due(now) or self.turnstile.wait(0.0):
            return
        self.controller_watch, change = watch.tick(now)
        if change is not None:
            self._link_change(change)

    def _link_change(self, change: LinkChange) -> None:
        self._last_heartbeat = -math.inf  # the next turn tells the new status
        if change.kind == "recovered":
            self._event("controller_recovered", f"answering again after {change.silent_s:.3f} s")
            self.statustext(5, f"controller back after {change.silent_s:.2f}s")
            return
        self.report.controller_losses += 1
        self._event("controller_lost", f"no command for {change.silent_s:.3f} s (wall)")
        if not self._armed_seen:
            self.statustext(2, "controller lost before arming")
            return
        self.failsafe_since = time.monotonic()
        if self.options.lockstep:
            action = "waiting for an armed command"
        else:
            action = "failsafe: brake and hover"
        self._event("failsafe_on", action)
        self.statustext(2, f"controller lost: {action}")

    def _end_failsafe(self) -> None:
        """An armed command after a loss: back to the controller's commands."""
        assert self.failsafe_since is not None
        held = time.monotonic() - self.failsafe_since
        self.report.failsafe_wall_s += held
        self.failsafe_since = None
        self._last_heartbeat = -math.inf
        self._event("failsafe_off", f"armed commands again after {held:.3f} s")
        self.statustext(5, f"failsafe off after {held:.2f}s")

    def _goodbye(self) -> None:
        """The flight is over (or stopped): say so, so the silence is not taken for a loss
        (three copies: a lossy link may drop one); a diverged simulation says so first
        (FLIGHT_TERMINATION)."""
        goodbye = self.codec.pack(messages.vehicle_heartbeat(ids.MAV_STATE_POWEROFF))
        if self.report.diverged:  # first why: the controller tells its ground stations
            why = messages.vehicle_heartbeat(ids.MAV_STATE_FLIGHT_TERMINATION)
            self.endpoint.send(self.codec.pack(why), self.controller)
        for _ in range(3):
            self.endpoint.send(goodbye, self.controller)

    def failsafe_command(self) -> Command:
        """:func:`runtime.failsafe.brake_hover` on the true state (real-time failsafe)."""
        v = self.config.vehicle
        state = self.state()
        return brake_hover(
            state.v_w, state.q_wb, state.omega_b, v.mass_kg, v.gravity_m_s2, v.inertia_kg_m2
        )

    def commands(self) -> list[tuple[int, Command, bool]]:
        """Decoded HIL_ACTUATOR_CONTROLS waiting now: ``(time_usec, command, armed)``.

        A datagram that is one lone valid command frame takes the codec's fast path
        (``parse_hot``: no message object); anything else goes through ``parse``, which counts
        what it drops. Both decoders make the same checks and refusals.
        """
        start = time.perf_counter()
        out = self._received(
            actuator_controls.command_from_actuator_fields,
            actuator_controls.command_from_actuator_controls,
        )
        self.report.time_wire_s += time.perf_counter() - start
        return out

    def answers(self, datagrams: list[bytes] | None = None) -> list[tuple[int, Controls, bool]]:
        """:meth:`commands` for the lockstep step: ``(time_usec, controls[0..3], armed)``, the
        controls as sent (:func:`plant.hotstep.advance` decodes them); same checks, same
        counts. ``datagrams``: these, already read, instead of what waits in the socket."""
        start = time.perf_counter()
        out = self._received(_controls_of_fields, _controls_of_message, datagrams)
        self.report.time_wire_s += time.perf_counter() - start
        return out

    def _received(
        self,
        hot_decode: Decoder[Sequence[Any], T],
        msg_decode: Decoder[Any, T],
        datagrams: list[bytes] | None = None,
    ) -> list[tuple[int, T, bool]]:
        """Every HIL_ACTUATOR_CONTROLS waiting now (or in ``datagrams``) through ``hot_decode``
        (a lone valid frame: ``parse_hot`` fields) or ``msg_decode`` (``parse``, which counts
        what it drops); refusals counted."""
        out: list[tuple[int, T, bool]] = []
        codec = self.codec
        if datagrams is None:
            datagrams = [data for data, _ in self.turnstile.receive()]
        for data in datagrams:
            hot = codec.parse_hot(data)
            if hot is not None:
                if hot[0] == ids.HIL_ACTUATOR_CONTROLS_ID:
                    self._take(out, hot_decode, hot[1])
                continue  # a lone ODOMETRY frame: not for the vehicle, as below
            for msg in codec.parse(data):
                if msg.get_msgId() == ids.HIL_ACTUATOR_CONTROLS_ID:
                    self._take(out, msg_decode, msg)
                elif msg.get_msgId() == ids.TIMESYNC_ID and msg.tc1 == 0:
                    self._answer_timesync(msg.ts1)
        self.report.bad_frames = codec.bad_frames
        return out

    def _take(self, out: list[tuple[int, T, bool]], decode: Decoder[Any, T], what: Any) -> None:
        """Append the command ``decode`` finds in ``what``, or count its refusal (logged by
        :meth:`heartbeat`, rate-limited)."""
        found = self.rejections.decoded(decode, what, self.scale)
        if found is None:
            self.report.rejected_commands += 1
            return
        t_us, command, armed, _ = found
        out.append((t_us, command, armed))

    def _answer_timesync(self, ts1: int) -> None:
        """A TIMESYNC request from the controller: our clock is simulated time [ns], which in
        real time runs with the wall clock from the armed start (``link.latency``).
        Before the start, and in lockstep, there is no such clock: no answer."""
        if self._start_wall is None or self.options.lockstep:
            return
        now_ns = round((time.perf_counter() - self._start_wall) * 1e9)
        reply = self.codec.pack(messages.timesync_reply(max(now_ns, 1), ts1))  # tc1 = 0 asks
        self.endpoint.send(reply, self.controller)
        self.report.timesync_answers += 1

    # -- physics and log -------------------------------------------------------------------
    def apply(self, command: Command, n_phys_steps: int, step0: int) -> None:
        """``n_phys_steps`` physics steps with ``command``, from physics step ``step0``."""
        start = time.perf_counter()
        args = (self.x, self.rotors, command.thrust_n, command.torque_b_nm, self.model,
                self.actuators, self.dt_phys, n_phys_steps)  # fmt: skip
        if self._disturbance_on:  # (off, the call without it: a microsecond less)
            self.x, self.rotors, _, _, flags = actuate(*args, step0, self._disturbance)
        else:
            self.x, self.rotors, _, _, flags = actuate(*args)
        self._applied = (command, self._applied[1] | flags)  # flags of the period so far
        self.report.time_physics_s += time.perf_counter() - start

    def log_rotors(self, t_us: int, command: Command, flags: int) -> None:
        """``/sitl/rotors`` for the period that ends at ``t_us`` (quad-X vehicles only)."""
        if self.writer is None or not self.actuators.quadx:
            return
        message = rotors_message(
            t_us / 1e6, self.rotors, command.thrust_n, command.torque_b_nm, flags,
            self.actuators.rotors,
        )  # fmt: skip
        self.writer.write(schemas.ROTORS, t_us * 1000, message)

    def log_truth(self, t_us: int) -> None:
        if self.writer is None:
            return
        start = time.perf_counter()
        self.writer.log_state_x(schemas.GROUND_TRUTH, t_us, self.x)
        self.log_disturbance(t_us)
        self.report.time_logging_s += time.perf_counter() - start

    def log_disturbance(self, t_us: int) -> None:
        """``/sitl/disturbance`` at ``t_us`` (a control period's start), when there is one."""
        if self.writer is None or not self._disturbance_on:
            return
        step = t_us // self.period_us * self.substeps
        message = disturbance_message(t_us / 1e6, step, self.dt_phys, self._disturbance)
        self.writer.write(schemas.DISTURBANCE, t_us * 1000, message)

    def lockstep_step(self, controls: Controls) -> float | None:
        """Advance one control period with the command whose HIL_ACTUATOR_CONTROLS
        ``controls[0..3]`` (checked) are ``controls`` and send the new state: the wall time
        (``perf_counter``) it left, or None when the state left what the wire can carry.

        The critical path of the lockstep pair, from the command to the state sent, is one
        compiled call (:func:`plant.hotstep.advance`: the command's decoding, limits, eq. (2),
        the wire floats), the divergence check on those floats and the ODOMETRY bytes made
        from them; the standard views and the ground-truth log come after the state has left.
        """
        start = time.perf_counter()
        self.x, self.rotors, floats, flags = advance(
            self.x, self.rotors, controls, self._step_constants, self.substeps,
            self.k * self.substeps,
        )  # fmt: skip
        self.k += 1
        if self._noise_on:  # the wire floats of the measured state, not the true one
            floats = odometry.state_to_wire_floats(*measured(*unpack(self.x), self.k, self._noise))
        if not odometry.floats_fit_the_wire(floats):
            self._report_divergence()
            return None
        t_us = self.k * self.period_us
        physics_done = time.perf_counter()
        self.endpoint.send(self.codec.pack_odometry_floats(t_us, floats), self.controller)
        sent = time.perf_counter()
        self._after_state_sent(t_us, controls, flags, start, physics_done, sent)
        return sent

    def _turn(self, turn: VehicleTurn, n: int) -> float | None:
        """:meth:`lockstep_step` in one compiled call (:mod:`runtime.vehicle_turn`) when the
        datagram ``turn.received[:n]`` is the armed answer to the state sent, with the
        bookkeeping after the new state has left: the wall time it left, or None (nothing
        done: the Python path takes the datagram)."""
        start = time.perf_counter()
        seq = self.codec.mav.seq
        status, length, x, rotors, flags, controls = turn.run(n, seq, self.k, self.x, self.rotors)
        if status != TAKEN:
            return None
        physics_done = time.perf_counter()
        self.endpoint.send(turn.out[:length].tobytes(), self.controller)
        sent = time.perf_counter()
        self.codec.mav.seq = (seq + 1) % 256
        self.x, self.rotors = x, rotors
        self._heard_controller(time.monotonic())  # an answer to our state: alive
        self._held = False
        self.k += 1
        self.report.compiled_turns += 1
        self._after_state_sent(self.t_us, controls, flags, start, physics_done, sent)
        return sent

    def _after_state_sent(
        self, t_us: int, controls: Controls, flags: int, start: float, stepped: float, sent: float
    ) -> None:
        """After a lockstep state left: the standard views when due, the ground truth, the
        disturbance and the rotors logged, the step's times counted."""
        views_done = sent
        if self.k % STANDARD_VIEW_EVERY == 0:
            self.send_standard_views()
            views_done = time.perf_counter()
        report = self.report
        report.time_physics_s += stepped - start
        report.time_wire_s += views_done - stepped
        if self.writer is not None:
            self.writer.log_state_x(schemas.GROUND_TRUTH, t_us, self.x)
            self.log_disturbance(t_us)
            if self.actuators.quadx:
                thrust, torque = actuator_controls.command_of_controls(
                    controls, self.scale.thrust_scale_n, self.scale.torque_scale_nm
                )
                self.log_rotors(t_us, Command(thrust, torque), flags)
            report.time_logging_s += time.perf_counter() - views_done

    def log_latency(self, t_us: int, latency_s: float) -> None:
        self.report.latencies_s.append(latency_s)
        if self.writer is not None:
            self.writer.write(
                schemas.VEHICLE_TIMING,
                t_us * 1000,
                {"t_s": t_us / 1e6, "latency_s": latency_s, "wall_time_s": time.time()},
            )

    def _event(self, event: str, detail: str) -> None:
        log.debug("%s: %s", event, detail)
        if self.writer is not None:
            self.writer.write(
                schemas.LINK_EVENT,
                self.t_us * 1000,
                {"t_s": self.t_us / 1e6, "source": "vehicle", "event": event, "detail": detail},
            )

    def _controller_silent(self) -> bool:
        return time.monotonic() - self._last_command_wall > self.failsafe.give_up_s

    # -- loops ------------------------------------------------------------------------------
    def run(self, stop: StopFlag) -> VehicleReport:
        try:
            return self._run(stop)
        finally:
            self.endpoint.close()

    def _run(self, stop: StopFlag) -> VehicleReport:
        with cyclic_gc_paused(), self._log():
            try:
                if self.options.lockstep:
                    self._run_lockstep(stop)
                else:
                    self._run_realtime(stop)
            finally:
                self._goodbye()  # before the log closes, which takes a while
                self.log_rejections(math.inf)
                loop_end = time.perf_counter()
                loop_end_cpu_s = time.process_time()
        self.report.log_finish_s = time.perf_counter() - loop_end
        if self.failsafe_since is not None:
            self.report.failsafe_wall_s += time.monotonic() - self.failsafe_since
        self.report.rejections = self.rejections.counts()
        self.report.bad_frames = self.codec.bad_frames
        if self._armed_at is not None:
            self.report.flight_wall_s = loop_end - self._armed_at
            self.report.flight_cpu_s = loop_end_cpu_s - self._armed_cpu_s
        self.report.steps = self.k
        if self.writer is not None:
            self.report.log_error = self.writer.error
        counters = self.endpoint.impairment_counters
        if counters is not None:
            self.report.link_impairment = asdict(counters)
        return self.report

    def _log(self) -> OffloadedWriter | _NoLog:
        if self.options.log_path is None:
            return _NoLog()
        self.writer = process_log(
            self.options.log_path,
            self.config,
            command="sitl",
            name="vehicle",
            spool_only=self.options.log_spool_only,
            space_bytes=self.options.log_space_bytes,
        )
        return self.writer

    def _lockstep_turn(self) -> VehicleTurn | None:
        """The compiled turn, where it makes the Python path's bytes: a plain link (no
        impairment, no signing)."""
        if self.endpoint.impaired is not None or not self.codec.unsigned:
            return None
        return VehicleTurn(
            self._step_constants, self.substeps, self.period_us,
            self._noise if self._noise_on else None,
        )  # fmt: skip

    def _flying(self, n_steps: int) -> bool:
        """Lockstep, armed and answered, not held nor in failsafe, with periods to fly: the
        next answer may take the compiled turn."""
        return (
            self._armed_seen and not self._held and self.failsafe_since is None
            and self.k < n_steps
        )  # fmt: skip

    def _run_lockstep(self, stop: StopFlag) -> None:
        n_steps = self.config.n_steps
        turn = self._lockstep_turn()
        spin_s = AdaptiveSpin(lockstep_spin_s(LOCKSTEP_SPIN_S))  # polls while polling pays
        self.log_truth(0)
        sent = self.send_state()
        while not stop.requested:
            now = time.perf_counter()
            self.heartbeat(now)
            self._watch_controller()
            wait = self.options.resend_timeout_s - (now - sent)
            if wait <= 0:
                if self._controller_silent():
                    self.report.gave_up = True
                    self._event("gave_up", f"no command for {self.failsafe.give_up_s:g} s")
                    return
                if self._armed_seen and not self._held:
                    self.report.resends += 1
                    if not self.controller_watch.lost:  # one event for the loss, not per resend
                        self._event("resend", f"no command for t = {self.t_us} us")
                sent = self.send_state()
                continue
            datagrams = None
            if turn is not None and self._flying(n_steps):
                n = self.turnstile.receive_into(turn.received, wait, spin_s)  # read as found
                if n is None:
                    continue
                step_sent = self._turn(turn, n)
                if step_sent is not None:
                    sent = step_sent
                    continue
                datagrams = [turn.received[:n].tobytes()]  # the Python path's
            elif not self.turnstile.wait(wait, spin_s):
                continue
            for t_us, controls, armed in self.answers(datagrams):
                if t_us != self.t_us:
                    self.report.stale_commands += 1
                    continue
                self._heard_controller(time.monotonic())  # an answer to our state: alive
                self._held = not armed and self.options.hold_until_armed
                if not armed and self.options.hold_until_armed:
                    continue  # disarmed: hold (at t = 0 until the first arm, or mid-flight)
                if self.failsafe_since is not None:
                    if not armed:
                        continue  # after a loss, wait for an armed controller
                    self._end_failsafe()
                if not self._armed_seen:
                    self._armed_seen, self._armed_at = True, time.perf_counter()
                    self._armed_cpu_s = time.process_time()
                if self.k >= n_steps:
                    self.report.finished = True
                    return
                step_sent = self.lockstep_step(controls)
                if step_sent is None:
                    return  # diverged
                sent = step_sent

    def _diverged(self) -> bool:
        """True (and the run ends, reported) when the state left what the wire can carry.

        A simulation blown up (:func:`link.odometry.state_fits_the_wire` false: non-finite,
        or beyond ``bounds.MAX_POSITION_M``, ``MAX_SPEED_M_S``, ``MAX_RATE_RAD_S`` as sent)
        cannot be sent, or the controller would refuse it: the vehicle stops with a message
        (exit code 4) instead of failing on the wire.
        """
        if odometry.state_fits_the_wire(self.state()):
            return False
        self._report_divergence()
        return True

    def _report_divergence(self) -> None:
        state = self.state()
        detail = f"t = {self.t_us / 1e6:.3f} s: p_w {state.p_w}, v_w {state.v_w},"
        detail += f" omega_b {state.omega_b}"
        self.report.diverged = True
        self._event("diverged", detail)
        log.error("the simulation diverged at %s", detail)

    def _run_realtime(self, stop: StopFlag) -> None:
        n_phys = self.config.n_steps * self.substeps
        j = 0  # physics steps elapsed
        self.log_truth(0)
        run = _RealtimeRun(Command(0.0, (0.0, 0.0, 0.0)), {0: self.send_state()})
        next_resend = run.sent_at[0] + self.options.resend_timeout_s
        while not stop.requested and j < n_phys:
            now = time.perf_counter()
            self.heartbeat(now)
            self._watch_controller()
            start_wall = self._start_wall
            deadline = next_resend if start_wall is None else start_wall + (j + 1) * self.dt_phys
            wait = deadline - now
            if wait > 0:
                # the physics step that ends a control period sends the state: on time
                sends = start_wall is not None and (j + 1) % self.substeps == 0
                poll_s = REALTIME_SEND_POLL_S if sends else 0.0
                if wait_readable_by([self.endpoint], deadline, poll_s):
                    self._take_realtime_commands(run)
                continue
            if self._armed_seen and self._controller_silent():
                self.report.gave_up = True
                self._event("gave_up", f"no command for {self.failsafe.give_up_s:g} s")
                return
            if start_wall is None:
                if self._controller_silent():
                    self.report.gave_up = True
                    return
                run.sent_at[0] = self.send_state()  # still waiting to be armed
                next_resend = run.sent_at[0] + self.options.resend_timeout_s
                continue
            if now - deadline > self.dt_phys:
                self.report.overruns += 1
            flying = self._realtime_physics_step(run, j)
            j += 1
            if not flying:
                break
        self.report.finished = j >= n_phys

    def _take_realtime_commands(self, run: _RealtimeRun) -> None:
        """The commands waiting now: each answer to a state sent takes over (its latency
        logged, older states forgotten), the first armed one starts the flight's clock; a
        repeat of the last applies but is no answer."""
        for t_us, cmd, armed in self.commands():
            repeat = t_us == run.last_applied_us
            if t_us not in run.sent_at and not repeat:
                self.report.stale_commands += 1
                continue
            if repeat:  # no new answer: applies, but does not count as one
                if self.failsafe_since is None:
                    run.command = cmd
                continue
            self._heard_controller(time.monotonic())
            if not armed and self._start_wall is None and self.options.hold_until_armed:
                continue
            starts = self._start_wall is None
            if starts:
                self._start_wall = self._armed_at = time.perf_counter()
                self._armed_cpu_s = time.process_time()
                self._armed_seen = True
            latency = time.perf_counter() - run.sent_at.pop(t_us)
            for old in [t for t in run.sent_at if t < t_us]:
                del run.sent_at[old]  # superseded: never applied
            if not starts:  # the arming answer: to which of the t = 0 resends?
                self.log_latency(t_us, latency)
            run.last_applied_us = t_us
            if self.failsafe_since is not None:
                if not armed:
                    continue  # after a loss, only an armed controller takes over
                self._end_failsafe()
            run.command = cmd

    def _realtime_physics_step(self, run: _RealtimeRun, j: int) -> bool:
        """Physics step ``j`` under the command in force (the failsafe's while it flies);
        the one that ends a control period sends and logs the state. False: diverged."""
        if self.failsafe_since is not None and j % self.substeps == 0:
            run.command = self.failsafe_command()  # once per control period, like a controller
        self.apply(run.command, 1, j)
        if (j + 1) % self.substeps == 0:
            self.k = (j + 1) // self.substeps
            if self._diverged():
                return False
            run.sent_at[self.t_us] = self.send_state()
            self.log_truth(self.t_us)
            self.log_rotors(self.t_us, *self._applied)
            self._applied = (self._applied[0], 0)
        return True


@dataclass
class _RealtimeRun:
    """What the real-time loop carries from one turn to the next."""

    command: Command
    """The command in force."""
    sent_at: dict[int, float]
    """When each state not yet answered was sent [s, perf_counter], by its ``t_us``."""
    last_applied_us: int | None = None
    """A command repeated for the state last answered still applies (the controller's
    failsafe while it gets no states is such a repeat), but it is no answer: only answers
    to new states keep the controller from being lost."""


def _controls_of_fields(
    fields: Sequence[Any], _scale: actuator_controls.ActuatorScale
) -> tuple[int, Controls, bool, bool]:
    return actuator_controls.controls_from_actuator_fields(fields)


def _controls_of_message(
    msg: Any, scale: actuator_controls.ActuatorScale
) -> tuple[int, Controls, bool, bool]:
    """:func:`link.actuator_controls.controls_from_actuator_fields` of a parsed message."""
    t_us, _, armed, lockstep = actuator_controls.command_from_actuator_controls(
        msg, scale
    )  # the checks
    c = msg.controls
    return t_us, (c[0], c[1], c[2], c[3]), armed, lockstep


class _NoLog:
    def __enter__(self) -> _NoLog:
        return self

    def __exit__(self, *exc: object) -> None:
        return None


def run(config: RunConfig, options: VehicleOptions) -> int:
    """Run the vehicle until the scenario's end or a signal; returns the exit code."""
    loop = partial(Vehicle, config, options)
    report = serve("vehicle", config, loop, lockstep=options.lockstep, omit=("latencies_s",))
    if report.diverged:
        return 4
    return 3 if report.gave_up else 0
