"""``hytrack ground``: a live terminal dashboard of a flying controller.

The monitor is a ground station on plain UDP. It listens on one port (``--port N`` or
``--connect udpin:HOST:PORT``; by default ``127.0.0.1:14550``, where the controller sends its
telemetry to, ``hytrack fly --gcs-out-port``), and from that same socket it sends a GCS
HEARTBEAT at 1 Hz to the controller's ground-station port (``--controller``, base port + 2,
by default ``127.0.0.1:14602``). The controller streams to every ground station that sends to
that port, so any listening port works, and the one given to ``--gcs-out-port`` gets no
duplicates (the controller keeps one peer per address).

Datagrams are parsed by :class:`link.codec.Codec` into a :class:`ground.telemetry.GroundState`;
:func:`render` draws that state with rich, and :class:`rich.live.Live` shows it about
:data:`RENDER_HZ` times a second.

Keys (read without blocking, in cbreak mode, only when stdin is a terminal): ``a`` arms and
``d`` disarms (COMMAND_LONG ``MAV_CMD_COMPONENT_ARM_DISARM`` to the controller; the
COMMAND_ACK result is shown), ``q`` quits. Ctrl-C and SIGTERM quit too; the terminal is
restored in every case.

The controller may go away and come back (a new flight on the same ports): after
:data:`ground.telemetry.LINK_TIMEOUT_S` without its heartbeat the dashboard shows LINK LOST
with the heartbeat's age, keeps the last values (dimmed), and follows the new flight as soon as
a heartbeat arrives. The exit status is 0 after ``q``, Ctrl-C or SIGTERM, 2 for bad arguments
or a port that cannot be bound.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import select
import signal
import socket
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from types import FrameType
from typing import Any

from rich.console import Console, Group, RenderableType
from rich.live import Live
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from base.errors import ConfigError, HytrackError
from ground.telemetry import (
    LINK_TIMEOUT_S,
    Belief,
    GroundState,
    LinkState,
    mav_state_name,
    severity_name,
)
from link import ids, messages, signing
from link.codec import Codec
from link.rejections import WireError

__all__ = [
    "DEFAULT_CONNECT",
    "DEFAULT_CONTROLLER",
    "GCS_COMPONENT_ID",
    "GCS_SYSTEM_ID",
    "RENDER_HZ",
    "Monitor",
    "main",
    "parse_endpoint",
    "render",
]

DEFAULT_CONNECT = "udpin:127.0.0.1:14550"
DEFAULT_CONTROLLER = "127.0.0.1:14602"
RENDER_HZ = 10.0
WIDE_COLUMNS = 140
"""From this terminal width on, the dashboard puts three panels side by side."""
HEARTBEAT_PERIOD_S = 1.0
GCS_SYSTEM_ID = 254
"""Our MAVLink system id: a ground station's range, not 255, which ``hytrack fly`` uses."""
GCS_COMPONENT_ID = 190
"""``MAV_COMP_ID_MISSIONPLANNER``, what ground stations send from."""
_MAX_DATAGRAM = 65535

Address = tuple[str, int]


class UsageError(HytrackError, ValueError):
    """A command-line value that cannot be used (the message says which and why)."""


def load_signing_key(path: Path | None) -> bytes | None:
    """The key of ``--signing-key`` (None without one); a :class:`UsageError` saying what is
    wrong with the file."""
    if path is None:
        return None
    try:
        return signing.load_key(path)
    except ConfigError as exc:
        raise UsageError(str(exc)) from None


def parse_foxglove(text: str | None) -> Address | None:
    """``--foxglove [HOST:]PORT`` (None without it); a :class:`UsageError` if malformed."""
    if text is None:
        return None
    from logs.live import parse_address

    try:
        return parse_address(text)
    except ValueError as exc:
        raise UsageError(f"--foxglove: {exc}") from None


def signing_link_id(listen_port: int) -> int:
    """The MAVLink 2 signing link id of a view listening on ``listen_port``: 2..255 (0 is the
    controller's, 1 ``hytrack fly``'s), so that two views of one controller sign on streams
    of their own."""
    return 2 + listen_port % 254


