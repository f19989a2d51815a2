"""link.impair: the --impair spec, and the seeded statistics of ImpairedSender."""

from __future__ import annotations

import pytest

from base.errors import ConfigError
from link.impair import (
    REORDER_MAX_HOLD_S,
    ImpairedSender,
    Impairment,
    parse_impairment,
)

TO = ("127.0.0.1", 9)


class Recorder:
    """A fake socket: every datagram handed to it, with the time of the pump that sent it."""

    def __init__(self) -> None:
        self.now = 0.0
        self.out: list[tuple[float, bytes]] = []

    def __call__(self, data: bytes, to: tuple[str, int]) -> None:
        assert to == TO
        self.out.append((self.now, data))


def sender(**kwargs: float | int) -> tuple[ImpairedSender, Recorder]:
    rec = Recorder()
    return ImpairedSender(Impairment(**kwargs), rec), rec  # type: ignore[arg-type]


def offer(s: ImpairedSender, rec: Recorder, n: int, dt_s: float = 0.0) -> None:
    """Send datagrams b"<i>" at times i * dt_s, then let everything out."""
    for i in range(n):
        rec.now = i * dt_s
        s.send(b"%d" % i, TO, rec.now)
    rec.now = n * dt_s + 10.0
    s.pump(rec.now)
    assert s.pending == 0


# --- the spec -------------------------------------------------------------------------------


def test_full_spec_parses_with_units() -> None:
    imp = parse_impairment(
        "loss=0.1,delay=5ms,jitter=2ms,dup=0.01,reorder=0.02,corrupt=0.01,seed=7"
    )
    assert imp == Impairment(
        loss=0.1, delay_s=0.005, jitter_s=0.002, duplicate=0.01, reorder=0.02, corrupt=0.01, seed=7
    )


@pytest.mark.parametrize(
    ("spec", "delay_s"),
    [("delay=250us", 250e-6), ("delay=0.01s", 0.01), ("delay=1.5ms", 1.5e-3), ("delay=0", 0.0),
     (" delay = 3ms ", 3e-3), ("delay=1e-3s", 1e-3)],
)  # fmt: skip
def test_time_units(spec: str, delay_s: float) -> None:
    assert parse_impairment(spec).delay_s == pytest.approx(delay_s, rel=1e-12)


def test_defaults_are_clean_and_seed_zero() -> None:
    imp = parse_impairment("seed=3")
    assert imp.is_clean and imp.seed == 3
    assert parse_impairment("loss=0").is_clean
    assert not parse_impairment("jitter=1us").is_clean


def test_spec_round_trips_exactly() -> None:
    imp = parse_impairment("loss=0.3,delay=7us,jitter=1.3ms,dup=0.5,reorder=1,corrupt=0.125,seed=9")
    assert parse_impairment(imp.to_spec()) == imp


@pytest.mark.parametrize(
    ("spec", "words"),
    [
        ("loss=1.5", ["loss", "[0, 1]"]),
        ("loss=-0.1", ["loss", "[0, 1]"]),
        ("loss=nan", ["loss", "[0, 1]"]),
        ("dup=x", ["dup", "[0, 1]"]),
        ("reorder=2", ["reorder", "[0, 1]"]),
        ("corrupt=1.01", ["corrupt", "[0, 1]"]),
        ("delay=5", ["delay", "unit"]),
        ("delay=5min", ["delay", "time"]),
        ("delay=-1ms", ["delay", "time"]),
        ("jitter=2s", ["jitter", "[0, 1 s]"]),
        ("seed=-1", ["seed", "integer"]),
        ("seed=1.5", ["seed", "integer"]),
        ("drop=0.1", ["drop", "loss, delay, jitter, dup, reorder, corrupt, seed"]),
        ("loss", ["loss", "value"]),
        ("loss=", ["loss", "value"]),
        ("loss=0.1,loss=0.2", ["loss", "twice"]),
        ("", ["empty"]),
    ],
)
def test_bad_specs_name_the_key_and_its_range(spec: str, words: list[str]) -> None:
    with pytest.raises(ConfigError) as info:
        parse_impairment(spec)
    assert info.value.parameter == "--impair"
    message = str(info.value)
    assert message.startswith("--impair: ")
    for word in words:
        assert word in message, message


def test_dataclass_checks_ranges_too() -> None:
    with pytest.raises(ConfigError, match="dup"):
        Impairment(duplicate=2.0)
    with pytest.raises(ConfigError, match="delay"):
        Impairment(delay_s=-1.0)


def test_derived_seeds_differ_per_role_and_repeat() -> None:
    imp = parse_impairment("loss=0.1,seed=1")
    a, b = imp.with_derived_seed("sitl"), imp.with_derived_seed("ctl")
    assert a.seed != b.seed
    assert a == imp.with_derived_seed("sitl")
    assert a.loss == b.loss == 0.1


# --- statistics (seeded, so these are exact repeatable draws, not flaky samples) ------------


@pytest.mark.parametrize("seed", [0, 1, 7])
def test_loss_drops_its_share(seed: int) -> None:
    s, rec = sender(loss=0.2, seed=seed)
    offer(s, rec, 5000)
    assert s.counters.dropped == 5000 - len(rec.out)
    assert abs(s.counters.dropped / 5000 - 0.2) < 0.03
    survivors = [int(d) for _, d in rec.out]
    assert survivors == sorted(survivors)  # loss alone keeps the order


