"""What a ground station knows about the controller, from the MAVLink messages it received.

:class:`GroundState` is the pure model behind ``hytrack ground``: the monitor's shell owns the
socket, the keyboard and the clock, parses datagrams with :class:`link.codec.Codec` and
passes each message in with the time it arrived (``now_s``, any monotonic clock [s]). Nothing
here reads a clock or touches a socket, so the tests feed synthetic messages and times.

Fields
------
What is kept, and from which message (all from the controller, sysid 1 / compid 1, unless said):

=========================  ======================================================================
field                      source
=========================  ======================================================================
link, heartbeat age        HEARTBEAT from 1:1; the link is *lost* after :data:`LINK_TIMEOUT_S`
                           without one (:meth:`GroundState.link`), and *up* again at the next;
                           *ended* after a POWEROFF heartbeat (the controller's goodbye)
armed, mode                HEARTBEAT ``base_mode`` (``SAFETY_ARMED`` bit), ``custom_mode``
system_status              HEARTBEAT ``system_status`` (``MAV_STATE``: BOOT, STANDBY, ...)
sensors healthy            SYS_STATUS: every present sensor healthy
sim time ``t_s``           NAMED_VALUE_FLOAT ``t`` [s]: the last state's time
one tracker step           :class:`Instant` (``instant``, ``instants``): DEBUG_FLOAT_ARRAY
                           ``ht_step`` (:func:`link.messages.step_array`), one message: the
                           step's time, ``p``, ``pd``, ``|p - pd|``, ``|omega - omega0|``,
                           their window peaks, ``h``, ``V2``, thrust; stale when no newer
                           step came for :data:`TRACKER_STALE_S`
peaks of the flight        the largest ``w_peak`` / ``pos_peak`` since the flight began
position                   LOCAL_POSITION_NED [m] (``p_ned``), and the paper's world ENU
                           (``p_enu``, through :func:`base.frames.ned_to_enu`)
reference                  POSITION_TARGET_LOCAL_NED (``pd_ned``, ``pd_enu``)
``|p - pd|``               NAMED_VALUE_FLOAT ``pos_err`` (the controller's own figure); until
                           one arrives, computed from the last position and reference
attitude                   ATTITUDE_QUATERNION: ``q_ned_frd`` as sent (sign kept), ``q_enu_flu``
                           (:func:`base.frames.attitude_ned_frd_to_enu_flu`), and roll,
                           pitch, yaw [deg] (ZYX of ``q_ned_frd``, display only: Euler angles
                           lose the sign that the hybrid law depends on)
``|omega - omega0|``       NAMED_VALUE_FLOAT ``w_err`` [rad/s]
mixer saturation           quad-X: NAMED_VALUE_FLOAT ``sat_r1`` .. ``sat_rp``
                           (:data:`link.messages.MIXER_SATURATION_NAMES`): the share of control
                           periods in which each rotor saturated and the mixer gave up yaw,
                           moved thrust, scaled roll/pitch (``saturation``; empty otherwise)
latency, horizon           NAMED_VALUE_FLOAT ``latency`` [s]: what the sampled-data compensation
                           predicts through (the state's age when its command acts; 0 in
                           lockstep), ``horizon`` [s]: where the law was evaluated (0: plain)
thrust, ``q0``             ATTITUDE_TARGET: thrust over full scale, ``q0`` as ``q_ned_frd``
``h``, ``V2``, jumps       NAMED_VALUE_FLOAT ``h``, ``V2``, ``jumps``; STATUSTEXT
                           ``jump at t=...s`` gives the time of the last jump; the count is
                           the larger of the ``jumps`` value and the jump texts of the flight
                           (the value comes at its own rate and may not have told the last
                           jump; a text may be lost)
rates                      every message type, every source: messages in the last
                           :data:`RATE_WINDOW_S` over the window [Hz]
loss                       MAVLink sequence numbers per (sysid, compid): a gap of ``n`` frames
                           (modulo 256) counts ``n`` lost
status texts               the last :data:`STATUSTEXT_KEPT` STATUSTEXTs with severity
                           (chunked texts reassembled; a replayed copy of one held is dropped)
command acks               COMMAND_ACK for commands sent (:meth:`GroundState.command_sent`),
                           PARAM_VALUE for parameter writes (:meth:`GroundState.param_sent`)
parameters                 PARAM_VALUE by name (``params``)
signing                    how the controller's HEARTBEAT is signed as this station sees it
                           (``controller_signing``, set by the shell); why an unanswered
                           command was refused (:attr:`GroundState.signing_problem`)
=========================  ======================================================================

Notes
-----
Sequence numbers restart when a sender restarts; a source silent for longer than
:data:`LINK_TIMEOUT_S` starts a fresh count, so a restarted controller is not counted as
hundreds of lost frames. Frames sent to another ground station from the same MAVLink endpoint
(the controller answers a command only to its sender) look like loss from here: a few counts
per command another station sends.
"""

