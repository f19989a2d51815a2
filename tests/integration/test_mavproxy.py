"""MAVProxy, headless, as a ground station of a real-time process pair.

MAVProxy, with its default modules, listens where the controller sends ground-station
telemetry (``--master=udpin:127.0.0.1:PORT``, like 14550 by default) and is driven by commands
on its standard input, as a person would type them. It must detect the vehicle from its heartbeat,
show its mode, attitude and local position (the known pose of :mod:`clients`, which the
disarmed vehicle holds), read and set the tracker's parameters (a refused set names its
range), arm it with ``arm throttle`` (COMMAND_ACK ACCEPTED, the controller
armed), and report the link down once the controller stops, with no FTP timeouts or fence
breaches from its modules on the way. Its whole output is written to
``mavproxy.txt`` in the test's folder and printed (``pytest -s``).

MAVProxy is installed into the running environment when missing, without its GUI
dependencies (``pip install pymavlink pyserial && pip install --no-deps mavproxy``); if that
fails the test is skipped with the reason.
"""

from __future__ import annotations

import contextlib
import importlib.util
import math
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from clients import (
    EXPECTED_EULER_NED_DEG,
    EXPECTED_NED_M,
    Lines,
    RealtimePair,
    free_udp_port,
    pip_install,
    stop_process,
)

from logs.reader import read_log

MAVPROXY = [sys.executable, "-m", "MAVProxy.mavproxy"]
NOISE = ("FTP: request timed out", "fence breach", "Failed to connect")
"""Lines that would mean the controller misleads MAVProxy's default modules."""
DETECT_TIMEOUT_S = 60.0
ANSWER_TIMEOUT_S = 15.0
LINK_DOWN_TIMEOUT_S = 20.0  # MAVProxy calls a link down after about 5 s of silence
ARMED_FLAG = 128  # MAV_MODE_FLAG_SAFETY_ARMED


