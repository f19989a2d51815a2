"""What both process shells (vehicle and controller) need from the operating system."""

from __future__ import annotations

import contextlib
import ctypes
import gc
import json
import os
import signal
import subprocess
from collections.abc import Iterator
from dataclasses import asdict
from types import FrameType
from typing import Any

from base.errors import HytrackError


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


@contextlib.contextmanager
def cyclic_gc_paused() -> Iterator[None]:
    """A control loop without cyclic-GC pauses: collect once, then only reference counting
    frees memory (the loops' messages are acyclic) until the block ends."""
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        gc.enable()


def stop_process(proc: subprocess.Popen[Any], grace_s: float) -> int:
    """SIGTERM, then SIGKILL after ``grace_s``; the exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(grace_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def pin_to_cpu(cpu: int | None) -> None:
    """Pin this process to one CPU (``None``: leave it to the scheduler)."""
    if cpu is not None and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {cpu})


RT_PRIORITY_RANGE = (1, 99)
"""``SCHED_FIFO`` priorities Linux accepts."""


def take_rt_priority(priority: int | None) -> str:
    """Run this process under ``SCHED_FIFO`` at ``priority`` (``None``: leave it as it is);
    returns the policy now in force, for the report (``"SCHED_FIFO 10"``, ``"SCHED_OTHER"``).

    A real-time pair on a shared machine misses its deadlines whenever an ordinary process
    takes the CPU: under ``SCHED_FIFO`` the pair's processes preempt them. Both loops sleep
    in ``select`` between turns, so they never hold a CPU for long (and the kernel's RT
    throttling keeps a share for everything else). Children (the log process) do not inherit
    it (``SCHED_RESET_ON_FORK``). Raises :class:`HytrackError` when the system refuses
    (it needs root, ``CAP_SYS_NICE`` or an ``rtprio`` limit).
    """
    check_rt_priority(priority)
    if priority is not None:
        if not hasattr(os, "SCHED_FIFO"):
            raise HytrackError("--rt-priority: SCHED_FIFO is not available on this system")
        policy = os.SCHED_FIFO | getattr(os, "SCHED_RESET_ON_FORK", 0)
        try:
            os.sched_setscheduler(0, policy, os.sched_param(priority))
        except OSError as exc:
            raise HytrackError(
                f"--rt-priority {priority}: the system refused SCHED_FIFO ({exc.strerror});"
                " it needs root, CAP_SYS_NICE or an rtprio limit (ulimit -r)"
            ) from None
    return scheduling()


def check_rt_priority(priority: int | None) -> None:
    """Refuse a priority outside :data:`RT_PRIORITY_RANGE` (before anything starts)."""
    low, high = RT_PRIORITY_RANGE
    if priority is not None and not low <= priority <= high:
        raise HytrackError(f"--rt-priority must be in [{low}, {high}], got {priority}")


def scheduling() -> str:
    """This process's scheduling policy (and priority when real time), e.g. ``SCHED_FIFO 10``."""
    if not hasattr(os, "sched_getscheduler"):
        return "unknown"
    policy = os.sched_getscheduler(0) & ~getattr(os, "SCHED_RESET_ON_FORK", 0)
    names = {getattr(os, n): n for n in ("SCHED_OTHER", "SCHED_FIFO", "SCHED_RR", "SCHED_BATCH",
                                          "SCHED_IDLE") if hasattr(os, n)}  # fmt: skip
    name = names.get(policy, str(policy))
    if policy in (getattr(os, "SCHED_FIFO", None), getattr(os, "SCHED_RR", None)):
        return f"{name} {os.sched_getparam(0).sched_priority}"
    return name


_PR_SET_TIMERSLACK = 29


def fine_timer_slack() -> bool:
    """Ask Linux to wake this process's timed sleeps within 1 ns of their time instead of the
    default 50 us of slack (``PR_SET_TIMERSLACK``): a real-time loop's sleeps end on time.
    False where the system has no such call."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return bool(libc.prctl(_PR_SET_TIMERSLACK, 1, 0, 0, 0) == 0)
    except (OSError, AttributeError):
        return False


def shares_a_cpu_under_fifo() -> bool:
    """Pinned to one CPU (``--pin-cpu``) and under ``SCHED_FIFO`` (``--rt-priority``): a peer
    woken on that CPU at the same priority runs only when this process blocks or yields."""
    if not hasattr(os, "sched_getaffinity") or len(os.sched_getaffinity(0)) != 1:
        return False
    return scheduling().startswith("SCHED_FIFO")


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
    summary["scheduling"] = scheduling()
    print(f"{name} report " + json.dumps(summary), flush=True)
