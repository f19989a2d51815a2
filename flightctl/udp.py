"""Loopback UDP endpoints for the process shells (non-blocking, bounded reads)."""

from __future__ import annotations

import socket
from collections.abc import Iterator

Address = tuple[str, int]

LOOPBACK = "127.0.0.1"
MAX_DATAGRAM = 65535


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
            raise OSError(f"cannot bind UDP {host}:{port}: {exc.strerror}") from None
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
