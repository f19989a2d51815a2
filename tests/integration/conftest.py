"""Shared helpers for tests that run real processes over loopback UDP."""

from __future__ import annotations

import os
import random
import subprocess
import sys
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
