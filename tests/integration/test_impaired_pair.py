"""The pair over an impaired vehicle link (``--impair``), on real loopback UDP."""

from __future__ import annotations

import json
import os
import re
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, free_base_port, hytrack_command, run_hytrack

from hytrack.fly import FlyOptions, _child
from link.impair import Impairment, parse_impairment
from link.pair import PairPorts
from link.udp import UdpEndpoint, wait_readable
from logs.reader import read_log

LOSSY = "loss=0.1,corrupt=0.02,seed=1"


def _fly(run_dir: Path, *extra: str) -> subprocess.Popen[str]:
    ports = ["--base-port", str(free_base_port()), "--gcs-out-port", str(free_base_port())]
    return subprocess.Popen(
        hytrack_command("fly", *ports, "--run-dir", str(run_dir), "--json", "--quiet", *extra),
        cwd=run_dir.parent,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )


def _report(run_dir: Path, name: str, who: str) -> dict:
    text = (run_dir / f"{name}.out").read_text()
    m = re.search(rf"^{who} report (\{{.*\}})$", text, re.MULTILINE)
    assert m is not None, text
    return json.loads(m.group(1))


@pytest.fixture(scope="module")
def clean_and_lossy(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, dict]]:
    """A clean and a lossy lockstep flight of 3 s, flown side by side (lockstep: no matter)."""
    d = tmp_path_factory.mktemp("impaired")
    runs = {"clean": (), "lossy": ("--impair", LOSSY)}
    procs = {name: _fly(d / name, "--duration", "3", *extra) for name, extra in runs.items()}
    out = {}
    for name, proc in procs.items():
        stdout, stderr = proc.communicate(timeout=300)
        assert proc.returncode == 0, (name, stderr)
        out[name] = (d / name, json.loads(stdout))
    return out


def test_lossy_lockstep_flies_exactly_the_clean_trajectory(clean_and_lossy) -> None:
    """Lost and corrupted packets are resent; the dynamics only advance on the right command."""
    (clean_dir, clean), (lossy_dir, lossy) = clean_and_lossy["clean"], clean_and_lossy["lossy"]
    truth = {
        name: read_log(d / "run.mcap").topics["/sitl/ground_truth"].messages
        for name, d in (("clean", clean_dir), ("lossy", lossy_dir))
    }
    assert len(truth["lossy"]) == len(truth["clean"]) == 751
    for a, b in zip(truth["clean"], truth["lossy"], strict=True):
        for key in ("t_s", "p_w_m", "v_w_m_s", "q_wb", "omega_b_rad_s"):
            assert tuple(np.atleast_1d(a[key])) == tuple(np.atleast_1d(b[key])), key  # bit for bit
    assert lossy["position_error_m"]["final"] == clean["position_error_m"]["final"]
    lossy_resends = lossy["link_events"].get("resend", 0)
    assert lossy_resends > 10
    # A clean run resends only when a turn stalls past the 20 ms resend timeout (a loaded
    # machine): far fewer than the losses cause.
    assert clean["link_events"].get("resend", 0) < lossy_resends / 2


def test_lossy_run_reports_what_the_impairment_did(clean_and_lossy) -> None:
    lossy_dir, _ = clean_and_lossy["lossy"]
    vehicle = _report(lossy_dir, "sitl", "vehicle")
    controller = _report(lossy_dir, "ctl", "controller")
    for report in (vehicle, controller):
        c = report["link_impairment"]
        assert 0.05 < c["dropped"] / c["offered"] < 0.15
        assert c["corrupted"] > 0
        assert c["duplicated"] == c["delayed"] == c["reordered"] == 0
    assert vehicle["finished"] and vehicle["resends"] > 10
    assert vehicle["bad_frames"] > 0  # the controller's corrupted commands, caught by the CRC
    assert controller["duplicate_states"] > 0  # resent states answered again
    # an impaired link takes the Python path, the clean one the compiled turns: the same flight
    assert vehicle["compiled_turns"] == controller["compiled_turns"] == 0
    clean_dir, _ = clean_and_lossy["clean"]
    assert _report(clean_dir, "sitl", "vehicle")["link_impairment"] is None
    clean_vehicle = _report(clean_dir, "sitl", "vehicle")
    clean_controller = _report(clean_dir, "ctl", "controller")
    assert clean_vehicle["compiled_turns"] >= clean_vehicle["steps"] - 2
    assert clean_controller["compiled_turns"] >= clean_controller["steps"] - 2


