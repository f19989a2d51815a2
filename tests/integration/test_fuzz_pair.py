"""A lockstep flight of the paper scenario under a flood of bad datagrams, on real loopback UDP.

While ``hytrack fly`` flies 300 s of Section V, this test fires more than 100,000 seeded bad
datagrams (``fuzzframes``) at the vehicle's port, the controller's vehicle-link port and its
ground-station port, from the moment the flight starts (simulated time read from the
controller's telemetry) as fast as the processes read them. Then:

* both processes survive, the flight finishes and is the clean one bit for bit (its final
  ``|p - pd|`` equals the in-process flight through the wire's float32);
* every counter of both processes is what decoding the same datagrams here gives, up to
  what the kernel dropped on each socket (``/proc/net/udp``; the sender holds back while a
  port's receive queue is long, so that is little), and each kind sent is counted;
* the counters reach the ground station (SYS_STATUS ``errors_comm``, a STATUSTEXT) and the
  MCAP log as a few rate-limited ``/link`` events, the last equal to the final counters;
* every UDP socket of the three processes is bound to 127.0.0.1.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import time
from collections import Counter
from pathlib import Path

import fuzzframes
import procnet
import pytest
from conftest import ROOT, free_base_port, hytrack_command

from link.codec import Codec
from link.udp import UdpEndpoint, free_port, wait_readable
from logs.reader import read_log
from runtime.config import load
from runtime.sim import simulate

DURATION_S = 300.0
POOL = {"ctl": 2500, "sitl": 2500, "gcs": 1000}
"""Distinct datagrams per port; each pool is sent ``CYCLES[port]`` times."""
CYCLES = {"ctl": 20, "sitl": 20, "gcs": 5}
SEED = 20261214
BURST = 100
RX_QUEUE_MAX_BYTES = 48 * 1024
"""Flow control: a port gets the next burst only when less than this is waiting on it (a
receive buffer of 208 KiB holds about 200 small datagrams; beyond it the kernel drops)."""


class Telemetry:
    """The test as a listener on the controller's ground-station output port."""

    def __init__(self) -> None:
        self.endpoint = UdpEndpoint(port=free_port())
        self.codec = Codec(255, 190)
        self.t_s = 0.0
        self.errors_comm = 0
        self.statustexts: list[str] = []

    def poll(self, timeout_s: float) -> None:
        if not wait_readable([self.endpoint], timeout_s):
            return
        for data, _ in self.endpoint.receive():
            for msg in self.codec.parse(data):
                kind = msg.get_type()
                if kind == "NAMED_VALUE_FLOAT" and msg.name == "t":
                    self.t_s = max(self.t_s, float(msg.value))
                elif kind == "SYS_STATUS":
                    self.errors_comm = max(self.errors_comm, int(msg.errors_comm))
                elif kind == "STATUSTEXT":
                    self.statustexts.append(msg.text)


def _report(run_dir: Path, name: str, who: str) -> dict:
    text = (run_dir / f"{name}.out").read_text()
    m = re.search(rf"^{who} report (\{{.*\}})$", text, re.MULTILINE)
    assert m is not None, text
    return json.loads(m.group(1))


def _socket(port: int) -> procnet.UdpSocket | None:
    return next((s for s in procnet.udp_sockets() if s.local_port == port), None)


