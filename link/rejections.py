"""What a process refused from one of its links, counted by reason, and when to report it.

A flood of bad datagrams must neither crash a process nor blow up its log: every refusal is
one integer increment, and the counters are reported (MCAP ``/link`` event, STATUSTEXT) at
most once per interval of wall time, and only when they changed.

The frame-level counts (``bad_frame``, ``unknown_id``, ``wrong_source``) live in the
:class:`~link.codec.Codec` as plain ``int`` attributes, so its hot path only adds; the
value-level ones (a :class:`WireError`'s ``reason``) and any the shell adds
(e.g. the signing refusals of the ground-station link) are counted here.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from typing import Any, Protocol, TypeVar

from base.errors import HytrackError


class WireError(HytrackError, ValueError):
    """A message that cannot be encoded, or a received one that must not be trusted.

    The message says why (wrong frame, non-finite field, quaternion norm, ...); ``reason`` is
    one of :data:`REJECT_REASONS` (for the per-reason rejection counters of the shells).
    """

    def __init__(self, message: str, reason: str = "bad_field") -> None:
        super().__init__(message)
        self.reason = reason


REJECT_REASONS: tuple[str, ...] = (
    "bad_frame",
    "unknown_id",
    "wrong_source",
    "nonfinite",
    "out_of_range",
    "quaternion",
    "bad_field",
)
"""Why a received datagram or message is dropped, as counted by the process shells:

* ``bad_frame``: not MAVLink 2, a bad CRC, length or flags, a frame cut off by the datagram's
  end (:attr:`Codec.bad_frames`);
* ``unknown_id``: a well-formed frame of a message id outside the common dialect
  (:attr:`Codec.unknown_frames`);
* ``wrong_source``: a valid frame from a system/component other than the peer's
  (:attr:`Codec.wrong_source`);
* ``nonfinite``: a NaN or infinite state or command field;
* ``out_of_range``: a finite but absurd value (:data:`MAX_POSITION_M`, ...);
* ``quaternion``: a quaternion norm off by more than :data:`QUAT_NORM_TOLERANCE`;
* ``bad_field``: another field the decoder refuses (``frame_id``, ...).
"""


T = TypeVar("T")

_FRAME_REASONS = ("bad_frame", "unknown_id", "wrong_source")
_VALUE_REASONS = tuple(r for r in REJECT_REASONS if r not in _FRAME_REASONS)


class FrameCounters(Protocol):
    """What :class:`RejectionCounter` reads from a codec (``link.codec.Codec`` has it)."""

    def rejected(self) -> dict[str, int]: ...


class RejectionCounter:
    """Refusals on one link by reason: the codec's frame counters plus the value refusals.

    Parameters
    ----------
    codec
        The link's codec (its :meth:`~link.codec.Codec.rejected` counters).
    extra_reasons
        More reason keys the shell counts with :meth:`count` (all start at 0).
    interval_s
        Shortest wall time between two reports of :meth:`due` [s].
    """

    def __init__(
        self, codec: FrameCounters, extra_reasons: Iterable[str] = (), interval_s: float = 1.0
    ) -> None:
        if not (math.isfinite(interval_s) and interval_s >= 0.0):
            raise ValueError(f"interval_s must be >= 0 s, got {interval_s!r}")
        self.codec = codec
        self.values: dict[str, int] = dict.fromkeys((*_VALUE_REASONS, *extra_reasons), 0)
        self.last_detail = ""
        """The message of the last refusal counted here (empty if none)."""
        self.interval_s = interval_s
        self._reported_total: dict[str, int] = {}
        self._last_check_s: dict[str, float] = {}

    def refuse(self, exc: WireError) -> None:
        """Count a message a decoder refused, under its ``reason``."""
        self.count(exc.reason, str(exc))

    def decoded(self, decode: Callable[..., T], *args: Any) -> T | None:
        """``decode(*args)``, or None when it refuses (:class:`WireError`): the refusal is
        counted under its reason. How a process takes what arrives on its link."""
        try:
            return decode(*args)
        except WireError as exc:
            self.refuse(exc)
            return None

    def count(self, reason: str, detail: str = "") -> None:
        """Count one refusal under ``reason`` (a key of :meth:`counts`)."""
        self.values[reason] = self.values.get(reason, 0) + 1
        if detail:
            self.last_detail = detail

    def counts(self) -> dict[str, int]:
        """Every counter by reason, the codec's first (all keys present, zeros included)."""
        out = self.codec.rejected()
        for reason, n in self.values.items():
            out[reason] = out.get(reason, 0) + n
        return out

    def total(self) -> int:
        return sum(self.counts().values())

    def due(
        self, now_s: float, channel: str = "log", interval_s: float | None = None
    ) -> dict[str, int] | None:
        """The counters if they changed since the last report on ``channel``; looked at once
        per ``interval_s`` (default: the constructor's) at most, so a change is reported
        within about one interval.

        ``now_s`` is any monotonic wall clock [s] (``math.inf``: a final report now). Each
        channel (e.g. the log and the ground station) keeps its own pace. Returns None
        otherwise (the usual case: a subtraction and a comparison).
        """
        interval = self.interval_s if interval_s is None else interval_s
        if now_s - self._last_check_s.get(channel, -math.inf) < interval:
            return None
        self._last_check_s[channel] = now_s
        counts = self.counts()
        total = sum(counts.values())
        if total == self._reported_total.get(channel, 0):
            return None
        self._reported_total[channel] = total
        return counts


def summary(counts: dict[str, int]) -> str:
    """``"rejected 12: bad_frame 10, nonfinite 2"``: the total and the non-zero counters."""
    parts = [f"{reason} {n}" for reason, n in counts.items() if n]
    return f"rejected {sum(counts.values())}" + (": " + ", ".join(parts) if parts else "")