def test_realtime_pair_converges_over_a_lossy_jittery_link(tmp_path: Path) -> None:
    proc = run_hytrack(
        "fly", "--realtime", "--duration", "8", "--impair", "loss=0.2,jitter=5ms,seed=1",
        "--base-port", str(free_base_port()), "--gcs-out-port", str(free_base_port()),
        "--run-dir", str(tmp_path / "rt"), "--json", "--quiet", cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["position_error_m"]["final"] < 0.2
    c = _report(tmp_path / "rt", "sitl", "vehicle")["link_impairment"]
    assert 0.15 < c["dropped"] / c["offered"] < 0.25 and c["delayed"] > 0


def test_realtime_pair_predicts_through_an_11_ms_round_trip(tmp_path: Path) -> None:
    """5 ms each way with 1 ms jitter: the controller estimates the latency from TIMESYNC and
    predicts through it. The plain law cycles at about 10 rad/s and 0.3 m on this link
    (``benchmarks/bench_rates.py``, 10 ms); compensated, the paper's convergence holds.
    Measured over 20-30 s of a 30 s run: ``|p - pd|`` <= 0.2 mm, ``|w - w0|`` <= 0.022 rad/s;
    here a 20 s run is held to the issue's bar for 20-30 s, over its last 5 s."""
    proc = run_hytrack(
        "fly", "--realtime", "--duration", "20", "--impair", "delay=5ms,jitter=1ms,seed=1",
        "--base-port", str(free_base_port()), "--gcs-out-port", str(free_base_port()),
        "--run-dir", str(tmp_path / "rt"), "--json", "--quiet", cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["position_error_m"]["late_max"] < 0.01, s["position_error_m"]
    assert s["omega_error_rad_s"]["late_max"] < 0.2, s["omega_error_rad_s"]
    comp = s["compensation"]
    assert comp["mode"] == "predictive" and comp["full_horizon_share"] > 0.99
    measured = s["timing"]["latency_ms"]["p50"]  # the vehicle's own measurement
    assert abs(comp["latency_estimate_ms"]["p50"] - measured) < 2.0, (comp, measured)
    assert 8.0 < measured < 14.0
    assert _report(tmp_path / "rt", "sitl", "vehicle")["timesync_answers"] > 100
    controller = _report(tmp_path / "rt", "ctl", "controller")
    assert controller["timesync_answers"] > 100 and controller["timesync_refused"] == 0
    assert 0.008 < controller["round_trip_s"] < 0.014


def test_bad_spec_fails_before_anything_starts(tmp_path: Path) -> None:
    proc = run_hytrack("fly", "--impair", "loss=2", "--run-dir", str(tmp_path / "r"), cwd=tmp_path)
    assert proc.returncode == 2
    assert "--impair: loss must be a probability in [0, 1]" in proc.stderr
    assert not (tmp_path / "r").exists()


def test_fly_gives_each_child_the_spec_with_its_own_seed(tmp_path: Path) -> None:
    imp = parse_impairment(LOSSY)
    options = FlyOptions(ports=PairPorts(), impairment=imp)
    specs = {}
    for command in ("sitl", "ctl"):
        argv = _child(command, tmp_path / "c.toml", options, tmp_path / "x.mcap")
        specs[command] = parse_impairment(argv[argv.index("--impair") + 1])
    assert specs["sitl"].seed != specs["ctl"].seed
    assert specs["sitl"] == imp.with_derived_seed("sitl")
    assert specs["ctl"] == imp.with_derived_seed("ctl")
    assert "--impair" not in _child("sitl", tmp_path / "c.toml", FlyOptions(PairPorts()), tmp_path)


def test_delayed_datagrams_leave_on_time_from_an_active_loop() -> None:
    """wait_readable wakes up for the next due datagram: it leaves within ~0.1 ms of due."""
    delay_s = 0.002
    sender = UdpEndpoint(impairment=Impairment(delay_s=delay_s, seed=1))
    receiver = UdpEndpoint()
    late, received = [], 0
    try:
        for i in range(200):
            t0 = time.perf_counter()
            before = sender.sent
            sender.send(b"%d" % i, receiver.address)
            assert sender.sent == before  # held
            deadline = t0 + 1.0
            while sender.sent == before and time.perf_counter() < deadline:
                wait_readable([sender], 0.02)  # a loop waiting on its own socket, as the pair's do
            late.append(time.perf_counter() - t0 - delay_s)
            if wait_readable([receiver], 0.05):
                received += sum(1 for _ in receiver.receive())
    finally:
        sender.close()
        receiver.close()
    assert received == 200
    assert min(late) >= 0.0
    assert float(np.median(late)) < 1e-4, sorted(late)[::20]
