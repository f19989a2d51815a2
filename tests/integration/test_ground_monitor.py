"""``hytrack ground`` driven in a real terminal (tmux) against a real-time process pair.

The monitor starts first, in a detached tmux session of 160 x 45 on a private tmux server; a
real-time ``hytrack fly`` (the paper scenario, 20 s) then flies to the monitor's port. The test
reads the screen with ``capture-pane -p`` until the dashboard shows the link up, the vehicle
armed, a simulated time past 1 s, a position error, ``h = -1`` and one jump (the paper's
scenario jumps once, at t = 0), stops the pair with SIGTERM, waits for FLIGHT ENDED (the
controller's goodbye heartbeat; not LINK LOST, even past the heartbeat timeout), and quits
the monitor with ``q``. Every wait is bounded; the screens seen are written to the test's
temporary folder (and printed, ``pytest -s``).
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from conftest import ROOT, free_base_port, hytrack_command

from ground.telemetry import LINK_TIMEOUT_S

needs_tmux = pytest.mark.skipif(
    shutil.which("tmux") is None, reason="tmux is not installed: these tests need a terminal"
)

COLUMNS, LINES = 160, 45
START_TIMEOUT_S = 30.0
FLIGHT_TIMEOUT_S = 150.0  # the first flight on a machine compiles the kernels (about a minute)
LOST_TIMEOUT_S = 15.0


def _free_port(avoid: range) -> int:
    import socket

    while True:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            port = int(s.getsockname()[1])
        if port not in avoid:
            return port


class Tmux:
    """A private tmux server (``-L``) with one session; never touches the user's server."""

    def __init__(self, name: str) -> None:
        self.name = name

    def run(self, *args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            ["tmux", "-L", self.name, *args], capture_output=True, text=True, check=False
        )

    def start(self, command: str) -> None:
        done = self.run(
            "new-session", "-d", "-s", "ground", "-x", str(COLUMNS), "-y", str(LINES), command
        )
        assert done.returncode == 0, done.stderr
        self.socket_path = self.run("display-message", "-p", "#{socket_path}").stdout.strip()

    def screen(self) -> str:
        return self.run("capture-pane", "-p", "-t", "ground").stdout

    def keys(self, *keys: str) -> None:
        self.run("send-keys", "-t", "ground", *keys)

    def alive(self) -> bool:
        return self.run("has-session", "-t", "ground").returncode == 0

    def kill(self) -> None:
        self.run("kill-server")
        if getattr(self, "socket_path", ""):
            Path(self.socket_path).unlink(missing_ok=True)  # tmux leaves it behind


def wait_screen(tmux: Tmux, ok: Callable[[str], bool], timeout_s: float, what: str) -> str:
    deadline = time.monotonic() + timeout_s
    screen = ""
    while time.monotonic() < deadline:
        screen = tmux.screen()
        if ok(screen):
            return screen
        time.sleep(0.2)
    pytest.fail(f"the monitor did not show {what} within {timeout_s:.0f} s; screen:\n{screen}")


def sim_time_s(screen: str) -> float | None:
    m = re.search(r"sim time\s+(\d+\.\d+) s", screen)
    return None if m is None else float(m.group(1))


_VEC = r"([-+]\d+\.\d{4}) ([-+]\d+\.\d{4}) ([-+]\d+\.\d{4})\s+m"


def step_figures(screen: str) -> tuple[list[float], list[float], float] | None:
    """``p``, ``pd`` and ``|p - pd|`` of the tracker's panel (one step), None if not shown."""
    p = re.search(r"│ p  ENU\s+" + _VEC, screen)
    pd = re.search(r"│ pd ENU\s+" + _VEC, screen)
    err = re.search(r"\|p - pd\|\s+(\d+\.\d{4}) m", screen)
    if p is None or pd is None or err is None:
        return None
    return [float(x) for x in p.groups()], [float(x) for x in pd.groups()], float(err.group(1))


def flying(screen: str) -> bool:
    return (
        "LINK UP" in screen
        and re.search(r"armed\s+ARMED", screen) is not None
        and re.search(r"\|p - pd\|\s+\d+\.\d+ m", screen) is not None
        and re.search(r"│ h\s+-1 ", screen) is not None
        and re.search(r"jumps\s+1 ", screen) is not None
    )


