"""The controller's ground-station socket: garbage is counted, and a sender of it gets no
telemetry (real loopback sockets, driven in-process)."""

from __future__ import annotations

import time

from flightctl.app import Controller, ControllerOptions
from link import ids, messages
from link.codec import Codec
from link.pair import PairPorts
from link.udp import UdpEndpoint, free_base_port, wait_readable
from runtime.config import load


def _serve_until(controller: Controller, done, timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        wait_readable([controller.gcs], 0.01)
        controller._serve_gcs(time.monotonic())


def test_garbage_senders_are_counted_and_not_taken_as_ground_stations() -> None:
    ports = PairPorts.from_base(free_base_port())
    controller = Controller(
        load(None, scenario="paper", duration_s=1.0), ControllerOptions(ports=ports)
    )
    junk, station = UdpEndpoint(), UdpEndpoint()
    try:
        for i in range(50):
            junk.send(bytes([0x55, i]) * 10, (ports.host, ports.gcs))
        _serve_until(controller, lambda: controller.gcs_rejections.counts()["bad_frame"] >= 50)
        assert controller.gcs_rejections.counts()["bad_frame"] == 50
        assert junk.address not in controller.gcs_peers
        station.send(Codec(255, 190).pack(messages.gcs_heartbeat()), (ports.host, ports.gcs))
        _serve_until(controller, lambda: station.address in controller.gcs_peers)
        assert station.address in controller.gcs_peers
        assert controller.rejected_total() == 50  # SYS_STATUS errors_comm
        sys_status = controller._telemetry(ids.SYS_STATUS_ID, time.monotonic())
        assert sys_status.errors_comm == 50
    finally:
        for endpoint in (junk, station, controller.link, controller.gcs):
            endpoint.close()
