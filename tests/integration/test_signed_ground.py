"""``hytrack ground --signing-key`` against a controller that signs, through the real processes.

A lockstep pair (``hytrack ctl --signing-key`` and ``hytrack sitl``, started by hand so that
the controller waits disarmed, the vehicle held) serves both views:

* the web view with the key arms, disarms and sets a parameter over its WebSocket, and the
  controller's own heartbeat and PARAM_VALUE say it took them; the web view without the key
  is refused, says why, and the controller stays disarmed;
* the terminal view (in tmux) with the key arms and disarms with ``a`` and ``d``; without it
  ``a`` is refused with the reason on the screen;
* a bad key file ends ``hytrack ground`` with one line.

Every wait is bounded.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import select
import shlex
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from conftest import ROOT, free_base_port, hytrack_command

START_TIMEOUT_S = 150.0  # a first run on a machine compiles the kernels
ANSWER_TIMEOUT_S = 15.0
REFUSED = "refused, unsigned: the controller signs its link"


def _free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _stop(proc: subprocess.Popen[Any]) -> str:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    try:
        out, _ = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out or ""


@pytest.fixture(scope="module")
def signed_pair(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    """A lockstep pair whose controller signs its ground-station link; yields its base
    port and the key file; at the end, the controller's report."""
    tmp = tmp_path_factory.mktemp("signed-ground")
    key = tmp / "key.hex"
    key.write_text(secrets.token_hex(32) + "\n")
    base = free_base_port()
    # lockstep: a disarmed vehicle is held (in real time it would fall until armed again)
    common = ["--duration", "100000", "--base-port", str(base)]
    common += ["--gcs-out-port", str(_free_udp_port())]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    ctl = subprocess.Popen(
        hytrack_command("ctl", *common, "--signing-key", str(key)),
        cwd=tmp,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    sitl = subprocess.Popen(
        hytrack_command("sitl", *common),
        cwd=tmp,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    pair: dict[str, Any] = {"base": base, "key": key, "tmp": tmp}
    try:
        yield pair
    finally:
        out = _stop(ctl)
        _stop(sitl)
        print(out)


@contextmanager
def web_view(pair: dict[str, Any], *extra: str) -> Iterator[tuple[Any, str]]:
    """``hytrack ground --web`` on ports of its own, and a WebSocket to it."""
    from websockets.sync.client import connect

    argv = [
        "ground", "--web", "--web-port", "0", "--port", str(_free_udp_port()),
        "--controller", f"127.0.0.1:{pair['base'] + 2}", *extra,
    ]  # fmt: skip
    proc = subprocess.Popen(
        hytrack_command(*argv),
        cwd=ROOT,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    try:
        assert proc.stdout is not None
        ready, _, _ = select.select([proc.stdout], [], [], 30)
        line = proc.stdout.readline() if ready else ""
        match = re.search(r"web view at (http://\S+)/ ", line)
        assert match, f"no URL printed: {line!r}"
        url = match.group(1)
        with connect(url.replace("http://", "ws://") + "/ws", origin=url, open_timeout=10) as ws:  # type: ignore[arg-type]
            yield ws, url
    finally:
        _stop(proc)


def status_where(ws: Any, ok: Callable[[dict[str, Any]], bool], timeout_s: float, what: str):
    """The first status from the view for which ``ok`` holds."""
    deadline = time.monotonic() + timeout_s
    last: dict[str, Any] = {}
    while time.monotonic() < deadline:
        try:
            msg = json.loads(ws.recv(timeout=max(0.1, deadline - time.monotonic())))
        except TimeoutError:
            break
        if "status" in msg:
            last = msg["status"]
            if ok(last):
                return last
    pytest.fail(f"{what}: not within {timeout_s:.0f} s; last status: {json.dumps(last)[:2000]}")


def _ready(s: dict[str, Any]) -> bool:
    """Link up and the vehicle link up (STANDBY or ACTIVE): arming can be accepted."""
    return s["link"] == "UP" and s["system_status"] in ("STANDBY", "ACTIVE")


def test_the_signed_web_view_arms_disarms_and_sets_parameters(signed_pair) -> None:
    with web_view(signed_pair, "--signing-key", str(signed_pair["key"])) as (ws, _):
        s = status_where(ws, _ready, START_TIMEOUT_S, "the controller, vehicle link up")
        s = status_where(ws, lambda s: s["signing"].startswith("on"), 10, "signing verified")
        assert s["signing_problem"] is None

        ws.send(json.dumps({"type": "param", "name": "HT_KP", "value": 1.25}))
        s = status_where(
            ws, lambda s: (s["command"] or {}).get("answered"), ANSWER_TIMEOUT_S, "PARAM_VALUE"
        )
        assert s["command"]["text"] == "HT_KP = 1.25: ACCEPTED"
        s = status_where(ws, lambda s: s["params"].get("HT_KP") == 1.25, 5, "HT_KP read back")
        ws.send(json.dumps({"type": "param", "name": "HT_KSAT", "value": 1e6}))  # out of range
        s = status_where(
            ws, lambda s: (s["command"] or {}).get("answered"), ANSWER_TIMEOUT_S, "a refusal"
        )
        assert s["command"]["text"].startswith("HT_KSAT = 1e+06: refused, stays ")
        ws.send(json.dumps({"type": "param", "name": "HT_KP", "value": 1.0}))

        ws.send(json.dumps({"type": "arm", "arm": True}))
        s = status_where(
            ws,
            lambda s: s["armed"] is True and (s["command"] or {}).get("answered"),
            ANSWER_TIMEOUT_S,
            "armed, from the controller's heartbeat",
        )
        assert s["command"]["text"] == "arm: ACCEPTED"
        ws.send(json.dumps({"type": "arm", "arm": False}))
        s = status_where(
            ws,
            lambda s: (
                s["armed"] is False and (s["command"] or {}).get("text") == "disarm: ACCEPTED"
            ),
            ANSWER_TIMEOUT_S,
            "disarmed",
        )


def test_the_unsigned_web_view_is_refused_and_says_why(signed_pair) -> None:
    with web_view(signed_pair) as (ws, _):
        s = status_where(ws, _ready, START_TIMEOUT_S, "the controller, vehicle link up")
        s = status_where(ws, lambda s: s["signing_problem"] is not None, 10, "signing seen")
        assert "NO KEY" in s["signing"]
        assert s["armed"] is False
        ws.send(json.dumps({"type": "arm", "arm": True}))
        s = status_where(
            ws,
            lambda s: (s["command"] or {}).get("text", "").startswith("arm: refused"),
            ANSWER_TIMEOUT_S,
            "the refusal",
        )
        assert s["command"]["text"] == (
            "arm: refused, unsigned: the controller signs its link (MAVLink 2 signing) and"
            " refuses unsigned commands; start hytrack ground with --signing-key FILE"
        )
        s = status_where(ws, lambda s: s["heartbeat_age_s"] < 0.5, 5, "a fresh heartbeat")
        assert s["armed"] is False  # the controller did not take it
        ws.send(json.dumps({"type": "param", "name": "HT_KP", "value": 1.5}))
        s = status_where(
            ws,
            lambda s: (s["command"] or {}).get("text", "").startswith("HT_KP = 1.5: refused"),
            ANSWER_TIMEOUT_S,
            "the parameter write refused",
        )
        assert REFUSED in s["command"]["text"]
        # the controller itself says what it refused (its rate-limited STATUSTEXT)
        s = status_where(
            ws,
            lambda s: any("unsigned" in t["text"] for t in s["texts"]),
            15,
            "the controller's rejection text",
        )


needs_tmux = pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed")


class Tmux:
    """A private tmux server (``-L``) with one 160 x 45 session."""

    def __init__(self, name: str) -> None:
        self.name = name

    def run(self, *args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            ["tmux", "-L", self.name, *args], capture_output=True, text=True, check=False
        )

    def start(self, command: str) -> None:
        done = self.run("new-session", "-d", "-s", "g", "-x", "160", "-y", "45", command)
        assert done.returncode == 0, done.stderr
        self.socket_path = self.run("display-message", "-p", "#{socket_path}").stdout.strip()

    def screen(self) -> str:
        return self.run("capture-pane", "-p", "-t", "g").stdout

    def wait(self, ok: Callable[[str], bool], timeout_s: float, what: str) -> str:
        deadline = time.monotonic() + timeout_s
        screen = ""
        while time.monotonic() < deadline:
            screen = self.screen()
            if ok(screen):
                return screen
            time.sleep(0.2)
        pytest.fail(f"{what}: not within {timeout_s:.0f} s; screen:\n{screen}")

    def kill(self) -> None:
        self.run("kill-server")
        if getattr(self, "socket_path", ""):
            Path(self.socket_path).unlink(missing_ok=True)


def _terminal_view(pair: dict[str, Any], name: str, *extra: str) -> Tmux:
    root = shlex.quote(str(ROOT))
    argv = [
        sys.executable, "-m", "hytrack.cli", "ground", "--port", str(_free_udp_port()),
        "--controller", f"127.0.0.1:{pair['base'] + 2}", *extra,
    ]  # fmt: skip
    tmux = Tmux(f"hytrack-signed-{name}-{os.getpid()}")
    tmux.start(f"cd {root} && env -u COLUMNS -u LINES PYTHONPATH={root} {shlex.join(argv)}")
    return tmux


def _flat(screen: str) -> str:
    """The screen's text with the line breaks of wrapped lines taken out."""
    return re.sub(r"\s+", " ", screen)


@needs_tmux
def test_the_terminal_view_signs_and_without_the_key_says_why(signed_pair) -> None:
    signed = _terminal_view(signed_pair, "signed", "--signing-key", str(signed_pair["key"]))
    plain = _terminal_view(signed_pair, "plain")
    try:
        ready = re.compile(r"status\s+(STANDBY|ACTIVE)")
        screen = signed.wait(
            lambda s: "LINK UP" in s and ready.search(s) is not None and "verifies" in _flat(s),
            START_TIMEOUT_S,
            "the signed view: link up, signing verified",
        )
        signed.run("send-keys", "-t", "g", "a")
        screen = signed.wait(
            lambda s: "arm: ACCEPTED" in s and re.search(r"armed\s+ARMED", s) is not None,
            ANSWER_TIMEOUT_S,
            "armed from the terminal",
        )
        plain.wait(lambda s: "NO KEY" in s, START_TIMEOUT_S, "the unsigned view: no key")
        signed.run("send-keys", "-t", "g", "d")
        signed.wait(lambda s: "disarm: ACCEPTED" in s, ANSWER_TIMEOUT_S, "disarmed")
        plain.run("send-keys", "-t", "g", "a")
        screen = plain.wait(
            lambda s: REFUSED in _flat(s), ANSWER_TIMEOUT_S, "the refusal on the screen"
        )
        assert "--signing-key FILE" in _flat(screen)
        assert re.search(r"armed\s+disarmed", screen), screen
    finally:
        signed.kill()
        plain.kill()


def test_a_bad_key_file_ends_the_ground_view_with_one_line(tmp_path: Path) -> None:
    key = tmp_path / "short.key"
    key.write_bytes(b"12345")
    for args in ((), ("--web",)):
        done = subprocess.run(
            hytrack_command("ground", *args, "--signing-key", str(key)),
            capture_output=True,
            text=True,
            timeout=60,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
            check=False,
        )
        assert done.returncode == 2
        assert done.stderr.splitlines() == [
            f"hytrack: error: hytrack ground: --signing-key: {key} must hold a 32-byte key (32"
            " raw bytes or 64 hex digits), got 5 bytes (see hytrack ground --help)"
        ]