def test_duplication_sends_identical_second_copies() -> None:
    s, rec = sender(duplicate=0.1, seed=2)
    offer(s, rec, 5000)
    c = s.counters
    assert len(rec.out) == 5000 + c.duplicated
    assert abs(c.duplicated / 5000 - 0.1) < 0.02
    payloads = [d for _, d in rec.out]
    assert sorted(set(payloads), key=int) == [b"%d" % i for i in range(5000)]
    doubled = sum(payloads[i] == payloads[i + 1] for i in range(len(payloads) - 1))
    assert doubled == c.duplicated  # the copy follows its original


def test_corruption_changes_one_to_three_bytes_keeping_the_length() -> None:
    rec = Recorder()
    s = ImpairedSender(Impairment(corrupt=1.0, seed=3), rec)
    original = bytes(range(40))
    for _ in range(500):
        s.send(original, TO, 0.0)
    assert s.counters.corrupted == 500 and len(rec.out) == 500
    for _, data in rec.out:
        assert len(data) == len(original)
        assert 1 <= sum(a != b for a, b in zip(data, original, strict=True)) <= 3


def test_corruption_rate() -> None:
    rec = Recorder()
    s = ImpairedSender(Impairment(corrupt=0.05, seed=4), rec)
    for _ in range(5000):
        s.send(b"0123456789", TO, 0.0)
    changed = sum(d != b"0123456789" for _, d in rec.out)
    assert changed == s.counters.corrupted
    assert abs(changed / 5000 - 0.05) < 0.01


def test_delay_with_jitter_holds_for_delay_plus_minus_jitter_and_releases_in_due_order() -> None:
    delay, jitter, step = 0.005, 0.002, 1e-5
    s, rec = sender(delay_s=delay, jitter_s=jitter, seed=5)
    sent_at: dict[bytes, float] = {}
    t = 0.0
    for i in range(1000):  # one datagram every 0.1 ms, pumped every 10 us
        rec.now = t = i * 1e-4
        s.send(b"%d" % i, TO, t)
        sent_at[b"%d" % i] = t
        for k in range(1, 10):
            rec.now = t + k * step
            s.pump(rec.now)
    while s.pending:
        t += step
        rec.now = t
        s.pump(t)
    assert len(rec.out) == 1000 and s.counters.delayed == 1000
    holds = [out_t - sent_at[d] for out_t, d in rec.out]
    assert min(holds) >= delay - jitter - 1e-12
    assert max(holds) <= delay + jitter + step + 1e-12
    assert min(holds) < delay - 0.9 * jitter and max(holds) > delay + 0.9 * jitter
    times = [out_t for out_t, _ in rec.out]
    assert times == sorted(times)  # released in due order ...
    order = [int(d) for _, d in rec.out]
    assert order != sorted(order)  # ... which jitter of 4 ms span reorders


def test_next_due_tells_when_to_wake() -> None:
    s, rec = sender(delay_s=0.003, seed=6)
    assert s.next_due() is None
    s.send(b"a", TO, 1.0)
    assert s.next_due() == pytest.approx(1.003)
    assert s.pump(1.0029) == 0 and rec.out == []
    rec.now = 1.003
    assert s.pump(1.003) == 1 and s.next_due() is None


def test_zero_delay_goes_out_at_once() -> None:
    s, rec = sender(loss=0.5, seed=1)
    s.send(b"x", TO, 0.0)
    s.send(b"y", TO, 0.0)
    assert s.pending == 0 and s.counters.delayed == 0
    assert len(rec.out) + s.counters.dropped == 2


def test_reorder_one_swaps_every_pair() -> None:
    s, rec = sender(reorder=1.0, seed=8)
    offer(s, rec, 6)
    assert [int(d) for _, d in rec.out] == [1, 0, 3, 2, 5, 4]
    assert s.counters.reordered == 3


def test_reorder_rate_swaps_neighbours() -> None:
    s, rec = sender(reorder=0.02, seed=9)
    offer(s, rec, 5000)
    order = [int(d) for _, d in rec.out]
    assert sorted(order) == list(range(5000))
    swaps = [i for i in range(4999) if order[i] > order[i + 1]]
    assert len(swaps) == s.counters.reordered
    assert abs(len(swaps) / 5000 - 0.02) < 0.008
    assert all(order[i] == order[i + 1] + 1 for i in swaps)  # neighbours, nothing further


def test_a_held_back_datagram_goes_out_anyway_when_no_other_comes() -> None:
    s, rec = sender(reorder=1.0, seed=10)
    s.send(b"lonely", TO, 0.0)
    assert rec.out == [] and s.next_due() == pytest.approx(REORDER_MAX_HOLD_S)
    rec.now = REORDER_MAX_HOLD_S
    s.pump(rec.now)
    assert rec.out == [(REORDER_MAX_HOLD_S, b"lonely")]


# --- determinism ----------------------------------------------------------------------------

ALL = dict(loss=0.1, delay_s=0.002, jitter_s=0.001, duplicate=0.05, reorder=0.05, corrupt=0.05)


def test_same_seed_same_decisions_and_another_seed_others() -> None:
    runs = []
    for seed in (11, 11, 12):
        s, rec = sender(**ALL, seed=seed)
        offer(s, rec, 2000, dt_s=1e-4)
        runs.append((rec.out, s.counters))
    assert runs[0] == runs[1]
    assert runs[0][0] != runs[2][0]


def test_decisions_for_the_nth_datagram_do_not_depend_on_the_others() -> None:
    """Each datagram draws the same numbers whatever befell the ones before it."""
    a, rec_a = sender(loss=0.3, seed=13)
    b, rec_b = sender(loss=0.3, duplicate=0.5, reorder=0.2, seed=13)
    offer(a, rec_a, 1000)
    offer(b, rec_b, 1000)
    assert {d for _, d in rec_a.out} == {d for _, d in rec_b.out}
