"""Loopback UDP endpoints for the process shells (non-blocking, bounded reads)."""

from __future__ import annotations

import select
import socket
import time
from collections.abc import Iterator

from flightctl.errors import HytrackError

Address = tuple[str, int]

LOOPBACK = "127.0.0.1"
MAX_DATAGRAM = 65535


class LinkError(HytrackError):
    """A socket could not be set up (a port in use, an address not on this machine)."""


class UdpEndpoint:
    """A bound, non-blocking UDP socket.

    Binds to loopback unless told otherwise; ``port = 0`` picks a free port (``address``
    tells which).
    """

    def __init__(self, host: str = LOOPBACK, port: int = 0) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            raise LinkError(f"cannot bind UDP {host}:{port}: {exc.strerror}") from None
        self.sock.setblocking(False)
        self.sent = 0
        self.received = 0
        self.send_errors = 0

    @property
    def address(self) -> Address:
        host, port = self.sock.getsockname()[:2]
        return (host, port)

    def fileno(self) -> int:
        return self.sock.fileno()

    def send(self, data: bytes, to: Address) -> bool:
        """Send one datagram; a refused or full socket is counted, never raised."""
        try:
            self.sock.sendto(data, to)
        except (BlockingIOError, ConnectionRefusedError, OSError):
            self.send_errors += 1
            return False
        self.sent += 1
        return True

    def receive(self, limit: int = 256) -> Iterator[tuple[bytes, Address]]:
        """Every datagram waiting now (at most ``limit``), without blocking."""
        for _ in range(limit):
            try:
                data, sender = self.sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionRefusedError:
                continue  # an ICMP error from an earlier send to a closed port
            self.received += 1
            yield data, sender[:2]

    def close(self) -> None:
        self.sock.close()


def free_port(host: str = LOOPBACK) -> int:
    """A UDP port that is free now (for tests and for a second pair)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def wait_readable(endpoints: list[UdpEndpoint], timeout_s: float, spin_s: float = 0.0) -> list:
    """The endpoints with data within ``timeout_s``; polls without sleeping for ``spin_s`` first.

    A lockstep pair hands the turn back and forth every few tens of microseconds; a process
    that sleeps in ``select`` between turns wakes on a cold, slowed-down core. Spinning for a
    short while keeps the turn-around short and costs only the time the peer takes anyway.
    """
    if spin_s > 0.0:
        end = time.perf_counter() + min(spin_s, timeout_s)
        while True:
            ready, _, _ = select.select(endpoints, [], [], 0.0)
            if ready:
                return ready
            now = time.perf_counter()
            if now >= end:
                timeout_s -= spin_s
                break
    ready, _, _ = select.select(endpoints, [], [], max(0.0, timeout_s))
    return ready