@needs_tmux
def test_monitor_follows_a_flight_shows_link_lost_and_quits(tmp_path: Path) -> None:
    base = free_base_port()
    port = _free_port(range(base, base + 3))
    rc_file = tmp_path / "monitor.rc"
    monitor = " ".join(
        shlex.quote(a)
        for a in [
            sys.executable, "-m", "ground.monitor",
            "--port", str(port), "--controller", f"127.0.0.1:{base + 2}",
        ]
    )  # fmt: skip
    root = shlex.quote(str(ROOT))
    command = (
        # COLUMNS/LINES, which tmux may inherit from pytest as 80 x 24, would override the pane's
        # real size for rich.
        f"cd {root} && env -u COLUMNS -u LINES PYTHONPATH={root} {monitor}"
        f" 2> {shlex.quote(str(tmp_path / 'monitor.err'))}; echo $? > {shlex.quote(str(rc_file))}"
    )
    tmux = Tmux(f"hytrack-ground-test-{os.getpid()}-{base}")
    fly: subprocess.Popen[bytes] | None = None
    screens: dict[str, str] = {}
    try:
        tmux.start(command)
        screens["waiting"] = wait_screen(
            tmux, lambda s: "WAITING" in s, START_TIMEOUT_S, "the waiting dashboard"
        )
        fly_args = [
            "fly", "--realtime", "--duration", "20", "--quiet",
            "--base-port", str(base), "--gcs-out-port", str(port),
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
        screens["flying"] = wait_screen(
            tmux, flying, FLIGHT_TIMEOUT_S, "link up, armed, |p - pd|, h = -1 and 1 jump"
        )
        assert "jump at t=0.000s: h +1 -> -1" in screens["flying"]
        # A simulated time past 1 s: give the flight a few more seconds to get there.
        deadline = time.monotonic() + 5.0
        best_t = sim_time_s(screens["flying"]) or 0.0
        while best_t <= 1.0 and time.monotonic() < deadline:
            time.sleep(0.2)
            screens["flying"] = tmux.screen()
            best_t = max(best_t, sim_time_s(screens["flying"]) or 0.0)
        assert fly.poll() is None, "the flight ended before the checks"
        # p, pd and |p - pd| shown together are of one step: they agree to 1 mm
        agreed = 0
        for _ in range(10):
            screen = tmux.screen()
            shown = step_figures(screen)
            if shown is not None:
                p, pd, err = shown
                gap = sum((a - b) ** 2 for a, b in zip(p, pd, strict=True)) ** 0.5
                assert abs(gap - err) < 1e-3, (p, pd, err, screen)
                agreed += 1
            time.sleep(0.2)
        assert agreed >= 5, screen

        peak_shown = re.search(r"\|w - w0\| peak\s+(\d+\.\d+) rad/s", tmux.screen())
        fly.send_signal(signal.SIGTERM)
        # fly stops both processes and exits 130 (interrupted), after merging the logs
        assert fly.wait(timeout=60) in (0, 130), (tmp_path / "fly.log").read_text()
        review = subprocess.run(
            hytrack_command("review", str(tmp_path / "run" / "run.mcap"), "--json"),
            capture_output=True,
            text=True,
            timeout=120,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
            check=True,
        )
        logged = json.loads(review.stdout)["omega_error_rad_s"]["max"]
        assert peak_shown is not None
        assert float(peak_shown.group(1)) == pytest.approx(logged, rel=0.10)  # the flight's
        # the controller says goodbye: the flight reads as ended, not as a lost link
        screens["ended"] = wait_screen(
            tmux, lambda s: "FLIGHT ENDED at t = " in s, LOST_TIMEOUT_S, "FLIGHT ENDED"
        )
        time.sleep(LINK_TIMEOUT_S + 0.5)  # past the heartbeat timeout: still ended, not lost
        screens["ended"] = tmux.screen()
        assert "FLIGHT ENDED" in screens["ended"] and "LINK LOST" not in screens["ended"]
        assert re.search(r"armed\s+— \(flight ended\)", screens["ended"]), screens["ended"]
        assert re.search(r"link losses\s+0 ", screens["ended"])

        tmux.keys("q")
        deadline = time.monotonic() + 10.0
        while not rc_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert rc_file.exists(), f"the monitor did not quit on q; screen:\n{tmux.screen()}"
        assert rc_file.read_text().strip() == "0", (tmp_path / "monitor.err").read_text()
        assert (tmp_path / "monitor.err").read_text() == ""
        deadline = time.monotonic() + 5.0
        while tmux.alive() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not tmux.alive()
    finally:
        for name, screen in screens.items():
            (tmp_path / f"screen-{name}.txt").write_text(screen)
            print(f"--- screen: {name} ---\n{screen}")
        if fly is not None and fly.poll() is None:
            fly.send_signal(signal.SIGTERM)
            try:
                fly.wait(timeout=30)
            except subprocess.TimeoutExpired:
                fly.kill()
        tmux.kill()

    assert best_t > 1.0, f"simulated time shown stayed at {best_t} s"


@needs_tmux
def test_ctrl_c_quits_and_restores_the_terminal(tmp_path: Path) -> None:
    port = _free_port(range(0))
    root = shlex.quote(str(ROOT))
    rc_file, stty_file = tmp_path / "monitor.rc", tmp_path / "stty.txt"
    command = (
        f"cd {root} && env -u COLUMNS -u LINES PYTHONPATH={root} {shlex.quote(sys.executable)}"
        f" -m ground.monitor --port {port} --controller 127.0.0.1:{_free_port(range(0))};"
        f" echo $? > {shlex.quote(str(rc_file))}; stty -a > {shlex.quote(str(stty_file))}"
    )
    tmux = Tmux(f"hytrack-ground-test-{os.getpid()}-{port}")
    try:
        tmux.start(command)
        wait_screen(tmux, lambda s: "WAITING" in s, START_TIMEOUT_S, "the waiting dashboard")
        tmux.keys("C-c")
        deadline = time.monotonic() + 10.0
        while not stty_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert rc_file.read_text().strip() == "0"
        time.sleep(0.2)  # stty's output may still be on its way
        modes = stty_file.read_text().split()
        assert "icanon" in modes and "echo" in modes  # cbreak undone
    finally:
        tmux.kill()


def test_without_a_terminal_no_keys_and_sigterm_quits(tmp_path: Path) -> None:
    port = _free_port(range(0))
    proc = subprocess.Popen(
        [sys.executable, "-m", "ground.monitor", "--port", str(port)],
        cwd=ROOT,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    try:
        time.sleep(3.0)
        assert proc.poll() is None
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    text = out.decode()
    assert "keys: none (stdin is not a terminal)" in text  # the last frame, printed at exit
    assert "hytrack ground: 0 messages received" in text


def test_a_port_in_use_is_an_error(tmp_path: Path) -> None:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        done = subprocess.run(
            [sys.executable, "-m", "ground.monitor", "--port", str(port)],
            cwd=ROOT,
            stdin=subprocess.DEVNULL,
            capture_output=True,
            text=True,
            timeout=60,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )
    assert done.returncode == 2
    assert f"cannot bind UDP 127.0.0.1:{port}" in done.stdout + done.stderr


@pytest.mark.parametrize(
    "argv",
    [["--connect", "tcp:127.0.0.1:14550"], ["--controller", "127.0.0.1"], ["--port", "0"]],
)
def test_bad_arguments(argv: list[str]) -> None:
    from ground.monitor import main

    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2


@pytest.mark.parametrize("width", [160, 100])
def test_dashboard_from_datagrams(width: int) -> None:
    from rich.console import Console

    from ground.monitor import Monitor, render
    from link import ids, messages
    from link.codec import Codec

    monitor = Monitor(("127.0.0.1", 0), ("127.0.0.1", _free_port(range(0))))
    ctl = Codec(1, 1)
    try:
        import socket

        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            from pymavlink.dialects.v20 import common as ml

            step = {  # one tracker step at t = 2.5 s: its position, reference and errors
                "p_n_m": 1.25, "p_e_m": 0.0, "p_d_m": -1.0,
                "pd_n_m": 1.0, "pd_e_m": 0.0, "pd_d_m": -1.0,
                "pos_err_m": 0.25, "w_err_rad_s": 0.5, "pos_peak_m": 0.25,
                "w_peak_rad_s": 40.0, "h": -1.0, "V2": 0.5, "thrust": 0.5,
            }  # fmt: skip
            msgs = [
                messages.heartbeat(True, ids.MAV_STATE_ACTIVE, 0),
                ml.MAVLink_local_position_ned_message(9, 1.25, 0.0, -1.0, 0, 0, 0),
                messages.step_array(2_500_000, step),
                messages.named_value_float(9, "t", 2.5),
                messages.named_value_float(9, "jumps", 1.0),
                *messages.statustext(6, "jump at t=0.000s: h +1 -> -1"),
            ]
            for msg in msgs:
                tx.sendto(ctl.pack(msg), monitor.listen)
            deadline = time.monotonic() + 5.0
            while monitor.state.received < len(msgs) and time.monotonic() < deadline:
                monitor.receive()
                time.sleep(0.01)
        console = Console(record=True, width=width, height=45, color_system=None)
        now = time.monotonic()
        console.print(render(monitor, now, keys=True, width=width))
        screen = console.export_text()
    finally:
        monitor.close()
    assert max(len(line) for line in screen.splitlines()) <= width
    for expected in [
        "LINK UP", "ARMED", "sim time        2.500 s", "0.2500 m", "jump at t=0.000s",
        "tracker at its step t = 2.500 s", "+0.0000 +1.2500 +1.0000  m",
        "40.0000 rad/s (the flight's)",
    ]:  # fmt: skip
        assert expected in screen, screen
    assert re.search(r"│ h\s+-1 ", screen) and re.search(r"jumps\s+1 ", screen)
