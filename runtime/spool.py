"""The spool of a pair process's log: its record format and the copying of records to it
(standard library only: the log process, :mod:`runtime.logspool`, imports nothing else
while the run lasts).

A spool ``<log path>.spool`` holds the records a producer (:class:`runtime.logsink.OffloadedWriter`)
sent, each behind a :data:`HEADER`, the first an open record (:data:`OPEN`), the last the log
process's end record (:data:`END`); :mod:`runtime.runlog` writes MCAP from spools.
"""

from __future__ import annotations

import contextlib
import errno
import os
import pickle
import struct
from pathlib import Path
from typing import IO

SPOOL_SUFFIX = ".spool"
"""The records of a run in progress sit in ``<log path>.spool`` until the log is written."""
HEADER = struct.Struct("<IB")
"""Record header: payload length [bytes], kind (the kinds: runtime.logsink)."""
OPEN = ord("O")
END = ord("E")
"""The log process's last record in a spool: its input ended (the producer's close record
before it, or the producer's death)."""
_END_RECORD = HEADER.pack(0, END)


def spool_path(log_path: str | os.PathLike[str]) -> Path:
    return Path(str(log_path) + SPOOL_SUFFIX)


def read_exact(stream: IO[bytes], n: int) -> bytes | None:
    data = stream.read(n)
    return data if data is not None and len(data) == n else None


WRITE_FAILED = 3
"""Exit code of a log process whose spool could not be written (a full disk): it kept
reading its input to the end, so its producer never waited, and kept nothing after the
failed write."""


def spool(stream: IO[bytes]) -> tuple[Path, str | None] | None:
    """Copy the records on ``stream`` to the spool its open record names, until it ends.

    Returns the spool's path and, when a write failed, the OS's reason (nothing is written
    after a failed write: the spool ends with the records before it, the last perhaps cut
    short, which readers leave out). The input is read to its end either way. None when the
    input does not start with an open record."""
    header = read_exact(stream, HEADER.size)
    if header is None or header[4] != OPEN:
        return None
    payload = read_exact(stream, HEADER.unpack(header)[0])
    if payload is None:
        return None
    opening = pickle.loads(payload)
    path = spool_path(opening[0])
    space = opening[5] if len(opening) > 5 else None
    error: str | None = None
    with path.open("r+b" if path.exists() else "wb", buffering=0) as out:
        out.truncate()
        sink = _Sink(out.fileno(), space)
        try:
            sink.write(header + payload)
        except OSError as exc:
            error = exc.strerror or str(exc)
        read = getattr(stream, "read1", stream.read)
        while chunk := read(1 << 16):
            if error is None:
                try:
                    sink.write(chunk)  # in the OS's hands: a crash here loses nothing received
                except OSError as exc:
                    error = exc.strerror or str(exc)
            # after a failed write the records are read and dropped: the producer never waits
        if error is None:
            try:
                sink.write(_END_RECORD)
            except OSError as exc:
                error = exc.strerror or str(exc)
    return path, error


class _Sink:
    """Whole writes to a file descriptor; ``space``: the room the disk has for the file
    [bytes] (fault injection for tests: past it a write fails with ``ENOSPC`` after writing
    what fits, as on a disk that fills), None for the disk's own."""

    def __init__(self, fd: int, space: int | None) -> None:
        self.fd = fd
        self.space = space
        self.written = 0

    def write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            if self.space is not None and self.written + len(view) > self.space:
                room = max(0, self.space - self.written)
                if room:
                    self.written += os.write(self.fd, view[:room])
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            n = os.write(self.fd, view)
            self.written += n
            view = view[n:]


def keeps_spool(path: Path) -> bool:
    """The spool's open record asks for the spool to be kept (another process writes the
    log from it: ``OffloadedWriter(spool_only=True)``)."""
    with path.open("rb") as stream:
        header = read_exact(stream, HEADER.size)
        payload = None if header is None else read_exact(stream, HEADER.unpack(header)[0])
    opening = pickle.loads(payload) if payload is not None else ()
    return len(opening) > 4 and bool(opening[4])


def stay_out_of_the_way() -> None:
    """Run only on CPU time the control loop does not want.

    Pinned to one CPU (inherited from a producer started with ``--pin-cpu``), move to the
    others; and take the idle scheduling class (nice 19 where there is none). A full pipe
    makes the producer wait, which frees a CPU for this process.
    """
    if hasattr(os, "sched_getaffinity"):
        inherited = os.sched_getaffinity(0)
        others = set(range(os.cpu_count() or 1)) - inherited
        if len(inherited) == 1 and others:
            with contextlib.suppress(OSError):
                os.sched_setaffinity(0, others)
    try:
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))  # type: ignore[attr-defined]
    except (AttributeError, OSError):
        with contextlib.suppress(OSError):
            os.nice(19)