from __future__ import annotations

import math
import re
import struct
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, replace
from typing import Any

from base import quat
from base.frames import attitude_ned_frd_to_enu_flu, ned_to_enu
from base.quat import Quat
from base.vec3 import Vec3
from link import ids, messages, signing
from link.messages import MIXER_SATURATION_NAMES, REPLAYED

__all__ = [
    "CONTROLLER",
    "LINK_TIMEOUT_S",
    "RATE_WINDOW_S",
    "STATUSTEXT_KEPT",
    "CommandResult",
    "GroundState",
    "LinkState",
    "StatusText",
    "mav_result_name",
    "mav_state_name",
    "severity_name",
]

CONTROLLER: tuple[int, int] = (1, ids.CONTROLLER_COMPONENT_ID)
"""(sysid, compid) of the vehicle a ground station follows: the controller."""
LINK_TIMEOUT_S = 3.0
"""Without a HEARTBEAT from :data:`CONTROLLER` for this long [s] the link is lost."""
RATE_WINDOW_S = 2.0
"""Sliding window of the message rates [s]."""
STATUSTEXT_KEPT = 8
"""How many of the latest STATUSTEXTs are kept."""
COMMAND_TIMEOUT_S = 1.5
"""A command without COMMAND_ACK for this long [s] is shown as unanswered."""
TRACKER_STALE_S = 0.5
"""Without a newer tracker step for this long [s of wall time] (the controller sends one ten
times a second while it runs) the tracker's figures are stale: disarmed, or a lost link."""
_KEPT_STEPS = 64
"""Tracker steps kept (:attr:`GroundState.instants`)."""

_JUMP_TEXT = re.compile(r"jump at t=([-+0-9.eE]+)\s*s")
RESTART_S = 0.5
"""Simulated time going back by more than this [s] means a new flight on the same ports."""
_STATUSTEXT_LEN = 50


def _enum_name(enum: str, value: int, prefix: str) -> str:
    name = ids.enum_name(enum, value)
    if name is None:
        return str(value)
    return name.removeprefix(prefix)


def mav_state_name(value: int) -> str:
    """``MAV_STATE`` without prefix (``3`` -> ``"STANDBY"``); unknown values as a number."""
    return _enum_name("MAV_STATE", value, "MAV_STATE_")


def severity_name(value: int) -> str:
    """``MAV_SEVERITY`` without prefix (``6`` -> ``"INFO"``)."""
    return _enum_name("MAV_SEVERITY", value, "MAV_SEVERITY_")


def mav_result_name(value: int) -> str:
    """``MAV_RESULT`` without prefix (``0`` -> ``"ACCEPTED"``)."""
    return _enum_name("MAV_RESULT", value, "MAV_RESULT_")


class LinkState:
    """Values of :meth:`GroundState.link`."""

    WAITING = "WAITING"
    """No HEARTBEAT from the controller yet."""
    UP = "UP"
    LOST = "LOST"
    """The last HEARTBEAT is older than :data:`LINK_TIMEOUT_S`."""
    ENDED = "ENDED"
    """The last HEARTBEAT said POWEROFF: the flight is over (the controller said goodbye)."""


@dataclass(frozen=True)
class Belief:
    """The tracker's model of the vehicle at one step, and its estimate of what the model
    misses (tracking.estimator), as the controller tells it."""

    model_mass_kg: float
    mass_kg: float
    """The mass the law uses: estimated, or the model's without an estimator."""
    push_ned_n: Vec3
    """The unmodelled force it estimates, NED [N]."""
    torque_frd_nm: Vec3
    """The unmodelled torque it estimates, FRD [N m]."""
    inertia_factor: Vec3
    """Each body axis's inertia as a factor of the model's."""


