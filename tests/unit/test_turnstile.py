"""Turnstile (epoll) waits and reads like wait_readable and UdpEndpoint.receive, on real
loopback UDP."""

from __future__ import annotations

import threading
import time

from link.impair import Impairment
from link.udp import AdaptiveSpin, ReadyWatch, Turnstile, UdpEndpoint, wait_readable


def test_turnstile_waits_and_receives_whole_batches() -> None:
    a, b, c = UdpEndpoint(), UdpEndpoint(), UdpEndpoint()
    try:
        gate = Turnstile(a)
        start = time.perf_counter()
        assert not gate.wait(0.01)
        assert not gate.wait(0.005, spin_s=0.002)
        assert time.perf_counter() - start >= 0.014  # it did wait
        assert gate.receive() == []
        for i in range(5):
            b.send(bytes([i]) * (i + 1), a.address)
        c.send(b"from c", a.address)
        assert gate.wait(1.0, spin_s=0.0003)
        deadline = time.monotonic() + 5.0
        got: list[tuple[bytes, tuple[str, int]]] = []
        while len(got) < 6 and time.monotonic() < deadline:
            if gate.wait(0.1):
                got += gate.receive(limit=4)
        assert [d for d, _ in got] == [bytes([i]) * (i + 1) for i in range(5)] + [b"from c"]
        assert [s for _, s in got] == [b.address] * 5 + [c.address]
        assert a.received == 6
        assert gate.receive() == [] and not gate.wait(0.0)
        b.send(b"x", a.address)
        assert gate.wait(1.0)
        assert gate.receive() == [(b"x", b.address)]
    finally:
        for e in (a, b, c):
            e.close()


def test_wait_readable_by_returns_at_its_deadline_or_at_data() -> None:
    """Never before the deadline without data; at once with data (real loopback UDP)."""
    from link.udp import wait_readable_by

    a, b = UdpEndpoint(), UdpEndpoint()
    try:
        for poll_s in (0.0, 0.004):
            deadline = time.perf_counter() + 0.01
            assert wait_readable_by([a], deadline, poll_s) == []
            late = time.perf_counter() - deadline
            assert 0.0 <= late < 0.05  # generous: a loaded machine may be late, never early
        b.send(b"x", a.address)
        start = time.perf_counter()
        assert wait_readable_by([a], start + 1.0, 0.004) == [a]
        assert time.perf_counter() - start < 0.5
    finally:
        a.close()
        b.close()


def test_ready_watch_tells_which_endpoints_have_data_as_wait_readable_does() -> None:
    a, b, sender = UdpEndpoint(), UdpEndpoint(), UdpEndpoint()
    try:
        watch = ReadyWatch([a, b])
        start = time.perf_counter()
        assert watch.wait(0.005, spin_s=0.002) == []
        assert time.perf_counter() - start >= 0.005  # it did wait
        sender.send(b"to b", b.address)
        assert watch.wait(1.0, spin_s=0.0003) == [b] == wait_readable([a, b], 1.0)
        sender.send(b"to a", a.address)
        time.sleep(0.01)
        assert sorted(map(id, watch.wait(1.0))) == sorted(map(id, (a, b)))
        assert list(b.receive()) == [(b"to b", sender.address)]
        assert watch.wait(0.0) == [a]
        watch.close()
        impaired = UdpEndpoint(impairment=Impairment(loss=0.0, delay_s=0.001))
        assert ReadyWatch([a, impaired]).wait(0.0) == [a]  # wait_readable itself
        impaired.close()
    finally:
        for e in (a, b, sender):
            e.close()


