"""``hytrack ground --web``: the server over real loopback sockets, and the page in Chromium.

Without a browser: a fake controller (a UDP socket of the test) talks MAVLink 2 to a running
``hytrack ground --web``; the test fetches the page and every file it loads over HTTP, opens the
WebSocket like the page does, checks the snapshot and updates, and presses "arm" through it
(the COMMAND_LONG must reach the controller, its COMMAND_ACK must come back to the page).

With a browser (Debian's ``chromium`` driven by ``playwright``, no browser download): a
lockstep ``hytrack fly`` (paper scenario; lockstep, so that a loaded machine slows the flight
down instead of upsetting it; stopped with SIGTERM once the checks are done) sends its
telemetry to the web view, and the test is
a second ground station of the same controller (the controller answers every station that
sends it heartbeats). The page must load without console errors, show the sim time,
``|p - pd|``, ``h``, ``V2`` and the jumps the test reads itself, draw its plots, and arm and
disarm the controller from its buttons. Screenshots go to the test's temporary folder (the
path is printed; ``pytest -s``). Without chromium or playwright the browser test skips and
says why. Every wait is bounded.
"""

from __future__ import annotations

import http.client
import json
import os
import re
import select
import shutil
import signal
import socket
import subprocess
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from conftest import ROOT, free_base_port, hytrack_command
from pymavlink.dialects.v20 import common as ml

from ground.monitor import Monitor
from link import ids, messages
from link.codec import Codec

