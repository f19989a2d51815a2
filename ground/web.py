"""``hytrack ground --web``: the ground station's view in a browser, fed over a WebSocket.

One asyncio loop runs three things:

* the ground station of :class:`ground.monitor.Monitor` (its UDP socket, GCS heartbeats to the
  controller, :class:`ground.telemetry.GroundState`: the numbers of the terminal view);
* a sampler at :data:`SAMPLE_HZ` that adds a :class:`ground.web_model.Sample` to the history
  whenever the simulated time advanced, and sends what is new to every page at
  :data:`PUSH_HZ`;
* one HTTP and WebSocket server (``websockets``) on ``--web-host:--web-port``, loopback by
  default: ``GET /`` and the files of ``ground/web_static/`` (the page, its script and the
  front-end libraries it ships with: nothing is fetched from elsewhere), and ``/ws``.

WebSocket messages (JSON text)
------------------------------
server -> page:

* ``{"type": "snapshot", "info": {...}, "flight": n, "first": k, "history": {...},
  "jumps_t_s": [...], "status": {...}}`` on connect: everything kept, columns as in
  :func:`ground.web_model.columns`, ``first`` the number of the first sample;
* ``{"type": "update", "flight": n, "first": k, "history": {...}, "jumps_t_s": [...],
  "status": {...}}`` at :data:`PUSH_HZ`: the samples numbered ``k`` and later (a page drops
  those it already has) and every jump of the flight; a new ``flight`` means start over;
* ``{"type": "error", "message": "..."}`` for a message it could not use.

page -> server: ``{"type": "arm", "arm": true|false}``: COMMAND_LONG
``MAV_CMD_COMPONENT_ARM_DISARM`` to the controller; its COMMAND_ACK shows in
``status.command``. ``{"type": "param", "name": "HT_KP", "value": 1.25}``: PARAM_SET; the
PARAM_VALUE echo shows there too (ACCEPTED, or refused with the value that stays). With
``--signing-key`` both go out signed; without it, a controller that signs refuses them and
``status.command`` says so (``status.signing_problem``).

Safety
------
Served on loopback unless ``--web-host`` says otherwise. Because the page can arm the vehicle,
a request must name this server in its ``Host`` header (a loopback name when bound to
loopback: no DNS rebinding) and a WebSocket opened from a browser must come from this server's
own page (``Origin``): another site open in the same browser cannot reach the buttons. Bound
to any other address, every request (the page, its files, the WebSocket) must carry the
view's access token (:mod:`ground.web_access`; 401 without, 403 with another); the URL
printed at start carries it, and a line says so.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import email.utils
import json
import logging
import math
import re
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from base.version import __version__
from ground.monitor import Address, Monitor, UsageError, open_monitor
from ground.web_access import Access, is_loopback
from ground.web_model import History, columns, status

__all__ = [
    "DEFAULT_WEB_HOST",
    "DEFAULT_WEB_PORT",
    "PUSH_HZ",
    "SAMPLE_HZ",
    "STATIC_DIR",
    "WebView",
    "add_arguments",
    "run",
]

DEFAULT_WEB_HOST = "127.0.0.1"
DEFAULT_WEB_PORT = 8765
SAMPLE_HZ = 20.0
"""How often the state is sampled [Hz of wall time]: faster than the controller's 10 Hz named
values, so each is kept once."""
PUSH_HZ = 10.0
"""How often pages get what is new [Hz]."""
STATIC_DIR = Path(__file__).resolve().parent / "web_static"
"""The page, its script and style, and ``vendor/`` (uPlot, three.js, with their licenses)."""

_CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".svg": "image/svg+xml",
    ".png": "image/png",
    ".txt": "text/plain; charset=utf-8",
}
_MAX_MESSAGE_BYTES = 4096
_PARAM_NAME = re.compile(r"[A-Z0-9_]{1,16}")
_TOKEN = re.compile(r"[A-Za-z0-9._~-]{8,256}")

log = logging.getLogger(__name__)


def _json(obj: Any) -> str:
    return json.dumps(obj, allow_nan=False, separators=(",", ":"))


def _error(message: str) -> str:
    return _json({"type": "error", "message": message})


def _finite(value: Any) -> Any:
    """``value`` with NaN and infinities as None (JSON has neither), recursively."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def static_file(path: str) -> Path | None:
    """The file of :data:`STATIC_DIR` a URL path names (``/`` is ``index.html``), or None."""
    rel = path.split("?", 1)[0].lstrip("/") or "index.html"
    candidate = (STATIC_DIR / rel).resolve()
    if STATIC_DIR not in candidate.parents or not candidate.is_file():
        return None
    if candidate.suffix not in _CONTENT_TYPES:
        return None
    return candidate