def test_adaptive_spin_gives_up_polling_that_does_not_catch_the_answers() -> None:
    spin = AdaptiveSpin(0.0003)
    for _ in range(10 * AdaptiveSpin.WINDOW):  # answers caught while polling: it keeps polling
        assert spin.next_spin_s() == 0.0003
        spin.turn(True)
    assert spin.pauses == 0
    for k in range(AdaptiveSpin.WINDOW):  # two in three answered only after the poll
        assert spin.next_spin_s() == 0.0003
        spin.turn(k % 3 == 0)
    assert spin.pauses == 1
    assert [spin.next_spin_s() for _ in range(AdaptiveSpin.PAUSE)] == [0.0] * AdaptiveSpin.PAUSE
    assert spin.next_spin_s() == 0.0003  # then polling is tried again
    for _ in range(AdaptiveSpin.WINDOW):  # and fails again: twice the pause
        spin.turn(False)
        spin.next_spin_s()
    waits = [spin.next_spin_s() for _ in range(2 * AdaptiveSpin.PAUSE + 1)]
    assert waits.count(0.0) == 2 * AdaptiveSpin.PAUSE - 1 and waits[-1] == 0.0003
    for _ in range(AdaptiveSpin.WINDOW):  # a trial that catches them: polling, pause reset
        spin.turn(True)
    assert spin.pauses == 2 and spin._pause == AdaptiveSpin.PAUSE


def test_an_adaptive_wait_counts_only_turns_that_were_answered() -> None:
    a, b = UdpEndpoint(), UdpEndpoint()
    try:
        spin = AdaptiveSpin(0.0005)
        watch = ReadyWatch([a])
        for _ in range(AdaptiveSpin.WINDOW):
            assert watch.wait(0.001, spin) == []  # nothing came: no turn, no verdict
        assert spin.pauses == 0 and spin._turns == 0
        for _ in range(AdaptiveSpin.WINDOW):
            b.send(b"x", a.address)
            time.sleep(0.002)  # already there: caught at the first poll
            assert watch.wait(1.0, spin) == [a]
            list(a.receive())
        assert spin.pauses == 0 and spin._turns == 0 and spin._caught == 0  # a whole window
    finally:
        a.close()
        b.close()


def test_receive_into_reads_what_comes_while_polling_or_after_sleeping() -> None:
    a, b = UdpEndpoint(), UdpEndpoint()
    try:
        gate, buffer = Turnstile(a), bytearray(65536)
        start = time.perf_counter()
        assert gate.receive_into(buffer, 0.01, 0.003) is None  # polled 3 ms, slept the rest
        assert time.perf_counter() - start >= 0.01
        spin = AdaptiveSpin(0.05)
        b.send(b"polled", a.address)
        n = gate.receive_into(buffer, 1.0, spin)
        assert n is not None and bytes(buffer[:n]) == b"polled"
        assert (spin._turns, spin._caught) == (1, 1)  # caught while polling
        b.send(b"x" * 3000, a.address)  # read whole, however long
        time.sleep(0.01)
        n = gate.receive_into(buffer, 1.0, 0.0)
        assert n == 3000 and a.received == 2
        # after a poll that found nothing, the wait's datagram is read: not caught polling
        spin = AdaptiveSpin(0.001)
        sender = threading.Timer(0.05, lambda: b.send(b"late", a.address))
        sender.start()
        n = gate.receive_into(buffer, 1.0, spin)
        sender.join()
        assert n is not None and bytes(buffer[:n]) == b"late"
        assert (spin._turns, spin._caught) == (1, 0)
    finally:
        a.close()
        b.close()


def test_receive_first_reads_its_endpoint_and_tells_the_others() -> None:
    link, gcs, peer = UdpEndpoint(), UdpEndpoint(), UdpEndpoint()
    try:
        watch, buffer = ReadyWatch([link, gcs]), bytearray(2048)
        peer.send(b"command", gcs.address)
        time.sleep(0.01)
        n, ready = watch.receive_first(link, buffer, 0.02, 0.001)
        assert n is None and ready == [gcs]  # nothing for the link; the other is told
        peer.send(b"state", link.address)
        n, ready = watch.receive_first(link, buffer, 1.0, 0.01)
        assert n is not None and bytes(buffer[:n]) == b"state" and link.received == 1
        assert watch.receive_first(link, buffer, 0.0, 0.0)[0] is None
        watch.close()
    finally:
        for e in (link, gcs, peer):
            e.close()
