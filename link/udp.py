"""Loopback UDP endpoints for the process shells (non-blocking, bounded reads).

An endpoint built with an :class:`~link.impair.Impairment` sends through a seeded
:class:`~link.impair.ImpairedSender`: held datagrams go out from inside ``send``,
``receive`` and :func:`wait_readable` (which wakes up when the next one is due), so a process
loop needs no extra call to release them.
"""

from __future__ import annotations

import select
import socket
import time
from collections.abc import Callable, Collection, Iterator
from functools import partial
from typing import Any

from base.errors import HytrackError
from link.impair import ImpairedSender, Impairment, ImpairmentCounters

Address = tuple[str, int]

LOOPBACK = "127.0.0.1"
MAX_DATAGRAM = 65535
DUE_SPIN_S = 0.0006
"""wait_readable polls, rather than sleeps, this long before a held datagram is due [s]."""


class LinkError(HytrackError):
    """A socket could not be set up (a port in use, an address not on this machine)."""


class UdpEndpoint:
    """A bound, non-blocking UDP socket.

    Binds to loopback unless told otherwise; ``port = 0`` picks a free port (``address``
    tells which). With ``impairment`` (and unless it is clean), every datagram sent goes
    through a seeded :class:`~link.impair.ImpairedSender`; ``sent`` then counts the
    datagrams that reached the socket, ``impairment_counters`` what was done to them.
    """

    def __init__(
        self, host: str = LOOPBACK, port: int = 0, impairment: Impairment | None = None
    ) -> None:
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
        self.impaired: ImpairedSender | None = None
        if impairment is not None and not impairment.is_clean:
            self.impaired = ImpairedSender(impairment, self._sendto)

    @classmethod
    def ephemeral(cls, host: str, avoid: Collection[int], tries: int = 64) -> UdpEndpoint:
        """An endpoint on a port the OS picks, never one of ``avoid``.

        A launcher that binds its own socket before its children bind theirs must not take
        one of their ports: the OS hands out any free port, and a port that was checked free
        for a child is free until the child binds it. Each refused pick stays bound until
        one is accepted, so the OS cannot propose it again. Raises :class:`LinkError` after
        ``tries`` refused picks.
        """
        refused: list[UdpEndpoint] = []
        try:
            for _ in range(tries):
                endpoint = cls(host, 0)
                if endpoint.address[1] not in avoid:
                    return endpoint
                refused.append(endpoint)
        finally:
            for endpoint in refused:
                endpoint.close()
        raise LinkError(f"the OS picked {tries} ports in a row that this run needs elsewhere")

    @property
    def address(self) -> Address:
        host, port = self.sock.getsockname()[:2]
        return (host, port)

    def fileno(self) -> int:
        return self.sock.fileno()

    @property
    def impairment_counters(self) -> ImpairmentCounters | None:
        return None if self.impaired is None else self.impaired.counters

    def next_due(self) -> float | None:
        """When the next held datagram is due (``time.perf_counter``), None if none is."""
        return None if self.impaired is None else self.impaired.next_due()

    def pump(self) -> None:
        """Send the held datagrams that are due now (a no-op without impairment)."""
        if self.impaired is not None:
            self.impaired.pump(time.perf_counter())

    def send(self, data: bytes, to: Address) -> bool:
        """Send one datagram; a refused or full socket is counted, never raised.

        Through an impairment, True means accepted (it may still be dropped or held).
        """
        if self.impaired is not None:
            self.impaired.send(data, to, time.perf_counter())
            return True
        return self._sendto(data, to)

    def _sendto(self, data: bytes, to: Address) -> bool:
        try:
            self.sock.sendto(data, to)
        except (BlockingIOError, ConnectionRefusedError, OSError):
            self.send_errors += 1
            return False
        self.sent += 1
        return True

    def receive(
        self, limit: int = 256, more: Callable[[], object] | None = None
    ) -> Iterator[tuple[bytes, Address]]:
        """Every datagram waiting now (at most ``limit``), without blocking.

        ``more``, when given, tells after each datagram whether another one waits (an epoll's
        ``poll(0.0)``, :class:`Turnstile`): the batch then ends without the error of an empty
        read."""
        if self.impaired is not None:
            self.impaired.pump(time.perf_counter())
        for _ in range(limit):
            try:
                data, sender = self.sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionRefusedError:
                continue  # an ICMP error from an earlier send to a closed port
            self.received += 1
            yield data, sender[:2]
            if more is not None and not more():
                return  # the batch is read: no empty read (and its error) to tell

    def close(self) -> None:
        if self.impaired is not None:
            self.impaired.discard()
        self.sock.close()


