"""The vehicle and controller processes over real loopback UDP sockets."""

from __future__ import annotations

import json
import math
import os
import select
import signal
import socket
import subprocess
import time
from pathlib import Path

import numpy as np
import procnet
import pytest
from clients import warm_kernels
from conftest import free_base_port, run_hytrack, spawn_hytrack
from pymavlink.dialects.v20 import common as mavlink

from logs.reader import read_log
from logs.summary import summarize
from runtime.config import load
from runtime.process import stop_process
from runtime.sim import simulate


class Peer:
    """A raw MAVLink endpoint for the test: a plain pymavlink codec on a bound socket."""

    def __init__(self, port: int, system: int = 255, component: int = 190) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
        self.mav.robust_parsing = True

    def send(self, msg: mavlink.MAVLink_message, port: int) -> None:
        self.sock.sendto(msg.pack(self.mav), ("127.0.0.1", port))

    def receive(self, timeout_s: float) -> list[tuple[mavlink.MAVLink_message, bytes]]:
        ready, _, _ = select.select([self.sock], [], [], timeout_s)
        if not ready:
            return []
        data, _ = self.sock.recvfrom(65535)
        return [(m, data) for m in (self.mav.parse_buffer(data) or [])]

    def wait_for(self, kind: str, timeout_s: float = 60.0, where=lambda m: True):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for msg, _ in self.receive(0.05):
                if msg.get_type() == kind and where(msg):
                    return msg
        raise AssertionError(f"no {kind} within {timeout_s} s")

    def close(self) -> None:
        self.sock.close()


@pytest.fixture(autouse=True, scope="module")
def _kernels_loaded() -> None:
    """The tests below spawn ``hytrack sitl`` alone and wait for it with deadlines: a vehicle
    compiling its kernels on a cold cache (a minute on a loaded machine) must not eat them."""
    warm_kernels()


def stop(proc: subprocess.Popen[bytes]) -> int:
    return stop_process(proc, 10)


