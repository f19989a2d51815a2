"""Requests to a ``hytrack ground --web`` bound to a non-loopback address, with and without
its access token. Run by ``test_web_access.py`` inside a network namespace of its own, where
ADDR is an address of that namespace's loopback device (nothing leaves the namespace):

    python web_token_probe.py ADDR

Prints one JSON object: the lines the view printed and the status of each request.
"""

from __future__ import annotations

import http.client
import json
import os
import re
import select
import signal
import socket
import subprocess
import sys
from pathlib import Path

from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

ROOT = Path(__file__).resolve().parents[2]


def get(addr: str, port: int, path: str, headers: dict[str, str] | None = None):
    conn = http.client.HTTPConnection(addr, port, timeout=10)
    try:
        conn.request("GET", path, headers=headers or {})
        resp = conn.getresponse()
        return resp.status, resp.getheader("Set-Cookie"), resp.read().decode(errors="replace")
    finally:
        conn.close()


def websocket(url: str, headers: dict[str, str] | None = None) -> int | str:
    """The handshake's refusal status, or the type of the first message."""
    origin = re.sub(r"^ws://([^/]+)/.*$", r"http://\1", url)
    try:
        with connect(url, origin=origin, additional_headers=headers, open_timeout=10) as ws:  # type: ignore[arg-type]
            return json.loads(ws.recv(timeout=10))["type"]
    except InvalidStatus as exc:
        return exc.response.status_code


def main() -> int:
    addr = sys.argv[1]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        udp = s.getsockname()[1]
    argv = [sys.executable, "-m", "hytrack.cli", "ground", "--web", "--web-host", addr,
            "--web-port", "0", "--port", str(udp)]  # fmt: skip
    proc = subprocess.Popen(
        argv, cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )  # fmt: skip
    out: dict[str, object] = {}
    try:
        assert proc.stdout is not None
        ready, _, _ = select.select([proc.stdout], [], [], 30)
        assert ready, "the view printed nothing"
        lines = [proc.stdout.readline().strip(), proc.stdout.readline().strip()]  # printed at once
        out["lines"] = lines
        m = re.search(r"web view at http://([^:/]+):(\d+)/\?token=([A-Za-z0-9_-]+) ", lines[0])
        assert m, lines
        host, port, token = m.group(1), int(m.group(2)), m.group(3)
        out["url_host"] = host
        for path in ("/", "/app.js", "/vendor/uplot/uPlot.iife.min.js", "/nothing.js"):
            out[f"no token {path}"] = get(addr, port, path)[0]
        out["wrong token /"] = get(addr, port, "/?token=not-the-token")[0]
        out["wrong bearer /app.js"] = get(addr, port, "/app.js", {"Authorization": "Bearer x"})[0]
        status, cookie, body = get(addr, port, f"/?token={token}")
        out["token /"] = status
        out["page"] = body[:200]
        out["cookie"] = cookie
        pair = (cookie or "").split(";")[0]
        # what a browser does next: every file the page loads, with the cookie only
        files = sorted(set(re.findall(r'(?:src|href)="([^":]+)"', body)))
        out["files with cookie"] = {f: get(addr, port, "/" + f, {"Cookie": pair})[0] for f in files}
        out["bearer /app.js"] = get(addr, port, "/app.js", {"Authorization": f"Bearer {token}"})[0]
        ws = f"ws://{addr}:{port}/ws"
        out["ws no token"] = websocket(ws)
        out["ws wrong token"] = websocket(ws + "?token=not-the-token")
        out["ws token"] = websocket(ws + f"?token={token}")
        out["ws cookie"] = websocket(ws, {"Cookie": pair})
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=15)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
