"""Killed, stopped and restarted processes over loopback UDP: failsafes, reports, logs.

Wall-clock figures are measured here against generous bounds (the machine is shared).
"""

from __future__ import annotations

import itertools
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import procnet
import pytest
from conftest import free_base_port, run_hytrack, spawn_hytrack
from pymavlink.dialects.v20 import common as mavlink
from test_pair import Peer, _children_of_run, stop

from logs.reader import read_log
from logs.summary import summarize

DETECT_BOUND_S = 0.5
"""The vehicle must go to failsafe within this long of a ``kill -9`` of the controller."""


def _parents() -> dict[int, int]:
    """pid -> parent pid of every process (from /proc)."""
    out = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            out[int(entry.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    return out


def _descendants(pid: int) -> set[int]:
    parents = _parents()
    found, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, pp in parents.items() if pp in frontier} - found
        found |= frontier
    return found


def _alive(pid: int) -> bool:
    """Running, not a zombie waiting for its parent."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _report(out: bytes, name: str) -> dict:
    for line in out.decode(errors="replace").splitlines():
        if line.startswith(f"{name} report "):
            return json.loads(line.removeprefix(f"{name} report "))
    raise AssertionError(f"no {name} report in {out[-2000:]!r}")


def _arm(gcs: Peer, gcs_port: int) -> None:
    """Wait for the controller's heartbeat with the vehicle link up, then arm it."""
    gcs.wait_for(
        "HEARTBEAT",
        60,
        where=lambda m: m.get_srcComponent() == 1 and m.system_status == mavlink.MAV_STATE_STANDBY,
    )
    command = mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1.0, 0, 0, 0, 0, 0, 0)
    for _ in range(5):
        gcs.send(command, gcs_port)
        try:
            ack = gcs.wait_for("COMMAND_ACK", 2, where=lambda m: m.command == 400)
        except AssertionError:
            continue
        if ack.result == mavlink.MAV_RESULT_ACCEPTED:
            return
        time.sleep(0.1)
    raise AssertionError("the controller did not accept arming")


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except FileNotFoundError:
        return 0


def _sim_time_reaches(gcs: Peer, t_s: float, timeout_s: float = 60.0) -> None:
    gcs.wait_for("NAMED_VALUE_FLOAT", timeout_s, where=lambda m: m.name == "t" and m.value >= t_s)


def _events(log_path: Path) -> list[tuple[float, str, str]]:
    return [(m["t_s"], m["event"], m["detail"]) for m in read_log(log_path).messages("/link")]