@pytest.fixture(scope="module")
def flood(tmp_path_factory: pytest.TempPathFactory) -> dict:
    pools = {t: fuzzframes.datagrams(t, n, SEED) for t, n in POOL.items()}
    expected = {}
    for target, pool in pools.items():
        counts, accepted = fuzzframes.replay(target, pool)
        assert accepted == 0  # nothing in the pools is acceptable
        expected[target] = Counter({k: v * CYCLES[target] for k, v in counts.items()})
    base = free_base_port()
    ports = {"sitl": base, "ctl": base + 1, "gcs": base + 2}
    telemetry = Telemetry()
    run_dir = tmp_path_factory.mktemp("fuzz") / "run"
    cmd = hytrack_command(
        "fly", "--duration", str(DURATION_S), "--base-port", str(base),
        "--gcs-out-port", str(telemetry.endpoint.address[1]),
        "--run-dir", str(run_dir), "--json", "--quiet",
    )  # fmt: skip
    proc = subprocess.Popen(
        cmd,
        cwd=run_dir.parent,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    sender = UdpEndpoint()
    queues = {t: [d for _, d in pool] * CYCLES[t] for t, pool in pools.items()}
    total = sum(map(len, queues.values()))
    sent = dict.fromkeys(queues, 0)
    bound: dict[str, list[procnet.UdpSocket]] = {}
    drops: dict[str, int] = {}
    try:
        deadline = time.monotonic() + 120.0
        while telemetry.t_s <= 0.0:  # armed and flying
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr
            telemetry.poll(0.05)
        for pid in [proc.pid, *procnet.children(proc.pid)]:
            name = procnet.pair_name(pid) or "?"
            bound[name] = procnet.process_udp_sockets(pid)
        while sum(sent.values()) < total:
            assert proc.poll() is None, "the pair ended during the flood"
            waiting = {s.local_port: s.rx_queue_bytes for s in procnet.udp_sockets()}
            for t, queue in queues.items():
                upto = min(len(queue), sent[t] + BURST)
                if waiting.get(ports[t], 0) >= RX_QUEUE_MAX_BYTES:
                    continue
                for data in queue[sent[t] : upto]:
                    sender.send(data, ("127.0.0.1", ports[t]))
                sent[t] = max(sent[t], upto)
            telemetry.poll(0.0005)
        assert sender.send_errors == 0 and sender.sent == total
        flood_end_t = telemetry.t_s
        # Wait until both processes have read everything, then read what the kernel dropped.
        while True:
            sockets = {t: _socket(p) for t, p in ports.items()}
            assert all(sockets.values()) and proc.poll() is None, "the pair ended too early"
            if all(s.rx_queue_bytes == 0 for s in sockets.values()):  # type: ignore[union-attr]
                drops = {t: s.drops for t, s in sockets.items()}  # type: ignore[union-attr]
                break
            telemetry.poll(0.01)
        while proc.poll() is None:
            telemetry.poll(0.05)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        sender.close()
        if proc.poll() is None:
            proc.kill()
        telemetry.endpoint.close()
    assert proc.returncode == 0, stderr
    return {
        "summary": json.loads(stdout),
        "run_dir": run_dir,
        "expected": expected,
        "pools": pools,
        "drops": drops,
        "sent": total,
        "flood_end_t": flood_end_t,
        "telemetry": telemetry,
        "bound": bound,
        "ports": ports,
    }


def test_the_flood_falls_inside_the_flight(flood) -> None:
    assert flood["sent"] >= 100_000
    assert 0.0 < flood["flood_end_t"] < DURATION_S


def test_the_flight_is_the_clean_one(flood) -> None:
    """No bad datagram changed anything: the final error is the in-process one, bit for bit."""
    config = load(None, scenario="paper", duration_s=DURATION_S)
    clean = simulate(config, quantize_wire=True).final_diagnostics
    assert clean is not None
    final = flood["summary"]["position_error_m"]["final"]
    assert final == clean.position_error_m
    assert final < 0.01


def test_counters_match_what_was_sent(flood) -> None:
    run_dir, expected, drops = flood["run_dir"], flood["expected"], flood["drops"]
    controller = _report(run_dir, "ctl", "controller")
    vehicle = _report(run_dir, "sitl", "vehicle")
    for target, counted in (
        ("ctl", controller["rejections"]),
        ("sitl", vehicle["rejections"]),
        ("gcs", controller["gcs_rejections"]),
    ):
        want = expected[target]
        lost = drops[target]
        assert lost < 0.1 * POOL[target] * CYCLES[target], (target, lost)
        for reason, n in want.items():
            # A dropped datagram holds at most a handful of bad frames (random bytes).
            assert n - 8 * lost <= counted[reason] <= n, (target, reason, counted, want, lost)
            if n:
                assert counted[reason] > 0, (target, reason)
        assert set(counted) >= set(want)
        assert all(counted[r] == 0 for r in counted if r not in want), (target, counted)
    kinds = {t: Counter(k for k, _ in pool) for t, pool in flood["pools"].items()}
    assert set(kinds["ctl"]) == {
        "random", "truncated", "bad_crc", "unknown_id", "wrong_source",
        "nonfinite", "out_of_range", "quaternion", "bad_field",
    }  # fmt: skip
    assert controller["rejected_states"] == sum(
        controller["rejections"][r]
        for r in ("nonfinite", "out_of_range", "quaternion", "bad_field")
    )
    assert vehicle["rejected_commands"] == sum(
        vehicle["rejections"][r] for r in ("nonfinite", "out_of_range")
    )
    assert controller["nonfinite_commands"] == 0
    assert vehicle["finished"] and not vehicle["gave_up"]


def test_ground_station_sees_the_counters(flood) -> None:
    telemetry = flood["telemetry"]
    assert telemetry.errors_comm > 1000
    assert any(text.startswith("vehicle link rejected") for text in telemetry.statustexts)


def test_log_is_readable_and_rejections_are_rate_limited(flood) -> None:
    log = read_log(flood["run_dir"] / "run.mcap")
    assert not log.truncated
    events = log.topics["/link"].messages
    names = Counter((e["source"], e["event"]) for e in events)
    n_rejection_events = sum(n for (_, ev), n in names.items() if "rejections" in ev)
    assert 3 <= n_rejection_events < 200, names  # > 100,000 bad datagrams, a few events
    controller = _report(flood["run_dir"], "ctl", "controller")
    vehicle = _report(flood["run_dir"], "sitl", "vehicle")
    for source, event, final in (
        ("controller", "rejections", controller["rejections"]),
        ("controller", "gcs_rejections", controller["gcs_rejections"]),
        ("vehicle", "rejections", vehicle["rejections"]),
    ):
        last = [e for e in events if e["source"] == source and e["event"] == event][-1]
        detail = json.loads(last["detail"])
        assert {k: v for k, v in detail.items() if k != "last"} == final
        if event == "rejections":
            assert detail["last"]  # the last refused value's reason
    assert flood["summary"]["messages"]["/vehicle/state"] == int(DURATION_S * 250) + 1


def test_every_socket_of_the_pair_binds_loopback(flood) -> None:
    bound = dict(flood["bound"])
    assert bound.pop("runlog") == []  # the run's log writer holds no socket of the launcher's
    assert set(bound) == {"fly", "ctl", "sitl"}
    for name, sockets in bound.items():
        assert sockets, name
        assert {s.local_host for s in sockets} == {"127.0.0.1"}, (name, sockets)
    ports = flood["ports"]
    assert {s.local_port for s in bound["ctl"]} == {ports["ctl"], ports["gcs"]}
    assert {s.local_port for s in bound["sitl"]} == {ports["sitl"]}
    assert not set(ports.values()) & procnet.udp6_ports()