@pytest.fixture(scope="session")
def mavproxy() -> list[str]:
    """The MAVProxy command, installed headless when missing (a skip says why it is not)."""
    if importlib.util.find_spec("MAVProxy") is None:
        reason = pip_install("pymavlink", "pyserial") or pip_install("--no-deps", "mavproxy")
        if reason is not None:
            pytest.skip(f"MAVProxy is not installed and could not be: {reason}")
    try:
        done = subprocess.run(
            [*MAVPROXY, "--version"], capture_output=True, text=True, timeout=60, check=False
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        pytest.skip(f"MAVProxy does not start: {exc}")
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
        pytest.skip(f"MAVProxy does not start: {tail}")
    return MAVPROXY


def fields(line: str) -> dict[str, float]:
    """The numeric fields of a ``status MSG`` line: ``NN: MSG {a : 1.0, b : 2, ...}``."""
    body = line[line.index("{") + 1 : line.rindex("}")]
    out: dict[str, float] = {}
    for item in body.split(", "):
        key, _, value = item.partition(" : ")
        with contextlib.suppress(ValueError):  # text fields are left out
            out[key.strip()] = float(value)
    return out


class Console:
    """MAVProxy with commands on its standard input and its output collected."""

    def __init__(self, command: list[str], port: int, folder: Path) -> None:
        args = [f"--master=udpin:127.0.0.1:{port}", "--no-state"]  # its default modules
        self.proc = subprocess.Popen(
            [*command, *args],
            cwd=folder,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
        )
        self.out = Lines(self.proc)

    def send(self, command: str) -> int:
        """Type ``command``; the mark of the output from here on."""
        mark = self.out.mark()
        assert self.proc.stdin is not None
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        return mark

    def status(self, message: str) -> dict[str, float]:
        """``status MESSAGE``: the fields of the last such message MAVProxy has received."""
        mark = self.send(f"status {message}")
        match = self.out.wait_for(rf"\d+: {message} \{{.*\}}", ANSWER_TIMEOUT_S, after=mark)
        return fields(match.group(0))

    def until(self, command: str, pattern: str, timeout_s: float = ANSWER_TIMEOUT_S) -> None:
        """Type ``command`` every second until a line after it matches ``pattern``."""
        deadline = time.monotonic() + timeout_s
        while True:
            mark = self.send(command)
            try:
                self.out.wait_for(pattern, 1.0, after=mark)
                return
            except AssertionError:
                if time.monotonic() > deadline:
                    raise

    def quit(self) -> int:
        """End of input ends MAVProxy (exit status 1 is its normal end of input)."""
        try:
            assert self.proc.stdin is not None
            self.proc.stdin.close()
            return self.proc.wait(15)
        except (subprocess.TimeoutExpired, BrokenPipeError):
            return stop_process(self.proc)


def test_mavproxy_detects_shows_arms_and_sees_the_link_go_down(
    mavproxy: list[str], tmp_path: Path
) -> None:
    port = free_udp_port()
    console: Console | None = None
    with RealtimePair(tmp_path, port) as pair:
        try:
            console = Console(mavproxy, port, tmp_path)
            out = console.out
            out.wait_for(r"Detected vehicle 1:1 on link 0", DETECT_TIMEOUT_S)
            out.wait_for(r"online system 1", ANSWER_TIMEOUT_S)
            # A generic quadrotor in custom mode 0: MAVProxy names it with ArduCopter's names.
            out.wait_for(r"Mode STABILIZE", ANSWER_TIMEOUT_S)

            hb = console.status("HEARTBEAT")
            assert (hb["type"], hb["autopilot"]) == (2, 0)  # quadrotor, generic autopilot
            assert not int(hb["base_mode"]) & ARMED_FLAG

            att = console.status("ATTITUDE")
            roll, pitch, yaw = (math.radians(a) for a in EXPECTED_EULER_NED_DEG)
            assert att["roll"] == pytest.approx(roll, abs=1e-5)
            assert att["pitch"] == pytest.approx(pitch, abs=1e-5)
            assert att["yaw"] == pytest.approx(yaw, abs=1e-5)

            pos = console.status("LOCAL_POSITION_NED")
            assert (pos["x"], pos["y"], pos["z"]) == pytest.approx(EXPECTED_NED_M, abs=1e-5)

            # The tracker's gains as parameters: one set accepted, one refused with the range.
            out.wait_for(r"Received 10 parameters", ANSWER_TIMEOUT_S)
            console.send("param set HT_DELTA 0.5")
            console.until("param show HT_DELTA", r"^(\S+> )?HT_DELTA\s+0\.5$")
            mark = console.send("param set HT_DELTA 9")
            out.wait_for(
                r"AP: HT_DELTA refused: tracker\.delta: .*\(0, 8\)", ANSWER_TIMEOUT_S, after=mark
            )

            mark = console.send("arm throttle")
            out.wait_for(
                r"Got COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED", ANSWER_TIMEOUT_S, after=mark
            )
            out.wait_for(r"(^|> )ARMED$", ANSWER_TIMEOUT_S, after=mark)
            assert int(console.status("HEARTBEAT")["base_mode"]) & ARMED_FLAG

            mark = console.out.mark()
            assert pair.stop_controller() == 0, pair.output("ctl")
            out.wait_for(r"link 1 down", LINK_DOWN_TIMEOUT_S, after=mark)
            console.quit()
        finally:
            if console is not None:
                stop_process(console.proc)
                capture = console.out.text()
                (tmp_path / "mavproxy.txt").write_text(capture + "\n")
                print(f"--- MAVProxy output ---\n{capture}")

    assert console is not None
    noisy = [line for line in console.out.snapshot() if any(n in line for n in NOISE)]
    assert not noisy, noisy
    # The controller's own log saw the arming come in from MAVProxy.
    events = read_log(pair.controller_log).messages("/link")
    assert [e["event"] for e in events if e["source"] == "controller"].count("armed") == 1
    assert re.search(r'"steps": [1-9]', pair.output("ctl")), pair.output("ctl")
