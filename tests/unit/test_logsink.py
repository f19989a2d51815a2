"""The log written by a helper process holds what a log written in place holds, and survives
the death of the process that feeds it."""

from __future__ import annotations

import math
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from base.loop import ReferenceSample, VehicleState
from logs import logsink, schemas
from logs.logsink import LogSinkError, OffloadedWriter
from logs.reader import read_log
from logs.spool import spool_path
from logs.steplog import log_step
from logs.writer import TelemetryWriter
from tracking.core import initial_memory, step
from tracking.params import TrackerParams
from tracking.reference import PaperEllipse

REPO = Path(__file__).resolve().parents[2]
META = {"config_json": "{}", "hytrack": "test", "command": "test"}


def random_steps(n: int, seed: int = 3) -> list[tuple]:
    """``n`` real tracker steps from random states along the paper's reference."""
    rng = random.Random(seed)
    params = TrackerParams()
    memory = initial_memory(1)
    out = []
    reference = PaperEllipse()
    for k in range(n):
        q = [rng.gauss(0, 1) for _ in range(4)]
        norm = math.sqrt(sum(x * x for x in q))
        state = VehicleState(
            (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-3, 3)),
            (rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-2, 2)),
            (q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm),
            (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-5, 5)),
        )
        t_us = 4000 * k
        ref = ReferenceSample(*reference.at(t_us / 1e6))
        command, memory, diag = step(state, ref, memory, params)
        applied = (command.thrust_n * 0.5, command.torque_b_nm, k % 2 == 0)
        out.append((t_us, state, ref, command, applied, diag))
    return out


def test_step_record_rebuilds_every_field_exactly() -> None:
    for t_us, state, ref, command, applied, diag in random_steps(50):
        record = logsink._pack_step(t_us, 1, state, ref, command, applied, diag)
        back_t, rule, *floats = logsink._STEP_RECORD.unpack(record)
        assert (back_t, rule) == (t_us, 1)
        assert logsink._unpack_step(floats) == (state, ref, command, applied, diag)
    assert any(diag.jumped for *_, diag in random_steps(50)), "no jump: h and jumped untested"


def _write_everything(writer: TelemetryWriter | OffloadedWriter, steps: list[tuple]) -> None:
    next_view_us = 0
    for t_us, state, ref, command, applied, diag in steps:
        if isinstance(writer, OffloadedWriter):
            writer.log_step(t_us, state, ref, command, applied, diag, "measured")
            writer.log_state(schemas.GROUND_TRUTH, t_us, state)
            x = (*state.p_w, *state.v_w, *state.q_wb, *state.omega_b)  # plant.dynamics layout
            writer.log_state_x(schemas.VEHICLE_STATE, t_us, x)
        else:
            next_view_us = log_step(
                writer, t_us, state, ref, command, applied, diag, "measured", next_view_us
            )
            message = {
                "t_s": t_us / 1e6,
                "p_w_m": state.p_w,
                "v_w_m_s": state.v_w,
                "q_wb": state.q_wb,
                "omega_b_rad_s": state.omega_b,
            }
            writer.write(schemas.GROUND_TRUTH, t_us * 1000, message)
            writer.write(schemas.VEHICLE_STATE, t_us * 1000, message)
        event = {"t_s": t_us / 1e6, "source": "controller", "event": "e", "detail": "d"}
        writer.write(schemas.LINK_EVENT, t_us * 1000, event)
    writer.write_log(5, schemas.LogLevel.WARNING, "a line", name="tracker")


def test_offloaded_log_equals_a_log_written_in_place(tmp_path: Path) -> None:
    steps = random_steps(300)
    with TelemetryWriter(tmp_path / "inline.mcap", metadata=META, config_toml="x = 1\n") as w:
        _write_everything(w, steps)
    offloaded = OffloadedWriter(
        tmp_path / "offloaded.mcap", metadata=META, config_toml="x = 1\n", name="controller"
    )
    _write_everything(offloaded, steps)
    offloaded.close()
    assert offloaded.error is None
    inline, off = read_log(tmp_path / "inline.mcap"), read_log(tmp_path / "offloaded.mcap")
    assert not off.truncated
    assert off.run_metadata == inline.run_metadata
    assert off.config_toml == inline.config_toml
    for topic in inline.topics:
        assert off.messages(topic) == inline.messages(topic), topic
    assert off.count(schemas.TRACKER) == 300


