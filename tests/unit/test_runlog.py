"""The run's log from the processes' spools: one streaming merge, while they are written."""

from __future__ import annotations

import json
import math
import pickle
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from test_logsink import META, random_steps

from logs import logsink, schemas
from logs.reader import read_log
from logs.runlog import RecordLog, RunLogWriter, write_log
from logs.spool import END, HEADER
from logs.summary import summarize, summarize_file
from logs.writer import TelemetryWriter
from tracking import flat


def _spool(path: Path, name: str, records: list[tuple[int, bytes]], *, close: bool = True,
           end: bool = True) -> Path:  # fmt: skip
    opening = pickle.dumps((str(path.with_suffix("")), META, "x = 1\n", name, True))
    with path.open("wb") as f:
        f.write(HEADER.pack(len(opening), logsink.OPEN) + opening)
        for kind, payload in records:
            f.write(HEADER.pack(len(payload), kind) + payload)
        if close:
            f.write(HEADER.pack(0, logsink.CLOSE))
        if end:
            f.write(HEADER.pack(0, END))
    return path


def _state(t_us: int, x: float) -> tuple[int, bytes]:
    return logsink.STATE, logsink.STATE_RECORD.pack(t_us, 0, x, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0)


def _event(t_us: int, source: str) -> tuple[int, bytes]:
    message = {"t_s": t_us / 1e6, "source": source, "event": "e", "detail": ""}
    return logsink.WRITE, pickle.dumps((schemas.LINK_EVENT, t_us * 1000, message))


def test_spools_merge_in_log_time_order_the_first_spool_first_at_equal_times(
    tmp_path: Path,
) -> None:
    a = _spool(tmp_path / "a.spool", "controller", [_event(t, "controller") for t in (0, 2, 4)])
    b = _spool(tmp_path / "b.spool", "vehicle",
               [_state(t, t) for t in (0, 1, 2, 3)] + [_event(4, "vehicle")])  # fmt: skip
    sources = write_log([a, b], tmp_path / "run.mcap")
    log = read_log(tmp_path / "run.mcap")
    assert not log.truncated
    events = [(m["t_s"], m["source"]) for m in log.messages(schemas.LINK_EVENT)]
    assert events == [(0.0, "controller"), (2e-6, "controller"), (4e-6, "controller"),
                      (4e-6, "vehicle")]  # fmt: skip
    assert log.topics[schemas.LINK_EVENT].sequence.tolist() == [1, 2, 3, 4]  # one count
    truth = log.messages(schemas.GROUND_TRUTH)
    assert [m["p_w_m"][0] for m in truth] == [0.0, 1.0, 2.0, 3.0]
    assert sources["spools"] == [
        {"file": "a.spool", "records": 3, "ended": "closed"},
        {"file": "b.spool", "records": 5, "ended": "closed"},
    ]
    assert json.loads(log.metadata["hytrack.sources"]["spools"]) == sources["spools"]


def test_a_dead_producer_and_a_dead_log_process_are_said_in_the_log(tmp_path: Path) -> None:
    died = _spool(tmp_path / "c.spool", "controller", [_event(0, "controller")], close=False)
    cut = _spool(tmp_path / "v.spool", "vehicle", [_state(0, 0.0), _state(4000, 1.0)],
                 close=False, end=False)  # fmt: skip
    sources = write_log([died, cut], tmp_path / "run.mcap")
    assert [s["ended"] for s in sources["spools"]] == ["producer died", "log process died"]
    lines = [m["message"] for m in read_log(tmp_path / "run.mcap").messages(schemas.LOG)]
    assert any("controller process ended without closing its log" in s for s in lines)
    assert any("log process of the vehicle process died" in s for s in lines)
    summary = summarize_file(tmp_path / "run.mcap")
    assert "ended without closing its log" in summary["ended_early"]