def parse_endpoint(text: str, *, scheme: str | None = None) -> Address:
    """``"udpin:127.0.0.1:14550"`` (with ``scheme="udpin"``) or ``"127.0.0.1:14602"``."""
    rest = text
    if scheme is not None:
        prefix = scheme + ":"
        if not text.startswith(prefix):
            raise UsageError(f"{text!r}: only {prefix}HOST:PORT is supported")
        rest = text[len(prefix) :]
    host, sep, port_text = rest.rpartition(":")
    if not sep or not host:
        raise UsageError(f"{text!r}: expected HOST:PORT")
    try:
        port = int(port_text)
    except ValueError:
        raise UsageError(f"{text!r}: port {port_text!r} is not a number") from None
    if not 1 <= port <= 65535:
        raise UsageError(f"{text!r}: port {port} out of 1..65535")
    return (host, port)


# --- the link ---------------------------------------------------------------------------------


class Monitor:
    """The ground station without a screen: one UDP socket, the codec and the state.

    Parameters
    ----------
    listen
        Address to bind (the controller's telemetry comes here).
    controller
        The controller's ground-station port: heartbeats and commands go there.
    signing_key
        MAVLink 2 signing (``--signing-key``, 32 bytes): every frame sent is signed, on the
        link id :func:`signing_link_id` of the port listened on, its timestamp kept at the
        wall time (:meth:`link.codec.Codec.keep_signing_clock`); the controller's heartbeats
        are checked against the key (:attr:`GroundState.controller_signing`).
    """

    def __init__(
        self, listen: Address, controller: Address, signing_key: bytes | None = None
    ) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind(listen)
        except OSError as exc:
            self.sock.close()
            raise UsageError(f"cannot bind UDP {listen[0]}:{listen[1]}: {exc.strerror}") from None
        self.sock.setblocking(False)
        self.listen: Address = self.sock.getsockname()[:2]
        self.controller = controller
        self.codec = Codec(GCS_SYSTEM_ID, GCS_COMPONENT_ID)
        self.signing_key = signing_key
        if signing_key is not None:
            self.codec.sign_outgoing(
                signing_key,
                link_id=signing_link_id(self.listen[1]),
                timestamp=signing.timestamp_now(time.time()),
            )
        self.state = GroundState(signs=signing_key is not None)
        self.started_s = time.monotonic()
        self.send_errors = 0
        self._next_heartbeat_s = self.started_s
        self._asked_params_s: float | None = None
        self.live: Any = None
        """``--foxglove``: a :class:`ground.live.GroundLive` to publish what arrives (None)."""

    def fileno(self) -> int:
        return self.sock.fileno()

    def send(self, msg: Any) -> bool:
        """Pack and send one message to the controller; a refused send is counted."""
        if self.signing_key is not None:
            self.codec.keep_signing_clock(signing.timestamp_now(time.time()))
        try:
            self.sock.sendto(self.codec.pack(msg), self.controller)
        except OSError:
            self.send_errors += 1
            return False
        return True

    def heartbeat_due(self, now_s: float) -> None:
        """Send our GCS HEARTBEAT when a period has passed; ask for the parameter list once
        the controller is heard (again after a lost link), as ground stations do."""
        if now_s >= self._next_heartbeat_s:
            self.send(messages.gcs_heartbeat())
            self._next_heartbeat_s = now_s + HEARTBEAT_PERIOD_S
            heard = self.state.last_heartbeat_s
            if heard is not None and (
                self._asked_params_s is None or self._asked_params_s < heard - LINK_TIMEOUT_S
            ):
                self.send(messages.param_request_list())
                self._asked_params_s = now_s

    def set_param(self, name: str, value: float, now_s: float) -> None:
        """PARAM_SET of ``name`` to ``value``; the PARAM_VALUE echo lands in the state.
        Raises :class:`UsageError` for a name the wire cannot carry."""
        try:
            msg = messages.param_set(name, value)
        except WireError as exc:
            raise UsageError(str(exc)) from None
        self.state.param_sent(name, value, now_s)
        self.send(msg)

    def arm(self, arm: bool, now_s: float) -> None:
        """COMMAND_LONG 400 (arm or disarm) to the controller; the ack lands in the state."""
        label = "arm" if arm else "disarm"
        self.state.command_sent(ids.MAV_CMD_COMPONENT_ARM_DISARM, label, now_s)
        self.send(messages.arm_command(arm))

    def receive(self, limit: int = 512) -> int:
        """Parse every waiting datagram into the state (at most ``limit``); how many."""
        n = 0
        while n < limit:
            try:
                data, _ = self.sock.recvfrom(_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:
                continue  # an ICMP answer to a heartbeat sent while the controller was down
            n += 1
            now_s = time.monotonic()
            for msg in self.codec.parse(data):
                how = None
                if msg.get_msgId() == ids.HEARTBEAT_ID:
                    how = signing.frame_signing(msg, self.signing_key)
                self.state.update(msg, now_s, how)
        if n and self.live is not None:
            self.live.update(self.state, time.time_ns())
        return n

    def serve_foxglove(self, address: Address | None) -> str | None:
        """Republish what arrives on the Foxglove protocol at ``address`` (``--foxglove``);
        the line to print (the server's URL), None without an address. Raises
        :class:`UsageError` when it cannot be served."""
        if address is None:
            return None
        from ground.live import GroundLive
        from logs.live import LiveServerError

        try:
            self.live = GroundLive(*address)
        except LiveServerError as exc:
            raise UsageError(f"--foxglove: {exc}") from None
        return str(self.live.server.notice("hytrack ground"))

    def close(self) -> None:
        if self.live is not None:
            self.live.close()
            self.live = None
        self.sock.close()


def open_monitor(
    listen: Address, controller: Address, signing_key: bytes | None, foxglove: Address | None
) -> Monitor:
    """A :class:`Monitor` bound to ``listen`` and republishing at ``foxglove`` (its URL printed
    to stderr); :class:`UsageError`, with nothing left open, when a port cannot be bound."""
    monitor = Monitor(listen, controller, signing_key)
    try:
        notice = monitor.serve_foxglove(foxglove)
    except UsageError:
        monitor.close()
        raise
    if notice is not None:
        print(notice, file=sys.stderr, flush=True)
    return monitor


# --- the screen -------------------------------------------------------------------------------


def _num(value: float | None, fmt: str = "{:+.3f}", unit: str = "") -> str:
    if value is None:
        return "—"
    return fmt.format(value) + (f" {unit}" if unit else "")


def _vec(v: Sequence[float] | None, fmt: str = "{:+8.3f}", unit: str = "m") -> str:
    if v is None:
        return "—"
    return " ".join(fmt.format(x) for x in v) + f"  {unit}"


def _kv(rows: Sequence[tuple[str, RenderableType | str]]) -> Table:
    grid = Table.grid(padding=(0, 2))
    grid.add_column(style="bold cyan", no_wrap=True)
    grid.add_column()
    for key, value in rows:
        grid.add_row(key, value)
    return grid


def _ms(value_s: float | None) -> str:
    return "—" if value_s is None else f"{1e3 * value_s:.1f} ms"


def _saturation_rows(shares: dict[str, float]) -> list[tuple[str, Text]]:
    """Quad-X: the share of control periods each rotor saturated (rotors 1-4) and each step
    of the mixer's policy was taken (nothing for ideal actuators, which have no mixer)."""
    if not shares:
        return []

    def pct(name: str) -> str:
        value = shares.get(name)
        return "-" if value is None else f"{100.0 * value:.1f}"

    def styled(text: str, *names: str) -> Text:
        worst = max((shares.get(n, 0.0) for n in names), default=0.0)
        return Text(text, style="green" if worst == 0.0 else "yellow" if worst < 0.05 else "red")

    rotor_names = [f"sat_r{i}" for i in range(1, 5)]
    return [
        ("rotors sat.", styled(" ".join(pct(n) for n in rotor_names) + "%", *rotor_names)),
        ("yaw given up", styled(pct("sat_yaw") + " %", "sat_yaw")),
        ("thrust moved", styled(pct("sat_thr") + " %", "sat_thr")),
        ("r/p scaled", styled(pct("sat_rp") + " %", "sat_rp")),
    ]


def _latency(value_s: float | None, horizon_s: float | None) -> str:
    """What the compensation predicted through: the estimated age of a state when its
    command starts to act, on the vehicle's physics grid (0 in lockstep, where a command acts
    at its state's time, and in real time when it arrives within the state's physics step)."""
    if value_s is None:
        return "—"
    if value_s == 0.0:
        return "0 ms (state -> command acting: lockstep, compensation off or under a physics step)"
    return f"{1e3 * value_s:.2f} ms (state -> command acting, estimated)"


def _horizon(value_s: float | None) -> str:
    """The compensation's horizon; 0 is the plain law (compensation off)."""
    if value_s is None:
        return "—"
    return "0 (plain law)" if value_s == 0.0 else _ms(value_s)


def _error_style(value: float | None, good: float, fair: float) -> str:
    if value is None:
        return "dim"
    if value < good:
        return "bold green"
    return "bold yellow" if value < fair else "bold red"


_SEVERITY_STYLE = {0: "bold red", 1: "bold red", 2: "bold red", 3: "red", 4: "yellow"}


def _belief_rows(b: Belief | None) -> list[tuple[str, str]]:
    """What the tracker believes of the vehicle at the step (its estimator)."""
    if b is None:
        return [("mass", "—")]
    return [
        ("mass", f"{b.mass_kg:.3f} kg (model {b.model_mass_kg:.3f} kg)"),
        ("inertia", "x" + " ".join(f"{f:.2f}" for f in b.inertia_factor) + " of the model"),
        ("push est. NED", _vec(b.push_ned_n, "{:+.3f}", "N")),
        ("torque est. FRD", _vec(b.torque_frd_nm, "{:+.4f}", "N m")),
    ]


def _row(cells: Sequence[RenderableType], ratios: Sequence[int]) -> Table:
    grid = Table.grid(expand=True)
    for ratio in ratios:
        grid.add_column(ratio=ratio)
    grid.add_row(*cells)
    return grid


def render(monitor: Monitor, now_s: float, keys: bool, width: int = 160) -> RenderableType:
    """The dashboard of ``monitor`` at ``now_s`` (``keys``: keyboard handled).

    ``width`` [columns] picks the layout: three panels side by side from
    :data:`WIDE_COLUMNS` on, a taller one below.
    """
    s = monitor.state
    link = s.link(now_s)
    border = {"UP": "green", "LOST": "red", "WAITING": "yellow", "ENDED": "blue"}[link]

    link_panel, banner = _link_panel(monitor, now_s, link, border)
    state_panel = _state_panel(s, link, border)
    tracker_panel = _tracker_panel(s, now_s, link, border)
    errors_panel = _compensation_panel(s, link, border)
    rates_panel = _rates_panel(s, now_s, border)
    texts_panel = _texts_panel(s, now_s, border)
    footer = _footer(s, now_s, keys)

    if width >= WIDE_COLUMNS:
        top = _row([link_panel, state_panel, Group(tracker_panel, errors_panel)], [3, 4, 4])
        body: list[RenderableType] = [top, _row([rates_panel, texts_panel], [2, 3])]
    else:  # a narrow terminal: fewer columns, more rows
        body = [
            _row([link_panel, Group(tracker_panel, errors_panel)], [1, 1]),
            state_panel,
            rates_panel,
            texts_panel,
        ]
    title = Text.assemble(
        (" hytrack ground ", "bold reverse"),
        "  ",
        banner,
        "  ",
        (
            "flight ended"
            if link == LinkState.ENDED
            else "armed"
            if s.armed
            else "disarmed"
            if s.armed is not None
            else "",
            "bold",
        ),
        ("" if s.t_s is None else f"   t = {s.t_s:.2f} s", "bold"),
    )
    return Group(title, *body, footer)


def _link_panel(monitor: Monitor, now_s: float, link: str, border: str) -> tuple[Panel, Text]:
    """The link panel and the title bar's banner."""
    s = monitor.state
    age = s.heartbeat_age_s(now_s)
    up = link == LinkState.UP
    if link == LinkState.UP:
        link_text = Text("UP", style="bold green")
        banner = Text(" LINK UP ", style="bold black on green")
    elif link == LinkState.LOST:
        link_text = Text("LINK LOST", style="bold white on red")
        banner = Text(f" LINK LOST: no heartbeat for {age:.1f} s ", style="bold white on red")
    elif link == LinkState.ENDED:
        link_text = Text("ENDED (the controller said goodbye)", style="bold blue")
        ended_at = "" if s.t_s is None else f" at t = {s.t_s:.2f} s"
        banner = Text(f" FLIGHT ENDED{ended_at} ", style="bold white on blue")
    else:
        link_text = Text("WAITING", style="bold yellow")
        banner = Text(" WAITING for the controller's heartbeat ", style="bold black on yellow")
    link_panel = Panel(
        _kv(
            [
                ("link", link_text),
                (
                    "heartbeat",
                    Text(
                        "—" if age is None else f"{age:.1f} s ago",
                        style="" if up else "bold red",
                    ),
                ),
                ("listening", f"udp {monitor.listen[0]}:{monitor.listen[1]}"),
                ("controller", f"udp {monitor.controller[0]}:{monitor.controller[1]}"),
                ("link losses", str(s.link_losses)),
                ("bad frames", str(monitor.codec.bad_frames + monitor.codec.unknown_frames)),
                (
                    "signing",
                    Text(s.signing_text(), style="bold red" if s.signing_problem else ""),
                ),
            ]
        ),
        title="link",
        border_style=border,
    )
    return link_panel, banner


def _state_panel(s: GroundState, link: str, border: str) -> Panel:
    """The vehicle's state as the last message told it."""
    up = link == LinkState.UP
    stale = "" if up else "dim"
    if s.armed is None:
        armed = Text("—")
    elif link == LinkState.ENDED:
        armed = Text("— (flight ended)", style="bold")
    elif s.armed:
        armed = Text("ARMED", style="bold red")
    else:
        armed = Text("disarmed", style="bold green")
    status = "—" if s.system_status is None else mav_state_name(s.system_status)
    mode = "—" if s.base_mode is None else f"custom {s.custom_mode}, base_mode 0x{s.base_mode:02X}"
    sensors = {None: "—", True: "healthy", False: "UNHEALTHY (no vehicle state)"}[s.sensors_healthy]
    euler = s.euler_deg
    q = s.q_enu_flu
    state_panel = Panel(
        _kv(
            [
                ("armed", armed),
                ("status", Text(status, style="bold red" if status == "CRITICAL" else "")),
                ("mode", mode),
                ("sensors", sensors),
                (
                    "sim time",
                    Text(_num(s.t_s, "{:.3f}", "s (the last state's)"), style="bold"),
                ),
                ("p  ENU now", _vec(s.p_enu)),
                ("q ENU/FLU", "—" if q is None else " ".join(f"{x:+.4f}" for x in q)),
                (
                    "roll pitch yaw",
                    "—" if euler is None else _vec(euler, "{:+8.2f}", "deg (NED/FRD)"),
                ),
            ]
        ),
        title="vehicle state" + ("" if up else " (last known)"),
        border_style=border,
        style=stale,
    )
    return state_panel


def _tracker_panel(s: GroundState, now_s: float, link: str, border: str) -> Panel:
    """The tracker at its last step (its figures all of that step)."""
    up = link == LinkState.UP
    i = s.instant
    idle = s.tracker_stale(now_s)
    if i is None:
        step_title = "tracker (hybrid law): no step yet"
    elif idle:
        step_title = f"tracker: STALE, idle since its step at t = {i.t_s:.3f} s"
    else:
        step_title = f"tracker at its step t = {i.t_s:.3f} s"
    step_style = "dim" if idle or not up else ""
    pos_err = None if i is None else i.pos_err_m
    w_err = None if i is None else i.w_err_rad_s
    h_text = Text("—" if i is None or i.h is None else f"{i.h:+d}", style="bold magenta")
    tracker_panel = Panel(
        _kv(
            [
                ("p  ENU", _vec(None if i is None else i.p_enu, "{:+.4f}")),
                ("pd ENU", _vec(None if i is None else i.pd_enu, "{:+.4f}")),
                (
                    "|p - pd|",
                    Text(_num(pos_err, "{:.4f}", "m"), style=_error_style(pos_err, 0.1, 0.5)),
                ),
                (
                    "|w - w0|",
                    Text(_num(w_err, "{:.4f}", "rad/s"), style=_error_style(w_err, 0.1, 1.0)),
                ),
                ("|w - w0| peak", _num(s.w_err_peak_rad_s, "{:.4f}", "rad/s (the flight's)")),
                ("h", h_text),
                ("V2", _num(None if i is None else i.V2, "{:.4g}")),
                ("thrust", _num(None if i is None else i.thrust, "{:.3f}", "of full scale")),
                *_belief_rows(None if i is None else i.estimate),
                ("jumps", Text("—" if s.jumps is None else str(s.jumps), style="bold")),
                ("last jump", _num(s.last_jump_t_s, "t = {:.3f}", "s")),
                (
                    "q0 NED/FRD",
                    "—" if s.q0_ned_frd is None else " ".join(f"{x:+.3f}" for x in s.q0_ned_frd),
                ),
            ]
        ),
        title=step_title,
        border_style=border,
        style=step_style,
    )
    return tracker_panel


def _compensation_panel(s: GroundState, link: str, border: str) -> Panel:
    """The sampled-data compensation's latency and horizon, the mixer's saturation."""
    stale = "" if link == LinkState.UP else "dim"
    errors_panel = Panel(
        _kv(
            [
                ("latency covered", _latency(s.latency_s, s.horizon_s)),
                ("horizon", _horizon(s.horizon_s)),
                *_saturation_rows(s.saturation),
            ]
        ),
        title="sampled-data compensation, mixer",
        border_style=border,
        style=stale,
    )
    return errors_panel


def _rates_panel(s: GroundState, now_s: float, border: str) -> Panel:
    """Each message's rate over the window, and the loss."""
    rates = s.rates_hz(now_s)
    rate_table = Table(box=None, padding=(0, 1), show_edge=False, header_style="bold cyan")
    rate_table.add_column("message")
    rate_table.add_column("Hz", justify="right")
    rate_table.add_column("count", justify="right")
    for kind in sorted(rates):
        rate_table.add_row(kind, f"{rates[kind]:.1f}", str(s.counts.get(kind, 0)))
    loss = f"received {s.received}, lost {s.lost} ({100.0 * s.loss_fraction:.2f} %)"
    rates_panel = Panel(
        Group(rate_table, Text(loss, style="bold")),
        title="rates (2 s window) and loss",
        border_style=border,
    )
    return rates_panel


def _texts_panel(s: GroundState, now_s: float, border: str) -> Panel:
    """The last status texts, at the wall time they came."""
    texts = Table.grid(padding=(0, 1))
    texts.add_column(style="dim")
    texts.add_column(no_wrap=True)
    texts.add_column()
    for t in s.status_texts:
        wall = time.localtime(time.time() - (now_s - t.received_s))
        texts.add_row(
            time.strftime("%H:%M:%S", wall),
            Text(severity_name(t.severity), style=_SEVERITY_STYLE.get(t.severity, "")),
            t.text,
        )
    if not s.status_texts:
        texts.add_row("", "", Text("none yet", style="dim"))
    texts_panel = Panel(texts, title="status texts (last 8)", border_style=border)
    return texts_panel


def _footer(s: GroundState, now_s: float, keys: bool) -> Text:
    """The keys, and the last command sent with its answer."""
    command = s.last_command
    footer = Text()
    if keys:
        footer.append(" keys: ", style="bold")
        footer.append("a", style="bold reverse")
        footer.append(" arm  ")
        footer.append("d", style="bold reverse")
        footer.append(" disarm  ")
        footer.append("q", style="bold reverse")
        footer.append(" quit")
    else:
        footer.append(" keys: none (stdin is not a terminal); Ctrl-C quits", style="dim")
    if command is not None:
        footer.append("    last command: ", style="bold")
        footer.append(f"{s.command_text(now_s)} ({now_s - command.sent_s:.1f} s ago)")
    return footer


# --- the terminal -----------------------------------------------------------------------------


@contextlib.contextmanager
def _cbreak(fd: int) -> Iterator[None]:
    """Keys without Enter and without echo; the terminal's settings come back on exit."""
    import termios
    import tty

    saved = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)
        yield
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)


