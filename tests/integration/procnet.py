"""Linux ``/proc`` views of UDP sockets for the integration tests: who binds what, what is
queued, what the kernel dropped."""

from __future__ import annotations

import os
import socket
import struct
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class UdpSocket:
    """One line of ``/proc/net/udp`` (IPv4)."""

    local_host: str
    local_port: int
    rx_queue_bytes: int
    inode: int
    drops: int
    """Datagrams the kernel dropped on this socket (a full receive buffer)."""


def udp_sockets() -> list[UdpSocket]:
    out = []
    lines = Path("/proc/net/udp").read_text().splitlines()[1:]
    for line in lines:
        f = line.split()
        host_hex, port_hex = f[1].split(":")
        host = socket.inet_ntoa(struct.pack("<I", int(host_hex, 16)))
        rx = int(f[4].split(":")[1], 16)
        out.append(UdpSocket(host, int(port_hex, 16), rx, int(f[9]), int(f[12])))
    return out


def udp6_ports() -> set[int]:
    """Ports bound by IPv6 UDP sockets (hytrack binds none)."""
    path = Path("/proc/net/udp6")
    if not path.exists():
        return set()
    return {int(line.split()[1].split(":")[1], 16) for line in path.read_text().splitlines()[1:]}


def socket_inodes(pid: int) -> set[int]:
    """Inodes of the sockets process ``pid`` holds open."""
    out = set()
    fd_dir = Path(f"/proc/{pid}/fd")
    for fd in fd_dir.iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            out.add(int(target[8:-1]))
    return out


def process_udp_sockets(pid: int) -> list[UdpSocket]:
    inodes = socket_inodes(pid)
    return [s for s in udp_sockets() if s.inode in inodes]


def children(pid: int) -> list[int]:
    try:
        return [int(x) for x in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except FileNotFoundError:
        return []


def pair_name(pid: int) -> str | None:
    """``fly``, ``ctl``, ``sitl`` or ``runlog`` for a process of a ``hytrack fly`` run: the
    pair's processes and the run's log writer are forked from the launcher and named
    ``hytrack-ctl`` / ``hytrack-sitl`` / ``hytrack-runlog`` in ``/proc/PID/comm`` (their command
    line is the launcher's); others by their command line."""
    try:
        comm = Path(f"/proc/{pid}/comm").read_text().strip()
    except OSError:
        return None
    if comm.startswith("hytrack-"):
        return comm.removeprefix("hytrack-")
    return next((a for a in cmdline(pid) if a in ("fly", "ctl", "sitl")), None)


def cmdline(pid: int) -> list[str]:
    try:
        raw = Path(f"/proc/{pid}/cmdline").read_bytes()
    except FileNotFoundError:
        return []
    return [a.decode(errors="replace") for a in raw.split(b"\0") if a]
