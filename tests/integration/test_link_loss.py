"""Each process alone against a scripted peer over loopback UDP: link loss, failsafe, recovery."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

from conftest import free_base_port, spawn_hytrack
from pymavlink.dialects.v20 import common as mavlink
from test_pair import Peer, stop

from base import quat
from base.loop import Command, VehicleState
from link import actuator_controls, odometry
from logs.reader import read_log
from plant.params import VehicleParams

SCALE = actuator_controls.ActuatorScale.from_vehicle(VehicleParams())
HOVER_N = VehicleParams().mass_kg * VehicleParams().gravity_m_s2
PERIOD_US = 4000


def _report(out: bytes, name: str) -> dict:
    for line in out.decode(errors="replace").splitlines():
        if line.startswith(f"{name} report "):
            return json.loads(line.removeprefix(f"{name} report "))
    raise AssertionError(f"no {name} report in {out[-2000:]!r}")


def _drain(peer: Peer, timeout_s: float = 0.0) -> list[tuple[float, mavlink.MAVLink_message]]:
    """Everything waiting on ``peer`` now (after up to ``timeout_s``), with arrival wall times."""
    got = []
    deadline = time.monotonic() + timeout_s
    while True:
        batch = peer.receive(max(0.0, deadline - time.monotonic()))
        if not batch:
            return got
        now = time.monotonic()
        got += [(now, m) for m, _ in batch]


def test_controller_holds_then_hovers_without_states_and_reports_it(tmp_path: Path) -> None:
    """Real time: states stop; after hold_s the armed controller commands m g, zero torque, and
    says so (STATUSTEXT, CRITICAL heartbeat, SYS_STATUS health); states come back 10 periods
    later in simulated time: tracking resumes and SYS_STATUS counts the 9 states missed."""
    base = free_base_port()
    gcs = Peer(free_base_port())
    vehicle = Peer(base, system=1, component=191)
    proc = spawn_hytrack(
        "ctl", "--realtime", "--base-port", str(base), "--gcs-out-port",
        str(gcs.sock.getsockname()[1]), cwd=tmp_path,
    )  # fmt: skip
    state = VehicleState((2.0, 0.0, 1.0), (0.0, 0.0, 0.0), quat.IDENTITY, (0.0, 0.0, 0.0))
    t_us = 0
    commands: list[tuple[float, int, Command, bool]] = []
    texts: list[tuple[float, int, str]] = []
    heartbeats: list[tuple[float, int]] = []
    sys_status: list[tuple[float, mavlink.MAVLink_message]] = []

    def collect(timeout_s: float) -> None:
        for now, m in _drain(vehicle, timeout_s):
            if m.get_type() == "HIL_ACTUATOR_CONTROLS":
                t, c, armed, _ = actuator_controls.command_from_actuator_controls(m, SCALE)
                commands.append((now, t, c, armed))
        for now, m in _drain(gcs):
            kind = m.get_type()
            if kind == "STATUSTEXT":
                texts.append((now, m.severity, m.text.rstrip("\0")))
            elif kind == "HEARTBEAT" and m.get_srcComponent() == 1:
                heartbeats.append((now, m.system_status))
            elif kind == "SYS_STATUS":
                sys_status.append((now, m))

    def feed(duration_s: float) -> float:
        nonlocal t_us
        end = time.monotonic() + duration_s
        last = time.monotonic()
        while time.monotonic() < end:
            vehicle.send(odometry.odometry(t_us, state), base + 1)
            last = time.monotonic()
            t_us += PERIOD_US
            collect(0.004)
        return last

    try:
        deadline = time.monotonic() + 60
        while not any(s == mavlink.MAV_STATE_STANDBY for _, s in heartbeats):
            assert time.monotonic() < deadline, "no STANDBY heartbeat"
            feed(0.2)
        arm = mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1.0, 0, 0, 0, 0, 0, 0)
        gcs.send(arm, base + 2)
        feed(1.0)
        assert commands[-1][3], "not armed"
        last_state_at = feed(0.2)
        n_before = len(commands)
        collect(1.5)  # no states: hold, then failsafe
        silent = commands[n_before:]
        t_us += 9 * PERIOD_US  # 9 states "lost" on the way
        feed(1.5)
    finally:
        code = stop(proc)
        out, _ = proc.communicate()
        gcs.close()
        vehicle.close()
    assert code == 0

    def is_failsafe(c: Command) -> bool:
        return abs(c.thrust_n - HOVER_N) < 1e-4 * HOVER_N and c.torque_b_nm == (0.0,) * 3

    failsafe = [(now, c) for now, _, c, armed in silent if armed and is_failsafe(c)]
    assert failsafe, "no failsafe command"
    first_at, first = failsafe[0]
    held = [now for now, _, c, _ in silent if now < first_at]
    assert held and not any(is_failsafe(c) for _, _, c, _ in commands[:n_before])
    assert 0.1 <= first_at - last_state_at < 0.6  # hold_s = 0.1 s, then the failsafe
    lost_at = next(now for now, sev, text in texts if "vehicle link lost" in text and sev == 2)
    assert any(s == mavlink.MAV_STATE_CRITICAL and now > lost_at for now, s in heartbeats)
    unhealthy = [m for now, m in sys_status if lost_at < now < lost_at + 1.5]
    assert unhealthy and not unhealthy[0].onboard_control_sensors_health & (
        mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    )
    back_at = next(now for now, sev, text in texts if "vehicle link back" in text)
    assert commands[-1][2].thrust_n != first.thrust_n  # the tracker again
    last_status = sys_status[-1][1]
    assert sys_status[-1][0] > back_at
    assert last_status.errors_comm == 9 and last_status.drop_rate_comm > 0
    assert last_status.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    report = _report(out, "controller")
    # (more than one loss if this test process was starved for 0.1 s on a loaded machine)
    assert report["vehicle_losses"] >= 1 and report["states_missed"] == 9
    assert report["failsafe_commands"] > 10 and report["failsafe_wall_s"] > 1.0


def test_vehicle_counts_only_new_answers_and_flies_its_own_failsafe(tmp_path: Path) -> None:
    """Real time: a controller that only repeats its command for an old state (its own
    failsafe, no states reaching it) is lost for the vehicle after failsafe_s; the vehicle
    brakes and hovers, says so on its link (STATUSTEXT, CRITICAL heartbeat) and goes back to
    the controller's commands at the first armed answer to a new state."""
    base = free_base_port()
    log = tmp_path / "vehicle.mcap"
    controller = Peer(base + 1, system=1, component=1)
    proc = spawn_hytrack(
        "sitl", "--realtime", "--duration", "30", "--base-port", str(base), "--log", str(log),
        cwd=tmp_path,
    )  # fmt: skip
    hover = Command(HOVER_N, (0.0, 0.0, 0.0))
    events: list[tuple[float, str, object]] = []
    last_answered = -1

    def answer(msg: mavlink.MAVLink_message) -> None:
        cmd = actuator_controls.actuator_controls(msg.time_usec, hover, True, False, SCALE)
        controller.sock.sendto(cmd.pack(controller.mav), ("127.0.0.1", base))

    def run(duration_s: float, fresh: bool) -> float:
        """Answer new states (``fresh``) or only repeat the last answer; last answer's time."""
        nonlocal last_answered
        end = time.monotonic() + duration_s
        answered_at = next_repeat = time.monotonic()
        while time.monotonic() < end:
            for m, _ in controller.receive(0.002):  # one datagram: answer as it comes
                now = time.monotonic()
                kind = m.get_type()
                if kind == "ODOMETRY" and fresh:
                    answer(m)
                    last_answered, answered_at = m.time_usec, now
                elif kind == "STATUSTEXT":
                    events.append((now, "text", m.text.rstrip("\0")))
                elif kind == "HEARTBEAT":
                    events.append((now, "heartbeat", m.system_status))
            if not fresh and last_answered >= 0 and time.monotonic() >= next_repeat:
                repeat = actuator_controls.actuator_controls(
                    last_answered, hover, True, False, SCALE
                )
                controller.sock.sendto(repeat.pack(controller.mav), ("127.0.0.1", base))
                next_repeat = time.monotonic() + 0.004
        return answered_at

    try:
        answer(controller.wait_for("ODOMETRY", 60))  # the vehicle is up
        run(1.0, fresh=True)
        last_fresh = run(1.0, fresh=False)
        run(1.0, fresh=True)
    finally:
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=30)
        stop(proc)
        controller.close()
    assert proc.returncode == 0
    # A starved test process (a loaded machine) may cause a loss of its own earlier; the one
    # that matters is the loss while the controller only repeats itself.
    lost = [t for t, kind, v in events if kind == "text" and "controller lost" in str(v)]
    lost_at = min((t for t in lost if t > last_fresh), default=None)
    assert lost_at is not None, events
    assert 0.2 <= lost_at - last_fresh < 0.6  # failsafe_s = 0.25 s after the last answer
    assert any(kind == "heartbeat" and v == mavlink.MAV_STATE_CRITICAL for _, kind, v in events)
    assert any(kind == "text" and "failsafe off" in str(v) and t > lost_at for t, kind, v in events)
    names = [m["event"] for m in read_log(log).messages("/link")]
    assert names[-4:] == ["controller_lost", "failsafe_on", "controller_recovered", "failsafe_off"]
    report = _report(out, "vehicle")
    assert report["controller_losses"] == len(lost) and report["failsafe_wall_s"] > 0.5