class _Stop:
    """Set by SIGINT/SIGTERM (the loop notices within one frame)."""

    def __init__(self) -> None:
        self.requested = False

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.requested = True


def _read_keys(fd: int) -> str:
    try:
        return os.read(fd, 64).decode("ascii", errors="ignore")
    except (BlockingIOError, InterruptedError):
        return ""


def run(
    listen: Address,
    controller: Address,
    *,
    console: Console | None = None,
    signing_key: bytes | None = None,
    foxglove: Address | None = None,
) -> int:
    """Show the dashboard until ``q``, Ctrl-C or SIGTERM; 0, or 2 if a port cannot be bound.
    ``signing_key``: sign what is sent (:class:`Monitor`); ``foxglove``: republish there."""
    console = console or Console()
    try:
        monitor = open_monitor(listen, controller, signing_key, foxglove)
    except UsageError as exc:
        console.print(f"hytrack ground: {exc}", style="bold red", highlight=False)
        return 2
    stop = _Stop()
    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    stdin_fd = sys.stdin.fileno() if sys.stdin is not None and sys.stdin.isatty() else None
    keys = stdin_fd is not None
    period = 1.0 / RENDER_HZ
    try:
        with contextlib.ExitStack() as stack:
            if stdin_fd is not None:
                stack.enter_context(_cbreak(stdin_fd))
            now = time.monotonic()
            live = stack.enter_context(
                Live(
                    render(monitor, now, keys, console.width),
                    console=console,
                    screen=console.is_terminal,
                    auto_refresh=False,
                    redirect_stdout=False,
                    redirect_stderr=False,
                )
            )
            next_frame = now
            watched: list[Any] = [monitor] + ([stdin_fd] if stdin_fd is not None else [])
            while not stop.requested:
                now = time.monotonic()
                monitor.heartbeat_due(now)
                if now >= next_frame:
                    live.update(render(monitor, now, keys, console.width), refresh=True)
                    next_frame = now + period
                ready, _, _ = select.select(watched, [], [], max(0.0, next_frame - now))
                if monitor in ready:
                    monitor.receive()
                if stdin_fd is not None and stdin_fd in ready:
                    for key in _read_keys(stdin_fd).lower():
                        if key == "q":
                            stop.requested = True
                        elif key in "ad":
                            monitor.arm(key == "a", time.monotonic())
                            next_frame = 0.0  # show "waiting" at once
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        monitor.close()
    s = monitor.state
    console.print(
        f"hytrack ground: {s.received} messages received, {s.lost} lost, "
        f"link lost {s.link_losses} time(s)",
        highlight=False,
    )
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hytrack ground",
        description="Live terminal dashboard of a flying hytrack controller (MAVLink over UDP).",
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--connect",
        default=None,
        metavar="udpin:HOST:PORT",
        help=f"where to listen for telemetry (default {DEFAULT_CONNECT})",
    )
    where.add_argument(
        "--port", type=int, default=None, metavar="N", help="listen on 127.0.0.1:N (UDP)"
    )
    parser.add_argument(
        "--controller",
        default=DEFAULT_CONTROLLER,
        metavar="HOST:PORT",
        help="the controller's ground-station port, base port + 2, where heartbeats and "
        f"arm/disarm go (default {DEFAULT_CONTROLLER})",
    )
    parser.add_argument(
        "--signing-key",
        type=Path,
        default=None,
        metavar="FILE",
        help="sign what this view sends with MAVLink 2 signing (FILE: the 32-byte key the"
        " controller was started with, raw or 64 hex digits); a controller with a key refuses"
        " unsigned arm, disarm and parameter writes",
    )
    parser.add_argument(
        "--foxglove",
        default=None,
        metavar="[HOST:]PORT",
        help="also republish what this view receives on the Foxglove WebSocket protocol (poses,"
        " /tf, the tracker's steps, status texts; HOST default 127.0.0.1)",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """``hytrack ground [--connect udpin:HOST:PORT | --port N] [--controller HOST:PORT]``."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.port is not None:
            listen = parse_endpoint(f"127.0.0.1:{args.port}")
        else:
            listen = parse_endpoint(args.connect or DEFAULT_CONNECT, scheme="udpin")
        controller = parse_endpoint(args.controller)
        key = load_signing_key(args.signing_key)
        live = parse_foxglove(args.foxglove)
    except UsageError as exc:
        parser.error(str(exc))
    return run(listen, controller, signing_key=key, foxglove=live)


if __name__ == "__main__":
    sys.exit(main())
