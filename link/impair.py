"""Seeded impairment of a datagram link: loss, delay, jitter, duplication, reordering, corruption.

The vehicle link of a pair is loopback UDP, which never loses, delays or damages anything. To
exercise the recovery paths (lockstep resends, stale and duplicate commands, the CRC check) a
process can put an :class:`ImpairedSender` in front of its socket's ``sendto``. Its decisions
come from a seeded generator, so a given seed and a given sequence of datagrams always give
the same drops, copies, delays and damaged bytes.

A spec is a comma-separated list of ``key=value`` (the ``--impair`` option)::

    loss=0.1,delay=5ms,jitter=2ms,dup=0.01,reorder=0.02,corrupt=0.01,seed=7

Per datagram offered, in this order:

1. **loss**: dropped with probability ``loss``;
2. **corrupt**: with probability ``corrupt``, one to three distinct bytes are XORed with a
   random non-zero mask (the length is kept; MAVLink's CRC is what should catch it);
3. **dup**: with probability ``dup`` a second, identical copy goes out too;
4. **delay, jitter**: each copy is held ``delay + U(-jitter, jitter)`` seconds (at least 0),
   so jitter larger than the gaps between datagrams reorders them as a real network would;
5. **reorder**: with probability ``reorder`` the datagram is held back and goes out right
   after the next datagram offered (neighbours swapped), or ``REORDER_MAX_HOLD_S`` after its
   own due time if no other datagram comes.

Every datagram draws the same six numbers from the generator whatever happens to it, so the
decisions for the n-th datagram depend only on the seed and n (the bytes a corruption flips
come from a second generator of the same seed).

Held datagrams wait in a heap until :meth:`ImpairedSender.pump` is called at or after their
due time; :class:`link.udp.UdpEndpoint` calls it on every send and receive, and
:func:`link.udp.wait_readable` wakes up for the next due time.
"""

from __future__ import annotations

import hashlib
import heapq
import itertools
import math
import random
import re
from collections.abc import Callable
from dataclasses import dataclass, fields, replace

from base.errors import ConfigError

Address = tuple[str, int]

OPTION = "--impair"
MAX_TIME_S = 1.0
"""Upper bound of ``delay`` and ``jitter`` [s]."""
REORDER_MAX_HOLD_S = 0.005
"""A datagram held back for reordering goes out at most this long after its due time [s]."""

_PROBABILITIES = {"loss": "loss", "dup": "duplicate", "reorder": "reorder", "corrupt": "corrupt"}
_TIMES = {"delay": "delay_s", "jitter": "jitter_s"}
_KEYS = ("loss", "delay", "jitter", "dup", "reorder", "corrupt", "seed")
_TIME_UNITS_S = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
_TIME_RE = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(s|ms|us)?\s*$")


@dataclass(frozen=True)
class Impairment:
    """What happens to each datagram a link sends (probabilities in [0, 1], times in s)."""

    loss: float = 0.0
    delay_s: float = 0.0
    jitter_s: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    corrupt: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for key, name in _PROBABILITIES.items():
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0.0 <= value <= 1.0):
                raise ConfigError(OPTION, f"{key} must be a probability in [0, 1], got {value!r}")
        for key, name in _TIMES.items():
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0.0 <= value <= MAX_TIME_S):
                raise ConfigError(
                    OPTION, f"{key} must be a time in [0, {MAX_TIME_S:g} s], got {value!r} s"
                )
        if not (isinstance(self.seed, int) and 0 <= self.seed < 2**64):
            raise ConfigError(OPTION, f"seed must be an integer in [0, 2^64), got {self.seed!r}")

    @property
    def is_clean(self) -> bool:
        """True when nothing is ever dropped, held, copied or changed."""
        return all(getattr(self, f.name) == 0 for f in fields(self) if f.name != "seed")

    def with_derived_seed(self, role: str) -> Impairment:
        """The same impairment with a seed derived from this one and ``role``.

        Two processes given one spec then draw different but repeatable streams.
        """
        digest = hashlib.sha256(f"{self.seed}:{role}".encode()).digest()
        return replace(self, seed=int.from_bytes(digest[:4], "big"))

    def to_spec(self) -> str:
        """The spec that parses back to exactly this impairment (times in s)."""
        parts = [f"{key}={getattr(self, name)!r}" for key, name in _PROBABILITIES.items()]
        parts += [f"{key}={getattr(self, name)!r}s" for key, name in _TIMES.items()]
        parts.append(f"seed={self.seed}")
        return ",".join(parts)


def _parse_time(key: str, text: str) -> float:
    m = _TIME_RE.match(text)
    if m is None:
        raise ConfigError(OPTION, f"{key} must be a time such as 5ms, 200us or 0.01s, got {text!r}")
    value = float(m.group(1))
    unit = m.group(2)
    if unit is None and value != 0.0:
        raise ConfigError(OPTION, f"{key} needs a unit (s, ms or us), got {text!r}")
    value_s = value * _TIME_UNITS_S[unit or "s"]
    if not 0.0 <= value_s <= MAX_TIME_S:
        raise ConfigError(OPTION, f"{key} must be a time in [0, {MAX_TIME_S:g} s], got {text!r}")
    return value_s


