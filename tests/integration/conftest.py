"""Shared helpers for tests that run real processes over loopback UDP."""

from __future__ import annotations

import hashlib
import os
import random
import shutil
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import pytest

from link import udp

ROOT = Path(__file__).resolve().parents[2]


def free_base_port() -> int:
    """A base port whose next two ports (the pair uses base .. base+2) are free now."""
    rng = random.Random()
    return udp.free_base_port(lambda: rng.randrange(20000, 60000))


def hytrack_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "hytrack.cli", *args]


def run_hytrack(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        hytrack_command(*args),
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        check=False,
    )


def spawn_hytrack(*args: str, cwd: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        hytrack_command(*args),
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )


@pytest.fixture
def base_port() -> int:
    return free_base_port()


@pytest.fixture(scope="session")
def warm_realtime_pair(tmp_path_factory: pytest.TempPathFactory) -> None:
    """A short real-time flight of the pair, once a session: a test that gives a real-time
    flight a wall-clock window (a client listening for some seconds) would otherwise lose it
    to the kernels compiling on a cold cache."""
    folder = tmp_path_factory.mktemp("warm")
    run_hytrack(
        "fly", "--realtime", "--duration", "0.5", "--quiet", "--run-dir", str(folder / "run"),
        "--base-port", str(free_base_port()), cwd=folder, timeout=600,
    )  # fmt: skip


def npm_modules(packages: Sequence[str], name: str, what: str) -> Path:
    """A ``node_modules`` folder with ``packages``, npm-installed once into a cache folder
    ``node-<name>-<hash of the packages>``; the test is skipped, saying why, without node and
    npm or when the install fails (``what``: what the packages are needed for)."""
    node, npm = shutil.which("node"), shutil.which("npm")
    if node is None or npm is None:
        pytest.skip(f"node and npm are needed for {what} (apt: nodejs npm)")
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    tag = hashlib.sha256(" ".join(packages).encode()).hexdigest()[:12]
    folder = base / "hytrack" / f"node-{name}-{tag}"
    modules = folder / "node_modules"
    if not all((modules / p.rsplit("@", 1)[0] / "package.json").exists() for p in packages):
        folder.mkdir(parents=True, exist_ok=True)
        try:
            done = subprocess.run(
                [npm, "install", "--prefix", str(folder), "--no-audit", "--no-fund", *packages],
                capture_output=True,
                text=True,
                timeout=300,
                check=False,
            )
        except (OSError, subprocess.TimeoutExpired) as exc:
            pytest.skip(f"npm install {' '.join(packages)}: {exc}")
        if done.returncode != 0:
            tail = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
            pytest.skip(f"npm install {' '.join(packages)} failed: {tail}")
    return modules
