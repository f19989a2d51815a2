"""The web view beyond loopback: without its access token it serves nothing.

``hytrack ground --web --web-host ADDR`` runs inside a network namespace made for the test
(``unshare -n``), ADDR a documentation address (192.0.2.1, TEST-NET-1) put on that
namespace's own loopback device: a non-loopback address of a host that exists only for the
test, so nothing reaches any network. ``web_token_probe.py`` asks for the page, its files and
the WebSocket with no token, a wrong one and the right one. Skipped, with the reason, where
network namespaces cannot be made (not root, or a sandbox that forbids them).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT

ADDR = "192.0.2.1"
HERE = Path(__file__).parent


def _namespace_missing() -> str | None:
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return "unshare or ip is not installed"
    done = subprocess.run(
        ["unshare", "-n", "sh", "-c", f"ip link set lo up && ip addr add {ADDR}/32 dev lo"],
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        return f"cannot make a network namespace here: {done.stderr.strip()}"
    return None


@pytest.mark.skipif(_namespace_missing() is not None, reason=str(_namespace_missing()))
def test_beyond_loopback_the_view_answers_only_its_token() -> None:
    script = (
        f"ip link set lo up && ip addr add {ADDR}/32 dev lo && exec"
        f" {sys.executable} {HERE / 'web_token_probe.py'} {ADDR}"
    )
    done = subprocess.run(
        ["unshare", "-n", "sh", "-c", script],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        check=False,
    )
    assert done.returncode == 0, done.stderr
    seen = json.loads(done.stdout)
    assert seen["url_host"] == ADDR
    assert "need the access token (192.0.2.1 is not loopback)" in seen["lines"][1]
    for path in ("/", "/app.js", "/vendor/uplot/uPlot.iife.min.js", "/nothing.js"):
        assert seen[f"no token {path}"] == 401, path
    assert seen["wrong token /"] == 403 and seen["wrong bearer /app.js"] == 403
    assert seen["ws no token"] == 401 and seen["ws wrong token"] == 403
    assert seen["token /"] == 200 and "<title>hytrack ground</title>" in seen["page"]
    assert "HttpOnly" in seen["cookie"] and "SameSite=Strict" in seen["cookie"]
    files = seen["files with cookie"]
    assert "app.js" in files and "vendor/uplot/uPlot.iife.min.js" in files
    assert set(files.values()) == {200}, files
    assert seen["bearer /app.js"] == 200
    assert seen["ws token"] == "snapshot" and seen["ws cookie"] == "snapshot"