def _listen(port: int, timeout_s: float = 5.0) -> Peer:
    """Bind ``port`` as soon as a killed process has let it go."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return Peer(port, system=1, component=1)
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.001)


def _wait_statustext(port: int, fragment: str, timeout_s: float) -> float | None:
    """Listen on ``port`` (the dead controller's) for the vehicle's STATUSTEXT: its wall time,
    or None when it went out before the port could be bound (a very loaded machine)."""
    listener = _listen(port)
    try:
        msg = listener.wait_for(
            "STATUSTEXT", timeout_s, where=lambda m: fragment in m.text.rstrip("\0")
        )
    except AssertionError:
        return None
    finally:
        listener.close()
    assert msg.severity == mavlink.MAV_SEVERITY_CRITICAL
    return time.time()


def test_realtime_kill_9_failsafe_restart_and_clean_stops(tmp_path: Path) -> None:
    """kill -9 of the controller mid-flight; a new controller on the same ports takes over.

    The vehicle detects the loss within 0.5 s and levels itself; the killed controller's log
    (finished by its log process) is readable, says the run ended early and loses at most about
    a second (in practice the log process's 50 ms batch); the restarted controller
    (armed through its GCS port) tracks again from a fresh q0 with h by the jump rule; SIGINT to
    the controller and SIGTERM to the vehicle then end both with finished logs.
    """
    base = free_base_port()
    gcs = Peer(free_base_port())
    gcs_out = str(gcs.sock.getsockname()[1])
    common = ("--realtime", "--base-port", str(base), "--gcs-out-port", gcs_out)
    veh_log, ctl1_log, ctl2_log = (tmp_path / f"{n}.mcap" for n in ("vehicle", "ctl1", "ctl2"))
    sitl = spawn_hytrack("sitl", "--duration", "30", "--log", str(veh_log), *common, cwd=tmp_path)
    ctl1 = spawn_hytrack("ctl", "--log", str(ctl1_log), *common, cwd=tmp_path)
    ctl2: subprocess.Popen[bytes] | None = None
    try:
        _arm(gcs, base + 2)
        _sim_time_reaches(gcs, 1.5)
        ctl1.send_signal(signal.SIGKILL)
        killed_at = time.time()
        detected_at = _wait_statustext(base + 1, "controller lost", 2.0)
        ctl1.wait(10)
        ctl2 = spawn_hytrack("ctl", "--log", str(ctl2_log), *common, cwd=tmp_path)
        _arm(gcs, base + 2)
        rearmed_at = time.time()  # the vehicle held its failsafe until about now
        restarted_at = time.monotonic()
        t_arm = gcs.wait_for("NAMED_VALUE_FLOAT", 30, where=lambda m: m.name == "t").value
        _sim_time_reaches(gcs, t_arm + 4.0)
        sitl.send_signal(signal.SIGTERM)  # the vehicle first: a controller stopping is a loss
        sitl_out, _ = sitl.communicate(timeout=30)
        ctl2.send_signal(signal.SIGINT)
        ctl2_out, _ = ctl2.communicate(timeout=30)
    finally:
        for p in (ctl1, ctl2, sitl):
            if p is not None:
                stop(p)
        gcs.close()
    assert ctl2.returncode == 0 and sitl.returncode == 0  # clean stops
    assert time.monotonic() - restarted_at < 60

    # The vehicle: lost once, level hover, then the new controller's armed commands.
    # (a loaded machine may starve a process for failsafe_s and add a loss: the one of the
    # kill is the longest)
    events = _events(veh_log)
    names = [e for _, e, _ in events]
    outages = [
        (float(d.split()[3]), i)
        for i, (_, e, d) in enumerate(events)
        if e == "controller_recovered"
    ]
    i_back = max(outages)[1]
    i_lost = max(i for i in range(i_back) if names[i] == "controller_lost")
    assert names[i_lost : i_lost + 2] == ["controller_lost", "failsafe_on"]
    assert names[i_back : i_back + 2] == ["controller_recovered", "failsafe_off"]
    veh = read_log(veh_log)
    assert not veh.truncated
    report = _report(sitl_out, "vehicle")
    assert report["controller_losses"] == names.count("controller_lost")
    # held from the loss (its STATUSTEXT goes out as the failsafe begins) until the restarted
    # controller, started and armed, answered
    held_at_least = 0.1 if detected_at is None else 0.8 * (rearmed_at - detected_at)
    assert report["failsafe_wall_s"] > held_at_least
    assert not report["gave_up"]

    # The killed controller's log: readable, says it ended early, at most ~1 s short of the kill.
    t_lost = events[i_lost][0]
    applied = [m["t_s"] for m in veh.messages("/sitl/timing") if m["t_s"] < t_lost]
    t_last_command = max(applied)  # the vehicle's time of the last command it applied
    # kill -> failsafe, wall: on the wire (kill to STATUSTEXT) when it could be caught, and
    # from the vehicle's log (real time: simulated s = wall s), from its last command on
    # (the kill came after that command left, so this bounds the delay from above).
    detect_log_s = t_lost - t_last_command
    detect_wire = "missed" if detected_at is None else f"{(detected_at - killed_at) * 1e3:.0f} ms"
    print(f"kill -9 -> vehicle failsafe: {detect_wire} on the wire, <= {detect_log_s * 1e3:.0f} ms")
    assert 0.0 < detect_log_s < DETECT_BOUND_S
    if detected_at is not None:
        assert 0.0 < detected_at - killed_at < DETECT_BOUND_S
    ctl1_data = read_log(ctl1_log)
    t_ctl1_last = ctl1_data.topics["/tracker"].t_s[-1]
    print(f"killed controller's log ends {t_last_command - t_ctl1_last:.3f} s before the kill")
    assert 0.0 <= t_last_command - t_ctl1_last < 1.3
    review = run_hytrack("review", str(ctl1_log), cwd=tmp_path)
    assert review.returncode == 0
    assert "is truncated at the run's end" in review.stderr and "killed?" in review.stderr
    assert "ENDED EARLY" in review.stdout

    # The restarted controller: a finished log, tracking from scratch.
    ctl2_data = read_log(ctl2_log)
    assert not ctl2_data.truncated
    assert _report(ctl2_out, "controller")["steps"] > 500
    tracker = ctl2_data.messages("/tracker")
    assert tracker[0]["t_s"] > t_lost  # it started after the loss, where the vehicle was
    first_err, last_err = tracker[0]["position_error_m"], tracker[-1]["position_error_m"]
    print(f"after restart |p - pd|: {first_err:.3f} m -> {last_err:.3f} m")
    # From 0.6-2 m (the longer the restart took, the farther the reference went) to a
    # fraction of it in 4 s: 1.06 -> 0.09, 0.65 -> 0.12, 2.00 -> 0.26 m in our runs.
    assert last_err < 0.35 * first_err and last_err < 0.5
    jumps = ctl2_data.messages("/events/jump")
    assert not jumps or jumps[0]["t_s"] == pytest.approx(tracker[0]["t_s"])  # h by the rule


def test_lockstep_vehicle_waits_for_a_restarted_controller(tmp_path: Path) -> None:
    """Lockstep: a killed controller is reported lost (wall time) while simulated time stands
    still; a restarted one is armed and the flight ends as if nothing had happened."""
    base = free_base_port()
    gcs = Peer(free_base_port())
    gcs_out = str(gcs.sock.getsockname()[1])
    common = ("--base-port", str(base), "--gcs-out-port", gcs_out)
    veh_log = tmp_path / "vehicle.mcap"
    # 60 s of simulated time: long enough that a lockstep pair (tens of times real time) is
    # still flying when the kill below lands
    sitl = spawn_hytrack("sitl", "--duration", "60", "--log", str(veh_log), *common, cwd=tmp_path)
    ctl1 = spawn_hytrack("ctl", "--log", str(tmp_path / "ctl1.mcap"), *common, cwd=tmp_path)
    ctl2: subprocess.Popen[bytes] | None = None
    try:
        _arm(gcs, base + 2)
        _sim_time_reaches(gcs, 0.2)
        ctl1.send_signal(signal.SIGKILL)
        _wait_statustext(base + 1, "controller lost", 2.0)
        ctl1.wait(10)
        ctl2 = spawn_hytrack("ctl", "--log", str(tmp_path / "ctl2.mcap"), *common, cwd=tmp_path)
        _arm(gcs, base + 2)
        sitl_out, _ = sitl.communicate(timeout=120)  # the vehicle flies to the end
    finally:
        for p in (ctl1, ctl2, sitl):
            if p is not None:
                stop(p)
        gcs.close()
    assert sitl.returncode == 0
    assert ctl2 is not None and ctl2.returncode == 0  # SIGTERM from stop(): a clean end
    report = _report(sitl_out, "vehicle")
    assert report["finished"] and report["controller_losses"] >= 1
    log = read_log(veh_log)
    names = [e for _, e, _ in _events(veh_log)]
    assert names[names.index("controller_lost") :][:2] == ["controller_lost", "failsafe_on"]
    assert "controller_recovered" in names and "failsafe_off" in names
    t = log.topics["/sitl/ground_truth"].log_time_ns
    assert len(t) == 15001 and all(b - a == 4_000_000 for a, b in itertools.pairwise(t))
    ctl2_log = read_log(tmp_path / "ctl2.mcap")
    assert not ctl2_log.truncated and ctl2_log.count("/tracker") > 10
    lost_events = [e for e in _events(tmp_path / "ctl2.mcap") if e[1] == "vehicle_lost"]
    assert lost_events == []  # the vehicle said its flight ended (POWEROFF heartbeat)


def test_fly_leaves_no_orphans_when_a_child_dies(tmp_path: Path) -> None:
    """kill -9 of the controller child: fly stops the vehicle, finishes run.mcap with what the
    controller sent before it died (and says so), exits 1, no orphans.

    (A dead vehicle child ends the flight loop the same way; SIGTERM to fly itself is
    test_pair's test_sigterm_stops_the_pair_cleanly_and_keeps_the_log.)
    """
    victim = "ctl"
    run_dir = tmp_path / "run"
    tree: set[int] = set()
    proc = spawn_hytrack(
        "fly", "--duration", "600", "--base-port", str(free_base_port()),
        "--gcs-out-port", str(free_base_port()), "--run-dir", str(run_dir), "--quiet",
        cwd=tmp_path,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        pids: list[int] = []
        while time.monotonic() < deadline:
            pids = _children_of_run(run_dir)
            if len(pids) == 2 and (run_dir / "controller.mcap.spool").exists():
                break
            time.sleep(0.1)
        spool = run_dir / "vehicle.mcap.spool"  # grows with the flight, once armed
        while time.monotonic() < deadline and _size(spool) < 50_000:
            time.sleep(0.05)
        while time.monotonic() < deadline and len(tree) < 4:
            tree = _descendants(proc.pid)  # ctl and sitl, each with its log process
            time.sleep(0.1)
        assert len(tree) >= 4, tree
        target = next(p for p in pids if procnet.pair_name(p) == victim)
        os.kill(target, signal.SIGKILL)
        out, _ = proc.communicate(timeout=60)
    finally:
        stop(proc)
    assert proc.returncode == 1
    assert _children_of_run(run_dir) == []
    assert [p for p in tree if _alive(p)] == []  # log processes included
    assert f"{victim} exited with code -9" in out.decode(errors="replace")
    log = read_log(run_dir / "run.mcap")
    assert not log.truncated and math.isfinite(log.time_range_s()[1])
    assert "the controller process ended without closing its log" in summarize(log)["ended_early"]
    assert not list(run_dir.glob("*.spool"))  # run.mcap is final: its recovery spools are gone


def test_lockstep_vehicle_holds_while_disarmed_mid_flight(tmp_path: Path) -> None:
    """Lockstep: a disarm mid-flight stops simulated time (the vehicle does not fall for the
    tens of simulated seconds a wall-clock second is); arming again resumes the flight."""
    base = free_base_port()
    gcs = Peer(free_base_port())
    common = ("--base-port", str(base), "--gcs-out-port", str(gcs.sock.getsockname()[1]))
    veh_log = tmp_path / "vehicle.mcap"
    # 30 s of simulated time, so that the disarm lands mid-flight even at tens of times real time
    sitl = spawn_hytrack("sitl", "--duration", "30", "--log", str(veh_log), *common, cwd=tmp_path)
    ctl = spawn_hytrack("ctl", *common, cwd=tmp_path)
    try:
        _arm(gcs, base + 2)
        _sim_time_reaches(gcs, 1.0)
        disarm = mavlink.MAVLink_command_long_message(1, 1, 400, 0, 0.0, 0, 0, 0, 0, 0, 0)
        gcs.send(disarm, base + 2)
        gcs.wait_for("COMMAND_ACK", 10, where=lambda m: m.command == 400)
        gcs.wait_for("HEARTBEAT", 10, where=lambda m: m.get_srcComponent() == 1 and not (
            m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED))  # fmt: skip
        held = [gcs.wait_for("NAMED_VALUE_FLOAT", 10, where=lambda m: m.name == "t").value]
        time.sleep(1.0)  # 1 s of wall time: tens of simulated seconds if the vehicle ran on
        held.append(gcs.wait_for("NAMED_VALUE_FLOAT", 10, where=lambda m: m.name == "t").value)
        _arm(gcs, base + 2)
        sitl_out, _ = sitl.communicate(timeout=120)
    finally:
        for p in (ctl, sitl):
            stop(p)
        gcs.close()
    assert sitl.returncode == 0
    assert held[1] - held[0] < 0.05, held  # simulated time stood still while disarmed
    report = _report(sitl_out, "vehicle")
    assert report["finished"] and not report["diverged"]
    heights = [m["p_w_m"][2] for m in read_log(veh_log).messages("/sitl/ground_truth")]
    assert len(heights) == 7501 and min(heights) > -1.0  # it never fell


def test_a_killed_run_log_writer_leaves_a_readable_log_and_its_spools(tmp_path: Path) -> None:
    """kill -9 of fly's run-log writer mid-flight: the flight goes on, run.mcap is what the
    writer had flushed (truncated, readable, within a second of where it was), the spools are
    kept, fly says how to recover, and --recover writes the whole run.mcap from them."""
    run_dir = tmp_path / "run"
    proc = spawn_hytrack(
        "fly", "--realtime", "--duration", "4", "--base-port", str(free_base_port()),
        "--gcs-out-port", str(free_base_port()), "--run-dir", str(run_dir), "--quiet",
        cwd=tmp_path,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        writer = None
        while time.monotonic() < deadline and writer is None:
            # the writer is fly's forked child named hytrack-runlog
            for pid in _descendants(proc.pid):
                if procnet.pair_name(pid) == "runlog" and _size(run_dir / "run.mcap") > 20_000:
                    writer = pid
            time.sleep(0.05)
        assert writer is not None, "no run-log writer writing"
        os.kill(writer, signal.SIGKILL)
        out, _ = proc.communicate(timeout=120)
    finally:
        stop(proc)
    text = out.decode(errors="replace")
    assert proc.returncode == 5, text  # the flight flew to its end; its log is incomplete
    assert "the run's log writer was killed (signal 9)" in text
    assert "python -m logs.runlog --recover" in text
    cut = read_log(run_dir / "run.mcap")
    assert cut.truncated and cut.count("/tracker") > 0
    spools = sorted(p.name for p in run_dir.glob("*.spool"))
    assert spools == ["controller.mcap.spool", "vehicle.mcap.spool"]
    recovered = subprocess.run(
        [sys.executable, "-m", "logs.runlog", "--recover", str(run_dir)],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert recovered.returncode == 0, recovered.stderr
    whole = read_log(run_dir / "run.mcap")
    assert not whole.truncated
    assert whole.count("/tracker") > cut.count("/tracker")
    assert whole.time_range_s()[1] >= 3.9  # the flight's 4 s, all of it
    assert not list(run_dir.glob("*.spool"))