@pytest.fixture(scope="module")
def lockstep_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    d = tmp_path_factory.mktemp("fly")
    proc = run_hytrack(
        "fly", "--duration", "3", "--base-port", str(free_base_port()),
        "--gcs-out-port", str(free_base_port()), "--run-dir", str(d / "run"), "--json",
        "--quiet", cwd=d,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return d / "run", json.loads(proc.stdout)


def test_lockstep_pair_flies_exactly_the_wire_quantized_simulation(lockstep_run) -> None:
    run_dir, _ = lockstep_run
    log = read_log(run_dir / "run.mcap")
    states_seen: list[dict] = []

    class Tap:
        def write(self, topic: str, t_ns: int, msg: dict) -> None:
            if topic == "/vehicle/state":
                states_seen.append(msg)

        def write_log(self, *a: object, **k: object) -> None:
            pass

    result = simulate(load(run_dir / "config.toml"), writer=Tap(), quantize_wire=True)  # type: ignore[arg-type]
    pair_states = log.topics["/vehicle/state"].messages
    assert len(pair_states) == len(states_seen) == 751
    for mine, theirs in zip(states_seen, pair_states, strict=True):
        for key in ("p_w_m", "v_w_m_s", "q_wb", "omega_b_rad_s"):
            assert tuple(theirs[key]) == tuple(mine[key])  # bit for bit
    truth = log.topics["/sitl/ground_truth"].messages[-1]
    assert result.final_state is not None
    assert tuple(truth["p_w_m"]) == result.final_state.p_w
    assert tuple(truth["q_wb"]) == result.final_state.q_wb


def test_fly_log_is_complete(lockstep_run) -> None:
    run_dir, summary = lockstep_run
    log = read_log(run_dir / "run.mcap")
    assert not log.truncated
    for topic in ("/vehicle/state", "/reference", "/command", "/tracker", "/sitl/ground_truth"):
        assert log.count(topic) == 751, topic
        t = log.topics[topic].log_time_ns
        assert np.all(np.diff(t) > 0) and t[0] == 0 and t[-1] == 3_000_000_000
    for topic in ("/vehicle/pose", "/reference/pose", "/tf"):  # for viewing: every 20 ms
        assert log.topics[topic].log_time_ns.tolist() == list(range(0, 3_000_000_001, 20_000_000))
    # run.mcap is the only log of the run; the spools it was written from are gone
    assert sorted(p.name for p in run_dir.iterdir()) == [
        "config.toml",
        "ctl.out",
        "run.mcap",
        "sitl.out",
    ]
    assert log.count("/events/jump") == 1
    assert log.config["tracker"]["K"] == 5.0
    assert log.config_toml and "[tracker]" in log.config_toml
    sources = json.loads(log.metadata["hytrack.sources"]["spools"])
    assert [(s["file"], s["ended"]) for s in sources] == [
        ("controller.mcap.spool", "closed"),
        ("vehicle.mcap.spool", "closed"),
    ]
    assert summary["command_time"]["whole_s"] >= summary["command_time"]["flight_s"] > 0
    assert summary["jumps"][0]["t_s"] == 0.0
    assert summary["link_events"].get("armed") == 1
    assert summary["position_error_m"]["final"] < 0.6
    speed = summary["flight_speed"]  # the flight's own pace, from the vehicle's report
    assert speed["simulated_s"] == pytest.approx(3.0)
    assert 0 < speed["flight_wall_s"] < 60 and speed["real_time_factor"] > 0.05
    assert speed["step_wall_us"] == pytest.approx(speed["flight_wall_s"] / 750 * 1e6)


def test_realtime_pair_converges_with_latency_and_jitter_recorded(tmp_path: Path) -> None:
    proc = run_hytrack(
        "fly", "--realtime", "--duration", "6", "--base-port", str(free_base_port()),
        "--gcs-out-port", str(free_base_port()), "--run-dir", str(tmp_path / "rt"), "--json",
        "--quiet", cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["position_error_m"]["final"] < 0.15
    assert s["position_error_m"]["t_below_0.1"] is not None
    timing = s["timing"]
    assert timing["latency_ms"]["count"] > 1000
    assert timing["jitter_ms"]["count"] > 1000
    assert timing["latency_ms"]["p50"] < 5.0  # generous: CI machines are shared


def test_vehicle_puts_known_ned_frd_values_on_the_wire(tmp_path: Path) -> None:
    """ENU (1, 2, 3) m, level with the nose east, flying east, rates FLU (0.1, 0.2, 0.3)."""
    base = free_base_port()
    cfg = tmp_path / "known.toml"
    cfg.write_text(
        'scenario = "hover"\n[initial]\np = [1.0, 2.0, 3.0]\nv = [1.0, 0.0, 0.0]\n'
        "q = [1.0, 0.0, 0.0, 0.0]\nomega = [0.1, 0.2, 0.3]\n"
    )
    controller = Peer(base + 1, system=1, component=1)  # stand in for the controller
    proc = spawn_hytrack("sitl", "--config", str(cfg), "--base-port", str(base), cwd=tmp_path)
    try:
        odo = controller.wait_for("ODOMETRY")
        hb = controller.wait_for("HEARTBEAT")
    finally:
        code = stop(proc)
        controller.close()
    assert code == 0
    assert odo.frame_id == mavlink.MAV_FRAME_LOCAL_NED
    assert odo.child_frame_id == mavlink.MAV_FRAME_BODY_FRD
    assert odo.time_usec == 0
    np.testing.assert_allclose((odo.x, odo.y, odo.z), (2.0, 1.0, -3.0), rtol=0, atol=1e-6)
    r = math.sqrt(0.5)
    np.testing.assert_allclose(odo.q, (r, 0.0, 0.0, r), atol=1e-7)  # yaw 90 deg: nose east
    np.testing.assert_allclose((odo.vx, odo.vy, odo.vz), (1.0, 0.0, 0.0), atol=1e-6)  # forward
    np.testing.assert_allclose(
        (odo.rollspeed, odo.pitchspeed, odo.yawspeed), (0.1, -0.2, -0.3), atol=1e-7
    )
    assert math.isnan(odo.pose_covariance[0])
    assert hb.get_srcComponent() != 1  # the simulator is not a second autopilot
    assert hb.type != mavlink.MAV_TYPE_QUADROTOR


def test_controller_heartbeat_link_detection_arming_and_parameters(tmp_path: Path) -> None:
    base = free_base_port()
    gcs = Peer(free_base_port())
    vehicle = Peer(base, system=1, component=191)
    gcs_out = str(gcs.sock.getsockname()[1])
    proc = spawn_hytrack("ctl", "--base-port", str(base), "--gcs-out-port", gcs_out, cwd=tmp_path)
    ctl_port, gcs_port = base + 1, base + 2
    r = math.sqrt(0.5)
    nan21 = [math.nan] + [0.0] * 20
    odometry = mavlink.MAVLink_odometry_message(
        int(1e6), mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD, 0.0, 0.0, -1.0,
        [r, 0.0, 0.0, r], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, nan21, nan21, 0, 0, 100,
    )  # fmt: skip

    def heartbeat(status: int, feed: bool = False) -> mavlink.MAVLink_message:
        """The next controller heartbeat with ``status``; ``feed`` keeps states coming."""
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if feed:
                vehicle.send(odometry, ctl_port)
                vehicle.receive(0.0)
            for msg, _ in gcs.receive(0.1):
                if (
                    msg.get_type() == "HEARTBEAT"
                    and msg.get_srcComponent() == 1
                    and msg.system_status == status
                ):
                    return msg
        raise AssertionError(f"no heartbeat with status {status}")

    def arm(value: bool) -> int:
        command = mavlink.MAVLink_command_long_message(1, 1, 400, 0, float(value), 0, 0, 0, 0, 0, 0)
        gcs.send(command, gcs_port)
        return gcs.wait_for("COMMAND_ACK", 10, where=lambda m: m.command == 400).result

    def send_state() -> mavlink.MAVLink_message:
        """The answer to this state (answers to earlier ones may still be queued: the
        controller's heartbeat tells an arm at once, before the feed has drained them)."""
        vehicle.send(odometry, ctl_port)
        t_us = odometry.time_usec
        return vehicle.wait_for("HIL_ACTUATOR_CONTROLS", 10, where=lambda m: m.time_usec == t_us)

    try:
        hb = heartbeat(mavlink.MAV_STATE_BOOT)  # up, but no vehicle yet
        assert hb.type == mavlink.MAV_TYPE_QUADROTOR
        assert hb.autopilot == mavlink.MAV_AUTOPILOT_GENERIC
        assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        assert arm(True) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        cmd = send_state()
        assert cmd.time_usec == int(1e6) and cmd.controls[0] == 0.0
        assert not cmd.mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        heartbeat(mavlink.MAV_STATE_STANDBY, feed=True)
        vehicle.send(odometry, ctl_port)
        assert arm(True) == mavlink.MAV_RESULT_ACCEPTED
        hb = heartbeat(mavlink.MAV_STATE_ACTIVE, feed=True)
        assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        odometry.time_usec += 4000  # a new state, so the tracker steps
        cmd = send_state()
        assert cmd.mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED and cmd.flags & 1
        assert cmd.controls[0] > 0.2  # the tracker's thrust, normalized
        vehicle.send(odometry, ctl_port)
        assert arm(False) == mavlink.MAV_RESULT_ACCEPTED
        heartbeat(mavlink.MAV_STATE_STANDBY, feed=True)
        gcs.send(mavlink.MAVLink_param_request_list_message(1, 1), gcs_port)
        assert gcs.wait_for("PARAM_VALUE", 10).param_count >= 8
        gcs.send(mavlink.MAVLink_mission_request_list_message(1, 1, 0), gcs_port)
        assert gcs.wait_for("MISSION_COUNT", 10).count == 0
        # A map position for QGroundControl: the default origin, 1 m up.
        gpi = gcs.wait_for("GLOBAL_POSITION_INT", 10)
        assert gpi.lat == 387369460 and gpi.lon == -91426850
        assert gpi.relative_alt == 1000 and gpi.alt == 101000 and gpi.hdg == 9000
        gcs.send(
            mavlink.MAVLink_command_long_message(1, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0), gcs_port
        )
        home = gcs.wait_for("HOME_POSITION", 10)
        assert (home.latitude, home.longitude, home.altitude) == (387369460, -91426850, 100000)
        heartbeat(mavlink.MAV_STATE_CRITICAL)  # no more states: vehicle link lost
    finally:
        code = stop(proc)
        gcs.close()
        vehicle.close()
    assert code == 0


def test_two_pairs_fly_side_by_side(tmp_path: Path) -> None:
    procs = []
    for name in ("a", "b"):
        procs.append(
            spawn_hytrack(
                "fly",
                "--duration",
                "1",
                "--base-port",
                str(free_base_port()),
                "--gcs-out-port",
                str(free_base_port()),
                "--run-dir",
                str(tmp_path / name),
                "--quiet",
                cwd=tmp_path,
            )
        )
    for p in procs:
        out, _ = p.communicate(timeout=300)
        assert p.returncode == 0, out.decode()
    for name in ("a", "b"):
        assert read_log(tmp_path / name / "run.mcap").count("/tracker") == 251


def _children_of_run(run_dir: Path) -> list[int]:
    """The ``ctl`` and ``sitl`` processes of the ``hytrack fly`` run in ``run_dir`` (forked by
    the launcher: its command line, their own process name; procnet.pair_name)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        if str(run_dir) in cmdline and procnet.pair_name(int(entry.name)) in ("ctl", "sitl"):
            pids.append(int(entry.name))
    return pids


def test_sigterm_stops_the_pair_cleanly_and_keeps_the_log(tmp_path: Path) -> None:
    run_dir = tmp_path / "stopped"
    proc = spawn_hytrack(
        "fly", "--realtime", "--duration", "60", "--base-port", str(free_base_port()),
        "--gcs-out-port", str(free_base_port()), "--run-dir", str(run_dir), "--quiet",
        cwd=tmp_path,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if (run_dir / "controller.mcap.spool").exists() and len(_children_of_run(run_dir)) == 2:
            break
        time.sleep(0.1)
    time.sleep(2.0)  # fly for a while
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert _children_of_run(run_dir) == []  # no orphans
    log = read_log(run_dir / "run.mcap")
    assert not log.truncated  # both children closed their logs; run.mcap was finished
    assert log.count("/tracker") > 100
    assert summarize(log)["duration_s"] > 0.5
    assert os.path.exists(run_dir / "config.toml")


def test_a_port_in_use_is_one_clear_line(tmp_path: Path) -> None:
    base = free_base_port()
    blocker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    blocker.bind(("127.0.0.1", base + 1))  # the controller's vehicle-link port
    try:
        proc = run_hytrack(
            "fly", "--duration", "1", "--base-port", str(base), "--gcs-out-port",
            str(free_base_port()), "--run-dir", str(tmp_path / "busy"), "--quiet", cwd=tmp_path,
        )  # fmt: skip
    finally:
        blocker.close()
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and f"cannot bind UDP 127.0.0.1:{base + 1}" in lines[0]
    assert _children_of_run(tmp_path / "busy") == []


def test_lockstep_vehicle_resends_a_state_whose_command_was_lost(tmp_path: Path) -> None:
    """A lost command never hangs lockstep: the vehicle resends its state and counts it."""
    from base.loop import Command
    from link import actuator_controls
    from plant.params import VehicleParams

    base = free_base_port()
    controller = Peer(base + 1, system=1, component=1)
    scale = actuator_controls.ActuatorScale.from_vehicle(VehicleParams())
    log = tmp_path / "vehicle.mcap"
    proc = spawn_hytrack("sitl", "--base-port", str(base), "--log", str(log), cwd=tmp_path)
    hover = Command(1.5 * 9.81, (0.0, 0.0, 0.0))
    seen: list[int] = []
    try:
        deadline = time.monotonic() + 60
        dropped = False
        while time.monotonic() < deadline and len(seen) < 40:
            for msg, _ in controller.receive(0.1):
                if msg.get_type() != "ODOMETRY":
                    continue
                seen.append(msg.time_usec)
                if msg.time_usec == 12000 and not dropped:
                    dropped = True  # lose the command for this state
                    continue
                cmd = actuator_controls.actuator_controls(msg.time_usec, hover, True, True, scale)
                controller.sock.sendto(cmd.pack(controller.mav), ("127.0.0.1", base))
    finally:
        code = stop(proc)
        controller.close()
    assert code == 0
    assert seen.count(12000) >= 2  # resent after the timeout
    assert seen.index(16000) > seen.index(12000) + 1  # and only then did time move on
    events = [m["event"] for m in read_log(log).messages("/link")]
    assert "resend" in events


def test_the_pair_flies_the_iris_inside_its_envelope_as_the_simulation_does(tmp_path) -> None:
    """``--vehicle iris --tuning envelope``: rotors, motor lag and the mixer in the vehicle
    process, the envelope tuning in the controller's. The Section V start comes home below
    1 cm, losing about a millimetre of height, and the lockstep pair flies the wire-quantized
    in-process simulation bit for bit."""
    proc = run_hytrack(
        "fly", "--vehicle", "iris", "--tuning", "envelope", "--duration", "20",
        "--base-port", str(free_base_port()), "--gcs-out-port", str(free_base_port()),
        "--run-dir", str(tmp_path / "run"), "--json", "--quiet", cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["position_error_m"]["final"] < 0.01
    assert s["height_loss_m"] < 0.01, s["height_loss_m"]
    config = load(tmp_path / "run" / "config.toml")
    assert config.vehicle.actuators == "quadx" and config.tracker.tuning == "envelope"
    result = simulate(config, quantize_wire=True)
    truth = read_log(tmp_path / "run" / "run.mcap").topics["/sitl/ground_truth"].messages[-1]
    assert result.final_state is not None
    assert tuple(truth["p_w_m"]) == result.final_state.p_w  # bit for bit


def test_a_noisy_pair_logs_both_states_and_flies_the_noisy_simulation(tmp_path) -> None:
    """``--noise``: the vehicle measures its state with the seeded noise before it is sent.
    The run log holds what the controller received (``/vehicle/state``, noisy) and the truth
    (``/sitl/ground_truth``); the lockstep pair is the wire-quantized simulation of the same
    noise, bit for bit."""
    proc = run_hytrack(
        "fly", "--noise", "attitude=0.005,rate=0.01,position=0.002,seed=3", "--duration", "3",
        "--base-port", str(free_base_port()), "--gcs-out-port", str(free_base_port()),
        "--run-dir", str(tmp_path / "run"), "--json", "--quiet", cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    config = load(tmp_path / "run" / "config.toml")
    assert config.noise.attitude_rad == 0.005 and config.noise.seed == 3
    log = read_log(tmp_path / "run" / "run.mcap")
    seen = log.topics["/vehicle/state"].messages[-1]
    truth = log.topics["/sitl/ground_truth"].messages[-1]
    offset = np.subtract(seen["p_w_m"], truth["p_w_m"])
    assert 0.0 < np.linalg.norm(offset) < 0.02  # measured, not true
    result = simulate(config, quantize_wire=True)
    assert result.final_state is not None
    assert tuple(truth["p_w_m"]) == result.final_state.p_w  # bit for bit


def test_a_disturbed_pair_flies_the_disturbed_simulation(tmp_path) -> None:
    """``--disturbance``: the vehicle process applies the seeded wrench (constant and gusts,
    with noise on top); the lockstep pair is the wire-quantized simulation of the same
    disturbance, bit for bit, and the resolved config records it."""
    proc = run_hytrack(
        "fly", "--disturbance", "force=0.3,-0.2,0,torque=0,0,0.005,gust_force=0.3,"
        "gust_torque=0.004,period=1.5,seed=5", "--noise", "rate=0.01,seed=2", "--duration", "3",
        "--base-port", str(free_base_port()), "--gcs-out-port", str(free_base_port()),
        "--run-dir", str(tmp_path / "run"), "--json", "--quiet", cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    config = load(tmp_path / "run" / "config.toml")
    assert config.disturbance.force_w_n == (0.3, -0.2, 0.0) and config.disturbance.seed == 5
    log = read_log(tmp_path / "run" / "run.mcap")
    truth = log.topics["/sitl/ground_truth"].messages[-1]
    result = simulate(config, quantize_wire=True)
    assert result.final_state is not None
    assert tuple(truth["p_w_m"]) == result.final_state.p_w  # bit for bit
    assert tuple(truth["omega_b_rad_s"]) == result.final_state.omega_b
    pushed = log.topics["/sitl/disturbance"].messages  # the wrench at each state's time
    assert len(pushed) == config.n_steps + 1
    assert pushed[0]["force_w_n"] != [0.3, -0.2, 0.0]  # the gust is on top of the constant
    assert abs(np.mean([m["force_w_n"][0] for m in pushed]) - 0.3) < 0.2
    calm = simulate(load(None, duration_s=3.0, noise={"rate_rad_s": 0.01, "seed": 2}))
    assert calm.final_state is not None and calm.final_state.p_w != result.final_state.p_w
