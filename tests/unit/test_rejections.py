"""Per-reason rejection counters and their rate-limited reports."""

from __future__ import annotations

import math

import pytest

from link import rejections
from link.codec import Codec
from link.rejections import RejectionCounter, summary


def test_counts_join_the_codec_counters_and_the_value_refusals() -> None:
    codec = Codec(1, 1, accept_from=(1, 191))
    counter = RejectionCounter(codec, extra_reasons=("unsigned",))
    assert set(counter.counts()) == {*rejections.REJECT_REASONS, "unsigned"}
    assert counter.total() == 0
    codec.parse(b"\x01\x02\x03")
    counter.refuse(rejections.WireError("ODOMETRY: non-finite value", "nonfinite"))
    counter.count("unsigned", "COMMAND_LONG unsigned")
    counts = counter.counts()
    assert (counts["bad_frame"], counts["nonfinite"], counts["unsigned"]) == (1, 1, 1)
    assert counter.total() == 3
    assert counter.last_detail == "COMMAND_LONG unsigned"


def test_due_reports_a_change_at_most_once_per_interval() -> None:
    codec = Codec(1, 1)
    counter = RejectionCounter(codec, interval_s=1.0)
    assert counter.due(0.0) is None  # nothing yet
    for _ in range(1000):  # a flood ...
        codec.parse(b"junk")
    assert counter.due(0.5) is None  # ... looked at once per interval
    first = counter.due(1.0)
    assert first is not None and first["bad_frame"] == 1000
    codec.parse(b"more")
    assert counter.due(1.5) is None
    assert counter.due(2.0) == {**first, "bad_frame": 1001}
    assert counter.due(5.0) is None  # unchanged: no report
    codec.parse(b"again")
    assert counter.due(5.1) is None
    assert counter.due(math.inf) is not None  # a final report ignores the interval


def test_summary_names_the_nonzero_counters() -> None:
    assert summary({"bad_frame": 10, "unknown_id": 0, "nonfinite": 2}) == (
        "rejected 12: bad_frame 10, nonfinite 2"
    )
    assert summary({"bad_frame": 0}) == "rejected 0"


def test_wire_error_reason_defaults_to_bad_field() -> None:
    assert rejections.WireError("x").reason == "bad_field"
    with pytest.raises(ValueError, match="interval_s"):
        RejectionCounter(Codec(1, 1), interval_s=-1.0)


def test_each_channel_keeps_its_own_pace() -> None:
    codec = Codec(1, 1)
    counter = RejectionCounter(codec, interval_s=1.0)
    codec.parse(b"junk")
    assert counter.due(0.0) is not None
    assert counter.due(0.0, "statustext", 10.0) is not None  # not consumed by the log
    codec.parse(b"more")
    assert counter.due(1.0) is not None
    assert counter.due(5.0, "statustext", 10.0) is None
    assert counter.due(10.0, "statustext", 10.0) == counter.counts()  # the change, later