class WebView:
    """The ground station, its history and the pages watching it.

    Parameters
    ----------
    monitor
        The ground station (bound UDP socket, state); :meth:`close` closes it.
    web_host
        The address the HTTP server binds: requests must name it (or, on loopback, a loopback
        name) in their ``Host`` header.
    access
        Who may ask (:class:`ground.web_access.Access`): beyond loopback, holders of the
        token only. Default: the rule for ``web_host`` without ``--web-token``.
    """

    def __init__(self, monitor: Monitor, web_host: str, access: Access | None = None) -> None:
        self.monitor = monitor
        self.web_host = web_host
        self.access = access if access is not None else Access(web_host)
        self.history = History()
        self.clients: set[Any] = set()
        self.web_port = 0
        self._pushed = 0
        """Number of the first sample not yet sent to the pages."""
        self._pushed_flight = 0

    # -- what the pages get -----------------------------------------------------------------
    def info(self) -> dict[str, Any]:
        return {
            "version": __version__,
            "listen": list(self.monitor.listen),
            "controller": list(self.monitor.controller),
        }

    def status(self, now_s: float) -> dict[str, Any]:
        m = self.monitor
        return _finite(
            status(
                m.state,
                now_s,
                time.time(),
                listen=m.listen,
                controller=m.controller,
                bad_frames=m.codec.bad_frames + m.codec.unknown_frames,
            )
        )

    def snapshot(self, now_s: float) -> str:
        h = self.history
        first, samples = h.since(0)
        return _json(
            {
                "type": "snapshot",
                "info": self.info(),
                "flight": h.flight,
                "first": first,
                "history": _finite(columns(samples)),
                "jumps_t_s": list(h.jumps_t_s),
                "status": self.status(now_s),
            }
        )

    def update(self, now_s: float) -> str:
        """What is new since the last update (everything kept, after a new flight)."""
        h = self.history
        start = 0 if h.flight != self._pushed_flight else self._pushed
        first, samples = h.since(start)
        self._pushed, self._pushed_flight = h.next_number, h.flight
        return _json(
            {
                "type": "update",
                "flight": h.flight,
                "first": first,
                "history": _finite(columns(samples)),
                "jumps_t_s": list(h.jumps_t_s),
                "status": self.status(now_s),
            }
        )

    # -- what the pages send ----------------------------------------------------------------
    def handle(self, text: str | bytes) -> str | None:
        """Act on one message from a page; an error message to send back, or None."""
        if isinstance(text, bytes) or len(text) > _MAX_MESSAGE_BYTES:
            return _error("expected a short JSON text message")
        try:
            msg = json.loads(text)
        except json.JSONDecodeError:
            return _error("not JSON")
        kind = msg.get("type") if isinstance(msg, dict) else None
        if kind == "arm":
            arm = msg.get("arm")
            if not isinstance(arm, bool):
                return _error("arm: expected true or false")
            log.info("page asks to %s", "arm" if arm else "disarm")
            self.monitor.arm(arm, time.monotonic())
            return None
        if kind == "param":
            name, value = msg.get("name"), msg.get("value")
            if not isinstance(name, str) or not _PARAM_NAME.fullmatch(name):
                return _error("param: name must be 1..16 of A-Z, 0-9 and _")
            if isinstance(value, bool) or not isinstance(value, int | float):
                return _error("param: value must be a number")
            if not math.isfinite(value):
                return _error("param: value must be finite")
            log.info("page sets %s = %r", name, value)
            self.monitor.set_param(name, float(value), time.monotonic())
            return None
        return _error('expected {"type": "arm", ...} or {"type": "param", ...}')

    # -- HTTP -------------------------------------------------------------------------------
    def host_allowed(self, host_header: str | None) -> bool:
        """Whether a ``Host`` header names this server (see the module's Safety notes)."""
        if not host_header:
            return False
        name = urlsplit("//" + host_header).hostname or ""
        if is_loopback(self.web_host):
            return is_loopback(name)
        return True

    def process_request(self, connection: Any, request: Any) -> Any:
        """Serve files; let ``/ws`` through to the WebSocket handshake when it is ours."""
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        host = request.headers.get("Host")
        if not self.host_allowed(host):
            return connection.respond(403, "unknown Host\n")
        headers_in = {k.lower(): v for k, v in request.headers.raw_items()}
        decision = self.access.check(request.path, headers_in)
        if decision.status:
            log.warning("refused %s %s: %s", decision.status, request.path.split("?")[0], host)
            return connection.respond(decision.status, decision.reason)
        path = request.path.split("?", 1)[0]
        if path == "/ws":
            origin = request.headers.get("Origin")
            if origin is not None and urlsplit(origin).netloc != host:
                return connection.respond(403, "the WebSocket is for this server's page only\n")
            return None
        file = static_file(path)
        if file is None:
            return connection.respond(404, "not found\n")
        body = file.read_bytes()
        headers = Headers(
            [
                ("Date", email.utils.formatdate(usegmt=True)),
                ("Connection", "close"),
                ("Content-Length", str(len(body))),
                ("Content-Type", _CONTENT_TYPES[file.suffix]),
                ("Cache-Control", "no-cache"),
                ("X-Content-Type-Options", "nosniff"),
            ]
        )
        if decision.set_cookie is not None:
            headers["Set-Cookie"] = decision.set_cookie
        return Response(200, "OK", headers, body)

    async def serve_client(self, connection: Any) -> None:
        """One page: the snapshot, then its messages until it goes."""
        from websockets.asyncio.server import broadcast

        self.clients.add(connection)
        try:
            await connection.send(self.snapshot(time.monotonic()))
            async for message in connection:
                reply = self.handle(message)
                if reply is not None:
                    await connection.send(reply)
                else:  # every page shows "arm: waiting" at once
                    broadcast(self.clients, self.update(time.monotonic()))
        except Exception as exc:  # a page that went away mid-send
            from websockets.exceptions import ConnectionClosed

            if not isinstance(exc, ConnectionClosed):
                raise
        finally:
            self.clients.discard(connection)

    # -- the loop ---------------------------------------------------------------------------
    async def tick(self, stop: asyncio.Event) -> None:
        """Heartbeats, sampling and pushes until ``stop``."""
        from websockets.asyncio.server import broadcast

        sample_period = 1.0 / SAMPLE_HZ
        push_every = max(1, round(SAMPLE_HZ / PUSH_HZ))
        n = 0
        while not stop.is_set():
            now = time.monotonic()
            self.monitor.heartbeat_due(now)
            self.history.observe(self.monitor.state, now)
            n += 1
            if n % push_every == 0 and self.clients:
                broadcast(self.clients, self.update(now))
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), sample_period)


