"""Everything binds loopback unless told otherwise (the running pair: test_fuzz_pair.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from flightctl.app import Controller, ControllerOptions
from ground.monitor import DEFAULT_CONNECT, DEFAULT_CONTROLLER
from hytrack.fly import GroundLink
from link.pair import PairPorts
from link.udp import LOOPBACK, LinkError, UdpEndpoint, free_base_port
from runtime.config import load
from sitl.app import Vehicle, VehicleOptions


def test_defaults_are_loopback() -> None:
    assert LOOPBACK == "127.0.0.1"
    assert PairPorts().host == PairPorts.from_base(20000).host == LOOPBACK
    assert DEFAULT_CONNECT == "udpin:127.0.0.1:14550"
    assert DEFAULT_CONTROLLER.startswith("127.0.0.1:")
    endpoint = UdpEndpoint()
    try:
        assert endpoint.address[0] == LOOPBACK
    finally:
        endpoint.close()


def test_the_processes_and_the_launcher_bind_loopback() -> None:
    config = load(None, scenario="paper", duration_s=1.0)
    ports = PairPorts.from_base(free_base_port())
    controller = Controller(config, ControllerOptions(ports=ports))
    vehicle = Vehicle(config, VehicleOptions(ports=ports))
    ground = GroundLink(ports)
    try:
        bound = [controller.link.address, controller.gcs.address, vehicle.endpoint.address]
        assert bound == [(LOOPBACK, ports.controller), (LOOPBACK, ports.gcs),
                         (LOOPBACK, ports.vehicle)]  # fmt: skip
        assert ground.endpoint.address[0] == LOOPBACK
    finally:
        controller.link.close()
        controller.gcs.close()
        vehicle.endpoint.close()
        ground.close()


def test_the_launchers_own_port_is_never_one_the_pair_needs() -> None:
    """The launcher binds before its children: the OS must not hand it one of their ports.

    The OS picks ephemeral ports at random from a range of about 28 000; refusing 20 000 of
    them makes most first picks refused, so the retry is exercised on every run.
    """
    port_range = Path("/proc/sys/net/ipv4/ip_local_port_range").read_text()
    low, high = (int(v) for v in port_range.split())
    avoid = set(range(low, low + (high - low) * 5 // 7))
    endpoints = [UdpEndpoint.ephemeral(LOOPBACK, avoid=avoid) for _ in range(20)]
    try:
        assert all(e.address[1] not in avoid for e in endpoints)
    finally:
        for e in endpoints:
            e.close()


def test_a_launcher_refused_every_port_says_so() -> None:
    with pytest.raises(LinkError, match="picked 4 ports in a row"):
        UdpEndpoint.ephemeral(LOOPBACK, avoid=range(1, 65536), tries=4)
