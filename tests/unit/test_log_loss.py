"""A log that cannot be written stops nothing and keeps what it had: the MCAP file cut back to
its last whole chunk, a spool that reads its input to the end, the producer that goes on, the
children's output copied in memory, and the one line that says what was kept."""

from __future__ import annotations

import errno
import io
import os
import pickle
from pathlib import Path

import pytest
from test_logsink import META, random_steps
from test_runlog import _spool, _state

from hytrack.childout import ChildOutput, ChildOutputs
from hytrack.logloss import log_loss
from logs import logsink, schemas
from logs import spool as runtime_spool
from logs.logfile import log_info
from logs.logsink import OffloadedWriter
from logs.logstream import LogStream, LogWriteError
from logs.reader import read_log
from logs.runlog import RunLogWriter, SpoolRecords, spool_extent, write_log
from logs.spool import CUT, HEADER, NEARLY_FULL, spool, spool_path
from logs.summary import summarize_file
from logs.writer import TelemetryWriter

NO_SPACE = os.strerror(errno.ENOSPC)


def _state_message(t_s: float) -> dict[str, object]:
    return {"t_s": t_s, "p_w_m": [t_s, 0.0, 1.0], "v_w_m_s": [0.0, 0.0, 0.0],
            "q_wb": [1.0, 0.0, 0.0, 0.0], "omega_b_rad_s": [0.0, 0.0, 0.0]}  # fmt: skip


def test_a_failed_write_cuts_the_stream_back_to_its_last_whole_unit(tmp_path: Path) -> None:
    stream = LogStream(tmp_path / "a", space_bytes=100)
    stream.write(b"x" * 60)
    stream.keep(5)
    with pytest.raises(LogWriteError) as caught:
        stream.write(b"y" * 60)  # 40 of them fit: written, then cut away
    assert caught.value.reason == NO_SPACE and caught.value.kept_until_ns == 5
    assert (tmp_path / "a").read_bytes() == b"x" * 60
    with pytest.raises(LogWriteError):
        stream.write(b"z")  # nothing after a failure: the file stays as it was cut
    stream.close()
    assert (tmp_path / "a").read_bytes() == b"x" * 60