def free_port(host: str = LOOPBACK) -> int:
    """A UDP port that is free now (for tests and for a second pair)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def free_base_port(
    candidates: Callable[[], int] | None = None, *, count: int = 3, tries: int = 200
) -> int:
    """A port whose next ``count - 1`` ports are free too (a pair binds base .. base + 2).

    ``candidates`` proposes bases (default: a free port the OS picks). Raises
    :class:`LinkError` when ``tries`` candidates all failed.
    """
    propose = candidates or free_port
    for _ in range(tries):
        base = propose()
        socks = []
        try:
            for port in range(base, base + count):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind((LOOPBACK, port))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise LinkError(f"no {count} free UDP ports in a row after {tries} tries")


def wait_readable(endpoints: list[UdpEndpoint], timeout_s: float, spin_s: Spin = 0.0) -> list:
    """The endpoints with data within ``timeout_s``; polls without sleeping for ``spin_s`` first.

    A lockstep pair hands the turn back and forth every few tens of microseconds; a process
    that sleeps in ``select`` between turns wakes on a cold, slowed-down core. Spinning for a
    short while keeps the turn-around short and costs only the time the peer takes anyway.

    An impaired endpoint holding datagrams shortens the wait to the next due time and the
    due ones go out before this returns (possibly with nothing readable).
    """
    dues = [d for d in (e.next_due() for e in endpoints) if d is not None]
    if not dues:
        return _wait(endpoints, timeout_s, spin_s)
    due = min(dues)
    if due - time.perf_counter() >= timeout_s:
        ready = _wait(endpoints, timeout_s, spin_s)
    else:
        # select oversleeps by 0.1-0.5 ms: sleep until DUE_SPIN_S before the due time, then poll.
        fixed = spin_s.spin_s if isinstance(spin_s, AdaptiveSpin) else spin_s
        ready = _by(lambda t, s: _wait(endpoints, t, s), due, DUE_SPIN_S, fixed)
    for e in endpoints:
        e.pump()
    return ready


def wait_readable_by(endpoints: list[UdpEndpoint], deadline: float, poll_s: float) -> list:
    """The endpoints with data before ``deadline`` (``time.perf_counter``), returning on time.

    ``select`` with a timeout oversleeps by 0.05-0.5 ms on these machines; a real-time loop
    that must act *at* ``deadline`` sleeps until ``poll_s`` before it and polls from there
    (``poll_s = 0``: plain sleep). Data ends the wait at once either way.
    """
    return _by(lambda t, _s: wait_readable(endpoints, t), deadline, poll_s)


def _by(
    wait: Callable[[float, float], list], deadline: float, poll_s: float, spin_s: float = 0.0
) -> list:
    """``wait(timeout_s, spin_s)`` until ``poll_s`` before ``deadline`` (``time.perf_counter``),
    then ``wait(0.0, 0.0)`` until ``deadline``: what became readable, empty at the deadline.
    The one way this module sleeps towards a time (a deadline, a held datagram's due time)."""
    left = deadline - time.perf_counter()
    if left > poll_s:
        ready = wait(left - poll_s, min(spin_s, left - poll_s))
        if ready:
            return ready
    while time.perf_counter() < deadline:
        ready = wait(0.0, 0.0)
        if ready:
            return ready
    return []


def _wait(endpoints: list[UdpEndpoint], timeout_s: float, spin_s: Spin) -> list:
    return _spin_then_block(lambda t: select.select(endpoints, [], [], t)[0], timeout_s, spin_s)


class AdaptiveSpin:
    """How long a lockstep loop polls for its peer's answer before sleeping, as long as
    polling pays.

    Polling keeps a lockstep turn-around short while each process of the pair has a CPU of its
    own. When it has not (another program holds one of two CPUs), the peer cannot compute its
    answer while this process polls, and every turn costs the whole poll on each side:
    ``benchmarks/bench_pair.py`` measured 620 us per round trip polling 0.3 ms against 22 us
    sleeping at once, with a third program on one of the two CPUs. So each turn answered is
    counted as caught while polling or only after it (a wait that times out with nothing is
    no turn): when fewer than half of :data:`WINDOW` turns were caught, the next
    :data:`PAUSE` waits sleep at once, then polling is tried again; each trial that fails in a
    row doubles the pause, up to :data:`LONGEST_PAUSE` waits (a trial costs a window of whole
    polls). Only the wall time of a turn depends on it, never what is computed.
    """

    WINDOW = 64
    PAUSE = 2048
    LONGEST_PAUSE = 64 * 2048

    def __init__(self, spin_s: float) -> None:
        self.spin_s = spin_s
        self.pauses = 0
        """How many times polling was given up."""
        self._turns = 0
        self._caught = 0
        self._paused = 0
        self._pause = self.PAUSE

    def next_spin_s(self) -> float:
        """The poll of the next wait [s]."""
        if self._paused:
            self._paused -= 1
            return 0.0
        return self.spin_s

    def turn(self, caught: bool) -> None:
        """A wait (polled for :meth:`next_spin_s` > 0) ended with data: ``caught`` while
        polling."""
        self._turns += 1
        self._caught += caught
        if self._turns == self.WINDOW:
            if 2 * self._caught < self.WINDOW:
                self._paused = self._pause
                self._pause = min(2 * self._pause, self.LONGEST_PAUSE)
                self.pauses += 1
            else:
                self._pause = self.PAUSE
            self._turns = self._caught = 0


Spin = float | AdaptiveSpin
"""A wait's polling: a fixed time [s], or an :class:`AdaptiveSpin`."""


def _spin_then_block(poll: Callable[[float], list], timeout_s: float, spin: Spin) -> list:
    """``poll(0.0)`` without sleeping for the spin (at most ``timeout_s``), then ``poll`` for
    the rest of ``timeout_s``: what is ready. The one way this module waits for data."""
    adaptive = spin if isinstance(spin, AdaptiveSpin) else None
    spin_s = spin if adaptive is None else adaptive.next_spin_s()
    if spin_s > 0.0:
        end = time.perf_counter() + min(spin_s, timeout_s)
        while True:
            ready = poll(0.0)
            if ready:
                if adaptive is not None:
                    adaptive.turn(True)
                return ready
            if time.perf_counter() >= end:
                timeout_s -= spin_s
                break
        ready = poll(max(0.0, timeout_s))
        if ready and adaptive is not None:
            adaptive.turn(False)
        return ready
    return poll(max(0.0, timeout_s))


def _spin_then_receive(
    endpoint: UdpEndpoint,
    buffer: Any,
    timeout_s: float,
    spin: Spin,
    wait: Callable[[float], bool],
) -> int | None:
    """One datagram of ``endpoint`` into ``buffer`` within ``timeout_s``: its length, None if
    none came. For the poll (:func:`_spin_then_block`'s) the socket itself is read: a read
    that finds the datagram is the read, where a poll of ``epoll`` that finds it needs one
    more (about 0.9 us a turn on each side of the pair, measured); then ``wait(rest)`` tells
    whether one came and it is read. Counted in ``endpoint.received``."""
    adaptive = spin if isinstance(spin, AdaptiveSpin) else None
    spin_s = spin if adaptive is None else adaptive.next_spin_s()
    recv_into = endpoint.sock.recv_into
    if spin_s > 0.0:
        clock = time.perf_counter
        end = clock() + min(spin_s, timeout_s)
        while True:
            try:
                n = recv_into(buffer)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                if clock() >= end:
                    break
                continue
            if adaptive is not None:
                adaptive.turn(True)
            endpoint.received += 1
            return n
        timeout_s -= spin_s
    if not wait(max(0.0, timeout_s)):
        return None
    try:
        n = recv_into(buffer)
    except (BlockingIOError, InterruptedError, ConnectionRefusedError):
        return None  # nothing after all (or an ICMP error of an earlier send)
    if spin_s > 0.0 and adaptive is not None:
        adaptive.turn(False)
    endpoint.received += 1
    return n


class Turnstile:
    """:func:`wait_readable` and :meth:`UdpEndpoint.receive` for one endpoint, cheaper per call.

    A lockstep turn waits for one datagram and reads it, tens of thousands of times a second.
    ``select`` builds its descriptor set from the endpoint's ``fileno()`` each call, and the
    generator of :meth:`UdpEndpoint.receive` ends each batch on the error of an empty read: a
    few microseconds a turn. Here an ``epoll`` registered once tells both when the socket is
    readable and when a batch has been read; the results are the same. An impaired endpoint
    (or a system without ``epoll``) goes through :func:`wait_readable` and ``receive``.
    """

    def __init__(self, endpoint: UdpEndpoint) -> None:
        self.endpoint = endpoint
        self._epoll: select.epoll | None = None
        if endpoint.impaired is None and hasattr(select, "epoll"):
            self._epoll = select.epoll()
            self._epoll.register(endpoint.fileno(), select.EPOLLIN)

    def wait(self, timeout_s: float, spin_s: Spin = 0.0) -> bool:
        """``bool(wait_readable([endpoint], timeout_s, spin_s))`` (epoll's timeout is whole
        milliseconds, rounded up)."""
        if self._epoll is None:
            return bool(wait_readable([self.endpoint], timeout_s, spin_s))
        return bool(_spin_then_block(self._epoll.poll, timeout_s, spin_s))

    def receive_into(self, buffer: Any, timeout_s: float, spin: Spin = 0.0) -> int | None:
        """One datagram into ``buffer`` within ``timeout_s`` [s], the socket itself polled for
        ``spin`` first (:func:`_spin_then_receive`): its length, None if none came. Only
        for an endpoint without impairment (its held datagrams are not read here)."""
        return _spin_then_receive(
            self.endpoint, buffer, timeout_s, spin, lambda rest: self.wait(rest)
        )

    def receive(self, limit: int = 256) -> list[tuple[bytes, Address]]:
        """``list(endpoint.receive(limit))``: every datagram waiting now, without blocking."""
        more = None if self._epoll is None else partial(self._epoll.poll, 0.0)
        return list(self.endpoint.receive(limit, more))


class ReadyWatch:
    """:func:`wait_readable` for a fixed set of endpoints, cheaper per call (the controller's
    lockstep loop polls its vehicle link and its ground-station socket tens of times a turn).

    ``select`` takes each endpoint's ``fileno()`` and builds its descriptor sets at every
    call; an ``epoll`` registered once answers the same question. With an impaired endpoint
    (held datagrams have due times) or without ``epoll`` it is :func:`wait_readable` itself.
    """

    def __init__(self, endpoints: list[UdpEndpoint]) -> None:
        self.endpoints = list(endpoints)
        self._epoll: select.epoll | None = None
        if hasattr(select, "epoll") and all(e.impaired is None for e in self.endpoints):
            self._epoll = select.epoll()
            for e in self.endpoints:
                self._epoll.register(e.fileno(), select.EPOLLIN)
            self._by_fd = {e.fileno(): e for e in self.endpoints}

    def wait(self, timeout_s: float, spin_s: Spin = 0.0) -> list[UdpEndpoint]:
        """The endpoints with data within ``timeout_s`` [s], after polling ``spin_s`` [s]
        (epoll's timeout is whole milliseconds, rounded up)."""
        if self._epoll is None:
            return wait_readable(self.endpoints, timeout_s, spin_s)
        events = _spin_then_block(self._epoll.poll, timeout_s, spin_s)
        by_fd = self._by_fd
        return [by_fd[fd] for fd, _ in events]

    def receive_first(
        self, endpoint: UdpEndpoint, buffer: Any, timeout_s: float, spin: Spin = 0.0
    ) -> tuple[int | None, list[UdpEndpoint]]:
        """A datagram of ``endpoint`` (one of the watched) into ``buffer`` within
        ``timeout_s`` [s]: ``(its length or None, the endpoints found ready)``. While polling
        only ``endpoint``'s socket is read (:func:`_spin_then_receive`); the others are told
        only when the poll found nothing and the wait did. No impaired endpoints."""
        ready: list[UdpEndpoint] = []

        def wait(rest: float) -> bool:
            ready.extend(self.wait(rest))
            return endpoint in ready

        return _spin_then_receive(endpoint, buffer, timeout_s, spin, wait), ready

    def close(self) -> None:
        if self._epoll is not None:
            self._epoll.close()