async def serve(
    monitor: Monitor,
    web_host: str,
    web_port: int,
    on_ready: Callable[[str], None],
    on_error: Callable[[str], None],
    access: Access | None = None,
) -> int:
    """Serve until SIGINT or SIGTERM; 0, or 2 if the web port cannot be bound."""
    from websockets.asyncio.server import serve as ws_serve

    view = WebView(monitor, web_host, access)
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    loop.add_reader(monitor.fileno(), monitor.receive)
    try:
        try:
            server = await ws_serve(
                view.serve_client,
                web_host,
                web_port,
                process_request=view.process_request,
                max_size=_MAX_MESSAGE_BYTES,
                logger=logging.getLogger("ground.web.server"),
            )
        except OSError as exc:
            on_error(
                f"hytrack ground: cannot listen on TCP {web_host}:{web_port} (--web-host,"
                f" --web-port): {exc.strerror or exc}"
            )
            return 2
        async with server:
            sockname = next(iter(server.sockets)).getsockname()
            view.web_port = int(sockname[1])
            host = sockname[0] if ":" not in sockname[0] else f"[{sockname[0]}]"
            listen, ctl = monitor.listen, monitor.controller
            url = f"http://{host}:{view.web_port}/{view.access.url_suffix()}"
            on_ready(
                f"hytrack ground: web view at {url}  (telemetry on udp"
                f" {listen[0]}:{listen[1]}, controller udp {ctl[0]}:{ctl[1]}; Ctrl-C quits)"
            )
            if view.access.required:
                beyond = "" if is_loopback(web_host) else f" ({web_host} is not loopback)"
                on_ready(
                    f"hytrack ground: the page, its files and its WebSocket need the access"
                    f" token{beyond}: requests without it are refused (401, or 403 with"
                    " another token); open the URL above, which carries it"
                )
            await view.tick(stop)
            for client in list(view.clients):
                await client.close(1001, "ground station stopping")
    finally:
        loop.remove_reader(monitor.fileno())
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(sig)
    return 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``--web``, ``--web-port`` and ``--web-host`` on the ``hytrack ground`` parser."""
    group = parser.add_argument_group("web view")
    group.add_argument(
        "--web",
        action="store_true",
        help="serve a live web page (plots, top and 3D views, arm/disarm) instead of the"
        " terminal dashboard",
    )
    group.add_argument(
        "--web-port",
        type=int,
        default=DEFAULT_WEB_PORT,
        metavar="N",
        help=f"TCP port of the page, 0..65535, 0 for any free one (default {DEFAULT_WEB_PORT})",
    )
    group.add_argument(
        "--web-host",
        default=DEFAULT_WEB_HOST,
        metavar="ADDR",
        help=f"address the page is served on (default {DEFAULT_WEB_HOST}: this machine only;"
        " any other address needs the access token, which the printed URL carries)",
    )
    group.add_argument(
        "--web-token",
        default=None,
        metavar="TOKEN",
        help="the access token the page, its files and its WebSocket require (default: a"
        " random one when --web-host is not loopback, none on loopback)",
    )


def check_arguments(args: argparse.Namespace) -> None:
    """A :class:`UsageError` naming the bad web option, if any."""
    if not 0 <= args.web_port <= 65535:
        raise UsageError(f"--web-port {args.web_port}: out of 0..65535")
    if not args.web_host:
        raise UsageError("--web-host: expected an address")
    if args.web_token is not None and not _TOKEN.fullmatch(args.web_token):
        raise UsageError(
            "--web-token: expected 8..256 of A-Z, a-z, 0-9 and -._~ (it goes in a URL)"
        )


def run(
    listen: Address,
    controller: Address,
    web_host: str,
    web_port: int,
    signing_key: bytes | None = None,
    web_token: str | None = None,
    foxglove: Address | None = None,
) -> int:
    """The web view until Ctrl-C or SIGTERM; 0, or 2 if a port cannot be bound.
    ``signing_key``: sign what is sent (:class:`ground.monitor.Monitor`); ``foxglove``:
    republish what arrives there."""
    try:
        monitor = open_monitor(listen, controller, signing_key, foxglove)
    except UsageError as exc:
        print(f"hytrack ground: {exc}", file=sys.stderr)
        return 2
    try:
        code = asyncio.run(
            serve(
                monitor,
                web_host,
                web_port,
                on_ready=lambda line: print(line, flush=True),
                on_error=lambda line: print(line, file=sys.stderr),
                access=Access(web_host, web_token),
            )
        )
    finally:
        monitor.close()
    if code == 0:
        s = monitor.state
        print(
            f"hytrack ground: {s.received} messages received, {s.lost} lost, "
            f"link lost {s.link_losses} time(s)",
            flush=True,
        )
    return code