def test_lockstep_vehicle_reports_a_silent_controller_and_gives_up(tmp_path: Path) -> None:
    """Lockstep, [failsafe] failsafe_s = 0.2, give_up_s = 1: a controller that stops answering
    is reported lost (simulated time stands still) and the vehicle ends with exit code 3."""
    base = free_base_port()
    cfg = tmp_path / "quick.toml"
    cfg.write_text("[failsafe]\nfailsafe_s = 0.2\ngive_up_s = 1.0\n")
    log = tmp_path / "vehicle.mcap"
    controller = Peer(base + 1, system=1, component=1)
    proc = spawn_hytrack(
        "sitl", "--config", str(cfg), "--base-port", str(base), "--log", str(log), cwd=tmp_path
    )
    hover = Command(HOVER_N, (0.0, 0.0, 0.0))
    texts: list[tuple[float, str]] = []
    answered = 0
    last_answer = time.monotonic()
    try:
        while answered < 50:  # 50 control periods, then silence
            for m, _ in controller.receive(1.0):
                # each state once: a resend (the vehicle kept off the CPU 20 ms, as the log
                # process starts) answered again would be a stale command, not a step
                if m.get_type() == "ODOMETRY" and m.time_usec == PERIOD_US * answered:
                    cmd = actuator_controls.actuator_controls(m.time_usec, hover, True, True, SCALE)
                    controller.sock.sendto(cmd.pack(controller.mav), ("127.0.0.1", base))
                    answered, last_answer = answered + 1, time.monotonic()
        deadline = time.monotonic() + 30
        while proc.poll() is None and time.monotonic() < deadline:
            for m, _ in controller.receive(0.05):
                if m.get_type() == "STATUSTEXT":
                    texts.append((time.monotonic(), m.text.rstrip("\0")))
        ended = time.monotonic()
        out, _ = proc.communicate(timeout=30)
    finally:
        stop(proc)
        controller.close()
    assert proc.returncode == 3
    assert 1.0 <= ended - last_answer < 10.0
    lost_at = next(t for t, text in texts if "controller lost: waiting" in text)
    assert 0.2 <= lost_at - last_answer < 0.8
    events = [m["event"] for m in read_log(log).messages("/link")]
    assert events[-3:] == ["controller_lost", "failsafe_on", "gave_up"]
    report = _report(out, "vehicle")
    assert report["gave_up"] and report["controller_losses"] == 1 and report["steps"] == 50