START_TIMEOUT_S = 30.0
FLIGHT_TIMEOUT_S = 150.0  # a first flight on a machine compiles the kernels (about a minute)
FLIGHT_S = 600.0
"""Simulated seconds asked for: more than the test needs; it stops the flight when done."""


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def web_ground(*args: str) -> Iterator[tuple[subprocess.Popen[str], str]]:
    """``hytrack ground --web --web-port 0 ARGS`` and the URL it prints; SIGTERM at the end."""
    proc = subprocess.Popen(
        hytrack_command("ground", "--web", "--web-port", "0", *args),
        cwd=ROOT,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    try:
        assert proc.stdout is not None
        ready, _, _ = select.select([proc.stdout], [], [], START_TIMEOUT_S)
        line = proc.stdout.readline() if ready else ""
        match = re.search(r"web view at (http://\S+)/ ", line)
        assert match, f"no URL printed: {line!r} {proc.poll()}"
        yield proc, match.group(1)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def wait_for(ok: Callable[[], Any], timeout_s: float, what: str, pump: Callable[[], None]) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        pump()
        value = ok()
        if value:
            return value
        time.sleep(0.05)
    pytest.fail(f"{what}: not within {timeout_s:.0f} s")


class FakeController:
    """A UDP socket speaking as the controller (sysid 1, compid 1) to one ground station."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.port = int(self.sock.getsockname()[1])
        self.codec = Codec(1, 1)
        self.received: list[Any] = []

    def send(self, to: tuple[str, int], *msgs: Any) -> None:
        for msg in msgs:
            self.sock.sendto(self.codec.pack(msg), to)

    def pump(self) -> None:
        while True:
            try:
                data, _ = self.sock.recvfrom(65535)
            except BlockingIOError:
                return
            self.received.extend(self.codec.parse(data))

    def close(self) -> None:
        self.sock.close()


def http_get(url: str, path: str, host: str | None = None) -> tuple[int, str, bytes]:
    parts = url.removeprefix("http://").split(":")
    conn = http.client.HTTPConnection(parts[0], int(parts[1]), timeout=10)
    try:
        conn.putrequest("GET", path, skip_host=host is not None)
        if host is not None:
            conn.putheader("Host", host)
        conn.endheaders()
        resp = conn.getresponse()
        return resp.status, resp.getheader("Content-Type") or "", resp.read()
    finally:
        conn.close()


def test_server_page_files_websocket_and_arm(tmp_path: Path) -> None:
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    ctl = FakeController()
    listen = _free_udp_port()
    try:
        with web_ground("--port", str(listen), "--controller", f"127.0.0.1:{ctl.port}") as (
            proc,
            url,
        ):
            # the page and everything it loads, served from the package
            status, ctype, body = http_get(url, "/")
            assert status == 200 and ctype.startswith("text/html")
            page = body.decode()
            wanted = set(re.findall(r'(?:src|href)="([^":]+)"', page))
            wanted |= set(re.findall(r'"\./([^"]+\.js)"', page))  # the import map
            for module in ("app.js", "plots.js", "view3d.js"):
                code = http_get(url, "/" + module)[2].decode()
                wanted |= {m.lstrip("./") for m in re.findall(r'from "(\./[^"]+)"', code)}
                wanted |= {
                    "vendor/three/addons/" + m.removeprefix("three/addons/")
                    for m in re.findall(r'from "(three/addons/[^"]+)"', code)
                }
            assert {"app.js", "vendor/uplot/uPlot.iife.min.js"} <= wanted
            for path in sorted(wanted):
                status, ctype, body = http_get(url, "/" + path)
                assert status == 200 and body, path
                kind = {".js": "text/javascript", ".css": "text/css"}[Path(path).suffix]
                assert ctype.startswith(kind), (path, ctype)
            for license_path in ("vendor/uplot/LICENSE", "vendor/three/LICENSE"):
                assert (ROOT / "ground" / "web_static" / license_path).is_file()
            assert http_get(url, "/../pyproject.toml")[0] == 404
            assert http_get(url, "/nothing.js")[0] == 404
            assert http_get(url, "/", host="attacker.example:80")[0] == 403

            ws_url = url.replace("http://", "ws://") + "/ws"
            with pytest.raises(InvalidStatus):
                connect(ws_url, origin="http://attacker.example", open_timeout=10)  # type: ignore[arg-type]

            with connect(ws_url, origin=url, open_timeout=10) as ws:  # type: ignore[arg-type]
                snap = json.loads(ws.recv(timeout=10))
                assert snap["type"] == "snapshot" and snap["status"]["link"] == "WAITING"
                assert snap["info"]["controller"] == ["127.0.0.1", ctl.port]
                # the fake controller hears the heartbeats and learns the station's address
                station = ("127.0.0.1", listen)
                wait_for(
                    lambda: any(m.get_type() == "HEARTBEAT" for m in ctl.received),
                    10,
                    "a GCS heartbeat at the controller",
                    ctl.pump,
                )
                for i in range(3):  # one tracker step a batch, in one message
                    err = 0.5 / (i + 1)
                    step = {
                        "p_n_m": err, "p_e_m": 0.0, "p_d_m": -1.0,
                        "pd_n_m": 0.0, "pd_e_m": 0.0, "pd_d_m": -1.0,
                        "pos_err_m": err, "w_err_rad_s": 0.1, "pos_peak_m": err,
                        "w_peak_rad_s": 0.2, "h": -1.0, "V2": 0.5, "thrust": 0.5,
                    }  # fmt: skip
                    ctl.send(
                        station,
                        messages.heartbeat(True, ids.MAV_STATE_ACTIVE, 0),
                        messages.step_array(1_000_000 * (1 + i), step),
                        messages.named_value_float(0, "t", 1.0 + i),
                        messages.named_value_float(0, "jumps", 1.0),
                    )
                    time.sleep(0.12)

                def update_with(ok: Callable[[dict[str, Any]], bool]) -> dict[str, Any]:
                    deadline = time.monotonic() + 10
                    while time.monotonic() < deadline:
                        msg = json.loads(ws.recv(timeout=10))
                        if msg["type"] == "update" and ok(msg):
                            return msg
                    pytest.fail("no such update")

                up = update_with(lambda m: m["status"]["t_s"] == 3.0)
                s = up["status"]
                assert s["link"] == "UP" and s["armed"] is True and s["h"] == -1
                assert s["pos_err_m"] == pytest.approx(0.5 / 3, rel=1e-6)
                assert up["flight"] == 1

                ws.send(json.dumps({"type": "arm", "arm": False}))
                cmd = wait_for(
                    lambda: next((m for m in ctl.received if m.get_type() == "COMMAND_LONG"), None),
                    10,
                    "COMMAND_LONG at the controller",
                    ctl.pump,
                )
                assert cmd.command == ids.MAV_CMD_COMPONENT_ARM_DISARM and cmd.param1 == 0.0
                assert cmd.get_srcSystem() == 254
                waiting = update_with(lambda m: m["status"]["command"] is not None)
                assert waiting["status"]["command"]["text"] == "disarm: waiting"
                ctl.send(
                    station,
                    ml.MAVLink_command_ack_message(ids.MAV_CMD_COMPONENT_ARM_DISARM, 0),
                )
                acked = update_with(lambda m: m["status"]["command"]["answered"])
                assert acked["status"]["command"]["text"] == "disarm: ACCEPTED"

                ws.send("not json")
                reply = json.loads(ws.recv(timeout=10))
                while reply["type"] != "error":  # updates keep coming meanwhile
                    reply = json.loads(ws.recv(timeout=10))
                assert reply["message"] == "not JSON"
            proc.send_signal(signal.SIGTERM)
            out, err = proc.communicate(timeout=15)
            assert proc.returncode == 0, err
            assert "messages received" in out and err == ""
    finally:
        ctl.close()


def test_bad_web_arguments_end_with_one_line() -> None:
    done = subprocess.run(
        hytrack_command("ground", "--web", "--web-port", "70000"),
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        check=False,
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "hytrack: error: hytrack ground: --web-port 70000: out of 0..65535"
        " (see hytrack ground --help)"
    ]
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = subprocess.run(
            hytrack_command(
                "ground", "--web", "--web-port", str(port), "--port", str(_free_udp_port())
            ),
            capture_output=True,
            text=True,
            timeout=60,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
            check=False,
        )
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        f"hytrack ground: cannot listen on TCP 127.0.0.1:{port} (--web-host, --web-port)"
    ), done.stderr


# --- the page in a browser ---------------------------------------------------------------------


def _browser_missing() -> str | None:
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "playwright is not installed (pip install playwright)"
    if _chromium() is None:
        return "no chromium binary (apt-get install chromium)"
    return None


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path is not None:
            return path
    return None


needs_browser = pytest.mark.skipif(
    _browser_missing() is not None, reason=f"web view in a browser: {_browser_missing()}"
)


class Recorder:
    """The test's own ground station: every tracker step it was told of, by its time."""

    def __init__(self, controller_port: int) -> None:
        self.monitor = Monitor(("127.0.0.1", 0), ("127.0.0.1", controller_port))
        self.steps: dict[float, Any] = {}
        self.arrived: dict[float, float] = {}
        """When (monotonic wall time) each step first reached this station."""

    def pump(self) -> None:
        self.monitor.heartbeat_due(time.monotonic())
        self.monitor.receive()
        for step in self.monitor.state.instants:
            if step.t_s not in self.steps:
                self.arrived[step.t_s] = time.monotonic()
            self.steps[step.t_s] = step


def _norm(a: Any, b: Any) -> float:
    return float(sum((x - y) ** 2 for x, y in zip(a, b, strict=True)) ** 0.5)


@needs_browser
def test_page_in_chromium_follows_a_flight_and_arms(tmp_path: Path) -> None:
    from playwright.sync_api import sync_playwright

    base = free_base_port()
    listen = _free_udp_port()
    recorder = Recorder(base + 2)
    problems: list[str] = []
    fly: subprocess.Popen[bytes] | None = None
    shots: list[Path] = []
    try:
        with (
            web_ground("--port", str(listen), "--controller", f"127.0.0.1:{base + 2}") as (
                ground,
                url,
            ),
            sync_playwright() as pw,
        ):
            browser = pw.chromium.launch(
                executable_path=_chromium(), headless=True, args=["--no-sandbox", "--disable-gpu"]
            )
            try:
                page = browser.new_page(viewport={"width": 1600, "height": 1000})
                page.on(
                    "console",
                    lambda m: (
                        problems.append(f"console {m.type}: {m.text}")
                        if m.type == "error"
                        else None
                    ),
                )
                page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
                page.goto(url + "/")
                page.wait_for_function(
                    "document.getElementById('page-link').dataset.value === 'live'", timeout=15000
                )
                assert page.inner_text("#link-badge").startswith("WAITING")

                fly_args = [
                    "fly", "--duration", str(FLIGHT_S), "--quiet",
                    "--base-port", str(base), "--gcs-out-port", str(listen),
                    "--run-dir", str(tmp_path / "run"),
                ]  # fmt: skip
                with (tmp_path / "fly.log").open("wb") as log:
                    fly = subprocess.Popen(
                        hytrack_command(*fly_args),
                        cwd=tmp_path,
                        stdout=log,
                        stderr=subprocess.STDOUT,
                        env={**os.environ, "PYTHONPATH": str(ROOT)},
                    )

                def value(name: str) -> Any:
                    raw = page.get_attribute(f"#v-{name}", "data-value")
                    return None if not raw else json.loads(raw)

                def values(*names: str) -> dict[str, Any]:
                    raw = page.evaluate(
                        "names => Object.fromEntries(names.map("
                        "n => [n, document.getElementById('v-' + n).dataset.value]))",
                        list(names),
                    )
                    return {n: None if not v else json.loads(v) for n, v in raw.items()}

                def flying() -> bool:
                    t = value("t_s")
                    return (
                        page.get_attribute("#link-badge", "data-value") == "UP"
                        and page.get_attribute("#armed-badge", "data-value") == "true"
                        and t is not None
                        and t > 2.0
                    )

                wait_for(flying, FLIGHT_TIMEOUT_S, "page: link up, armed, t > 2 s", recorder.pump)

                # every figure of the tracker shown at once is of one step, the one the test got
                checked = 0
                deadline = time.monotonic() + 20
                names = ("tracker_t_s", "pos_err_m", "h", "V2", "p_enu_m", "pd_enu_m")
                while checked < 10 and time.monotonic() < deadline:
                    shown = values(*names)  # one DOM, at once
                    t = shown["tracker_t_s"]
                    recorder.pump()
                    if t not in recorder.steps:
                        time.sleep(0.1)
                        continue
                    step = recorder.steps[t]
                    assert shown["pos_err_m"] == pytest.approx(step.pos_err_m, rel=1e-9)
                    assert (shown["h"], shown["V2"]) == (step.h, pytest.approx(step.V2, rel=1e-9))
                    assert shown["p_enu_m"] == pytest.approx(step.p_enu, abs=1e-9)
                    assert shown["pd_enu_m"] == pytest.approx(step.pd_enu, abs=1e-9)
                    # p, pd and |p - pd| shown together agree to 1 mm (float32 on the wire)
                    gap = _norm(shown["p_enu_m"], shown["pd_enu_m"])
                    assert abs(gap - shown["pos_err_m"]) < 1e-3, (t, gap, shown)
                    # live: what the page shows reached the test less than a second ago (wall
                    # time: a lockstep flight covers tens of simulated seconds in one)
                    assert time.monotonic() - recorder.arrived[t] < 1.0
                    checked += 1
                    time.sleep(0.25)
                assert checked == 10, "the page never showed a step the test had received"
                assert value("jumps") >= 1 and value("h") in (-1, 1)
                assert re.fullmatch(r"\d+\.\d{4} m", page.inner_text("#v-pos_err_m"))
                assert page.inner_text("#texts").count("jump at t=0.000s") == 1  # not replayed
                assert "latency covered" in page.inner_text("#card-flight")

                shots.append(tmp_path / "ground-web-flying.png")
                page.screenshot(path=str(shots[-1]))

                # disarm and arm from the page; the controller's heartbeat says so to both
                page.click("#btn-disarm")
                page.wait_for_function(
                    "document.getElementById('v-command').dataset.value === 'disarm: ACCEPTED'",
                    timeout=10000,
                )
                wait_for(
                    lambda: (
                        recorder.monitor.state.armed is False
                        and page.get_attribute("#armed-badge", "data-value") == "false"
                    ),
                    10,
                    "disarmed, seen by the test and the page",
                    recorder.pump,
                )
                page.click("#btn-arm")
                page.wait_for_function(
                    "document.getElementById('v-command').dataset.value === 'arm: ACCEPTED'",
                    timeout=10000,
                )
                wait_for(
                    lambda: (
                        recorder.monitor.state.armed is True
                        and page.get_attribute("#armed-badge", "data-value") == "true"
                    ),
                    10,
                    "armed again",
                    recorder.pump,
                )

                # the end of the flight: it reads as ended; the last values stay, the test's
                fly.send_signal(signal.SIGTERM)
                wait_for(lambda: fly.poll() is not None, 60, "the flight to stop", recorder.pump)
                assert fly.returncode in (0, 130), (tmp_path / "fly.log").read_text()
                page.wait_for_function(
                    "document.getElementById('link-badge').dataset.value === 'ENDED'",
                    timeout=15000,
                )
                assert page.inner_text("#link-badge").startswith("FLIGHT ENDED at t = ")
                assert page.get_attribute("#armed-badge", "data-value") == "ended"
                recorder.pump()
                final = recorder.monitor.state.instant
                assert final is not None
                assert value("tracker_t_s") == final.t_s
                assert value("pos_err_m") == pytest.approx(final.pos_err_m, rel=1e-9)
                assert value("V2") == pytest.approx(final.V2, rel=1e-9)
                assert value("h") == final.h

                points = page.evaluate("window.hytrack.points()")
                assert page.evaluate("window.hytrack.webgl()")
                assert min(points.values()) >= 20, points  # about 10 samples a second
                last_t = page.evaluate("window.hytrack.store.t.at(-1)")
                assert last_t == final.t_s
                jumps = page.evaluate("window.hytrack.store.jumps")
                # the plot's jumps are the jump texts; the counter (a named value at its
                # own rate) may not have told the last one before the flight was stopped
                texts = [t.text for t in recorder.monitor.state.status_texts]
                assert 0.0 in jumps and len(jumps) == sum("jump at t=" in t for t in texts)
                assert len(jumps) >= (recorder.monitor.state.jumps or 0)

                # the peak of |omega - omega0|: shown and plotted within 10 % of the log's
                review = subprocess.run(
                    hytrack_command("review", str(tmp_path / "run" / "run.mcap"), "--json"),
                    capture_output=True,
                    text=True,
                    timeout=120,
                    env={**os.environ, "PYTHONPATH": str(ROOT)},
                    check=True,
                )
                logged = json.loads(review.stdout)["omega_error_rad_s"]["max"]
                plotted = page.evaluate("Math.max(...window.hytrack.store.wMax.filter(v => v))")
                assert value("w_err_peak_rad_s") == pytest.approx(logged, rel=0.10)
                assert plotted == pytest.approx(logged, rel=0.10)
                shots.append(tmp_path / "ground-web-end.png")
                page.screenshot(path=str(shots[-1]))
                assert ground.poll() is None, "the web view stopped with the flight"
            except BaseException:
                shots.append(tmp_path / "ground-web-failure.png")
                page.screenshot(path=str(shots[-1]))
                raise
            finally:
                browser.close()  # before the server stops: the page would log its retries
    finally:
        print("screenshots:", *shots)
        if fly is not None and fly.poll() is None:
            fly.send_signal(signal.SIGTERM)
            try:
                fly.wait(timeout=30)
            except subprocess.TimeoutExpired:
                fly.kill()
        recorder.monitor.close()
    assert not problems, problems