@dataclass(frozen=True, kw_only=True)
class StepFigures:
    """The tracker's figures of one step that the ground stations show beside ``|p - pd|``
    (None: not reported); given by name."""

    w_err_rad_s: float | None = None
    """``|omega - omega0|`` [rad/s]."""
    pos_err_max_m: float | None = None
    """The largest ``|p - pd|`` over the steps since the previous batch [m]."""
    w_err_max_rad_s: float | None = None
    """The largest ``|omega - omega0|`` over the steps since the previous batch [rad/s]."""
    h: int | None = None
    V2: float | None = None
    thrust: float | None = None
    """Thrust over full scale at the step."""


@dataclass(frozen=True)
class Instant(StepFigures):
    """What the controller said of one tracker step, all of the same simulated time: its
    position, its reference and the errors it computed (one DEBUG_FLOAT_ARRAY ``ht_step``,
    :func:`link.messages.step_array`)."""

    t_s: float
    """Simulated time of the step [s] (the array's ``time_usec``)."""
    p_ned: Vec3
    pd_ned: Vec3
    pos_err_m: float
    """``|p - pd|`` as the controller computed it [m]."""
    estimate: Belief | None = None
    """What the tracker believed of the vehicle at the step (None from an older controller)."""

    @property
    def p_enu(self) -> Vec3:
        return ned_to_enu(self.p_ned)

    @property
    def pd_enu(self) -> Vec3:
        return ned_to_enu(self.pd_ned)


@dataclass(frozen=True)
class StatusText:
    """One STATUSTEXT as received: ``severity`` is a ``MAV_SEVERITY`` (0 emergency .. 7 debug)."""

    received_s: float
    severity: int
    text: str
    source: tuple[int, int]


@dataclass(frozen=True)
class CommandResult:
    """A command or parameter write this station sent and its answer (``result`` None: none
    yet): a COMMAND_ACK's ``MAV_RESULT``, or for a PARAM_SET (``param``: the name and the
    value asked for) the PARAM_VALUE echo, ACCEPTED when it holds that value."""

    command: int
    """The ``MAV_CMD``, or :data:`link.ids.PARAM_SET_ID` for a parameter write."""
    label: str
    sent_s: float
    result: int | None = None
    acked_s: float | None = None
    param: tuple[str, float] | None = None
    answer: str | None = None
    """What the answer said, when more than the result's name (a refused value: what stays)."""
    link: str = "UP"
    """The link (:class:`LinkState`) when it was sent: no controller, no answer."""

    def describe(self, now_s: float, unanswered_because: str | None = None) -> str:
        """``"arm: ACCEPTED"``, ``"arm: waiting"`` or ``"arm: no answer"`` (with
        ``unanswered_because``, why the controller does not answer, when it is known)."""
        if self.result is not None:
            return f"{self.label}: {self.answer or mav_result_name(self.result)}"
        if now_s - self.sent_s > COMMAND_TIMEOUT_S:
            if unanswered_because:
                return f"{self.label}: refused, {unanswered_because}"
            if self.link != LinkState.UP:
                return f"{self.label}: no answer (sent with the link {self.link})"
            return f"{self.label}: no answer"
        return f"{self.label}: waiting"


@dataclass
class _Source:
    last_seq: int | None = None
    last_s: float = -math.inf
    received: int = 0
    lost: int = 0


def _text(raw: Any) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return str(raw).split("\x00", 1)[0]


def _norm3(v: Iterable[float]) -> float:
    return math.sqrt(sum(x * x for x in v))