def test_the_log_follows_a_growing_spool_and_ends_when_told(tmp_path: Path) -> None:
    """write_log reads a spool while it is written (records cut anywhere) and, once told the
    flight is over, writes what is there: every record, once."""
    path = tmp_path / "g.spool"
    opening = pickle.dumps((str(tmp_path / "g"), META, None, "vehicle", True))
    records = [_state(4000 * k, float(k)) for k in range(3000)]
    blob = b"".join(HEADER.pack(len(p), kind) + p for kind, p in records)
    path.write_bytes(HEADER.pack(len(opening), logsink.OPEN) + opening)
    flying = threading.Event()
    flying.set()

    def produce() -> None:
        with path.open("ab") as f:
            for i in range(0, len(blob), 7777):  # pieces that cut records in the middle
                f.write(blob[i : i + 7777])
                f.flush()
                time.sleep(0.002)
        flying.clear()  # no close or end record: the flight ends as the launcher says

    thread = threading.Thread(target=produce)
    thread.start()
    write_log([path], tmp_path / "run.mcap", follow=flying.is_set)
    thread.join()
    log = read_log(tmp_path / "run.mcap")
    assert [m["p_w_m"][0] for m in log.messages(schemas.GROUND_TRUTH)] == [
        float(k) for k in range(3000)
    ]


def test_the_forked_writer_writes_the_run_log_and_its_summary(tmp_path: Path) -> None:
    steps = random_steps(200)
    ctl = [(logsink.STEP, logsink._pack_step(t, 0, s, r, c, a, d)) for t, s, r, c, a, d in steps]
    veh = [(logsink.STATE, logsink._pack_state(t, 0, s)) for t, s, *_ in steps]
    spools = [_spool(tmp_path / "c.spool", "controller", ctl),
              _spool(tmp_path / "v.spool", "vehicle", veh)]  # fmt: skip
    writer = RunLogWriter(spools, tmp_path / "run.mcap", metadata=META, config_toml="a = 1\n")
    writer.start()
    writer.join()
    assert writer.error is None and writer.finished_at is not None
    log = read_log(tmp_path / "run.mcap")
    assert log.count(schemas.TRACKER) == log.count(schemas.GROUND_TRUTH) == 200
    assert log.config_toml == "a = 1\n"
    # the summary the writer kept equals the summary of the messages read back
    kept = summarize_file(tmp_path / "run.mcap")
    again = summarize(log)
    for key in ("position_error_m", "omega_error_rad_s", "thrust_n", "height_loss_m",
                "series", "jump_count", "messages", "link_events"):  # fmt: skip
        assert kept[key] == again[key], key


def test_steps_written_a_block_at_a_time_make_the_same_file_byte_for_byte(
    tmp_path: Path,
) -> None:
    """RecordLog.write_steps (the in-process run's log) against RecordLog.write one record at a
    time: jumps, non-finite values (refused messages) and chunks closed mid-block included,
    at irregular times (the viewing topics' schedule), in blocks of several sizes."""
    steps = random_steps(400)
    records: list[tuple[float, ...]] = []
    times: list[int] = []
    for k, (_, state, ref, command, applied, diag) in enumerate(steps):
        payload = logsink.pack_step(0, 1, state, ref, command, applied, diag)
        floats = list(logsink.STEP_RECORD.unpack(payload)[2:])
        if k in (17, 18, 230):
            floats[3] = math.nan if k != 230 else math.inf  # a velocity: /vehicle/state refused
        records.append(tuple(floats))
        times.append(k * 3000 + (k % 7) * 500)
    assert any(r[flat.JUMPED_AT] != 0.0 for r in records), "no jump in the steps"

    def log_with(path: Path, write: Callable[[RecordLog], None]) -> bytes:
        writer = TelemetryWriter(path, metadata=META, config_toml=None, chunk_size=20_000,
                                 flush_interval_s=1e9)  # fmt: skip
        with writer:
            write(RecordLog(writer, "sim"))
        return path.read_bytes()

    def one_by_one(log: RecordLog) -> None:
        for t, r in zip(times, records, strict=True):
            log.write(logsink.STEP, logsink.STEP_RECORD.pack(t, 1, *r))

    expected = log_with(tmp_path / "one.mcap", one_by_one)
    for block in (1, 7, 64, 400):

        def in_blocks(log: RecordLog, block: int = block) -> None:
            for i in range(0, len(records), block):
                log.write_steps(1, times[i : i + block], records[i : i + block])

        assert log_with(tmp_path / f"block{block}.mcap", in_blocks) == expected, block

        def in_arrays(log: RecordLog, block: int = block) -> None:  # runtime.simsteps' rows
            for i in range(0, len(records), block):
                log.write_steps(1, times[i : i + block], np.array(records[i : i + block]))

        assert log_with(tmp_path / f"array{block}.mcap", in_arrays) == expected, block
    log = read_log(tmp_path / "one.mcap")
    assert len(log.topics[schemas.VEHICLE_STATE].sequence) == len(records) - 3