def _parse_probability(key: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.0 <= value <= 1.0:  # also rejects NaN
        raise ConfigError(OPTION, f"{key} must be a probability in [0, 1], got {text!r}")
    return value


def parse_impairment(spec: str) -> Impairment:
    """An :class:`Impairment` from ``key=value,...`` (keys: see the module docstring).

    Raises :class:`~base.errors.ConfigError` naming ``--impair``, the key and its allowed
    range for an unknown or repeated key, a missing value or a value out of range.
    """
    values: dict[str, float | int] = {}
    seen: set[str] = set()
    items = [item.strip() for item in spec.split(",")]
    if not any(items):
        raise ConfigError(OPTION, f"empty spec; give key=value pairs with keys {', '.join(_KEYS)}")
    for item in items:
        key, sep, text = (part.strip() for part in item.partition("="))
        if key not in _KEYS:
            raise ConfigError(OPTION, f"unknown key {key!r}; the keys are {', '.join(_KEYS)}")
        if not sep or not text:
            raise ConfigError(OPTION, f"{key} needs a value ({key}=...)")
        if key in seen:
            raise ConfigError(OPTION, f"{key} is given twice")
        seen.add(key)
        if key in _PROBABILITIES:
            values[_PROBABILITIES[key]] = _parse_probability(key, text)
        elif key in _TIMES:
            values[_TIMES[key]] = _parse_time(key, text)
        else:
            try:
                seed = int(text, 10)
            except ValueError:
                seed = -1
            if not 0 <= seed < 2**64:
                raise ConfigError(OPTION, f"seed must be an integer in [0, 2^64), got {text!r}")
            values["seed"] = seed
    return Impairment(**values)  # type: ignore[arg-type]


@dataclass
class ImpairmentCounters:
    """What an :class:`ImpairedSender` did (counts of datagrams)."""

    offered: int = 0
    """Datagrams given to ``send``."""
    dropped: int = 0
    duplicated: int = 0
    """Datagrams sent twice (the extra copies)."""
    corrupted: int = 0
    delayed: int = 0
    """Copies held for a positive time (delay and jitter)."""
    reordered: int = 0
    """Datagrams held back to go out after the next one."""
    released: int = 0
    """Copies handed to the socket."""


class ImpairedSender:
    """Send datagrams through a seeded :class:`Impairment` (no I/O of its own).

    Parameters
    ----------
    impairment
        What to do to each datagram.
    transmit
        The real send, ``transmit(data, address)`` (e.g. a socket's ``sendto``).

    Times (``now``, due times) are seconds on one monotonic clock chosen by the caller
    (:class:`link.udp.UdpEndpoint` uses ``time.perf_counter``).
    """

    def __init__(self, impairment: Impairment, transmit: Callable[[bytes, Address], object]):
        self.impairment = impairment
        self.counters = ImpairmentCounters()
        self._transmit = transmit
        self._rng = random.Random(impairment.seed)
        self._bytes_rng = random.Random(f"{impairment.seed}:corrupt")
        self._queue: list[tuple[float, int, bytes, Address]] = []
        self._order = itertools.count()
        self._held: tuple[float, bytes, Address] | None = None
        """A datagram held back for reordering: (latest release time, data, address)."""

    @property
    def pending(self) -> int:
        """Copies waiting to go out (reordering hold included)."""
        return len(self._queue) + (self._held is not None)

    def next_due(self) -> float | None:
        """The earliest time a held copy is due, or None when nothing waits."""
        due = self._queue[0][0] if self._queue else None
        if self._held is not None and (due is None or self._held[0] < due):
            due = self._held[0]
        return due

    def send(self, data: bytes, to: Address, now: float) -> None:
        """Offer one datagram at time ``now``; what is due (this one too) goes out now."""
        imp = self.impairment
        c = self.counters
        c.offered += 1
        rng = self._rng.random
        u_loss, u_corrupt, u_dup, u_reorder, u_j0, u_j1 = (
            rng(), rng(), rng(), rng(), rng(), rng()
        )  # fmt: skip
        if u_loss < imp.loss:
            c.dropped += 1
            self.pump(now)
            return
        if u_corrupt < imp.corrupt:
            data = self._corrupt(data)
            c.corrupted += 1
        copies = (u_j0, u_j1) if u_dup < imp.duplicate else (u_j0,)
        c.duplicated += len(copies) - 1
        holding_this = False
        for i, u_jitter in enumerate(copies):
            hold = max(0.0, imp.delay_s + imp.jitter_s * (2.0 * u_jitter - 1.0))
            due = now + hold
            c.delayed += hold > 0.0
            if i == 0 and u_reorder < imp.reorder and self._held is None:
                self._held = (due + REORDER_MAX_HOLD_S, data, to)
                c.reordered += 1
                holding_this = True
                continue
            self._push(due, data, to)
            if self._held is not None and not holding_this:
                _, held_data, held_to = self._held
                self._held = None
                self._push(due, held_data, held_to)  # the same due time, right after this one
        self.pump(now)

    def pump(self, now: float) -> int:
        """Send every held copy due at ``now`` in due order; returns how many went out."""
        if self._held is not None and self._held[0] <= now:
            deadline, data, to = self._held
            self._held = None
            self._push(deadline, data, to)
        n = 0
        queue = self._queue
        while queue and queue[0][0] <= now:
            _, _, data, to = heapq.heappop(queue)
            self._transmit(data, to)
            n += 1
        self.counters.released += n
        return n

    def discard(self) -> int:
        """Forget every held copy (the link closes); returns how many were forgotten."""
        n = self.pending
        self._queue.clear()
        self._held = None
        return n

    def _push(self, due: float, data: bytes, to: Address) -> None:
        heapq.heappush(self._queue, (due, next(self._order), data, to))

    def _corrupt(self, data: bytes) -> bytes:
        if not data:
            return data
        rng = self._bytes_rng
        out = bytearray(data)
        for i in rng.sample(range(len(out)), min(len(out), rng.randint(1, 3))):
            out[i] ^= rng.randint(1, 255)
        return bytes(out)