def test_a_log_on_a_full_disk_keeps_every_whole_chunk_and_says_how_far(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    writer = TelemetryWriter(
        path, metadata=META, config_toml="x = 1\n", chunk_size=4000, space_bytes=30_000
    )
    written = 0
    with pytest.raises(LogWriteError) as caught:
        for k in range(100_000):
            writer.write(schemas.VEHICLE_STATE, k * 4_000_000, _state_message(k * 0.004))
            written += 1
    writer.close()  # only closes: no summary on a full disk, no second error
    error = caught.value
    assert error.path == path and error.reason == NO_SPACE
    assert path.stat().st_size <= 30_000
    log = read_log(path)
    assert log.truncated  # no footer, and no record cut short: every chunk in it is whole
    times = [m["t_s"] for m in log.messages(schemas.VEHICLE_STATE)]
    assert times == [k * 0.004 for k in range(len(times))]
    assert 0 < len(times) < written
    assert error.kept_until_ns == round(times[-1] * 1e9)
    info = log_info(path)
    assert info.stop_reason == "no footer (the writer did not finish the file)"  # no cut record
    assert info.span_s == (0.0, pytest.approx(times[-1], abs=1e-12))


def test_a_log_that_cannot_start_raises_the_write_error(tmp_path: Path) -> None:
    with pytest.raises(LogWriteError) as caught:
        TelemetryWriter(tmp_path / "run.mcap", metadata=META, config_toml=None, space_bytes=10)
    assert caught.value.kept_until_ns is None


def _records(n: int) -> bytes:
    opening = pickle.dumps(("unused", META, None, "vehicle", True))
    data = HEADER.pack(len(opening), logsink.OPEN) + opening
    for k in range(n):
        kind, payload = _state(k * 4000, float(k))
        data += HEADER.pack(len(payload), kind) + payload
    return data


def test_a_spool_on_a_full_disk_reads_its_input_to_the_end(tmp_path: Path) -> None:
    """The log process never makes its producer wait for a full disk: it reads every record
    and keeps those before the failed write."""
    log = tmp_path / "vehicle.mcap"
    opening = pickle.dumps((str(log), META, None, "vehicle", True, 5000))
    records = _records(1000)[len(_records(0)) :]
    stream = io.BytesIO(HEADER.pack(len(opening), logsink.OPEN) + opening + records)
    path, error = spool(stream)  # type: ignore[misc]
    assert path == spool_path(log) and error == NO_SPACE
    assert stream.tell() == len(stream.getvalue())  # all read
    assert path.stat().st_size == 5000
    n, latest, how = spool_extent(path)
    assert how == "log process died"  # no end record: the reader stops at the last whole one
    reader = SpoolRecords(path, "vehicle")
    reader.fill()
    assert len(reader.queue) == n and 0 < n < 1000
    assert latest == (n - 1) * 4000 * 1000


def test_a_producer_goes_on_when_its_spool_fills(tmp_path: Path) -> None:
    path = tmp_path / "controller.mcap"
    writer = OffloadedWriter(
        path, metadata=META, config_toml=None, name="controller", spool_only=True,
        space_bytes=20_000,
    )  # fmt: skip
    steps = random_steps(200)
    for k in range(10):  # ten times the room: the producer is never held up
        for t_us, state, ref, command, applied, diag in steps:
            writer.log_step(t_us + k * 10**6, state, ref, command, applied, diag, "paper")
    writer.close()
    assert writer.error == f"controller.mcap.spool: {NO_SPACE}"
    assert spool_path(path).stat().st_size == 20_000
    write_log([spool_path(path)], tmp_path / "run.mcap")  # what it kept makes a log
    log = read_log(tmp_path / "run.mcap")
    assert not log.truncated and 0 < log.count(schemas.TRACKER) < 2000


def test_a_childs_output_on_a_full_disk_is_kept_in_memory(tmp_path: Path) -> None:
    output = ChildOutput("ctl", Path("/dev/full"))  # every write: ENOSPC
    outputs = ChildOutputs({"ctl": output})
    outputs.start()
    with os.fdopen(output.write_fd, "wb") as pipe:
        pipe.write(b"hytrack: warning: something\n" * 5000)  # more than a pipe holds
        pipe.write(b'controller report {"steps": 7, "log_error": null}\nlast words')
    outputs.join(10.0)
    assert output.ended.is_set() and output.file_error == NO_SPACE
    assert outputs.reports() == {"ctl": {"steps": 7, "log_error": None}}
    assert output.last_line() == "last words"


def _run_dir(tmp_path: Path, *, ctl_closed: bool, veh_closed: bool) -> list[Path]:
    ctl = _spool(tmp_path / "controller.mcap.spool", "controller",
                 [_state(t, 0.0) for t in range(0, 2_000_000, 4000)], close=ctl_closed,
                 end=ctl_closed)  # fmt: skip
    veh = _spool(tmp_path / "vehicle.mcap.spool", "vehicle",
                 [_state(t, 0.0) for t in range(0, 1_000_000, 4000)], close=veh_closed,
                 end=veh_closed)  # fmt: skip
    return [ctl, veh]


def test_the_line_of_a_run_log_on_a_full_disk(tmp_path: Path) -> None:
    spools = _run_dir(tmp_path, ctl_closed=False, veh_closed=False)
    reports = {
        "ctl": {"log_error": f"controller.mcap.spool: {NO_SPACE}"},
        "sitl": {"log_error": f"vehicle.mcap.spool: {NO_SPACE}"},
    }
    loss = log_loss(
        tmp_path, tmp_path / "run.mcap", spools,
        writer_error=f"run.mcap: {NO_SPACE}", writer_kept_ns=500_000_000, reports=reports,
        flight_end_ns=20 * 10**9,
    )  # fmt: skip
    assert loss is not None and loss.keep_spools
    assert loss.line == (
        f"the run's log is incomplete: run.mcap, controller.mcap.spool and vehicle.mcap.spool:"
        f" {NO_SPACE}; {tmp_path / 'run.mcap'} holds the flight to t = 0.500 s, the spools in"
        f" {tmp_path} the controller's to t = 1.996 s and the vehicle's to t = 0.996 s;"
        f" nothing was kept after t = 1.996 s (of the 20.000 s flown); to write run.mcap from"
        f" the spools (once there is room): python -m logs.runlog --recover {tmp_path}"
    )
    assert "\n" not in loss.line


def test_the_line_of_a_killed_writer_points_at_spools_that_hold_it_all(tmp_path: Path) -> None:
    spools = _run_dir(tmp_path, ctl_closed=True, veh_closed=True)
    loss = log_loss(
        tmp_path, tmp_path / "run.mcap", spools,
        writer_error="the run's log writer was killed (signal 9)", writer_kept_ns=None,
        reports={}, flight_end_ns=None,
    )  # fmt: skip
    assert loss is not None and loss.keep_spools
    assert "killed (signal 9)" in loss.line and "the spools in" in loss.line
    assert "all of it" in loss.line and "once there is room" not in loss.line
    assert loss.line.endswith(f"python -m logs.runlog --recover {tmp_path}")


def test_a_whole_log_has_no_line_and_a_cut_spool_has_one(tmp_path: Path) -> None:
    spools = _run_dir(tmp_path, ctl_closed=True, veh_closed=True)
    args = {"writer_error": None, "writer_kept_ns": None, "flight_end_ns": 10**9}
    assert log_loss(tmp_path, tmp_path / "run.mcap", spools, reports={}, **args) is None
    spools = _run_dir(tmp_path, ctl_closed=False, veh_closed=True)
    loss = log_loss(tmp_path, tmp_path / "run.mcap", spools, reports={}, **args)
    assert loss is not None and not loss.keep_spools  # run.mcap holds what they held
    assert "controller.mcap.spool: its log process died" in loss.line
    assert loss.line.endswith(
        "holds all that was kept: nothing of the controller's telemetry after t = 1.996 s"
        " (of the 1.000 s flown)"
    )


def test_a_run_log_writer_that_fails_says_why_and_prints_nothing(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    """A bug in the writer (here: a spool that is not one) comes back as one sentence; its
    traceback goes to runlog.err, not to the user's terminal."""
    for name in ("controller.mcap.spool", "vehicle.mcap.spool"):
        (tmp_path / name).write_bytes(b"not a spool at all")
    writer = RunLogWriter(
        [tmp_path / "controller.mcap.spool", tmp_path / "vehicle.mcap.spool"],
        tmp_path / "run.mcap", metadata=META, config_toml=None,
    )  # fmt: skip
    writer.start()
    writer.join()
    assert writer.error is not None and writer.error.startswith("LogSinkError: ")
    assert writer.error.endswith(f"its traceback: {tmp_path / 'runlog.err'})")
    assert "Traceback" in (tmp_path / "runlog.err").read_text()
    out, err = capfd.readouterr()
    assert out == err == ""


def test_a_run_log_on_a_full_disk_reports_how_far_it_went(tmp_path: Path) -> None:
    spools = _run_dir(tmp_path, ctl_closed=True, veh_closed=True)
    write_log(spools, tmp_path / "whole.mcap", metadata=META)  # one chunk, then the summary
    whole = (tmp_path / "whole.mcap").stat().st_size
    for space, kept in ((20_000, None), (whole - 200, 1_996_000_000)):  # 0 chunks, 1 chunk
        writer = RunLogWriter(spools, tmp_path / "run.mcap", metadata=META, config_toml=None,
                              space_bytes=space)  # fmt: skip
        writer.start()
        writer.join()
        assert writer.error == f"run.mcap: {NO_SPACE}"
        assert writer.kept_until_ns == kept
        info = log_info(tmp_path / "run.mcap")  # a valid MCAP file: the chunks that fit
        assert info.truncated
        assert info.span_s == (None if kept is None else (0.0, pytest.approx(kept * 1e-9)))


def test_a_spool_stops_with_room_left_at_a_whole_record(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A nearly full disk: the log process keeps the room for the log written from the
    spools, and its spool ends with its last whole record and a cut record that says why."""
    calls = []

    def room_left(folder: Path, more: int, ratio: float = 1.0) -> bool:
        calls.append(more)
        return len(calls) <= 3  # room for three chunks of input

    monkeypatch.setattr(runtime_spool, "room_left", room_left)
    log = tmp_path / "vehicle.mcap"
    opening = pickle.dumps((str(log), META, None, "vehicle", True))
    records = _records(5000)[len(_records(0)) :]  # records across 64 KiB chunks of input
    stream = io.BytesIO(HEADER.pack(len(opening), logsink.OPEN) + opening + records)
    path, error = spool(stream)  # type: ignore[misc]
    assert error == NEARLY_FULL and stream.tell() == len(stream.getvalue())
    n, latest, how = spool_extent(path)
    assert how == "disk nearly full"
    record_size = HEADER.size + logsink.STATE_RECORD.size
    assert n == 3 * (1 << 16) // record_size  # three chunks of records after the open one
    assert latest == (n - 1) * 4000 * 1000
    reason = NEARLY_FULL.encode()
    kept = len(HEADER.pack(0, 0)) + len(opening) + n * record_size
    assert path.read_bytes()[kept:] == HEADER.pack(len(reason), CUT) + reason
    write_log([path], tmp_path / "run.mcap")
    summary = summarize_file(tmp_path / "run.mcap")
    assert not summary["truncated"] and "stopped keeping its telemetry" in summary["ended_early"]