class GroundState:
    """The ground station's picture of one controller, updated message by message.

    Feed it with :meth:`update` (a parsed pymavlink message and its arrival time) and ask it
    with the time of the question (:meth:`link`, :meth:`heartbeat_age_s`, :meth:`rates_hz`).
    Attributes hold the last value received, ``None`` until the first one.
    """

    def __init__(self, controller: tuple[int, int] = CONTROLLER, *, signs: bool = False) -> None:
        self.controller = controller
        self.signs = signs
        """This station signs what it sends (``--signing-key``)."""
        self.controller_signing: str | None = None
        """How the controller's last HEARTBEAT was signed, as this station sees it
        (:func:`link.signing.frame_signing`: unsigned, signed, verified, other key)."""
        self.params: dict[str, float] = {}
        """Every PARAM_VALUE from the controller by name, latest value."""
        self.instant: Instant | None = None
        """The latest tracker step whose position, reference and errors all arrived."""
        self.instant_received_s: float | None = None
        """When :attr:`instant` last moved to a newer step."""
        self.instants: deque[Instant] = deque(maxlen=_KEPT_STEPS)
        """The latest instants, oldest first (a sampler slower than the batches takes each)."""
        self.w_err_peak_rad_s: float | None = None
        """The largest ``|omega - omega0|`` of the flight so far (from ``w_peak``)."""
        self.pos_err_peak_m: float | None = None
        self.p_ms: int | None = None
        """``time_boot_ms`` of :attr:`p_ned` (the controller's clock [ms]): a new position."""
        # link
        self.last_heartbeat_s: float | None = None
        self.link_losses = 0
        """How many times the link went from up to lost (counted by :meth:`link`)."""
        self._was_up = False
        # vehicle state
        self.armed: bool | None = None
        self.base_mode: int | None = None
        self.custom_mode: int | None = None
        self.system_status: int | None = None
        self.sensors_healthy: bool | None = None
        self.t_s: float | None = None
        self.p_ned: Vec3 | None = None
        self.v_ned: Vec3 | None = None
        self.pd_ned: Vec3 | None = None
        self.q_ned_frd: Quat | None = None
        self.omega_frd: Vec3 | None = None
        self.q0_ned_frd: Quat | None = None
        self.thrust_normalized: float | None = None
        # tracker internals
        self.h: int | None = None
        self.V2: float | None = None
        self.jumps: int | None = None
        self.last_jump_t_s: float | None = None
        self.named_pos_err_m: float | None = None
        self.w_err_rad_s: float | None = None
        self.latency_s: float | None = None
        """The latency the controller's prediction covers (NAMED_VALUE_FLOAT ``latency``)."""
        self.horizon_s: float | None = None
        """Where its law was evaluated, from the state's time (``horizon``; 0: plain law)."""
        self.saturation: dict[str, float] = {}
        """Quad-X: the mixer's saturation shares by name (``sat_r1`` .. ``sat_rp``)."""
        self.named: dict[str, float] = {}
        """Every NAMED_VALUE_FLOAT by name, latest value."""
        # link statistics
        self.sources: dict[tuple[int, int], _Source] = {}
        self._arrivals: dict[str, deque[float]] = {}
        self.counts: dict[str, int] = {}
        """Messages received by type, since start."""
        # texts, commands
        self.status_texts: deque[StatusText] = deque(maxlen=STATUSTEXT_KEPT)
        self._chunks: dict[tuple[tuple[int, int], int], list[bytes]] = {}
        self._text_jumps = 0
        """Jump texts of this flight (a jump's time going back starts a new count)."""
        self._named_jumps: int | None = None
        """The controller's last ``jumps`` value."""
        self.last_command: CommandResult | None = None

    # -- input ------------------------------------------------------------------------------
    def update(self, msg: Any, now_s: float, signing: str | None = None) -> None:
        """Take one parsed message (pymavlink ``MAVLink_message``) received at ``now_s``;
        ``signing``: how its frame was signed (:func:`link.signing.frame_signing`), if the
        shell checked (it does for the controller's heartbeats)."""
        kind = msg.get_type()
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        self._count(kind, source, msg.get_seq(), now_s)
        if source != self.controller:
            return
        if signing is not None and kind == "HEARTBEAT":
            self.controller_signing = signing
        handler = _HANDLERS.get(kind)
        if handler is not None:
            handler(self, msg, now_s)

    def command_sent(self, command: int, label: str, now_s: float) -> None:
        """Note a COMMAND_LONG sent to the controller; its COMMAND_ACK fills the result."""
        self.last_command = CommandResult(command, label, now_s, link=self.link(now_s))

    def param_sent(self, name: str, value: float, now_s: float) -> None:
        """Note a PARAM_SET sent to the controller; its PARAM_VALUE echo fills the result."""
        label = f"{name} = {value:g}"
        self.last_command = CommandResult(
            ids.PARAM_SET_ID, label, now_s, param=(name, value), link=self.link(now_s)
        )

    @property
    def signing_problem(self) -> str | None:
        """Why the controller will refuse this station's commands and parameter writes, as
        far as its signed telemetry tells (None: nothing known against them)."""
        if self.controller_signing == signing.SIGNED:
            return (
                "unsigned: the controller signs its link (MAVLink 2 signing) and refuses"
                " unsigned commands; start hytrack ground with --signing-key FILE"
            )
        if self.controller_signing == signing.OTHER_KEY:
            return (
                "bad signature: the controller signs with another key than this view's"
                " --signing-key"
            )
        return None

    def command_text(self, now_s: float) -> str | None:
        """The last command and its answer, or why it has none (None: no command sent)."""
        cmd = self.last_command
        if cmd is None:
            return None
        if cmd.link != LinkState.UP:
            return cmd.describe(now_s, unanswered_because=None)
        return cmd.describe(now_s, self.signing_problem)

    def signing_text(self) -> str:
        """The signing of the link in a few words (what the views show)."""
        theirs = self.controller_signing
        if theirs is None:
            return "this view signs" if self.signs else "—"
        if theirs == signing.VERIFIED:
            return "on: the controller's signature verifies with this view's key"
        if theirs == signing.OTHER_KEY:
            return "the controller signs with ANOTHER KEY: commands refused"
        if theirs == signing.SIGNED:
            return "the controller signs; this view has NO KEY: commands refused"
        return "off" + (" (this view signs anyway)" if self.signs else "")

    def _count(self, kind: str, source: tuple[int, int], seq: int, now_s: float) -> None:
        self.counts[kind] = self.counts.get(kind, 0) + 1
        arrivals = self._arrivals.setdefault(kind, deque())
        arrivals.append(now_s)
        src = self.sources.setdefault(source, _Source())
        if src.last_seq is not None and now_s - src.last_s <= LINK_TIMEOUT_S:
            src.lost += (seq - src.last_seq - 1) % 256
        src.last_seq, src.last_s = seq, now_s
        src.received += 1

    def _on_heartbeat(self, msg: Any, now_s: float) -> None:
        self.last_heartbeat_s = now_s
        self._was_up = True
        self.base_mode = int(msg.base_mode)
        self.custom_mode = int(msg.custom_mode)
        self.armed = bool(msg.base_mode & ids.MAV_MODE_FLAG_SAFETY_ARMED)
        self.system_status = int(msg.system_status)

    def _on_sys_status(self, msg: Any, now_s: float) -> None:
        present = msg.onboard_control_sensors_present
        self.sensors_healthy = (msg.onboard_control_sensors_health & present) == present

    def _on_local_position(self, msg: Any, now_s: float) -> None:
        self.p_ned = (float(msg.x), float(msg.y), float(msg.z))
        self.v_ned = (float(msg.vx), float(msg.vy), float(msg.vz))
        self.p_ms = int(msg.time_boot_ms)

    def _on_position_target(self, msg: Any, now_s: float) -> None:
        self.pd_ned = (float(msg.x), float(msg.y), float(msg.z))

    def _on_debug_float_array(self, msg: Any, now_s: float) -> None:
        found = messages.step_values(msg)
        if found is None:
            return
        t_us, v = found
        t_s = t_us / 1e6
        last = self.instant
        if last is not None and t_s < last.t_s - RESTART_S:
            self._forget_flight()  # time went back: a new flight on the same ports
        elif last is not None and t_s <= last.t_s:
            return  # the same step again (the controller idle), or an old one
        h = v["h"]
        self.instant = Instant(
            t_s=t_s,
            p_ned=(v["p_n_m"], v["p_e_m"], v["p_d_m"]),
            pd_ned=(v["pd_n_m"], v["pd_e_m"], v["pd_d_m"]),
            pos_err_m=v["pos_err_m"],
            w_err_rad_s=v["w_err_rad_s"],
            pos_err_max_m=v["pos_peak_m"],
            w_err_max_rad_s=v["w_peak_rad_s"],
            h=round(h) if math.isfinite(h) else None,
            V2=v["V2"],
            thrust=v["thrust"],
            estimate=Belief(
                v["m_model_kg"],
                v["m_est_kg"],
                (v["push_n_n"], v["push_e_n"], v["push_d_n"]),
                (v["torque_x_nm"], v["torque_y_nm"], v["torque_z_nm"]),
                (v["j_fx"], v["j_fy"], v["j_fz"]),
            )
            if v["m_model_kg"] > 0.0  # an older controller pads these with zeros
            else None,
        )
        self.instants.append(self.instant)
        self.instant_received_s = now_s
        for value, attr in (
            (v["w_peak_rad_s"], "w_err_peak_rad_s"),
            (v["pos_peak_m"], "pos_err_peak_m"),
        ):
            if math.isfinite(value):
                old = getattr(self, attr)
                setattr(self, attr, value if old is None else max(old, value))

    def _forget_flight(self) -> None:
        self.instant = None
        self.instants.clear()
        self.w_err_peak_rad_s = self.pos_err_peak_m = None

    def tracker_stale(self, now_s: float) -> bool:
        """Whether :attr:`instant` is old news: no newer tracker step for
        :data:`TRACKER_STALE_S` (the tracker is idle: disarmed, or the link is lost)."""
        received = self.instant_received_s
        return received is None or now_s - received > TRACKER_STALE_S

    def _on_attitude_quaternion(self, msg: Any, now_s: float) -> None:
        self.q_ned_frd = (float(msg.q1), float(msg.q2), float(msg.q3), float(msg.q4))
        self.omega_frd = (float(msg.rollspeed), float(msg.pitchspeed), float(msg.yawspeed))

    def _on_attitude_target(self, msg: Any, now_s: float) -> None:
        q = msg.q
        self.q0_ned_frd = (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
        self.thrust_normalized = float(msg.thrust)

    def _on_named_value(self, msg: Any, now_s: float) -> None:
        name = _text(msg.name)
        value = float(msg.value)
        self.named[name] = value
        if name == "t":
            self.t_s = value
        elif name == "h":
            self.h = round(value)
        elif name == "V2":
            self.V2 = value
        elif name == "jumps":
            counted = round(value)
            if self._named_jumps is not None and counted < self._named_jumps:
                # the controller counts again, a new flight: no more of its texts than that
                self._text_jumps = min(self._text_jumps, counted)
            self._named_jumps = counted
            self.jumps = max(counted, self._text_jumps)
        elif name == "pos_err":
            self.named_pos_err_m = value
        elif name == "w_err":
            self.w_err_rad_s = value
        elif name == "latency":
            self.latency_s = value
        elif name == "horizon":
            self.horizon_s = value
        elif name in MIXER_SATURATION_NAMES:
            self.saturation[name] = value

    def _on_statustext(self, msg: Any, now_s: float) -> None:
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        raw = msg.text if isinstance(msg.text, bytes) else str(msg.text).encode("ascii", "replace")
        text_id = int(getattr(msg, "id", 0))
        if text_id == 0:
            text = _text(raw)
        else:
            key = (source, text_id)
            if int(getattr(msg, "chunk_seq", 0)) == 0:
                self._chunks[key] = []
            parts = self._chunks.setdefault(key, [])
            parts.append(raw)
            if b"\x00" not in raw and len(raw) >= _STATUSTEXT_LEN:
                return  # more chunks to come
            text = _text(b"".join(self._chunks.pop(key)))
        if text.endswith(REPLAYED):
            original = text.removesuffix(REPLAYED)
            if any(t.text in (original, text) for t in self.status_texts):
                return  # this station has it already
        self.status_texts.append(StatusText(now_s, int(msg.severity), text, source))
        match = _JUMP_TEXT.search(text)
        if match is not None:
            t_s = float(match.group(1))
            if self.last_jump_t_s is not None and t_s < self.last_jump_t_s - RESTART_S:
                self._text_jumps = 0  # a jump before the last one: a new flight
            self._text_jumps += 1
            self.last_jump_t_s = t_s
            # the counter (a named value at its own rate) may not have told this one yet
            self.jumps = max(self._text_jumps, self._named_jumps or 0)

    def _on_param_value(self, msg: Any, now_s: float) -> None:
        name = _text(msg.param_id)
        value = float(msg.param_value)
        self.params[name] = value
        cmd = self.last_command
        if cmd is None or cmd.param is None or cmd.result is not None or cmd.param[0] != name:
            return
        asked = struct.unpack("<f", struct.pack("<f", cmd.param[1]))[0]  # the wire's float32
        accepted = value == asked
        self.last_command = replace(
            cmd,
            result=ids.MAV_RESULT_ACCEPTED if accepted else ids.MAV_RESULT_DENIED,
            acked_s=now_s,
            answer=None if accepted else f"refused, stays {value:g}",
        )

    def _on_command_ack(self, msg: Any, now_s: float) -> None:
        cmd = self.last_command
        if cmd is not None and cmd.command == msg.command:
            self.last_command = replace(cmd, result=int(msg.result), acked_s=now_s)

    # -- questions --------------------------------------------------------------------------
    def texts_since(self, last: StatusText | None) -> list[StatusText]:
        """The kept status texts that arrived after ``last`` (all of them if it is None or
        no longer kept)."""
        texts = list(self.status_texts)
        for i in range(len(texts) - 1, -1, -1):
            if texts[i] is last:
                return texts[i + 1 :]
        return texts

    def heartbeat_age_s(self, now_s: float) -> float | None:
        """Seconds since the last HEARTBEAT from the controller (None: never)."""
        return None if self.last_heartbeat_s is None else now_s - self.last_heartbeat_s

    def link(self, now_s: float) -> str:
        """:class:`LinkState` at ``now_s``; counts an up -> lost transition in ``link_losses``."""
        age = self.heartbeat_age_s(now_s)
        if age is None:
            return LinkState.WAITING
        if self.system_status == ids.MAV_STATE_POWEROFF:
            self._was_up = False  # a goodbye is no loss
            return LinkState.ENDED
        if age > LINK_TIMEOUT_S:
            if self._was_up:
                self._was_up = False
                self.link_losses += 1
            return LinkState.LOST
        return LinkState.UP

    @property
    def p_enu(self) -> Vec3 | None:
        """Position in the paper's world frame (ENU, z up) [m]."""
        return None if self.p_ned is None else ned_to_enu(self.p_ned)

    @property
    def pd_enu(self) -> Vec3 | None:
        """Reference position in the paper's world frame (ENU) [m]."""
        return None if self.pd_ned is None else ned_to_enu(self.pd_ned)

    @property
    def q_enu_flu(self) -> Quat | None:
        """Attitude in the paper's frames (ENU/FLU), sign kept."""
        return None if self.q_ned_frd is None else attitude_ned_frd_to_enu_flu(self.q_ned_frd)

    @property
    def euler_deg(self) -> tuple[float, float, float] | None:
        """Roll, pitch, yaw [deg] of ``q_ned_frd`` (ZYX; display only)."""
        return None if self.q_ned_frd is None else quat.euler_zyx_deg(self.q_ned_frd)

    @property
    def position_error_m(self) -> float | None:
        """``|p - pd|`` [m]: the controller's ``pos_err``, else from position and reference."""
        if self.named_pos_err_m is not None:
            return self.named_pos_err_m
        if self.p_ned is None or self.pd_ned is None:
            return None
        return _norm3(a - b for a, b in zip(self.p_ned, self.pd_ned, strict=True))

    def rates_hz(self, now_s: float) -> dict[str, float]:
        """Messages per second by type over the last :data:`RATE_WINDOW_S` (0 when silent)."""
        out: dict[str, float] = {}
        for kind, arrivals in self._arrivals.items():
            while arrivals and arrivals[0] <= now_s - RATE_WINDOW_S:
                arrivals.popleft()
            out[kind] = len(arrivals) / RATE_WINDOW_S
        return out

    @property
    def received(self) -> int:
        """Frames received from every source."""
        return sum(s.received for s in self.sources.values())

    @property
    def lost(self) -> int:
        """Frames missing in the sequence numbers of every source."""
        return sum(s.lost for s in self.sources.values())

    @property
    def loss_fraction(self) -> float:
        """``lost / (received + lost)``, 0 before anything arrived."""
        total = self.received + self.lost
        return 0.0 if total == 0 else self.lost / total


_HANDLERS = {
    "HEARTBEAT": GroundState._on_heartbeat,
    "SYS_STATUS": GroundState._on_sys_status,
    "LOCAL_POSITION_NED": GroundState._on_local_position,
    "POSITION_TARGET_LOCAL_NED": GroundState._on_position_target,
    "ATTITUDE_QUATERNION": GroundState._on_attitude_quaternion,
    "ATTITUDE_TARGET": GroundState._on_attitude_target,
    "NAMED_VALUE_FLOAT": GroundState._on_named_value,
    "STATUSTEXT": GroundState._on_statustext,
    "COMMAND_ACK": GroundState._on_command_ack,
    "PARAM_VALUE": GroundState._on_param_value,
    "DEBUG_FLOAT_ARRAY": GroundState._on_debug_float_array,
}