def test_a_step_record_in_an_array_is_the_bytes_of_one_in_a_tuple(tmp_path: Path) -> None:
    """The compiled turn's record (a float64 array) goes to the log as the same record."""
    writer = OffloadedWriter(tmp_path / "a.mcap", metadata=META, config_toml=None, name="c")
    sent: list[tuple[int, bytes]] = []
    real_record = writer._record
    writer._record = lambda kind, payload: sent.append((kind, payload))  # type: ignore[method-assign]
    rng = random.Random(9)
    for rule in logsink.RULES:
        record = tuple(rng.uniform(-1e3, 1e3) for _ in range(logsink.STEP_WIDTH))
        writer.log_record(123456, rule, record)
        writer.log_record_floats(123456, rule, np.array(record))
    with pytest.raises(ValueError, match="floats"):
        writer.log_record_floats(1, logsink.RULES[0], np.zeros(3))
    writer._record = real_record  # type: ignore[method-assign]
    writer.close()
    assert len(sent) == 2 * len(logsink.RULES)
    assert all(a == b for a, b in zip(sent[::2], sent[1::2], strict=True))


def test_a_refused_message_becomes_a_log_line(tmp_path: Path) -> None:
    writer = OffloadedWriter(tmp_path / "a.mcap", metadata=META, config_toml=None, name="vehicle")
    bad = {"t_s": 0.0, "source": "vehicle", "event": "x", "detail": "y", "extra": math.nan}
    writer.write(schemas.LINK_EVENT, 1000, bad)
    writer.write(schemas.LINK_EVENT, 2000, {**bad, "extra": 1.0} | {"t_s": 2e-6})
    writer.close()
    log = read_log(tmp_path / "a.mcap")
    lines = [m["message"] for m in log.messages(schemas.LOG)]
    assert any("refused" in line for line in lines), lines
    assert not log.truncated


def test_bad_path_fails_at_once(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("")
    with pytest.raises(LogSinkError, match="cannot write the log"):
        OffloadedWriter(tmp_path / "file" / "x.mcap", metadata=META, config_toml=None, name="v")


def test_log_is_whole_after_the_producer_is_killed(tmp_path: Path) -> None:
    """kill -9 of the producer: the log process finishes the file with all records sent."""
    path = tmp_path / "killed.mcap"
    script = textwrap.dedent(
        f"""
        import os, signal, sys
        sys.path.insert(0, {str(REPO)!r})
        from logs.logsink import OffloadedWriter
        from logs import schemas
        w = OffloadedWriter({str(path)!r}, metadata={META!r}, config_toml=None, name="controller")
        for k in range(2000):
            w.write(schemas.LINK_EVENT, k * 1000,
                    {{"t_s": k / 1e6, "source": "controller", "event": "e", "detail": ""}})
        w.flush()
        print(w._proc.pid, flush=True)
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=60, check=False
    )
    assert proc.returncode == -signal.SIGKILL
    sink_pid = int(proc.stdout.split()[0])
    _wait_gone(sink_pid)
    log = read_log(path)
    assert not log.truncated
    assert log.count(schemas.LINK_EVENT) == 2000
    last = log.messages(schemas.LOG)[-1]["message"]
    assert "ended without closing its log" in last
    assert not spool_path(path).exists()


def test_a_leftover_spool_is_recovered(tmp_path: Path) -> None:
    """A log process killed itself leaves its spool; --recover writes the log from it."""
    path = tmp_path / "left.mcap"
    writer = OffloadedWriter(path, metadata=META, config_toml=None, name="vehicle")
    steps = random_steps(20)
    for t_us, state, *_ in steps:
        writer.log_state(schemas.GROUND_TRUTH, t_us, state)
    writer.flush()
    spool = spool_path(path)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and not (spool.exists() and spool.stat().st_size > 2000):
        time.sleep(0.01)
    os.kill(writer._proc.pid, signal.SIGKILL)
    writer._proc.wait()
    assert spool.exists() and path.read_bytes() == b""
    proc = subprocess.run(
        [sys.executable, "-m", "logs.logspool", "--recover", str(spool)],
        capture_output=True, text=True, timeout=60, check=False, cwd=REPO,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    log = read_log(path)
    assert [m["p_w_m"] for m in log.messages(schemas.GROUND_TRUTH)] == [
        list(state.p_w) for _, state, *_ in steps
    ]
    assert "recovered from left.mcap.spool" in log.messages(schemas.LOG)[-1]["message"]
    assert not spool.exists()


def _wait_gone(pid: int, timeout_s: float = 20.0) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            status = Path(f"/proc/{pid}/status").read_text()
        except FileNotFoundError:
            return
        if "\nState:\tZ" in status:
            return  # exited, not yet reaped by whoever adopted it
        time.sleep(0.02)
    raise AssertionError(f"log process {pid} still running after {timeout_s} s")
