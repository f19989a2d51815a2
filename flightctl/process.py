"""What both process shells (vehicle and controller) need from the operating system."""

from __future__ import annotations

import json
import os
import signal
from dataclasses import asdict
from types import FrameType
from typing import Any


class StopFlag:
    """Set by SIGINT/SIGTERM: a loop checks it each iteration, ends and closes its log."""

    def __init__(self) -> None:
        self.requested = False

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.requested = True

    @classmethod
    def installed(cls) -> StopFlag:
        """A flag wired to SIGINT and SIGTERM."""
        flag = cls()
        signal.signal(signal.SIGTERM, flag)
        signal.signal(signal.SIGINT, flag)
        return flag


def pin_to_cpu(cpu: int | None) -> None:
    """Pin this process to one CPU (``None``: leave it to the scheduler)."""
    if cpu is not None and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {cpu})


def lockstep_spin_s(spin_s: float) -> float:
    """How long a lockstep loop polls for its peer's answer before sleeping [s].

    ``spin_s`` unless this process may run on one CPU only (``--pin-cpu``, ``taskset``): then
    its peer most likely shares that CPU (``hytrack fly --pin-cpu`` puts both there), and
    polling would only keep the peer from computing the answer. Sleeping in ``select`` hands
    the CPU straight to the peer instead.
    """
    if hasattr(os, "sched_getaffinity") and len(os.sched_getaffinity(0)) == 1:
        return 0.0
    return spin_s


def print_report(name: str, report: Any, wall_s: float, *, omit: tuple[str, ...] = ()) -> None:
    """One line ``<name> report {json}`` on stdout: counters and timings of a finished run."""
    summary = {k: v for k, v in asdict(report).items() if k not in omit}
    summary["wall_s"] = wall_s
    print(f"{name} report " + json.dumps(summary), flush=True)
