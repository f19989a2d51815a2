"""Helpers for the tests that drive real third-party clients against hytrack.

* :func:`pip_install` installs a client into the running interpreter's environment (the test
  set-up does it when a client is missing; a failure becomes a skip that says why).
* :class:`RealtimePair` runs ``hytrack sitl`` and ``hytrack ctl`` in real time as two
  processes (after :func:`warm_kernels`), disarmed: a ground station arms them. Until armed
  the vehicle holds its initial state, so a client must read exactly
  :data:`KNOWN_STATE_TOML`'s pose.
* :class:`Lines` collects a child's output lines in a thread and waits for patterns.

The known pose, derived by hand (no project code): ENU position (1, 2, 3) m is NED
(north 2, east 1, down -3). The FLU attitude ``q_wb = Rz(30°) Ry(-10°) Rx(20°)`` (yaw 30°
from east toward north, nose up 10°, right wing down 20°) is, in NED/FRD, yaw 60° (heading
from north), pitch +10°, roll +20°: FRD and FLU share the x axis (roll keeps its sign),
nose-up is a negative rotation about FLU's y (left) and a positive one about FRD's y (right),
and a heading measured from north clockwise is 90° minus the ENU yaw.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from conftest import ROOT, free_base_port, hytrack_command

from runtime import process


def _axis_angle(axis: int, angle_deg: float) -> tuple[float, float, float, float]:
    half = math.radians(angle_deg) / 2.0
    v = [0.0, 0.0, 0.0]
    v[axis] = math.sin(half)
    return (math.cos(half), v[0], v[1], v[2])


def qmul(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    """Hamilton product of scalar-first quaternions."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


Q_WB_ENU_FLU = qmul(qmul(_axis_angle(2, 30.0), _axis_angle(1, -10.0)), _axis_angle(0, 20.0))
"""The known attitude, body FLU to world ENU, scalar first."""
P_W_ENU_M = (1.0, 2.0, 3.0)

EXPECTED_NED_M = (2.0, 1.0, -3.0)
"""The known position as north, east, down [m]."""
EXPECTED_EULER_NED_DEG = (20.0, 10.0, 60.0)
"""The known attitude as NED/FRD roll, pitch, yaw [deg]."""


def euler_to_quat_ned(roll_deg: float, pitch_deg: float, yaw_deg: float) -> tuple[float, ...]:
    """Scalar-first quaternion of the aerospace z-y-x Euler angles (FRD to NED)."""
    return qmul(qmul(_axis_angle(2, yaw_deg), _axis_angle(1, pitch_deg)), _axis_angle(0, roll_deg))


KNOWN_STATE_TOML = (
    'scenario = "hover"\n[initial]\n'
    f"p = {list(P_W_ENU_M)}\nv = [0.0, 0.0, 0.0]\n"
    f"q = {[float(x) for x in Q_WB_ENU_FLU]}\nomega = [0.0, 0.0, 0.0]\n"
)


def pip_install(*args: str, timeout_s: float = 300.0) -> str | None:
    """``pip install ARGS`` into the running interpreter; None on success, else the reason."""
    try:
        done = subprocess.run(
            [sys.executable, "-m", "pip", "install", "-q", "--disable-pip-version-check", *args],
            capture_output=True,
            text=True,
            timeout=timeout_s,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"pip install {' '.join(args)}: {exc}"
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
        return f"pip install {' '.join(args)} failed: {last}"
    return None


class Lines:
    """The output lines of a child process, read in a thread, with bounded waits."""

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.proc = proc
        self.lines: list[str] = []
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            with self._lock:
                self.lines.append(line.rstrip("\n"))

    def snapshot(self) -> list[str]:
        with self._lock:
            return list(self.lines)

    def mark(self) -> int:
        """An index: :meth:`wait_for` with ``after=`` looks only at lines from here on."""
        return len(self.snapshot())

    def wait_for(self, pattern: str, timeout_s: float, after: int = 0) -> re.Match[str]:
        regex = re.compile(pattern)
        deadline = time.monotonic() + timeout_s
        while True:
            for line in self.snapshot()[after:]:
                match = regex.search(line)
                if match is not None:
                    return match
            if time.monotonic() > deadline:
                text = "\n".join(self.snapshot()[-40:])
                raise AssertionError(
                    f"no line matching {pattern!r} within {timeout_s:.0f} s; last lines:\n{text}"
                )
            time.sleep(0.05)

    def text(self) -> str:
        return "\n".join(self.snapshot())


def stop_process(proc: subprocess.Popen, timeout_s: float = 15.0) -> int:
    """SIGTERM, then SIGKILL after ``timeout_s``; the exit code."""
    return process.stop_process(proc, timeout_s)


_kernels_warm = False


def warm_kernels() -> None:
    """Load (or, on a fresh machine, compile) the math kernels once, in this process.

    They are compiled on first use and cached on disk. Both processes of a pair load them
    before they open their sockets; on a fresh machine both would compile them at once, for
    about a minute each, while the client under test waits. Filling the cache here first keeps
    the start of the pair short.
    """
    global _kernels_warm
    if not _kernels_warm:
        from runtime.config import build
        from runtime.sim import warm_up

        warm_up(build({}, scenario="hover"))
        _kernels_warm = True


class RealtimePair:
    """``hytrack sitl`` and ``hytrack ctl`` in real time, disarmed, on free loopback ports.

    The controller sends ground-station telemetry to ``gcs_out_port`` (where the client under
    test listens, like 14550 by default) and answers whoever writes to its ``+2`` port.
    """

    def __init__(
        self,
        folder: Path,
        gcs_out_port: int,
        duration_s: float = 60.0,
        controller_args: Sequence[str] = (),
    ) -> None:
        warm_kernels()
        self.folder = folder
        self.base_port = free_base_port()
        while gcs_out_port in range(self.base_port, self.base_port + 3):
            self.base_port = free_base_port()
        self.gcs_out_port = gcs_out_port
        self.config = folder / "known.toml"
        self.config.write_text(KNOWN_STATE_TOML)
        self.vehicle_log = folder / "vehicle.mcap"
        self.controller_log = folder / "controller.mcap"
        common = ["--config", str(self.config), "--realtime", "--duration", str(duration_s)]
        common += ["--base-port", str(self.base_port)]
        self.vehicle = self._spawn("sitl", *common, "--log", str(self.vehicle_log))
        self.controller = self._spawn(
            "ctl",
            *common,
            "--gcs-out-port",
            str(gcs_out_port),
            "--log",
            str(self.controller_log),
            *controller_args,
        )

    def _spawn(self, name: str, *args: str) -> subprocess.Popen[bytes]:
        out = (self.folder / f"{name}.out").open("wb")
        try:
            return subprocess.Popen(
                hytrack_command(name, *args),
                cwd=self.folder,
                stdout=out,
                stderr=subprocess.STDOUT,
                env={**os.environ, "PYTHONPATH": str(ROOT)},
            )
        finally:
            out.close()

    def output(self, name: str) -> str:
        return (self.folder / f"{name}.out").read_text(errors="replace")

    def stop_controller(self) -> int:
        return stop_process(self.controller)

    def stop(self) -> tuple[int, int]:
        return stop_process(self.controller), stop_process(self.vehicle)

    def __enter__(self) -> RealtimePair:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def free_udp_port() -> int:
    """A loopback UDP port free now (outside any pair's three ports: they are picked after)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
