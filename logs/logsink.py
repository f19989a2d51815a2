"""The MCAP log of a pair process, written by a log process once the run ends.

Encoding and writing a controller step (seven JSON messages, zstd chunks) costs about as much
as the tracker and the wire together, and doing it in a second process *during* a lockstep
run slows the pair down even from the other CPU (measured 2-3x on these 2-CPU machines).
So :class:`OffloadedWriter`, which has the :class:`logs.writer.TelemetryWriter` interface the
process shells use (``write``, ``write_log``, ``close``) plus :meth:`OffloadedWriter.log_step`
and :meth:`OffloadedWriter.log_state`, packs each call into a compact binary record, batches
records, and pipes them to a log process (:mod:`logs.logspool`) that only spools them to
``<log>.spool`` while the run lasts and writes the MCAP file from the spool at its end:

* A controller step travels as one ``struct`` record of its float fields (about 3 us to
  pack, against about 60 us to log in place); :func:`logs.runlog.write_log_from_spool`
  rebuilds the frozen dataclasses exactly (float64 in, float64 out) and calls
  :func:`logs.steplog.log_step`, so the file holds the same messages as a log written in
  place (tested).
* Records go down the pipe every ``FLUSH_INTERVAL_S`` of wall time or 64 KiB, and the log
  process hands them to the OS at once: a crash of either process loses at most that batch.
* The log process ignores SIGINT and SIGTERM and stops at the end of its input. When the
  producer closes the writer it sends a close record and waits for the log to be written;
  when the producer dies (``kill -9``) the input just ends, and the log is written with a
  ``/log`` error saying so, footer and all. A spool left by a log process killed itself is
  written with ``python -m logs.logspool --recover SPOOL``.
* A message the writer refuses (a NaN, a schema break) becomes a ``/log`` error line instead
  of ending the log.
* While the run lasts the MCAP file exists but is empty.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import struct
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from base.errors import HytrackError
from base.loop import Command, ReferenceSample, VehicleState
from logs import schemas
from logs.spool import HEADER as _HEADER
from logs.spool import WRITE_FAILED, spool_path
from tracking.core import Diagnostics
from tracking.flat import STEP_LAYOUT

FLUSH_INTERVAL_S = 0.05
"""Longest wall time a record waits in the producer before it goes down the pipe [s]."""
_FLUSH_BYTES = 1 << 14
"""Records buffered in the producer before they go down the pipe [bytes]. The controller's
step records fill 16 kB in about 13 steps, the vehicle's states in about 130: on a disk that
fills within the first thousand steps (a 2 MB run folder at the pair's pace), the vehicle's
first records reach its spool before the controller's spool leaves no room (with 64 kB they
often did not, and the log held none of the vehicle's telemetry)."""
_PIPE_BYTES = 1 << 20

OPEN, STEP, STATE, WRITE, LOG, CLOSE = b"OSVWLC"
"""Record kinds (the log process adds its end record, :data:`logs.spool.END`)."""
_OPEN, _STEP, _STATE, _WRITE, _LOG, _CLOSE = OPEN, STEP, STATE, WRITE, LOG, CLOSE
RULES = ("paper", "measured")
_RULES = RULES


class LogSinkError(HytrackError):
    """The log process could not be started or went away."""


# --- the step record ------------------------------------------------------------------------

_LAYOUT = STEP_LAYOUT
_STATE_LAYOUT = _LAYOUT.section("state")


def _tuple_of(*values: Any) -> tuple:
    """The applied actuation's ``(thrust_n, torque_b_nm, saturated)``."""
    return values


def _step_codec() -> tuple[struct.Struct, Callable[..., bytes], Callable[[Sequence[float]], tuple]]:
    """The step record: ``t_us``, rule index, then the floats of
    :data:`tracking.flat.STEP_LAYOUT` as float64 (ints and bools are exact in
    float64), packed from the step's dataclasses and built back into them through it."""
    record = struct.Struct(f"<qB{_LAYOUT.width}d")
    classes = {"state": VehicleState, "reference": ReferenceSample, "command": Command}
    flatten = [_LAYOUT.section(n).flattener(cls) for n, cls in classes.items()]
    flat_diag = _LAYOUT.section("diagnostics").flattener(Diagnostics)
    build = [_LAYOUT.section(n).builder(cls, _LAYOUT.at(n)) for n, cls in classes.items()]
    build_diag = _LAYOUT.section("diagnostics").builder(Diagnostics, _LAYOUT.at("diagnostics"))
    build_applied = _LAYOUT.section("applied").builder(_tuple_of, _LAYOUT.at("applied"))
    flat_state, flat_ref, flat_command = flatten
    build_state, build_ref, build_command = build
    pack = record.pack

    def pack_step(
        t_us: int, rule: int, s: Any, r: Any, c: Any, a: tuple[Any, Any, Any], d: Any
    ) -> bytes:
        return pack(
            t_us, rule, *flat_state(s), *flat_ref(r), *flat_command(c), a[0], *a[1], a[2],
            *flat_diag(d),
        )  # fmt: skip

    def unpack_step(f: Sequence[float]) -> tuple:
        return build_state(f), build_ref(f), build_command(f), build_applied(f), build_diag(f)

    return record, pack_step, unpack_step


_STEP_RECORD, _pack_step, _unpack_step = _step_codec()
STEP_RECORD = _STEP_RECORD
"""``<qB{STEP_WIDTH}d``: ``t_us``, the jump rule's index in :data:`RULES`, the step's floats
(:data:`tracking.flat.STEP_LAYOUT`)."""
pack_step = _pack_step
"""``pack_step(t_us, rule_index, state, reference, command, applied, diagnostics)``: the
bytes of a step record from the step's dataclasses (what the controller's record holds)."""
STEP_WIDTH = _LAYOUT.width
_STEP_HEAD = struct.Struct("<qB")
"""The step record's head: what :data:`STEP_RECORD` packs before the floats."""
assert _STEP_HEAD.size + 8 * STEP_WIDTH == _STEP_RECORD.size


def step_objects(
    record: tuple[float, ...] | list[float],
) -> tuple[VehicleState, ReferenceSample, Command, tuple, Diagnostics]:
    """``(state, reference, command, applied, diagnostics)`` from the floats of a step record
    (what :func:`tracking.flat.controller_step` returns), exactly."""
    return _unpack_step(record)  # type: ignore[no-any-return]


def _state_codec() -> tuple[struct.Struct, Callable[..., bytes], Callable[..., VehicleState]]:
    """A vehicle state on a state topic: ``t_us``, topic index, the fields of VehicleState
    (:data:`tracking.flat.STATE_LAYOUT`)."""
    record = struct.Struct(f"<qB{_STATE_LAYOUT.width}d")
    flatten = _STATE_LAYOUT.flattener(VehicleState)
    pack = record.pack

    def pack_state(t_us: int, topic: int, s: VehicleState) -> bytes:
        return pack(t_us, topic, *flatten(s))

    return record, pack_state, _STATE_LAYOUT.builder(VehicleState)


_STATE_RECORD, _pack_state, _unpack_state = _state_codec()
_STATE_TOPICS = (schemas.GROUND_TRUTH, schemas.VEHICLE_STATE)
STATE_RECORD, STATE_TOPICS = _STATE_RECORD, _STATE_TOPICS
_TIME = struct.Struct("<q")


def record_time_ns(kind: int, payload: bytes) -> int:
    """The log time [ns] of a record's messages (the order of a merge)."""
    if kind in (STEP, STATE):
        return _TIME.unpack_from(payload)[0] * 1000
    if kind == WRITE:
        return int(pickle.loads(payload)[1])
    if kind == LOG:
        return int(pickle.loads(payload)[0])
    return -1


# --- the producer side ----------------------------------------------------------------------


class OffloadedWriter:
    """A :class:`logs.writer.TelemetryWriter` in a child process (module docstring).

    Parameters
    ----------
    path
        The MCAP file; created (or truncated) here, so a bad path fails at once.
    metadata, config_toml
        As for :class:`~logs.writer.TelemetryWriter`.
    name
        Who writes, for the child's messages (``"controller"``, ``"vehicle"``).
    spool_only
        The log process keeps the spool (``<path>.spool``) and writes no MCAP file: another
        process writes the log from it while the run goes on (``hytrack fly``'s ``run.mcap``,
        :mod:`logs.runlog`); ``path`` itself is never created.
    space_bytes
        Fault injection for tests: the spool has room for this many bytes, as on a disk that
        fills (:func:`logs.spool.spool`). None: the disk's own room.

    A log process that cannot write its spool (a full disk) reads its input to the end all the
    same: the producer goes on, and :attr:`error` says so once the log is closed.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        metadata: dict[str, str],
        config_toml: str | None,
        name: str,
        spool_only: bool = False,
        space_bytes: int | None = None,
    ) -> None:
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            (spool_path(self.path) if spool_only else self.path).write_bytes(b"")
        except OSError as exc:
            raise LogSinkError(f"cannot write the log {self.path}: {exc.strerror}") from None
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "logs.logspool"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,  # a failed spool's reason, read at close()
        )
        assert self._proc.stdin is not None
        self._pipe: IO[bytes] | None = self._proc.stdin
        _grow_pipe(self._pipe)
        self._buffer = bytearray()
        self._next_flush = time.monotonic() + FLUSH_INTERVAL_S
        self.error: str | None = None
        """Why the log process stopped taking records (None while all is well)."""
        opening = (str(self.path), metadata, config_toml, name, spool_only, space_bytes)
        self._record(_OPEN, pickle.dumps(opening))
        self.flush()

    def log_step(
        self,
        t_us: int,
        state: VehicleState,
        ref: ReferenceSample,
        command: Command,
        applied: tuple[float, tuple[float, float, float], bool],
        diag: Diagnostics,
        rule: str,
    ) -> None:
        """:func:`logs.steplog.log_step` in the log process."""
        self._record(
            _STEP, _pack_step(t_us, _RULES.index(rule), state, ref, command, applied, diag)
        )

    def log_record(self, t_us: int, rule: str, record: tuple[float, ...]) -> None:
        """:meth:`log_step` of a step record already flat
        (:func:`tracking.flat.controller_step`): one ``struct`` pack."""
        self._record(_STEP, _STEP_RECORD.pack(t_us, _RULES.index(rule), *record))

    def log_record_floats(self, t_us: int, rule: str, floats: np.ndarray) -> None:
        """:meth:`log_record` of a step record in a float64 array (the compiled turn's,
        :mod:`runtime.controller_turn`): the same bytes, without a float object per field."""
        if floats.shape != (STEP_WIDTH,):
            raise ValueError(f"a step record has {STEP_WIDTH} floats, got {floats.shape}")
        data = np.ascontiguousarray(floats, "<f8").tobytes()  # no copy on a little-endian host
        self._record(_STEP, _STEP_HEAD.pack(t_us, _RULES.index(rule)) + data)

    def log_state(self, topic: str, t_us: int, state: VehicleState) -> None:
        """``write(topic, t_us * 1000, telemetry.vehicle_state_message(...))`` in the log process
        (``topic`` is the ground truth or the measured state)."""
        self._record(_STATE, _pack_state(t_us, _STATE_TOPICS.index(topic), state))

    def log_state_x(self, topic: str, t_us: int, x: tuple[float, ...]) -> None:
        """:meth:`log_state` of the state whose flat vector ``x`` lists the fields of
        :class:`VehicleState` in order (``p_w``, ``v_w``, ``q_wb``, ``omega_b``: the 13-tuple of
        :mod:`plant.dynamics`): the same record, packed without building the state."""
        self._record(_STATE, _STATE_RECORD.pack(t_us, _STATE_TOPICS.index(topic), *x))

    def write(self, topic: str, log_time_ns: int, message: dict[str, Any]) -> None:
        self._record(_WRITE, pickle.dumps((topic, log_time_ns, message), protocol=5))

    def write_log(self, log_time_ns: int, level: int, message: str, *, name: str = "") -> None:
        self._record(_LOG, pickle.dumps((log_time_ns, int(level), message, name), protocol=5))

    def _record(self, kind: int, payload: bytes) -> None:
        if self._pipe is None:
            return
        buffer = self._buffer
        buffer += _HEADER.pack(len(payload), kind)
        buffer += payload
        if len(buffer) >= _FLUSH_BYTES or time.monotonic() >= self._next_flush:
            self.flush()

    def flush(self) -> None:
        """Send what is buffered down the pipe (blocks while the pipe is full)."""
        self._next_flush = time.monotonic() + FLUSH_INTERVAL_S
        if self._pipe is None or not self._buffer:
            return
        try:
            self._pipe.write(self._buffer)
            self._pipe.flush()
        except (BrokenPipeError, OSError) as exc:
            self._lost(f"the log process went away ({exc.__class__.__name__})")
        self._buffer.clear()

    def _lost(self, why: str) -> None:
        self.error = why
        self._close_pipe()
        with contextlib.suppress(OSError):  # an output that cannot be written stops nothing
            print(f"hytrack: warning: {why}; {self.path} ends here", file=sys.stderr)

    def _close_pipe(self) -> None:
        pipe, self._pipe = self._pipe, None
        if pipe is not None:
            with contextlib.suppress(OSError):
                pipe.close()

    def close(self, timeout_s: float = 600.0) -> None:
        """Send the close record and wait for the log process to finish the file."""
        if self._pipe is not None:
            self._record(_CLOSE, b"")
            self.flush()
            self._close_pipe()
        try:
            code = self._proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            code = self._proc.wait()
            self.error = self.error or f"the log process did not finish within {timeout_s} s"
        if code == WRITE_FAILED and self.error is None:
            said = b""
            if self._proc.stdout is not None:
                with contextlib.suppress(OSError):
                    said = self._proc.stdout.read()
            self.error = said.decode(errors="replace").strip() or (
                f"the log process could not write {spool_path(self.path).name}"
            )
        elif code != 0 and self.error is None:
            self.error = f"the log process exited with code {code}"
        if self._proc.stdout is not None:
            self._proc.stdout.close()

    def __enter__(self) -> OffloadedWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _grow_pipe(pipe: IO[bytes]) -> None:
    """Raise the pipe's capacity so a burst (a jump's /log line, a chunk flush) never blocks."""
    try:
        import fcntl

        fcntl.fcntl(pipe.fileno(), getattr(fcntl, "F_SETPIPE_SZ", 1031), _PIPE_BYTES)
    except (ImportError, OSError):
        pass
